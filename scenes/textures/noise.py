"""Tileable multi-octave value noise and the two noise textures (grey and coloured)."""

from __future__ import annotations

import numpy as np

from scenes.texture_spec import ColorNoiseTexture, NoiseTexture
from scenes.textures.planes import modulation, planes

#: Texels per block of rows over which value noise sums its octaves (a block's two
#: float64 buffers stay in the CPU cache).
NOISE_BLOCK = 1 << 15


def _octave_rows(res: int, cells: int, rng: np.random.Generator) -> tuple:
    """One octave of :func:`value_noise` on a (cells, cells) lattice drawn from ``rng``,
    interpolated along u: (rows (m, res), j0 and j1 (res,) the rows below and above each
    texel row, gy and fy (res, 1) their smoothstep weights). Only the m <= 2 res lattice
    rows that some j0 or j1 names are interpolated."""
    lattice = rng.random((cells, cells))
    coord = np.arange(res) * cells / res
    i0 = np.floor(coord).astype(int)
    f = coord - i0
    f = f * f * (3 - 2 * f)
    g = 1 - f
    i1 = (i0 + 1) % cells
    used, j = np.unique(np.concatenate([i0, i1]), return_inverse=True)
    sub = lattice[used]
    rows = np.take(sub, i0, 1)  # L[j, k0] (1 - fx) + L[j, k1] fx, C order for row gathers
    rows *= g
    rows += np.take(sub, i1, 1) * f
    return rows, j[:res], j[res:], g[:, None], f[:, None]


def value_noise(res: int, period: float, octaves: int, rng: np.random.Generator,
                persistence: float = 0.5) -> np.ndarray:
    """Tileable multi-octave value noise in [0, 1], shape (res, res), float64.

    ``period`` is the coarsest lattice spacing in UV units; each octave halves it and multiplies its
    weight by ``persistence``. Interpolation is smoothstep-bilinear on a periodic lattice: texel (y,
    x) of an octave is ``(L[j0, k0] (1 - fx) + L[j0, k1] fx) (1 - fy) + (L[j1, k0] (1 - fx) + L[j1,
    k1] fx) fy`` with lattice L, cells (j0, k0) below it, j1 = j0 + 1 and k1 = k0 + 1 (mod cells)
    and fx, fy the smoothstep of its offsets; the noise is the sum of ``persistence**octave`` times
    the octaves, in octave order, over the sum of weights.

    The u pass runs once per octave on lattice rows (:func:`_octave_rows`); the v pass
    and the sum then run over blocks of :data:`NOISE_BLOCK` texels, all octaves per
    block: the same operations in the same order as texel by texel, at a fraction of the
    cost.
    """
    octaves_u, weights = [], []
    for octave in range(octaves):
        cells = max(1, round(1.0 / (period / 2**octave)))
        octaves_u.append(_octave_rows(res, cells, rng))
        weights.append(persistence**octave)
    total = np.zeros((res, res))
    step = max(1, NOISE_BLOCK // res)
    near, far = np.empty((step, res)), np.empty((step, res))
    for y in range(0, res, step):
        block = slice(y, min(res, y + step))
        a, b = near[: block.stop - y], far[: block.stop - y]
        for (rows, j0, j1, gy, fy), w in zip(octaves_u, weights, strict=True):
            np.multiply(np.take(rows, j0[block], 0, a, "clip"), gy[block], out=a)
            np.multiply(np.take(rows, j1[block], 0, b, "clip"), fy[block], out=b)
            a += b
            a *= w
            total[block] += a
    total /= sum(weights)
    return total


def noise_pattern(tex: NoiseTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) base colour ``base`` modulated by value noise."""
    n = value_noise(tex.resolution, tex.scale, tex.octaves, np.random.default_rng(tex.seed))
    return planes(base) * modulation(n, tex.amplitude)


def color_noise_pattern(tex: ColorNoiseTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) base colour ``base`` modulated by value noise, each channel its own."""
    rng = np.random.default_rng(tex.seed)
    n = np.stack([value_noise(tex.resolution, tex.scale, tex.octaves, rng) for _ in range(3)])
    return planes(base) * modulation(n, tex.amplitude)
