"""The real stereo pair that every installation has: Middlebury 2014 *Motorcycle*, as
scikit-image's wheel ships it (``skimage.data.stereo_motorcycle()``, no download).

The pair is the benchmark's default-exposure image pair downsampled by 4 (741x500) with
its dense ground truth (``inf`` = unknown, about 7 % of the pixels; the docstring's
"NaN" is in fact ``inf``) and the calibration from the function's docstring, valid
for the downsampled images: f = 994.978 px, principal point (311.193, 254.877) px
(0-based, as Middlebury writes it), doffs = 31.086 px, baseline 193.001 mm. Its
disparity follows ``x1 = x0 - d`` (checked in the tests by a photometric warp).
The search range ``ndisp`` is the ground truth's bound, ``ceil(max d) + 1`` (61),
as Middlebury's own ``calib.txt`` bounds each scene. No occlusion mask ships, so
``masks`` is absent and only the ``all`` region is evaluated.
"""

from __future__ import annotations

import numpy as np

from train.datasets.base import StereoDataset, Transform
from train.datasets.sample import from_zero_based, make_sample

#: Calibration of the downsampled pair (skimage.data.stereo_motorcycle's docstring).
FOCAL_PX, CX0_PX, CY0_PX, DOFFS_PX, BASELINE_M = 994.978, 311.193, 254.877, 31.086, 0.193001
NAME = "middlebury2014/Motorcycle (scikit-image)"


def motorcycle_calib() -> dict[str, np.ndarray]:
    """``K0``, ``K1``, ``R``, ``T`` of the pair in the project's conventions."""
    k0 = from_zero_based(np.array([[FOCAL_PX, 0, CX0_PX], [0, FOCAL_PX, CY0_PX], [0, 0, 1]]))
    k1 = k0.copy()
    k1[0, 2] += DOFFS_PX
    return {"K0": k0, "K1": k1, "R": np.eye(3), "T": np.array([-BASELINE_M, 0.0, 0.0])}


class BuiltinMotorcycle(StereoDataset):
    """One sample: the Motorcycle pair. ``root`` is accepted for the common loader
    signature and ignored (the data live inside the installed scikit-image)."""

    def __init__(self, root=None, transform: Transform | None = None, seed: int = 0) -> None:
        super().__init__([NAME], transform, seed, where="scikit-image")

    def load(self, item: str) -> dict:
        from skimage.data import stereo_motorcycle

        left, right, disp = stereo_motorcycle()
        valid = np.isfinite(disp)
        sample = make_sample(item, left.astype(np.float32), right.astype(np.float32),
                             disp, valid, motorcycle_calib())
        sample["ndisp"] = int(np.ceil(disp[valid].max())) + 1
        return sample
