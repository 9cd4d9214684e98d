"""``mocha-synth stats``: image statistics of a corpus against real stereo references.

Per pair (the left image unless stated; images in 8-bit levels 0..255, 16-bit sources
scaled by 1/257 as every loader does); the definitions and thresholds are also in
docs/realism.md:

* ``saturated``: share of pixels with any channel >= :data:`SATURATED_LEVEL` (254);
* ``dark``: share of pixels with every channel <= :data:`DARK_LEVEL` (2);
* ``noise_sigma``: Gaussian noise sigma in levels, scikit-image's
  ``estimate_sigma`` (wavelet MAD of the finest diagonal db2 band) per RGB channel,
  averaged over the three channels;
* ``gradient_median``: median gradient magnitude (levels/px) of the grey image (BT.601
  luma) after a Gaussian blur of :data:`BLUR_SIGMA_PX` (so that noise counts little),
  central differences;
* ``low_texture``: share of pixels whose local gradient energy, the root mean square of
  that gradient magnitude over a :data:`TEXTURE_WINDOW_PX` square window, is below
  :data:`LOW_TEXTURE_LEVELS_PER_PX`;
* ``lr_residual``: median over VALID, non-occluded (neither OCCLUDED nor OUT_OF_VIEW,
  where the source has masks) pixels whose match lies inside the right image of the
  per-pixel mean over RGB of ``|I0(x) - I1(x - d(x))|``, ``I1`` sampled bilinearly at the
  ground-truth disparity (``render.corpus.check``'s warp);
* ``disp_p5``, ``disp_p50``, ``disp_p95``: percentiles of the valid disparities divided
  by the image width; ``valid``: share of pixels with ground truth;
* ``sgbm_bad2``: OpenCV SGBM (``train.evaluate.SGBMMethod``) bad-2 (error > 2 px) on
  the valid, non-occluded pixels (all valid pixels without masks).
* ``spectrum_slope``: slope of the radially averaged power spectrum of the grey image on
  log-log axes (natural images: about -2), fitted from :data:`SLOPE_BAND` cycles per
  image to a quarter cycle per pixel over the central square, Hann-windowed;
* ``colour_spread``: the spread of colours, ``sqrt(var a* + var b*)`` of the CIELAB
  chromaticity over the pixels (0 for a grey image).

:func:`spectrum_slope` and :func:`colour_spread` also describe texture bitmaps
(tests/test_texture_statistics.py compares the families' textures with photographs).

Per data set: the median and the 10th / 90th percentiles of each statistic over its
pairs. The built-in real pair (Middlebury 2014 *Motorcycle* from scikit-image,
``train.datasets.builtin``) is a reference unless left out.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import torch
from matplotlib.figure import Figure
from scipy import ndimage

from render.corpus.check import _sample_at
from scenes.errors import SpecError
from train.datasets import LOADERS
from train.datasets.builtin import BuiltinMotorcycle
from train.evaluate import SGBMMethod, guess_format, open_dataset
from train.metrics import disparity_metrics, regions

SATURATED_LEVEL = 254.0
DARK_LEVEL = 2.0
BLUR_SIGMA_PX = 1.0
TEXTURE_WINDOW_PX = 5
LOW_TEXTURE_LEVELS_PER_PX = 2.0
LUMA = (0.299, 0.587, 0.114)
#: Lowest frequency (cycles per image side) of the spectrum slope fit.
SLOPE_BAND = 4
BUILTIN = "Motorcycle (builtin)"

#: statistic -> (column heading, factor for display: 100 for shares in %).
STATISTICS = {
    "saturated": ("saturated %", 100.0),
    "dark": ("dark %", 100.0),
    "noise_sigma": ("noise sigma (levels)", 1.0),
    "gradient_median": ("median gradient (levels/px)", 1.0),
    "low_texture": ("low texture %", 100.0),
    "lr_residual": ("L/R residual (levels)", 1.0),
    "disp_p5": ("disp p5 (% width)", 100.0),
    "disp_p50": ("disp p50 (% width)", 100.0),
    "disp_p95": ("disp p95 (% width)", 100.0),
    "valid": ("valid %", 100.0),
    "sgbm_bad2": ("SGBM bad-2 %", 100.0),
    "spectrum_slope": ("spectrum slope", 1.0),
    "colour_spread": ("colour spread (Lab)", 1.0),
}


def hwc_levels(image: torch.Tensor) -> np.ndarray:
    """``(3, H, W)`` tensor of levels -> ``(H, W, 3)`` float64 array of the same levels."""
    return image.permute(1, 2, 0).numpy().astype(np.float64)


def saturated_share(image: np.ndarray) -> float:
    """Share of pixels of ``(H, W, 3)`` levels with any channel >= SATURATED_LEVEL."""
    return float(np.mean((image >= SATURATED_LEVEL).any(axis=-1)))


def dark_share(image: np.ndarray) -> float:
    """Share of pixels of ``(H, W, 3)`` levels with every channel <= DARK_LEVEL."""
    return float(np.mean((image <= DARK_LEVEL).all(axis=-1)))


def noise_sigma(image: np.ndarray) -> float:
    """Noise sigma (levels) of ``(H, W, 3)``: wavelet MAD per channel, averaged; 0 where
    the finest diagonal band is exactly zero (scikit-image drops zeros and gives NaN)."""
    from skimage.restoration import estimate_sigma

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sigma = float(estimate_sigma(image, average_sigmas=True, channel_axis=-1))
    return sigma if np.isfinite(sigma) else 0.0


def gradient_statistics(image: np.ndarray) -> tuple[float, float]:
    """(median gradient magnitude, low-texture share) of ``(H, W, 3)`` levels."""
    grey = ndimage.gaussian_filter(image @ np.asarray(LUMA), BLUR_SIGMA_PX, mode="nearest")
    gy, gx = np.gradient(grey)
    energy = ndimage.uniform_filter(gx**2 + gy**2, TEXTURE_WINDOW_PX, mode="nearest")
    return (float(np.median(np.hypot(gx, gy))),
            float(np.mean(energy < LOW_TEXTURE_LEVELS_PER_PX**2)))


def spectrum_slope(image: np.ndarray) -> float | None:
    """Log-log slope of the radially averaged power spectrum of ``(H, W, 3)`` levels (or
    an ``(H, W)`` grey image): the central square of side ``s`` (BT.601 luma), its mean
    removed, times a 2-D Hann window; power averaged over integer radii ``r`` (``r / s``
    cycles per pixel) and fitted by a line over ``SLOPE_BAND <= r <= s / 4``. None for
    an image under 32 pixels a side or without contrast."""
    grey = image @ np.asarray(LUMA) if image.ndim == 3 else np.asarray(image, np.float64)
    s = min(grey.shape)
    if s < 32:
        return None
    top, left = (grey.shape[0] - s) // 2, (grey.shape[1] - s) // 2
    g = grey[top:top + s, left:left + s]
    g = (g - g.mean()) * np.outer(np.hanning(s), np.hanning(s))
    power = np.abs(np.fft.fftshift(np.fft.fft2(g))) ** 2
    y, x = np.indices(power.shape) - s // 2
    r = np.rint(np.hypot(x, y)).astype(np.int64)
    profile = np.bincount(r.ravel(), power.ravel()) / np.maximum(np.bincount(r.ravel()), 1)
    radii = np.arange(SLOPE_BAND, s // 4 + 1)
    if not np.all(profile[radii] > 0):
        return None
    return float(np.polyfit(np.log(radii), np.log(profile[radii]), 1)[0])


def colour_spread(image: np.ndarray) -> float:
    """``sqrt(var a* + var b*)`` over the pixels of ``(H, W, 3)`` sRGB levels 0..255 in
    CIELAB (D65, scikit-image's ``rgb2lab``): how far the colours spread around their
    mean chromaticity."""
    from skimage.color import rgb2lab

    lab = rgb2lab(np.clip(image / 255.0, 0.0, 1.0))
    return float(np.sqrt(lab[..., 1].var() + lab[..., 2].var()))


def photometric_residual(left: np.ndarray, right: np.ndarray, disparity: np.ndarray,
                         region: np.ndarray) -> float | None:
    """Median over ``region`` (``(H, W)`` bool) of ``mean_c |left - right(x - d)|`` in
    levels; pixels whose match falls outside the right image are left out."""
    x1 = np.mgrid[0:disparity.shape[0], 0:disparity.shape[1]][1] - disparity.astype(np.float64)
    region = region & (x1 >= 0) & (x1 <= disparity.shape[1] - 1)
    if not region.any():
        return None
    err = np.abs(left - _sample_at(right, x1)).mean(axis=-1)
    return float(np.median(err[region]))


def disparity_percentiles(disparity: np.ndarray, valid: np.ndarray) -> dict[str, float | None]:
    """p5, p50, p95 of the valid disparities relative to the image width."""
    if not valid.any():
        return dict.fromkeys(("disp_p5", "disp_p50", "disp_p95"))
    p = np.percentile(disparity[valid], [5, 50, 95]) / disparity.shape[1]
    return {"disp_p5": float(p[0]), "disp_p50": float(p[1]), "disp_p95": float(p[2])}


def sgbm_bad2(sample: dict) -> float | None:
    """SGBM bad-2 of one sample on its valid, non-occluded pixels (all valid without masks)."""
    pred = SGBMMethod()(sample)[None]
    result = disparity_metrics(pred, sample["disparity"], sample["valid"], sample.get("masks"))
    return result["nocc" if "nocc" in result else "all"]["bad_2"]


def pair_statistics(sample: dict, sgbm: bool = True) -> dict:
    """Every statistic of :data:`STATISTICS` for one sample dict (``None`` where empty)."""
    left, right = hwc_levels(sample["left"]), hwc_levels(sample["right"])
    disp, valid = sample["disparity"][0].numpy(), sample["valid"][0].numpy()
    good = regions(sample["valid"], sample.get("masks"))
    good = (good["nocc"] if "nocc" in good else good["all"])[0].numpy()
    gradient, low = gradient_statistics(left)
    return {"name": sample.get("name", ""), "size": [disp.shape[1], disp.shape[0]],
            "saturated": saturated_share(left), "dark": dark_share(left),
            "noise_sigma": noise_sigma(left), "gradient_median": gradient, "low_texture": low,
            "lr_residual": photometric_residual(left, right, disp, good),
            **disparity_percentiles(disp, valid), "valid": float(valid.mean()),
            "sgbm_bad2": sgbm_bad2(sample) if sgbm else None,
            "spectrum_slope": spectrum_slope(left), "colour_spread": colour_spread(left)}


def summarise(pairs: list[dict]) -> dict[str, dict]:
    """Statistic -> ``{"median", "p10", "p90", "n"}`` over the pairs that have it."""
    out = {}
    for key in STATISTICS:
        values = [p[key] for p in pairs if p.get(key) is not None]
        if values:
            p10, p50, p90 = np.percentile(values, [10, 50, 90])
            out[key] = {"median": float(p50), "p10": float(p10), "p90": float(p90),
                        "n": len(values)}
        else:
            out[key] = {"median": None, "p10": None, "p90": None, "n": 0}
    return out


def dataset_statistics(label: str, fmt: str, path: str, samples: Iterable[dict],
                       log=None) -> dict:
    """Per-pair statistics and their summary for one data set."""
    pairs = []
    for s in samples:
        pairs.append(pair_statistics(s))
        if log is not None:
            log(f"{label}: {pairs[-1]['name']}")
    return {"label": label, "format": fmt, "path": path, "pairs": pairs,
            "summary": summarise(pairs)}


def resolve_datasets(dataset: Path, items: list[tuple[str, str]]) -> list[tuple[Path, str]]:
    """(folder, format) of DATASET and each ``--reference``, from the command line's
    ``("reference" | "format", text)`` items in their order: a ``--format`` applies to
    the ``--reference`` before it (to DATASET when first); ``--reference DIR:FORMAT``
    names the format directly. DATASET defaults to ``ours``; a reference without a format
    gets the one its folder shows (``train.evaluate.guess_format``)."""
    out: list[list] = [[Path(dataset), None]]
    for kind, text in items:
        if kind == "reference":
            folder, _, fmt = text.rpartition(":")
            out.append([Path(folder), fmt] if folder and fmt in LOADERS else [Path(text), None])
        elif out[-1][1] is not None:
            raise SpecError(f"--format {text}: {out[-1][0]} already has format {out[-1][1]}")
        elif text not in LOADERS:
            raise SpecError(f"--format: unknown format '{text}' ({', '.join(LOADERS)})")
        else:
            out[-1][1] = text
    out[0][1] = out[0][1] or "ours"
    for ref in out[1:]:
        ref[1] = ref[1] or guess_format(ref[0])
        if ref[1] is None:
            raise SpecError(f"--reference {ref[0]}: cannot tell the layout; add --format "
                            f"({', '.join(LOADERS)})")
    return [(folder, fmt) for folder, fmt in out]


def _label(folder: Path, fmt: str) -> str:
    name = f"{folder.parent.name}/{folder.name}" if folder.name.isdigit() else folder.name
    return f"{name} ({fmt})"


def run_stats(datasets: list[tuple[Path, str]], out: Path, limit: int | None = None,
              builtin: bool = True, log=None) -> dict:
    """Statistics of every (folder, format) data set (the first is the corpus) and of
    the built-in pair; writes ``out/stats.json`` and ``out/stats.png``."""
    results = []
    for folder, fmt in datasets:
        data = open_dataset(fmt, folder)
        count = len(data) if limit is None else min(limit, len(data))
        results.append(dataset_statistics(_label(folder, fmt), fmt, str(folder),
                                          (data[i] for i in range(count)), log))
    if builtin:
        results.append(dataset_statistics(BUILTIN, "builtin", "skimage.data.stereo_motorcycle",
                                          iter(BuiltinMotorcycle()), log))
    result = {"thresholds": {"saturated_level": SATURATED_LEVEL, "dark_level": DARK_LEVEL,
                             "blur_sigma_px": BLUR_SIGMA_PX,
                             "texture_window_px": TEXTURE_WINDOW_PX,
                             "low_texture_levels_per_px": LOW_TEXTURE_LEVELS_PER_PX,
                             "sgbm_bad": 2.0},
              "datasets": results}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(result, indent=2) + "\n")
    figure(results, out / "stats.png")
    return result


def _cell(summary: dict, factor: float) -> str:
    if summary["median"] is None:
        return "-"
    m, lo, hi = (factor * summary[k] for k in ("median", "p10", "p90"))
    return f"{m:.2f}" if summary["n"] == 1 else f"{m:.2f} [{lo:.2f}, {hi:.2f}]"


def markdown_table(result: dict) -> str:
    """One row per data set: median [p10, p90] over its pairs of each statistic."""
    head = ["data set", "pairs", "size", *(label for label, _ in STATISTICS.values())]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in result["datasets"]:
        size = "x".join(map(str, d["pairs"][0]["size"])) if d["pairs"] else "-"
        cells = [_cell(d["summary"][k], f) for k, (_, f) in STATISTICS.items()]
        lines.append(f"| {d['label']} | {len(d['pairs'])} | {size} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(results: list[dict], png: Path) -> None:
    """One panel per statistic: per-pair values of each data set side by side (box and
    points)."""
    rows = -(-len(STATISTICS) // 4)
    fig = Figure(figsize=(16, 3.4 * rows), dpi=80)
    axes = fig.subplots(rows, 4).ravel()
    labels = [d["label"] for d in results]
    for ax, (key, (title, factor)) in zip(axes, STATISTICS.items(), strict=False):
        for i, d in enumerate(results):
            values = [factor * p[key] for p in d["pairs"] if p[key] is not None]
            if values:
                ax.boxplot([values], positions=[i], widths=0.5, showfliers=False)
                ax.plot(np.full(len(values), i), values, "o", alpha=0.5, markersize=4)
        ax.set_title(title, fontsize=10)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
        ax.set_xlim(-0.5, len(labels) - 0.5)
    for ax in axes[len(STATISTICS):]:
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(png)
