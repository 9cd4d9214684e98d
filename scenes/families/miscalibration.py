"""Miscalibrated rigs for the families: the right camera's departure, drawn per sample.

The draws come from ``default_rng([seed, index, STREAM])``, a stream of their own, so
that a sample's scene (geometry, materials, lights, sensor) is the same whether or not
the config asks for miscalibration: only the true right camera changes.
"""

from __future__ import annotations

import numpy as np

from scenes.families.config import MiscalibrationRanges

#: Third seed word of the miscalibration stream ("MC").
STREAM = 0x4D43
#: The fields of ``RigMiscalibration`` that are drawn, in draw order.
FIELDS = ("roll", "pitch", "yaw", "focal_scale", "cy_offset")


def sample_miscalibration(cfg: MiscalibrationRanges, seed: int, index: int) -> dict | None:
    """``rig.miscalibration`` of sample ``index`` of dataset ``seed`` (a dict of the five
    fields, each uniform in its range), or None (a perfect rig) with 1 - probability.
    Always the same six draws, so every sample's values are independent of the others'."""
    rng = np.random.default_rng([seed, index, STREAM])
    draw = rng.random()
    values = {name: float(rng.uniform(getattr(cfg, name).low, getattr(cfg, name).high))
              for name in FIELDS}
    return values if draw < cfg.probability else None
