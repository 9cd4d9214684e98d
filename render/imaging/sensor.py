"""Sensor model: linear radiance of one view -> 8-bit sRGB image as a camera records it.

Order of operations (per view, deterministic from an explicit generator):
exposure (x 2**(ev + bias), or the pair's metered exposure of render/imaging/exposure.py) and
white balance -> lens softness (``sharpen < 0``, below) -> vignetting ((1 - v) + v cos^4 of
the pixel's off-axis angle, from K) -> shot noise (Poisson in photo-electrons,
``full_well`` at 1.0) -> gain -> read noise (Gaussian, linear units) -> clip to [0, 1] ->
sRGB encoding -> processor sharpening (``sharpen > 0``) -> 8-bit rounding -> optional JPEG
round trip at ``jpeg_quality``. With the defaults the model is the identity before
encoding.

``sharpen`` is one signed sharpness: the image plus ``sharpen`` times its difference to
its Gaussian blur of ``SHARPEN_SIGMA_PX`` (per channel, :func:`unsharp`). Above 0 it is
the image processor's unsharp mask on the encoded image, after the noise, which it
sharpens too, its halos squeezed into the headroom to white and black
(:func:`within_headroom`: sharpening itself clips nothing); below 0 a blend towards the
blur (-1: the blur itself) of the linear radiance before the noise, as a softer lens
gives.

The clean pass (:func:`clean_sensor`) is the same chain without its noise, vignetting and
compression: exposure, white balance, lens softness, gain, sRGB encoding and sharpening.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image
from scipy import ndimage

from scenes.colour import linear_to_srgb
from scenes.spec import SHARPEN_SIGMA_PX, SensorSpec


def clean_sensor(sensor: SensorSpec) -> SensorSpec:
    """``sensor`` as the clean pass records: the same exposure, metering, white balance
    and gain, without shot and read noise, vignetting or JPEG (the model is then
    deterministic)."""
    return sensor.model_copy(update={"full_well": 0.0, "read_noise": 0.0, "vignetting": 0.0,
                                     "jpeg_quality": None})


def off_axis_cos4(k: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) ``cos^4`` of the off-axis angle of each pixel centre for intrinsics ``k``."""
    v, u = np.mgrid[0:height, 0:width] + 0.5
    x = (u - k[0, 2]) / k[0, 0]
    y = (v - k[1, 2]) / k[1, 1]
    return 1.0 / (1.0 + x * x + y * y) ** 2


def vignetting_factor(k: np.ndarray, width: int, height: int, strength: float) -> np.ndarray:
    """(H, W) multiplicative falloff (1 - s) + s * cos^4(theta) for intrinsics ``k``."""
    return (1.0 - strength) + strength * off_axis_cos4(k, width, height)


#: The share of the distance to white (or black) a sharpening halo may take at most
#: (:func:`within_headroom`): halos stop a quarter of the way short of white (beside
#: a pixel at level 240, at 251 at most).
HALO_HEADROOM = 0.75


def unsharp(image: np.ndarray, amount: float) -> np.ndarray:
    """(H, W, 3) ``image + amount * (image - blur)``, the blur Gaussian of
    ``SHARPEN_SIGMA_PX`` per channel (border: nearest)."""
    blurred = ndimage.gaussian_filter(image, (SHARPEN_SIGMA_PX, SHARPEN_SIGMA_PX, 0),
                                      mode="nearest")
    return image + amount * (image - blurred)


def within_headroom(encoded: np.ndarray, sharpened: np.ndarray) -> np.ndarray:
    """``sharpened``'s departure ``d`` from ``encoded`` (both (H, W, 3), encoded in
    [0, 1]) squeezed into the headroom an image processor's overshoot control leaves it:
    ``encoded + h * tanh(d / h)``, ``h`` :data:`HALO_HEADROOM` of the distance to white
    above and to black below. Small halos pass unchanged (tanh is the identity to first
    order); no halo reaches white or black, so sharpening saturates no pixel (a hard
    clip would saturate a band along every edge next to a bright region)."""
    d = sharpened - encoded
    h = HALO_HEADROOM * np.where(d > 0, 1.0 - encoded, encoded)
    room = h > 0
    return encoded + np.where(room, h * np.tanh(d / np.where(room, h, 1.0)), 0.0)


def apply_sensor(linear: np.ndarray, sensor: SensorSpec, k: np.ndarray,
                 rng: np.random.Generator, exposure: float | None = None) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W, 3) uint8 sRGB through ``sensor``; ``exposure``
    (linear multiplier, :func:`render.imaging.exposure.pair_exposure`) replaces
    ``2**(exposure_ev + exposure_bias_ev)`` when given."""
    h, w = linear.shape[:2]
    if exposure is None:
        exposure = 2.0 ** (sensor.exposure_ev + sensor.exposure_bias_ev)
    x = np.asarray(linear, dtype=np.float64) * exposure
    x = x * np.asarray(sensor.white_balance)[None, None, :]
    if sensor.sharpen is not None and sensor.sharpen < 0:
        x = unsharp(x, sensor.sharpen)
    if sensor.vignetting > 0:
        x = x * vignetting_factor(k, w, h, sensor.vignetting)[..., None]
    if sensor.full_well > 0:
        electrons = rng.poisson(np.clip(x, 0, None) * sensor.full_well)
        x = electrons / sensor.full_well
    x = x * sensor.gain
    if sensor.read_noise > 0:
        x = x + rng.normal(0.0, sensor.read_noise, x.shape)
    encoded = linear_to_srgb(x)
    if sensor.sharpen is not None and sensor.sharpen > 0:
        encoded = within_headroom(encoded, unsharp(encoded, sensor.sharpen))
    img = np.round(encoded * 255.0).astype(np.uint8)
    if sensor.jpeg_quality is not None:
        buf = io.BytesIO()
        Image.fromarray(img).save(buf, format="JPEG", quality=sensor.jpeg_quality)
        with Image.open(io.BytesIO(buf.getvalue())) as decoded:
            img = np.asarray(decoded.convert("RGB"))
    return img
