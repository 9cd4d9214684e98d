"""Robustness to mis-rectification: metrics binned by each sample's vertical misalignment.

A miscalibrated sample of ours (docs/mis-rectification.md) has ``flow0.pfm``, the true
left-to-right correspondence. Its size measure is the largest ``|dy|`` (pixels) over the
pixels where that flow is valid: the vertical search a matcher that trusts the nominal
rectification would need. A perfect rig (no ``flow0.pfm``) measures 0. Samples are
binned by :data:`BINS` (``[low, high)``) and each bin gets the metrics of
:mod:`train.metrics` against the nominal disparity ``disp0``, pooled over its pixels.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from render.io import read_pfm
from train.metrics import MetricAccumulator

#: Edges (pixels) of the misalignment bins.
BINS = (0.0, 0.25, 0.5, 1.0, 2.0, math.inf)
#: Regions reported per bin.
REGIONS = ("all", "nocc")


def vertical_misalignment(folder: Path) -> float:
    """Largest |dy| (pixels) of ``folder/flow0.pfm`` over its valid pixels; 0 without it."""
    path = Path(folder) / "flow0.pfm"
    if not path.is_file():
        return 0.0
    flow = read_pfm(path)
    dy = np.abs(flow[..., 1][flow[..., 2] > 0])
    return float(dy.max()) if dy.size else 0.0


class RobustnessAccumulator:
    """Metrics per misalignment bin: ``add(size, ...)`` per sample, then ``result()``."""

    def __init__(self) -> None:
        self.bins = [MetricAccumulator() for _ in BINS[:-1]]
        self.counts = [0] * (len(BINS) - 1)

    def add(self, size: float, pred: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
            masks: torch.Tensor | None = None) -> None:
        k = int(np.searchsorted(BINS, size, side="right")) - 1
        self.counts[k] += 1
        self.bins[k].add(pred, gt, valid, masks)

    def result(self) -> dict:
        """``{"measure", "bins": [{"range_px": [low, high], "samples", "regions"}]}`` over
        the non-empty bins (``high`` is None for the open last bin)."""
        bins = []
        for k, (acc, n) in enumerate(zip(self.bins, self.counts, strict=True)):
            if n:
                res = acc.result()
                hi = BINS[k + 1]
                bins.append({"range_px": [BINS[k], None if math.isinf(hi) else hi],
                             "samples": n, "regions": {r: res[r] for r in REGIONS if r in res}})
        return {"measure": "largest |dy| (px) of flow0 over its valid pixels, 0 for a "
                           "perfect rig; metrics against the nominal disparity disp0",
                "bins": bins}


def _cell(metrics: dict, key: str, scale: float = 1.0) -> str:
    return "-" if metrics.get(key) is None else f"{scale * metrics[key]:.3f}"


def markdown_table(results: dict[str, dict]) -> str:
    """Rows: method x misalignment bin (methods whose result has ``robustness``)."""
    lines = ["| method | max abs(dy) px | samples | EPE all | D1 % all | bad 2 % nocc |",
             "|---|---|---|---|---|---|"]
    rows = 0
    for name, res in results.items():
        for b in res.get("robustness", {}).get("bins", []):
            lo, hi = b["range_px"]
            a, nocc = b["regions"].get("all", {}), b["regions"].get("nocc", {})
            lines.append(f"| {name} | [{lo:g}, {'inf' if hi is None else f'{hi:g}'}) | "
                         f"{b['samples']} | {_cell(a, 'epe')} | {_cell(a, 'd1', 100)} | "
                         f"{_cell(nocc, 'bad_2', 100)} |")
            rows += 1
    return "\n".join(lines) + "\n" if rows else ""
