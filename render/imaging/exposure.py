"""Metered exposure (``sensor.metering: auto``): one exposure per pair from the linear
radiance of the left render, replacing ``2**exposure_ev`` in the sensor model.

Rule, on the left view's radiance ``x`` (H, W, 3) after white balance:

1. Key: the geometric mean of the luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B``
   (over pixels with ``Y > 0``, as Reinhard's average metering) maps to
   ``metering_key * 2**exposure_ev`` (0.18, middle grey, by default; the families jitter
   ``exposure_ev`` a little).
2. Highlight cap: the scale is lowered, if need be, until the ``1 - metering_clip``
   quantile of the largest channel maps to 1.0, so at most ``metering_clip`` of the
   pixels clip (before noise and vignetting; those move it by little).
3. ``exposure_bias_ev`` multiplies after the cap: deliberate over- or under-exposure,
   which the families sample rarely and tag.

The right view gets the same scale times ``2**(ev1 - ev0)`` (its own ``exposure_ev`` and
bias against the left's): both views share the exposure unless the scene's sensor pair
asks for a left/right difference. With ``metering: off`` the scale of a view is
``2**(exposure_ev + exposure_bias_ev)`` and nothing is measured.
"""

from __future__ import annotations

import numpy as np

from scenes.colour import LUMA
from scenes.spec import SensorPair, SensorSpec


def _fixed(s: SensorSpec) -> float:
    return 2.0 ** (s.exposure_ev + s.exposure_bias_ev)


def metered_scale(left: np.ndarray, s: SensorSpec) -> float:
    """Linear multiplier of the left view's radiance (H, W, 3) under ``s`` (rule 1-3)."""
    x = np.asarray(left, np.float64) * np.asarray(s.white_balance)
    y = x @ LUMA
    lit = y[y > 0]
    if lit.size == 0:
        return _fixed(s)
    scale = s.metering_key * 2.0**s.exposure_ev / float(np.exp(np.log(lit).mean()))
    peak = float(np.quantile(x.max(axis=-1), 1.0 - s.metering_clip))
    if peak > 0:
        scale = min(scale, 1.0 / peak)
    return scale * 2.0**s.exposure_bias_ev


def pair_exposure(left: np.ndarray, sensors: SensorPair) -> tuple[float, float]:
    """Linear exposure multipliers (left, right) of a pair; ``left`` the left view's
    linear radiance (H, W, 3)."""
    s0, s1 = sensors.view(0), sensors.view(1)
    if s0.metering == "off":
        return _fixed(s0), _fixed(s1)
    scale = metered_scale(left, s0)
    return scale, scale * _fixed(s1) / _fixed(s0)
