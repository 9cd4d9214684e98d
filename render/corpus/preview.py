"""Contact sheets of sample folders: im0, im1, disparity (turbo, with a scale bar) and
the mask classes overlaid on the left image; ``mocha-synth preview``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from render.corpus.dataset import Dataset
from render.io import read_pfm, read_png
from render.masks import Mask, has
from scenes.errors import SpecError

#: Overlay colours of the mask classes (later entries drawn on top).
OVERLAY = (
    (Mask.OCCLUDED | Mask.OUT_OF_VIEW, (0.9, 0.15, 0.15)),
    (Mask.TEXTURELESS, (0.55, 0.55, 0.55)),
    (Mask.SPECULAR, (1.0, 0.8, 0.1)),
    (Mask.TRANSPARENT, (0.2, 0.8, 1.0)),
    (Mask.LOW_VISIBILITY, (0.75, 0.75, 1.0)),
    (Mask.THIN, (0.1, 1.0, 0.2)),
    (Mask.PARTICLE, (1.0, 0.3, 1.0)),
    (Mask.EDGE, (1.0, 1.0, 1.0)),
)


def mask_overlay(image: np.ndarray, masks: np.ndarray, alpha: float = 0.6) -> np.ndarray:
    """(H, W, 3) float image in [0, 1]: the darkened left image with mask colours."""
    out = image.astype(np.float64) / 255.0 * 0.5
    for bits, colour in OVERLAY:
        sel = (masks & np.uint16(bits)) != 0
        out[sel] = (1 - alpha) * out[sel] + alpha * np.asarray(colour)
    return out


def contact_sheet(samples: list[Path], out: Path, titles: list[str] | None = None,
                  histogram: bool = False) -> None:
    """One row per sample folder (plus, with ``histogram``, a last row with the
    histogram of all their valid left disparities); writes a PNG at ``out``."""
    n = len(samples)
    rows = n + (1 if histogram else 0)
    fig = Figure(figsize=(12, 2.4 * rows), dpi=72)
    grid = fig.add_gridspec(rows, 4)
    axes = np.array([[fig.add_subplot(grid[r, c]) for c in range(4)] for r in range(n)])
    values = []
    for row, folder in enumerate(samples):
        im0, im1 = read_png(folder / "im0.png"), read_png(folder / "im1.png")
        disp, masks = read_pfm(folder / "disp0.pfm"), read_png(folder / "masks0.png")
        valid = has(masks, Mask.VALID)
        values.append(disp[valid])
        ax = axes[row]
        ax[0].imshow(im0)
        ax[1].imshow(im1)
        shown = ax[2].imshow(np.where(valid, disp, np.nan), cmap="turbo")
        fig.colorbar(shown, ax=ax[2], fraction=0.046, pad=0.02, label="px")
        ax[3].imshow(mask_overlay(im0, masks))
        ax[0].set_ylabel(titles[row] if titles else folder.name, fontsize=8)
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
    for a, title in zip(axes[0], ("im0", "im1", "disp0", "masks"), strict=True):
        a.set_title(title, fontsize=9)
    if histogram:
        hist = fig.add_subplot(grid[n, :])
        hist.hist(np.concatenate(values), bins=100, color="0.3")
        hist.set_xlabel("disparity (px), valid left pixels")
        hist.set_ylabel("pixels")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)


def preview_dataset(root: Path, out: Path, n: int = 16) -> int:
    """``mocha-synth preview``: a contact sheet of the first ``n`` finished samples of a
    dataset with a disparity histogram; returns how many samples it shows."""
    ds = Dataset(Path(root))
    entries = [e for _, e in sorted(ds.finished().items())][:n]
    if not entries:
        raise SpecError(f"{root}: no finished samples to preview")
    contact_sheet([ds.sample_dir(e["index"]) for e in entries], Path(out),
                  [e.get("case", e.get("family", e["id"])) + f" {e['id']}" for e in entries],
                  histogram=True)
    return len(entries)
