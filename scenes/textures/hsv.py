"""The colour-space jitter ``hsv`` of any texture, through HSV conversions on whole planes
that give scikit-image's values."""

from __future__ import annotations

import numpy as np

from scenes.texture_spec import HSVJitter
from scenes.textures.noise import value_noise
from scenes.textures.planes import frac, signed

#: Which of (v, p, q, t) each RGB channel takes in each hue sector of :func:`hsv_to_rgb`.
HSV_SECTORS = np.array([[0, 3, 1], [2, 0, 1], [1, 0, 3], [1, 2, 0], [3, 1, 0], [0, 1, 2]])


def rgb_to_hsv(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue, saturation and value planes, each (res, res) float64 in [0, 1], of RGB planes
    (3, res, res) in [0, 1]: the values of ``skimage.color.rgb2hsv``.

    Where every texel has a positive, finite value the formulas run here on whole planes
    (max and min by channel are exact, the rest is element-wise); otherwise the signed
    zeros and NaNs of black or invalid texels are left to scikit-image itself.
    """
    r, g, b = rgb
    v = np.maximum(np.maximum(r, g), b)
    if not (v > 0).all():
        from skimage.color import rgb2hsv

        hsv = rgb2hsv(np.ascontiguousarray(np.moveaxis(rgb, 0, -1)))
        return hsv[..., 0], hsv[..., 1], hsv[..., 2]
    delta = np.minimum(np.minimum(r, g), b)
    delta = np.subtract(v, delta, out=delta)  # +0.0 where grey, so s is too
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.subtract(g, b)  # red is largest
        h /= delta
        for largest, part, offset in ((g, b - r, 2.0), (b, r - g, 4.0)):  # they override
            part /= delta
            part += offset
            np.copyto(h, part, where=largest == v)
    h /= 6.0
    h = frac(h)
    h[delta == 0.0] = 0.0
    return h, np.divide(delta, v, out=delta), v


def hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, res, res) float64 RGB planes of hue, saturation and value planes (res, res) in
    [0, 1]: the values of ``skimage.color.hsv2rgb`` (each channel one of v, p, q, t by hue
    sector, :data:`HSV_SECTORS`)."""
    f = h * 6
    hi = np.floor(f)
    f -= hi
    options = np.empty((4, *h.shape))  # v, p = v (1 - s), q = v (1 - f s), t = v (1 - (1 - f) s)
    options[0] = v
    p, q, t = options[1:]
    np.subtract(1, s, out=p)
    p *= v
    np.multiply(f, s, out=q)
    np.subtract(1, q, out=q)
    q *= v
    np.subtract(1, f, out=t)
    t *= s
    np.subtract(1, t, out=t)
    t *= v
    return np.take_along_axis(options, HSV_SECTORS.T[:, hi.astype(np.uint8) % 6], 0)


def hsv_jitter(img: np.ndarray, jitter: HSVJitter) -> np.ndarray:
    """(3, res, res) float64: planes ``img`` (clipped to [0, 1] in place) with its hue
    turned by ``jitter.hue`` plus a smooth field of up to ``jitter.hue_variation``
    degrees, its saturation and value scaled (clipped), through scikit-image's HSV
    conversion (:func:`rgb_to_hsv`, :func:`hsv_to_rgb`)."""
    h, s, v = rgb_to_hsv(np.clip(img, 0.0, 1.0, out=img))
    shift = np.full(img.shape[1:], jitter.hue / 360.0)
    if jitter.hue_variation > 0:
        n = value_noise(img.shape[1], jitter.scale, 2, np.random.default_rng(jitter.seed))
        shift += signed(n, jitter.hue_variation / 360.0)
    shift += h  # h + shift
    return hsv_to_rgb(frac(shift), np.clip(s * jitter.saturation, 0.0, 1.0),
                      np.clip(v * jitter.value, 0.0, 1.0))
