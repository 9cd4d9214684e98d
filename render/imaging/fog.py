"""Fog by compositing (``fog.mode: composite``, the default): Koschmieder's law on the
clear render with the exact transmittance of the ground truth.

``I = J t + A (1 - t)`` per pixel and channel, ``J`` the clear linear radiance (rendered
without the medium), ``t`` the transmittance ``exp(-density * s)`` of the pixel-centre
ray (render/truth/views.py: ``s`` the path length inside the fog ball up to the surface, or to
the ball's boundary for sky pixels), ``A`` the airlight. Each view uses its own ``t`` and
both use the same ``A``, so the pair stays consistent, and nothing in it is random: fog
adds no Monte Carlo noise. The airlight is ``fog.airlight`` when given; otherwise it is
measured on the clear left render: ``fog.albedo`` times the mean radiance of the sky
pixels (the horizon sky lights the fog, as in the daylight model), or, where fewer than
:data:`MIN_SKY_SHARE` of the pixels see sky (rooms, closed streets, night), times the mean
radiance of the whole image (the light the scene's own emitters spread into the medium).
"""

from __future__ import annotations

import numpy as np

from scenes.spec import FogSpec

#: Share of sky pixels below which the airlight is measured on the whole image.
MIN_SKY_SHARE = 0.01


def airlight(clear: np.ndarray, sky: np.ndarray, fog: FogSpec) -> np.ndarray:
    """(3,) linear RGB airlight of ``fog`` for the clear (H, W, 3) render and its
    (H, W) bool sky mask."""
    if fog.airlight is not None:
        return np.asarray(fog.airlight, np.float64)
    seen = sky if sky.mean() >= MIN_SKY_SHARE else np.ones_like(sky)
    return np.asarray(fog.albedo, np.float64) * clear[seen].reshape(-1, 3).mean(axis=0)


def composite_fog(clear: np.ndarray, transmittance: np.ndarray,
                  light: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 fogged radiance ``J t + A (1 - t)``; ``transmittance`` (H, W)
    in [0, 1], ``light`` the (3,) airlight."""
    t = np.asarray(transmittance, np.float64)[..., None]
    return (clear * t + np.asarray(light)[None, None, :] * (1.0 - t)).astype(np.float32)
