"""From the renderer's linear radiance of both views to the two 8-bit camera images.

Per pair, in this order: non-finite radiance to 0 (a path tracer's rare NaN or infinite
sample: what the denoiser's input gets too, render/imaging/denoise.py) -> fog compositing
(``fog.mode: composite``, render/imaging/fog.py, with each view's exact transmittance) ->
metered exposure (render/imaging/exposure.py, one per pair) -> sensor model per view
(render/imaging/sensor.py: white balance, vignetting, shot and read noise, sRGB,
sharpening, JPEG), its noise from ``default_rng([render.seed, view, 0x5E])``. Ground
truth is only read (transmittance, sky mask), never changed.

The clean pass, when asked for, is the same fogged radiance and the same exposure through
:func:`render.imaging.sensor.clean_sensor` (no noise, vignetting or JPEG): it differs from
the image only by the sensor's noise, vignetting and compression.
"""

from __future__ import annotations

import numpy as np

from render.imaging.exposure import pair_exposure
from render.imaging.fog import airlight, composite_fog
from render.imaging.sensor import apply_sensor, clean_sensor
from render.masks import Mask, has
from render.rig import StereoRig
from render.truth.views import ViewTruth
from scenes.spec import SceneSpec


def fogged(spec: SceneSpec, linear: tuple[np.ndarray, np.ndarray],
           truths: tuple[ViewTruth, ViewTruth]) -> tuple[np.ndarray, np.ndarray]:
    """Both views' (H, W, 3) radiance with composited fog (unchanged without it, or with
    ``fog.mode: volumetric``, where the renderer traced the medium)."""
    if spec.fog is None or spec.fog.mode != "composite":
        return linear
    light = airlight(linear[0], has(truths[0].masks, Mask.SKY), spec.fog)
    return tuple(composite_fog(linear[v], truths[v].transmittance, light) for v in (0, 1))


def develop(spec: SceneSpec, rig: StereoRig, linear: tuple[np.ndarray, np.ndarray],
            truths: tuple[ViewTruth, ViewTruth], clean_pass: bool = False
            ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray],
                       tuple[np.ndarray, np.ndarray] | None]:
    """(uint8 sRGB images, linear radiance after fog, uint8 sRGB clean pass or None
    without ``clean_pass``) of both views, each (H, W, 3)."""
    linear = tuple(np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0) for x in linear)
    linear = fogged(spec, linear, truths)
    exposure = pair_exposure(linear[0], spec.sensor)
    images = tuple(apply_sensor(linear[v], spec.sensor.view(v), rig.K(v),
                                np.random.default_rng([spec.render.seed, v, 0x5E]),
                                exposure[v])
                   for v in (0, 1))
    clean = None
    if clean_pass:  # deterministic: the generator is never drawn from
        clean = tuple(apply_sensor(linear[v], clean_sensor(spec.sensor.view(v)), rig.K(v),
                                   np.random.default_rng(0), exposure[v])
                      for v in (0, 1))
    return images, linear, clean
