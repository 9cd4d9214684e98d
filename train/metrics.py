"""Disparity metrics: EPE, D1 (KITTI rule) and bad-t, over regions of the image.

Per pixel, ``err = |pred - gt|`` in pixels:

* ``epe``: mean ``err`` (pixels).
* ``d1``: fraction of pixels with ``err > 3`` **and** ``err > 0.05 * |gt|`` (KITTI's
  outlier rule; both strict, so an error of exactly 3 px or exactly 5 % is no outlier).
* ``bad_<t>`` for t in 0.5, 1, 2, 3: fraction of pixels with ``err > t`` (strict).

Fractions are in [0, 1] (multiply by 100 for the benchmarks' percentages).

Regions, always intersected with ``valid`` (pixels with ground truth):

* ``all``: every valid pixel.
* with ``masks`` (bits of :class:`render.masks.Mask`; our corpora, and VALID / OCCLUDED
  from the benchmarks' non-occlusion maps): ``nocc`` (neither OCCLUDED nor OUT_OF_VIEW),
  ``occluded`` (OCCLUDED or OUT_OF_VIEW), and one region per mask class: ``specular``,
  ``transparent``, ``thin``, ``edge``, ``particle``, ``low_visibility``,
  ``textureless``. Without ``masks`` only ``all`` is reported (occlusion unknown).

Layers (our corpora with layer-2 ground truth, :class:`LayerAccumulator`): on the
``specular`` and ``transparent`` pixels where both layers are ground truth, the metrics
against layer 1 (the mirror or the glass itself) and against layer 2 (the virtual
surface seen in it) over the same pixels, and ``follows_layer2``: among those where the
layers lie more than :data:`LAYER_SEPARATION_PX` apart (``separated`` of them), the
fraction where the prediction is closer to layer 2 than to layer 1.

A region with no pixel reports ``n = 0`` and ``None`` for every metric (never NaN).
Over a data set, :class:`MetricAccumulator` pools pixels of all images (sums of errors
and counts), as KITTI's devkit does, rather than averaging per-image numbers.
"""

from __future__ import annotations

import torch

from render.masks import Mask

THRESHOLDS = (0.5, 1.0, 2.0, 3.0)
D1_PIXELS = 3.0
D1_RELATIVE = 0.05
HIDDEN = Mask.OCCLUDED | Mask.OUT_OF_VIEW
CLASSES = {"occluded": HIDDEN, "specular": Mask.SPECULAR, "transparent": Mask.TRANSPARENT,
           "thin": Mask.THIN, "edge": Mask.EDGE, "particle": Mask.PARTICLE,
           "low_visibility": Mask.LOW_VISIBILITY, "textureless": Mask.TEXTURELESS}
METRICS = ("epe", "d1", *(f"bad_{t:g}" for t in THRESHOLDS))


def regions(valid: torch.Tensor, masks: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Boolean maps (``valid``'s shape) of every region (module docstring)."""
    valid = valid.bool()
    out = {"all": valid}
    if masks is not None:
        out["nocc"] = valid & ((masks & int(HIDDEN)) == 0)
        out.update({name: valid & ((masks & int(bit)) != 0) for name, bit in CLASSES.items()})
    return out


def error_sums(pred: torch.Tensor, gt: torch.Tensor, region: torch.Tensor) -> dict[str, float]:
    """Pixel count ``n`` and the sums behind :data:`METRICS` over ``region`` (same shapes)."""
    err = (pred.detach() - gt).abs()[region].double()
    ref = gt[region].abs().double()
    sums = {"n": float(err.numel()), "epe": err.sum().item(),
            "d1": ((err > D1_PIXELS) & (err > D1_RELATIVE * ref)).sum().item()}
    sums.update({f"bad_{t:g}": (err > t).sum().item() for t in THRESHOLDS})
    return sums


def summarise(sums: dict[str, float]) -> dict[str, float | int | None]:
    """Means from :func:`error_sums`; ``None`` metrics when ``n == 0``."""
    n = sums["n"]
    return {"n": int(n), **{m: (sums[m] / n if n else None) for m in METRICS}}


def disparity_metrics(pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
                      masks: torch.Tensor | None = None) -> dict[str, dict]:
    """Region -> ``{"n", "epe", "d1", "bad_0.5", "bad_1", "bad_2", "bad_3"}``.

    pred, gt: disparities in pixels, any equal shapes (e.g. ``(B, 1, H, W)``); valid:
    bool, same shape; masks: optional integer mask bits, same shape.
    """
    return {name: summarise(error_sums(pred, gt, r)) for name, r in regions(valid, masks).items()}


class MetricAccumulator:
    """Pixel-pooled metrics over many batches: ``add(...)`` each, then ``result()``."""

    def __init__(self) -> None:
        self.sums: dict[str, dict[str, float]] = {}

    def add(self, pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
            masks: torch.Tensor | None = None) -> None:
        for name, r in regions(valid, masks).items():
            total = self.sums.setdefault(name, dict.fromkeys(("n", *METRICS), 0.0))
            for key, value in error_sums(pred, gt, r).items():
                total[key] += value

    def result(self) -> dict[str, dict]:
        """Region -> metrics as in :func:`disparity_metrics`."""
        return {name: summarise(s) for name, s in self.sums.items()}


#: The classes of the layer comparison.
LAYER_CLASSES = {"specular": Mask.SPECULAR, "transparent": Mask.TRANSPARENT}
#: Layers closer than this (pixels) are not told apart by ``follows_layer2``.
LAYER_SEPARATION_PX = 1.0


class LayerAccumulator:
    """Pixel-pooled errors against both layers (module docstring, "Layers")."""

    def __init__(self) -> None:
        self.sums: dict[str, dict] = {}

    def add(self, pred: torch.Tensor, sample: dict) -> None:
        """One prediction (``(1, H, W)`` pixels) and its sample with ``masks`` and the
        layer-2 keys (:func:`train.datasets.sample.add_layer2`)."""
        gt, gt2 = sample["disparity"], sample["disparity_layer2"]
        both = sample["valid"].bool() & sample["valid_layer2"].bool()
        separated = (gt - gt2).abs() > LAYER_SEPARATION_PX
        closer = (pred - gt2).abs() < (pred - gt).abs()
        for name, bit in LAYER_CLASSES.items():
            region = both & ((sample["masks"] & int(bit)) != 0)
            total = self.sums.setdefault(name, {"separated": 0, "closer": 0, "layer1": {},
                                                "layer2": {}})
            for layer, target in (("layer1", gt), ("layer2", gt2)):
                for key, value in error_sums(pred, target, region).items():
                    total[layer][key] = total[layer].get(key, 0.0) + value
            total["separated"] += int((region & separated).sum())
            total["closer"] += int((region & separated & closer).sum())

    def result(self) -> dict[str, dict]:
        """Class -> ``{"n", "layer1", "layer2", "separated", "follows_layer2"}``."""
        out = {}
        for name, s in self.sums.items():
            sep = s["separated"]
            out[name] = {"n": int(s["layer1"]["n"]), "layer1": summarise(s["layer1"]),
                         "layer2": summarise(s["layer2"]), "separated": sep,
                         "follows_layer2": s["closer"] / sep if sep else None}
        return out
