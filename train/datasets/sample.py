"""The common sample format of every loader, and the conversions into it.

A sample is a plain dict (so that ``torch.utils.data.default_collate`` batches it):

* ``left``, ``right``: ``(3, H, W)`` float32 RGB in [0, 255] (greyscale is repeated to
  three channels, 16-bit images are scaled by 1/257).
* ``disparity``: ``(1, H, W)`` float32, left view, pixels, ``x1 = x0 - d``; 0 where
  invalid (never inf or NaN).
* ``valid``: ``(1, H, W)`` bool, where ``disparity`` is ground truth.
* ``calib``: ``{"K0", "K1": (3, 3), "R": (3, 3), "T": (3,)}`` float32 (pixels, metres),
  OpenCV frame, ``X1 = R @ X0 + T``, principal points in the project's continuous
  convention (pixel centres at ``u + 0.5``).
* ``masks`` (only where the source knows mask classes): ``(1, H, W)`` int32 bits of
  :class:`render.masks.Mask`.
* ``name``: str, ``"<source>/<sample id>"``.
* ``disparity_layer2``, ``valid_layer2``, ``weight_layer2`` (only our corpora, when
  asked for: ``layers=True``): ``(1, H, W)`` float32 layer-2 disparity of the left view
  (0 where invalid), bool where it is valid, float32 weight in [0, 1]
  (:mod:`render.truth.layers`: the virtual surface seen in mirrors and through glass).
* ``ndisp`` (only where the source states one): int, the disparity search range in
  pixels (Middlebury / ETH3D ``calib.txt`` ``ndisp``; ours the sample's ``calib.txt``
  bound ``ceil(max d) + 1``); scaled with the image by a resize. The SGBM baseline
  searches ``[0, ndisp)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import default_collate

from render.io import read_png
from render.masks import Mask
from render.rig import CALIB_MATRICES, PIXEL_CENTRE_OFFSET, StereoRig
from render.rig import parse_calib_json as parse_calib_mapping
from render.rig import read_calib_json as read_calib_mapping
from scenes.errors import SpecError

CALIB_KEYS = tuple(CALIB_MATRICES)
#: The optional keys of layer 2 (:func:`add_layer2`).
LAYER2_KEYS = ("disparity_layer2", "valid_layer2", "weight_layer2")


def read_rgb(path: Path) -> np.ndarray:
    """Any PNG (or other Pillow format) as ``(H, W, 3)`` float32 in [0, 255]."""
    return rgb_of(read_png(path))


def rgb_of(image: np.ndarray) -> np.ndarray:
    """A stored image array (:func:`render.io.read_png`) as ``(H, W, 3)`` float32 in
    [0, 255]."""
    scale = 1.0 / 257.0 if image.dtype == np.uint16 else 1.0
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    return image[..., :3].astype(np.float32) * np.float32(scale)


def rectified_calib(fx: float, fy: float, cx: float, cy: float, baseline: float,
                    doffs: float = 0.0) -> dict[str, np.ndarray]:
    """Calibration of a rectified rig: ``R = I``, ``T = (-baseline, 0, 0)``.

    ``cx``, ``cy``: left principal point in continuous coordinates (pixels);
    ``doffs = cx1 - cx0`` (pixels); ``baseline`` in metres.
    """
    k0 = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    k1 = k0.copy()
    k1[0, 2] += doffs
    return {"K0": k0, "K1": k1, "R": np.eye(3), "T": np.array([-baseline, 0.0, 0.0])}


def calib_from_rig(rig: StereoRig) -> dict[str, np.ndarray]:
    """``K0``, ``K1``, ``R``, ``T`` of a :class:`render.rig.StereoRig`."""
    return {"K0": rig.K0, "K1": rig.K1, "R": rig.R, "T": rig.T}


def read_calib_json(path: Path) -> dict[str, np.ndarray]:
    """``K0``, ``K1``, ``R``, ``T`` of our ``calib.json`` (any rig, rectified or not)."""
    return _matrices(read_calib_mapping(path))


def parse_calib_json(text: str | bytes, path: Path | str) -> dict[str, np.ndarray]:
    """:func:`read_calib_json` of a file's text (``path`` names it in errors)."""
    return _matrices(parse_calib_mapping(text, path))


