"""Colour planes and UV grids, the building blocks every texture painter shares.

Colour images are planar while a texture is drawn, (3, res, res) float64; a colour that
is the same everywhere is (3,) (:func:`planes` makes it broadcast). UV coordinates are
texel centres in [0, 1].
"""

from __future__ import annotations

import numpy as np


def frac(x: np.ndarray) -> np.ndarray:
    """``x % 1.0`` (Python's modulo: in [0, 1] for any sign) as ``x - floor(x)``: the same
    float64 values (numpy's remainder adds 1 to the exact ``fmod`` for negative x, here
    the exact difference is rounded once, the same number), many times faster. Of an
    integer-valued k, ``2 * frac(k / 2)`` is ``k % 2``."""
    out = np.floor(x)
    return np.subtract(x, out, out=out)


def uv_axes(res: int) -> tuple[np.ndarray, np.ndarray]:
    """Texel-centre coordinates in [0, 1], u (1, res) along the columns and v (res, 1)
    along the rows: they broadcast to the (res, res) grid."""
    c = (np.arange(res) + 0.5) / res
    return c[None, :], c[:, None]


def uv_grid(res: int) -> tuple[np.ndarray, np.ndarray]:
    """(res, res) texel-centre coordinates u (columns) and v (rows) in [0, 1], as
    C-contiguous arrays."""
    c = (np.arange(res) + 0.5) / res
    return np.meshgrid(c, c)


def signed(n: np.ndarray, amplitude: float) -> np.ndarray:
    """``amplitude * (2 n - 1)`` of noise ``n`` in [0, 1], computed in n's memory."""
    n *= 2.0
    n -= 1.0
    n *= amplitude
    return n


def modulation(n: np.ndarray, amplitude: float) -> np.ndarray:
    """``1 + amplitude * (2 n - 1)`` of noise ``n`` in [0, 1], computed in n's memory."""
    n = signed(n, amplitude)
    n += 1.0
    return n


def planes(colour: np.ndarray) -> np.ndarray:
    """A colour (3,) as (3, 1, 1), to broadcast over planes; planes (3, res, res) as they are."""
    return colour if colour.ndim == 3 else colour[:, None, None]


def blend(base: np.ndarray, other: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(3, res, res) ``base * (1 - w) + other * w``, w = ``weight`` (res, res) clipped to
    [0, 1] in place (the weight is used up): base where w = 0, other where it is 1 (each
    a colour (3,) or planes (3, res, res)); channel by channel, in few buffers."""
    w = np.clip(weight, 0.0, 1.0, out=weight)
    rest, part = 1 - w, np.empty_like(w)
    base, other = planes(base), planes(other)
    img = np.empty((3, *w.shape))
    for c in range(3):
        np.multiply(base[c], rest, out=img[c])
        img[c] += np.multiply(other[c], w, out=part)
    return img
