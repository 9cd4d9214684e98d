"""The training loss of MoCha-V2, paper Eq. 11 (``losst`` in ``mocha-v2.tex``).

    L = SmoothL1(d0 - gt) + sum_{k=1..n} gamma^(n-k) |d_k - gt|,   gamma = 0.9

``d0`` is the initial disparity of Eq. 10 (upsampled to full resolution), ``d_k`` the
k-th of the ``n`` iterations' predictions (the last, ``d_n``, after REMP; weight 1).
The paper leaves the reductions unstated; as in IGEV-Stereo, whose loss it follows:

* Pixels: ``valid & |gt| < max_disp`` (``max_disp`` = 192 px, the network's range) and
  finite ``gt``.
* Each term is the mean over those pixels of the whole batch pooled (not a mean of
  per-image means), so images with more ground truth weigh more. Smooth L1 is Fast
  R-CNN's (``beta = 1``: ``0.5 x^2`` for ``|x| < 1``, else ``|x| - 0.5``).
* ``gamma ** (n - k)`` literally (IGEV's rescaled ``gamma ** (15 / (n - 1))`` is not
  used).
* No pixel selected (empty mask): every term is 0, the loss is a finite 0 that still
  back-propagates (zero gradients), never NaN.

The target ``gt`` on mirrors and glass (``loss.layered``, :class:`LayeredTarget`): the
*layered* pixels are those with the SPECULAR or TRANSPARENT bit whose layer-2 weight is
at least ``loss.layer2_min_weight`` (the second layer carries that share of the light;
docs/layered-truth.md). ``layer1`` (the default) supervises the nearest surface there as
everywhere; ``exclude`` leaves layered pixels out of the loss; ``layer2`` supervises the
virtual surface (layer 2) on them, and leaves out those whose layer 2 is invalid (the
mirror shows the sky).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from render.masks import Mask
from scenes.errors import SpecError
from train.datasets.base import Transform
from train.datasets.sample import LAYER2_KEYS

GAMMA = 0.9
MAX_DISP = 192.0
#: ``loss.layered`` choices (module docstring).
LAYERED_MODES = ("layer1", "exclude", "layer2")
#: Mask bits of the pixels that have a second layer.
LAYERED_BITS = Mask.SPECULAR | Mask.TRANSPARENT


def loss_mask(gt: torch.Tensor, valid: torch.Tensor, max_disp: float = MAX_DISP):
    """Pixels that enter the loss: ``valid & isfinite(gt) & |gt| < max_disp``."""
    return valid.bool() & torch.isfinite(gt) & (gt.abs() < max_disp)


def disparity_loss(d0: torch.Tensor, preds: Sequence[torch.Tensor], gt: torch.Tensor,
                   valid: torch.Tensor, max_disp: float = MAX_DISP,
                   gamma: float = GAMMA) -> torch.Tensor:
    """Eq. 11 as a scalar tensor.

    d0: ``(B, 1, H, W)`` initial disparity, pixels; preds: the ``n >= 1`` iteration
    outputs ``d_1 .. d_n``, each ``(B, 1, H, W)``; gt: ``(B, 1, H, W)`` ground truth,
    pixels; valid: ``(B, 1, H, W)`` bool.
    """
    if not preds:
        raise ValueError("preds: needs at least one iteration's prediction")
    for name, t in (("d0", d0), ("valid", valid), *((f"preds[{k}]", p)
                                                    for k, p in enumerate(preds))):
        if t.shape != gt.shape:
            raise ValueError(f"{name}: shape {tuple(t.shape)}, gt has {tuple(gt.shape)}")
    mask = loss_mask(gt, valid, max_disp)
    count = mask.sum().clamp(min=1)
    target = torch.where(mask, gt, 0.0)

    def residual(d: torch.Tensor) -> torch.Tensor:
        # 0 outside the mask, selected (not multiplied), so that non-finite predictions
        # there give neither a NaN loss nor a NaN gradient
        return torch.where(mask, d - target, 0.0)

    r0 = residual(d0)
    loss = F.smooth_l1_loss(r0, torch.zeros_like(r0), reduction="sum", beta=1.0) / count
    n = len(preds)
    for k, d in enumerate(preds, start=1):
        loss = loss + gamma ** (n - k) * residual(d).abs().sum() / count
    return loss


def layered_target(sample: dict, mode: str, min_weight: float) -> dict:
    """``sample`` with ``disparity`` and ``valid`` chosen by ``mode`` on layered pixels
    (module docstring) and without the layer-2 keys.

    Needs ``masks`` and the layer-2 keys (:func:`train.datasets.sample.add_layer2`) unless
    ``mode`` is ``layer1``; a sample without them is a :class:`SpecError`.
    """
    if mode not in LAYERED_MODES:
        raise ValueError(f"layered mode {mode!r}: not one of {', '.join(LAYERED_MODES)}")
    out = {k: v for k, v in sample.items() if k not in LAYER2_KEYS}
    if mode == "layer1":
        return out
    if "disparity_layer2" not in sample or "masks" not in sample:
        raise SpecError(f"{sample['name']}: loss.layered {mode} needs layer-2 ground truth "
                        "(disp0_layer2.pfm, layer2_weight0.exr): render the corpus with a "
                        "version that writes them")
    layered = ((sample["masks"] & int(LAYERED_BITS)) != 0) & (
        sample["weight_layer2"] >= min_weight)
    if mode == "exclude":
        out["valid"] = sample["valid"] & ~layered
    else:
        second = layered & sample["valid_layer2"]
        out["disparity"] = torch.where(second, sample["disparity_layer2"], sample["disparity"])
        out["valid"] = sample["valid"] & (~layered | sample["valid_layer2"])
    return out


@dataclass(frozen=True)
class LayeredTarget:
    """Dataset transform: ``augment`` (if any) and then :func:`layered_target`."""

    mode: str
    min_weight: float
    augment: Transform | None = None

    def __call__(self, sample: dict, rng) -> dict:
        if self.augment is not None:
            sample = self.augment(sample, rng)
        return layered_target(sample, self.mode, self.min_weight)
