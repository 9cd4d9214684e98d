"""Camera-aware augmentation of samples (format: :mod:`train.datasets.sample`).

Photometric transforms change pixel values only. Every spatial transform also updates
the calibration, so that ``K0``, ``K1``, ``R``, ``T`` and the disparity describe the
transformed images exactly (REMP warps with them):

* Resize to ``(h', w')``: the effective scales are ``sx = w' / w``, ``sy = h' / h`` (of
  the rounded size, not the drawn factor). With pixel centres at ``u + 0.5``, continuous
  coordinates scale exactly (``x' = sx * x``; bilinear resampling with
  ``align_corners=False`` samples there), so ``K' = diag(sx, sy, 1) @ K`` for both views
  (fx, cx scale by sx; fy, cy by sy) and the disparity scales by ``sx``. R, T unchanged.
* Crop at ``(top, left)``: ``cx -= left``, ``cy -= top`` in both ``K0`` and ``K1`` (so
  ``doffs = cx1 - cx0`` and the disparity stay).
* Vertical jitter: the right crop starts ``dy`` rows lower than the left one (an integer,
  ``|dy| <= max_jitter``, default 2), so the right camera's ``cy1`` drops by ``dy`` more.
  It is exact (no resampling) and leaves the disparity unchanged; the rows no longer
  match exactly (by ``dy`` px), which is what the network learns to tolerate while the
  camera model stays true. Keep it small.
* No flips: a horizontal flip would swap the roles of the views (and the sign of the
  disparity); it is not offered.

Ground truth through a resize: dense maps are resampled bilinearly only where every
contributing pixel is valid (elsewhere the result is invalid, never a blend with an
invalid pixel); sparse maps (LiDAR, ``sparse=True``) are scattered: each valid pixel
goes to the target pixel containing its scaled centre, with disparity ``d * sx``, and
where several land on one pixel the largest disparity (nearest surface) wins. Mask
bits are resampled by nearest neighbour (pixel centres), their VALID bit set to the new
``valid``. Layer 2 (``disparity_layer2``, ``valid_layer2``, ``weight_layer2``, where a
sample has it) follows layer 1: its disparity dense with its own valid map, its weight
by nearest neighbour, and every crop.

Randomness comes only from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
import torchvision.transforms.functional as TF

from render.masks import Mask
from train.datasets.sample import LAYER2_KEYS

#: A dense disparity sample is kept where the valid taps carry this much weight.
FULL_WEIGHT = 1.0 - 1e-4


@dataclass(frozen=True)
class AugmentConfig:
    """Parameters of :class:`Augmentor` (defaults after RAFT-Stereo / IGEV-Stereo).

    crop: output ``(H, W)`` in pixels; ``None`` keeps the size (no scale, no crop).
    min_scale, max_scale: log2 range of the common scale factor.
    stretch_prob, max_stretch: probability and log2 range of extra, independent x and y
        factors (``sx != sy``).
    sparse: ground truth is sparse (KITTI LiDAR): scatter instead of interpolating.
    max_jitter: largest vertical offset of the right crop, integer pixels.
    brightness, contrast: factors drawn from ``[1 - b, 1 + b]``.
    saturation: factor range; hue: shift range ``[-hue, hue]`` (fraction of the circle).
    gamma: exponent range; ``255 * (x / 255) ** g``.
    asymmetric_prob: probability that each view draws its own photometric factors.
    eraser_prob, eraser_size, eraser_max_boxes: probability of painting 1 to
        ``eraser_max_boxes`` boxes of side ``eraser_size`` px (min, max) with the mean
        colour into the right image (occluders only one view sees).
    """

    crop: tuple[int, int] | None = (320, 736)
    min_scale: float = -0.2
    max_scale: float = 0.4
    stretch_prob: float = 0.8
    max_stretch: float = 0.2
    sparse: bool = False
    max_jitter: int = 2
    brightness: float = 0.4
    contrast: float = 0.4
    saturation: tuple[float, float] = (0.0, 1.4)
    hue: float = 0.5 / 3.14
    gamma: tuple[float, float] = (0.9, 1.1)
    asymmetric_prob: float = 0.2
    eraser_prob: float = 0.5
    eraser_size: tuple[int, int] = (50, 100)
    eraser_max_boxes: int = 2

    def __post_init__(self) -> None:
        for name in ("stretch_prob", "asymmetric_prob", "eraser_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name}: must lie in [0, 1], got {getattr(self, name)}")
        if self.min_scale > self.max_scale:
            raise ValueError(f"min_scale: {self.min_scale} > max_scale {self.max_scale}")
        if self.crop is not None and min(self.crop) < 1:
            raise ValueError(f"crop: must be positive (H, W), got {self.crop}")
        if self.max_jitter < 0 or not 0 < self.gamma[0] <= self.gamma[1]:
            raise ValueError("max_jitter must be >= 0 and gamma a positive (min, max) range")


# ------------------------------------------------------------------------ calibration
def scale_calib(calib: dict[str, torch.Tensor], sx: float, sy: float) -> dict:
    """Calibration after resizing by ``(sx, sy)``: ``K <- diag(sx, sy, 1) @ K``."""
    s = torch.diag(torch.tensor([sx, sy, 1.0], dtype=calib["K0"].dtype))
    return {**calib, "K0": s @ calib["K0"], "K1": s @ calib["K1"]}


def shift_calib(calib: dict[str, torch.Tensor], top: int, left: int, right_top: int) -> dict:
    """Calibration after cropping the left view at ``(top, left)`` and the right view at
    ``(right_top, left)``: principal points move by minus the crop origin."""
    k0, k1 = calib["K0"].clone(), calib["K1"].clone()
    k0[0, 2] -= left
    k1[0, 2] -= left
    k0[1, 2] -= top
    k1[1, 2] -= right_top
    return {**calib, "K0": k0, "K1": k1}


# ---------------------------------------------------------------------------- spatial
def _nearest_index(n_src: int, n_dst: int) -> torch.Tensor:
    """Source index of every target pixel centre under the scale ``n_dst / n_src``."""
    centres = (torch.arange(n_dst, dtype=torch.float64) + 0.5) * (n_src / n_dst)
    return centres.floor().long().clamp(0, n_src - 1)


def _resize_dense(disp: torch.Tensor, valid: torch.Tensor, size: tuple[int, int]):
    """Bilinear ``(1, H, W)`` disparity where all taps are valid; ``(disp, valid)``."""
    weight = valid.float()[None]
    num = F.interpolate((disp * weight[0])[None], size=size, mode="bilinear",
                        align_corners=False)[0]
    den = F.interpolate(weight, size=size, mode="bilinear", align_corners=False)[0]
    new_valid = den >= FULL_WEIGHT
    return torch.where(new_valid, num / den.clamp(min=FULL_WEIGHT), 0.0), new_valid


def _scatter_sparse(disp: torch.Tensor, valid: torch.Tensor, masks: torch.Tensor | None,
                    size: tuple[int, int]):
    """Scatter valid ``(1, H, W)`` points to ``size``; the largest disparity wins.
    Returns ``(disp, valid, masks)`` at ``size`` (disparity not yet scaled)."""
    (h, w), (nh, nw) = disp.shape[-2:], size
    ys, xs = torch.nonzero(valid[0], as_tuple=True)
    ty = ((ys + 0.5) * (nh / h)).floor().long()
    tx = ((xs + 0.5) * (nw / w)).floor().long()
    target = (ty * nw + tx).numpy()
    values = disp[0, ys, xs].numpy()
    order = np.lexsort((values, target))  # by target, then disparity ascending
    ordered = target[order]
    last = np.append(ordered[1:] != ordered[:-1], True)  # the largest of each target
    winner, tgt = torch.from_numpy(order[last]), torch.from_numpy(ordered[last])
    ys, xs = ys[winner], xs[winner]

    def place(src: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(nh * nw, dtype=src.dtype)
        out[tgt] = src[0, ys, xs]
        return out.view(1, nh, nw)

    return place(disp), place(valid), None if masks is None else place(masks)


def resize(sample: dict, sx: float, sy: float, sparse: bool = False) -> dict:
    """Resize a sample by about ``(sx, sy)`` (to ``round(W sx) x round(H sy)``).

    Images bilinear; ground truth dense or sparse (module docstring); calibration and
    disparity use the effective scales of the rounded size.
    """
    h, w = sample["left"].shape[-2:]
    nh, nw = max(1, round(h * sy)), max(1, round(w * sx))
    sx, sy = nw / w, nh / h
    images = F.interpolate(torch.stack((sample["left"], sample["right"])), size=(nh, nw),
                           mode="bilinear", align_corners=False)
    masks = sample.get("masks")
    if sparse:
        disp, valid, masks = _scatter_sparse(sample["disparity"], sample["valid"], masks,
                                             (nh, nw))
    else:
        disp, valid = _resize_dense(sample["disparity"], sample["valid"], (nh, nw))
        if masks is not None:
            masks = masks[:, _nearest_index(h, nh)][:, :, _nearest_index(w, nw)]
    out = {**sample, "left": images[0], "right": images[1], "disparity": disp * sx,
           "valid": valid, "calib": scale_calib(sample["calib"], sx, sy)}
    if "disparity_layer2" in sample:
        if sparse:
            raise ValueError("sparse ground truth has no layer 2")
        disp2, valid2 = _resize_dense(sample["disparity_layer2"], sample["valid_layer2"],
                                      (nh, nw))
        out["disparity_layer2"], out["valid_layer2"] = disp2 * sx, valid2
        out["weight_layer2"] = sample["weight_layer2"][:, _nearest_index(h, nh)][
            :, :, _nearest_index(w, nw)]
    if "ndisp" in sample:
        out["ndisp"] = math.ceil(sample["ndisp"] * sx)
    if masks is not None:
        out["masks"] = ((masks & ~int(Mask.VALID))
                        | torch.where(valid, int(Mask.VALID), 0)).to(masks.dtype)
    return out


def crop(sample: dict, top: int, left: int, height: int, width: int, dy: int = 0) -> dict:
    """Crop ``height x width`` at ``(top, left)``; the right view at ``(top + dy, left)``."""
    h, w = sample["left"].shape[-2:]
    if not (0 <= top and 0 <= top + dy and max(top, top + dy) + height <= h
            and 0 <= left and left + width <= w):
        raise ValueError(f"crop {height}x{width} at ({top}, {left}), dy {dy}: outside the "
                         f"{h}x{w} image")
    rows, cols = slice(top, top + height), slice(left, left + width)
    out = {key: sample[key][:, rows, cols] for key in ("left", "disparity", "valid", "masks",
                                                       *LAYER2_KEYS) if key in sample}
    out["right"] = sample["right"][:, top + dy:top + dy + height, cols]
    return {**sample, **out, "calib": shift_calib(sample["calib"], top, left, top + dy)}


# ------------------------------------------------------------------------ photometric
def _colour(image: torch.Tensor, p: dict) -> torch.Tensor:
    """Brightness, contrast, saturation, hue (in ``p["order"]``) and gamma of one
    ``(3, H, W)`` image in [0, 255]."""
    x = image / 255.0
    ops = (lambda x: TF.adjust_brightness(x, p["brightness"]),
           lambda x: TF.adjust_contrast(x, p["contrast"]),
           lambda x: TF.adjust_saturation(x, p["saturation"]),
           lambda x: TF.adjust_hue(x, p["hue"]))
    for k in p["order"]:
        x = ops[k](x)
    return x.clamp(0.0, 1.0).pow(p["gamma"]) * 255.0


def _colour_params(rng: np.random.Generator, cfg: AugmentConfig) -> dict:
    return {"brightness": rng.uniform(1 - cfg.brightness, 1 + cfg.brightness),
            "contrast": rng.uniform(1 - cfg.contrast, 1 + cfg.contrast),
            "saturation": rng.uniform(*cfg.saturation), "hue": rng.uniform(-cfg.hue, cfg.hue),
            "gamma": rng.uniform(*cfg.gamma), "order": rng.permutation(4)}


def chromatic(sample: dict, rng: np.random.Generator, cfg: AugmentConfig) -> dict:
    """Colour and gamma: the same factors for both views, or (``asymmetric_prob``) each
    view its own."""
    p0 = _colour_params(rng, cfg)
    p1 = _colour_params(rng, cfg) if rng.random() < cfg.asymmetric_prob else p0
    return {**sample, "left": _colour(sample["left"], p0), "right": _colour(sample["right"], p1)}


def erase(sample: dict, rng: np.random.Generator, cfg: AugmentConfig) -> dict:
    """With ``eraser_prob``, paint boxes of the right image's mean colour into it."""
    if rng.random() >= cfg.eraser_prob:
        return sample
    right = sample["right"].clone()
    mean = right.mean(dim=(1, 2), keepdim=True)
    h, w = right.shape[-2:]
    for _ in range(rng.integers(1, cfg.eraser_max_boxes + 1)):
        y0, x0 = rng.integers(0, h), rng.integers(0, w)
        dy, dx = rng.integers(cfg.eraser_size[0], cfg.eraser_size[1] + 1, size=2)
        right[:, y0:y0 + dy, x0:x0 + dx] = mean
    return {**sample, "right": right}