def _matrices(data: dict) -> dict[str, np.ndarray]:
    return {key: data[key] for key in CALIB_KEYS}


def from_zero_based(k: np.ndarray) -> np.ndarray:
    """Intrinsics with a 0-based pixel-centre principal point (OpenCV, KITTI,
    Middlebury) in the project's continuous convention: ``cx + 0.5``, ``cy + 0.5``."""
    k = np.array(k, dtype=np.float64)
    k[:2, 2] += PIXEL_CENTRE_OFFSET * k[2, 2]
    return k


def masks_from_nocc(valid: np.ndarray, nocc: np.ndarray) -> np.ndarray:
    """Mask bits from a Middlebury/ETH3D ``mask0nocc`` (255 = non-occluded): VALID where
    ``valid``, OCCLUDED where valid but not 255. ``(H, W)`` int32."""
    masks = np.where(valid, int(Mask.VALID), 0)
    return (masks | np.where(valid & (nocc != 255), int(Mask.OCCLUDED), 0)).astype(np.int32)


def make_sample(name: str, left: np.ndarray, right: np.ndarray, disparity: np.ndarray,
                valid: np.ndarray, calib: dict[str, np.ndarray],
                masks: np.ndarray | None = None) -> dict:
    """Build a sample dict from numpy arrays.

    left, right: ``(H, W, 3)`` in [0, 255]; disparity: ``(H, W)`` pixels (non-finite
    values are made invalid); valid: ``(H, W)`` bool; calib: ``K0``, ``K1``, ``R``,
    ``T`` arrays; masks: optional ``(H, W)`` mask bits.
    """
    if left.shape != right.shape or left.shape[:2] != disparity.shape:
        raise SpecError(f"{name}: image and disparity sizes differ "
                        f"({left.shape}, {right.shape}, {disparity.shape})")
    valid = np.asarray(valid, bool) & np.isfinite(disparity)
    sample = {
        "left": torch.from_numpy(np.ascontiguousarray(left.transpose(2, 0, 1), np.float32)),
        "right": torch.from_numpy(np.ascontiguousarray(right.transpose(2, 0, 1), np.float32)),
        "disparity": torch.from_numpy(np.where(valid, disparity, 0).astype(np.float32)[None]),
        "valid": torch.from_numpy(valid[None].copy()),
        "calib": {key: torch.as_tensor(np.asarray(calib[key]), dtype=torch.float32)
                  for key in CALIB_KEYS},
        "name": name,
    }
    if masks is not None:
        sample["masks"] = torch.from_numpy(np.asarray(masks, np.int32)[None].copy())
    return sample


def add_layer2(sample: dict, disparity: np.ndarray, valid: np.ndarray,
               weight: np.ndarray) -> None:
    """Put the left view's layer 2 into ``sample``: ``(H, W)`` disparity (pixels), valid
    (bool) and weight, the shapes of ``sample["disparity"]``."""
    if disparity.shape != tuple(sample["disparity"].shape[-2:]):
        raise SpecError(f"{sample['name']}: layer-2 size {disparity.shape} differs from the "
                        f"disparity's {tuple(sample['disparity'].shape[-2:])}")
    valid = np.asarray(valid, bool) & np.isfinite(disparity)
    arrays = (np.where(valid, disparity, 0).astype(np.float32), valid,
              np.asarray(weight, np.float32))
    sample.update({key: torch.from_numpy(a[None].copy())
                   for key, a in zip(LAYER2_KEYS, arrays, strict=True)})


def collate(samples: Sequence[dict]) -> dict:
    """Batch samples with ``default_collate`` over the keys all of them have (a mixture
    of sources with and without ``masks`` drops ``masks``). Images must share a size."""
    common = set.intersection(*(set(s) for s in samples))
    return default_collate([{k: s[k] for k in common} for s in samples])
