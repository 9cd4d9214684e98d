"""The regular patterns: checkerboards, stripes and tiles."""

from __future__ import annotations

import numpy as np

from scenes.texture_spec import CheckerTexture, StripesTexture, TilesTexture
from scenes.textures.planes import blend, frac, planes, uv_axes


def checker_pattern(tex: CheckerTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) squares of side ``scale`` alternating ``base`` and ``color2``."""
    u, v = uv_axes(tex.resolution)
    odd = frac((np.floor(u / tex.scale) + np.floor(v / tex.scale)) / 2) == 0.5
    return blend(base, np.asarray(tex.color2, dtype=np.float64), odd.astype(float))


def stripes_pattern(tex: StripesTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) stripes of period ``scale`` at ``angle``, ``color2`` past ``duty``."""
    u, v = uv_axes(tex.resolution)
    a = np.radians(tex.angle)
    phase = frac((u * np.cos(a) + v * np.sin(a)) / tex.scale)
    return blend(base, np.asarray(tex.color2, dtype=np.float64),
                 (phase >= tex.duty).astype(float))


def tiles_pattern(tex: TilesTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) tiles or bricks (rows offset by ``offset``) in ``color2`` mortar, each
    cell's brightness jittered by up to ``jitter``."""
    res = tex.resolution
    u, v = uv_axes(res)
    rows = v / (tex.scale / tex.aspect)
    shift = 2 * frac(np.floor(rows) / 2) * tex.offset
    fu, fv = frac(u / tex.scale + shift), frac(rows)
    m = tex.mortar / 2
    mortar = (fu < m) | (fu > 1 - m) | (fv < m * tex.aspect) | (fv > 1 - m * tex.aspect)
    cells = base
    if tex.jitter > 0:
        ncols = max(1, round(1.0 / tex.scale))
        nrows = max(1, round(tex.aspect / tex.scale))
        factor = 1.0 + tex.jitter * (2.0 * np.random.default_rng(tex.seed).random(
            (nrows, ncols)) - 1.0)
        col = np.floor(u / tex.scale + shift).astype(int) % ncols
        cells = planes(base) * factor[np.floor(rows).astype(int) % nrows, col]
    return blend(cells, np.asarray(tex.color2, dtype=np.float64), mortar.astype(float))