# -------------------------------------------------------------------------- pipeline
def random_scales(rng: np.random.Generator, cfg: AugmentConfig, h: int, w: int):
    """``(sx, sy)``: ``2 ** U(min_scale, max_scale)``, stretched with ``stretch_prob``,
    raised where needed so that the resized image still holds the crop."""
    sx = sy = 2.0 ** rng.uniform(cfg.min_scale, cfg.max_scale)
    if rng.random() < cfg.stretch_prob:
        sx *= 2.0 ** rng.uniform(-cfg.max_stretch, cfg.max_stretch)
        sy *= 2.0 ** rng.uniform(-cfg.max_stretch, cfg.max_stretch)
    ch, cw = cfg.crop
    return max(sx, cw / w), max(sy, ch / h)


def random_crop(sample: dict, rng: np.random.Generator, cfg: AugmentConfig) -> dict:
    """A uniformly placed ``cfg.crop`` with a vertical jitter of the right view."""
    (h, w), (ch, cw) = sample["left"].shape[-2:], cfg.crop
    top = int(rng.integers(0, h - ch + 1))
    dy = int(rng.integers(max(-cfg.max_jitter, -top), min(cfg.max_jitter, h - ch - top) + 1))
    return crop(sample, top, int(rng.integers(0, w - cw + 1)), ch, cw, dy)


class Augmentor:
    """``Augmentor(cfg)(sample, rng)``: chromatic and gamma, eraser, then (if ``cfg.crop``)
    random scale and stretch, crop and vertical jitter. Usable as a dataset transform."""

    def __init__(self, cfg: AugmentConfig | None = None) -> None:
        self.cfg = cfg or AugmentConfig()

    def __call__(self, sample: dict, rng: np.random.Generator) -> dict:
        cfg = self.cfg
        sample = erase(chromatic(sample, rng, cfg), rng, cfg)
        if cfg.crop is None:
            return sample
        h, w = sample["left"].shape[-2:]
        sample = resize(sample, *random_scales(rng, cfg, h, w), cfg.sparse)
        return random_crop(sample, rng, cfg)
