"""Middlebury stereo: MiddEval3 (F/H/Q) and the 2014 scene folders.

Both hold per scene ``im0.png``, ``im1.png``, ``calib.txt`` (``render.rig.read_calib_txt``:
cam0, cam1 with 0-based principal points, doffs, baseline in mm, ndisp, vmin, vmax, ...)
and a left disparity PFM with ``inf`` = unknown (``valid`` = finite):

* MiddEval3: ``<root>/training<F|H|Q>/<Scene>/`` with ``disp0GT.pfm`` and
  ``mask0nocc.png`` (255 non-occluded, 128 occluded, 0 unknown).
* 2014: ``<root>/<Scene>-perfect/`` (or ``-imperfect``) with ``disp0.pfm`` (``disp0GT.pfm``
  is accepted too), ``mask0nocc.png`` when present, and the right-image variants
  ``im1E.png`` (other exposure) and ``im1L.png`` (other lighting).

``masks`` (when ``mask0nocc.png`` exists): VALID, and OCCLUDED where not 255.
The calibration is rectified: ``R = I``, ``T = (-baseline, 0, 0)`` in metres, ``K1``
with ``cx1 = cx0 + doffs``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from render.io import read_pfm, read_png
from render.rig import read_calib_txt
from scenes.errors import SpecError
from train.datasets.base import StereoDataset, Transform
from train.datasets.sample import calib_from_rig, make_sample, masks_from_nocc, read_rgb

RESOLUTIONS = ("F", "H", "Q")
RIGHT_VARIANTS = ("im1", "im1E", "im1L")


def load_middlebury_style(name: str, folder: Path, gt_folder: Path, disp_file: str,
                          right_file: str = "im1.png") -> dict:
    """One Middlebury-format scene: images and ``calib.txt`` in ``folder``, ``disp_file``
    and the optional ``mask0nocc.png`` in ``gt_folder``."""
    rig, extras = read_calib_txt(folder / "calib.txt")
    disp = read_pfm(gt_folder / disp_file)
    valid = np.isfinite(disp)
    nocc_path = gt_folder / "mask0nocc.png"
    masks = masks_from_nocc(valid, read_png(nocc_path)) if nocc_path.is_file() else None
    sample = make_sample(name, read_rgb(folder / "im0.png"), read_rgb(folder / right_file),
                         disp, valid, calib_from_rig(rig), masks)
    if "ndisp" in extras:
        sample["ndisp"] = int(extras["ndisp"])
    return sample


def scene_folders(root: Path) -> list[Path]:
    """Sub-folders of ``root`` holding ``calib.txt``, sorted."""
    return sorted(p.parent for p in Path(root).glob("*/calib.txt"))


class MiddEval3(StereoDataset):
    """MiddEval3 training scenes at resolution ``F``, ``H`` or ``Q`` under ``root`` (the
    ``MiddEval3`` folder). Names are ``"middeval3<res>/<Scene>"``."""

    def __init__(self, root: Path, resolution: str = "F", transform: Transform | None = None,
                 seed: int = 0) -> None:
        if resolution not in RESOLUTIONS:
            raise ValueError(f"resolution: {resolution!r} is not one of {RESOLUTIONS}")
        self.resolution = resolution
        folder = Path(root) / f"training{resolution}"
        super().__init__(scene_folders(folder), transform, seed, where=f"{folder}: */calib.txt")

    def load(self, folder: Path) -> dict:
        return load_middlebury_style(f"middeval3{self.resolution}/{folder.name}", folder,
                                     folder, "disp0GT.pfm")


class Middlebury2014(StereoDataset):
    """Middlebury 2014 scene folders under ``root``; ``right`` picks the right image
    (``im1``, ``im1E`` or ``im1L``). Names are ``"middlebury2014/<Scene>-perfect"``."""

    def __init__(self, root: Path, right: str = "im1", transform: Transform | None = None,
                 seed: int = 0) -> None:
        if right not in RIGHT_VARIANTS:
            raise ValueError(f"right: {right!r} is not one of {RIGHT_VARIANTS}")
        self.right = right
        super().__init__(scene_folders(root), transform, seed, where=f"{root}: */calib.txt")

    def load(self, folder: Path) -> dict:
        disp_file = next((f for f in ("disp0.pfm", "disp0GT.pfm") if (folder / f).is_file()),
                         None)
        if disp_file is None:
            raise SpecError(f"{folder}: no disp0.pfm or disp0GT.pfm")
        return load_middlebury_style(f"middlebury2014/{folder.name}", folder, folder,
                                     disp_file, f"{self.right}.png")
