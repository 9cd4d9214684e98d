"""``mocha-synth check``: verify a dataset folder sample by sample.

For every ``ok`` manifest line: every listed file exists with the recorded sha256;
images are (H, W, 3) uint8, disparities (H, W) float32, masks (H, W) uint16 with the
sizes of ``calib.json``; and two ground-truth QA measures:

* left/right consistency: on VALID, non-occluded, non-edge left pixels, disp1 at
  x - disp0 equals disp0 within :data:`LR_TOLERANCE_PX` on at least
  :data:`LR_MIN_FRACTION` of them; disp1 there is the bilinear sample or the value at
  either of the two right pixel centres around x - disp0, whichever agrees best (where
  those two centres straddle a depth edge of the right view, interpolating across it
  means nothing; scenes dense with small objects have many such places);
* photometric warp error: the mean absolute difference (8-bit levels) between im0 and
  im1 sampled at x - disp0 on diffuse, non-occluded, non-edge pixels without particles
  or fog; it must be below :data:`WARP_MAX_LEVELS` and below the error of the same warp
  shifted by 2 px (times 1.1, so a misaligned ground truth fails where texture allows
  telling, while MC noise on textureless surfaces does not). A miscalibrated sample
  (``flow0.pfm``) is warped through its true correspondence (x + dx, y + dy) instead,
  on the pixels where that is valid.

The clean pass (:data:`render.sample_folder.CLEAN_FILES`) is optional; a sample that has
it has both views, each (H, W, 3) uint8 like ``im0.png``.

Layer-2 files (:data:`render.truth.layers.LAYER_FILES`) are optional (samples rendered before
layered ground truth have none); where a sample has them it must have all four, each
the size of ``calib.json``, with weights in [0, 1], weights and valid pixels only on
SPECULAR or TRANSPARENT pixels of that view's masks, and disparity 0 where invalid.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from render.corpus.dataset import Dataset, sha256
from render.io import read_exr, read_pfm, read_png
from render.masks import Mask
from render.rig import read_calib_json
from render.sample_folder import CLEAN_FILES
from render.truth.layers import LAYER_FILES, layer_files, read_second_layer
from scenes.errors import SpecError
from scenes.materials import MaterialClass

LR_TOLERANCE_PX = 1.0
LR_MIN_FRACTION = 0.99
WARP_MAX_LEVELS = 40.0


@dataclass
class SampleCheck:
    id: str
    problems: list[str]
    lr_fraction: float | None = None
    warp_error: float | None = None

    @property
    def ok(self) -> bool:
        return not self.problems


def _sample_at(img: np.ndarray, x: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
    """Bilinear samples of (H, W[, C]) ``img`` at column positions ``x`` (H, W) and row
    positions ``y`` (H, W; default: each pixel's own row), pixel-index units."""
    v = np.mgrid[0:x.shape[0], 0:x.shape[1]][0].astype(np.float64) if y is None else y
    if img.ndim == 2:
        return ndimage.map_coordinates(img, [v, x], order=1, mode="nearest")
    return np.stack([ndimage.map_coordinates(img[..., c], [v, x], order=1, mode="nearest")
                     for c in range(img.shape[2])], -1)


def ground_truth_qa(folder: Path) -> tuple[float | None, float | None, float | None]:
    """(LR-consistent fraction, warp error, warp error shifted by 2 px) of one sample."""
    d0, d1 = read_pfm(folder / "disp0.pfm"), read_pfm(folder / "disp1.pfm")
    m0 = read_png(folder / "masks0.png")
    h, w = d0.shape
    x1 = np.mgrid[0:h, 0:w][1] - d0.astype(np.float64)
    bad = Mask.OCCLUDED | Mask.OUT_OF_VIEW | Mask.EDGE
    good = ((m0 & Mask.VALID) != 0) & ((m0 & bad) == 0) & (x1 >= 0) & (x1 <= w - 1)
    if good.sum() < 50:
        return None, None, None
    rows = np.mgrid[0:h, 0:w][0]
    left = np.clip(np.floor(x1), 0, w - 1).astype(np.int64)
    right = np.minimum(left + 1, w - 1)
    gap = np.minimum.reduce([np.abs(_sample_at(d1, x1) - d0), np.abs(d1[rows, left] - d0),
                             np.abs(d1[rows, right] - d0)])
    lr = float(np.mean(gap[good] < LR_TOLERANCE_PX))
    material = read_exr(folder / "depth0.exr")["material"]
    lambert = good & (material == MaterialClass.DIFFUSE) & (
        (m0 & (Mask.PARTICLE | Mask.LOW_VISIBILITY)) == 0)
    y1 = None
    if (folder / "flow0.pfm").is_file():  # miscalibrated: the true correspondence
        flow = read_pfm(folder / "flow0.pfm").astype(np.float64)
        x1 = np.mgrid[0:h, 0:w][1] + flow[..., 0]
        y1 = rows + flow[..., 1]
        lambert &= (flow[..., 2] > 0) & (y1 >= 0) & (y1 <= h - 1) & (x1 >= 0)
    lambert &= x1 <= w - 3
    if lambert.sum() < 50:
        return lr, None, None
    im0 = read_png(folder / "im0.png").astype(np.float64)
    im1 = read_png(folder / "im1.png").astype(np.float64)
    err = float(np.abs(_sample_at(im1, x1, y1) - im0)[lambert].mean())
    shifted = float(np.abs(_sample_at(im1, x1 + 2.0, y1) - im0)[lambert].mean())
    return lr, err, shifted


def check_sample(ds: Dataset, entry: dict) -> SampleCheck:
    folder = ds.sample_dir(entry["index"])
    res = SampleCheck(entry["id"], [])
    for name, digest in entry.get("files", {}).items():
        path = folder / name
        if not path.is_file():
            res.problems.append(f"missing {name}")
        elif sha256(path) != digest:
            res.problems.append(f"sha256 mismatch {name}")
    if res.problems:
        return res
    return check_contents(folder, res)


def check_contents(folder: Path, res: SampleCheck) -> SampleCheck:
    """Shapes, dtypes and ground-truth QA of the files in sample ``folder``, into ``res``."""
    try:
        calib = read_calib_json(folder / "calib.json")
        size = (calib["height"], calib["width"])
        clean = [name for name in CLEAN_FILES if (folder / name).is_file()]
        if clean and len(clean) < len(CLEAN_FILES):
            res.problems.append(f"clean pass incomplete: only {clean[0]}")
        for name, shape, dtype in (("im0.png", (*size, 3), np.uint8),
                                   ("im1.png", (*size, 3), np.uint8),
                                   *((name, (*size, 3), np.uint8) for name in clean),
                                   ("masks0.png", size, np.uint16),
                                   ("masks1.png", size, np.uint16),
                                   ("disp0.pfm", size, np.float32),
                                   ("disp1.pfm", size, np.float32),
                                   *([("flow0.pfm", (*size, 3), np.float32)]
                                     if (folder / "flow0.pfm").is_file() else [])):
            arr = read_pfm(folder / name) if name.endswith(".pfm") else read_png(folder / name)
            if arr.shape != shape or arr.dtype != dtype:
                res.problems.append(f"{name} is {arr.dtype}{list(arr.shape)}, "
                                    f"expected {np.dtype(dtype)}{list(shape)}")
        if not res.problems:
            res.problems += layer_problems(folder, size)
        if not res.problems:
            lr, err, shifted = ground_truth_qa(folder)
            res.lr_fraction, res.warp_error = lr, err
            if lr is not None and lr < LR_MIN_FRACTION:
                res.problems.append(f"left/right consistency {lr:.3f} < {LR_MIN_FRACTION}")
            if err is not None and (err > WARP_MAX_LEVELS or err > 1.1 * shifted):
                res.problems.append(f"photometric warp error {err:.1f} (2 px off: {shifted:.1f})")
    except (SpecError, KeyError, ValueError) as exc:
        res.problems.append(str(exc).splitlines()[0])
    return res


def layer_problems(folder: Path, size: tuple[int, int]) -> list[str]:
    """What is wrong with the layer-2 files of sample ``folder`` (module docstring)."""
    present = [name for name in LAYER_FILES if (folder / name).is_file()]
    if not present:
        return []
    if len(present) < len(LAYER_FILES):
        missing = [name for name in LAYER_FILES if name not in present]
        return [f"layer-2 files incomplete: missing {', '.join(missing)}"]
    problems = []
    for view in (0, 1):
        layer = read_second_layer(folder, view)
        layered = (read_png(folder / f"masks{view}.png")
                   & (Mask.SPECULAR | Mask.TRANSPARENT)) != 0
        name, weights = layer_files(view)
        if layer.disparity.shape != size:
            problems.append(f"{name} is {list(layer.disparity.shape)}, expected {list(size)}")
            continue
        if not (np.all(layer.weight >= 0) and np.all(layer.weight <= 1)):
            problems.append(f"{weights}: W outside [0, 1]")
        if np.any(layer.weight[~layered] != 0) or np.any(layer.valid & ~layered):
            problems.append(f"{weights}: weight or valid pixels that are "
                            "neither SPECULAR nor TRANSPARENT")
        if not np.all(np.isfinite(layer.disparity)) or np.any(layer.disparity[~layer.valid]):
            problems.append(f"{name}: non-finite, or not 0 where layer 2 is invalid")
    return problems


def check_dataset(root: Path) -> tuple[list[SampleCheck], list[dict]]:
    """(checks of every ok sample, failed manifest lines) of a dataset folder."""
    ds = Dataset(Path(root))
    if not (ds.root / "dataset.json").is_file():
        raise SpecError(f"{root}: not a dataset folder (no dataset.json)")
    lines = ds.read_manifest()
    finished = ds.finished()
    failed = [x for x in lines if x.get("status") == "failed" and x["index"] not in finished]
    return [check_sample(ds, e) for _, e in sorted(finished.items())], failed
