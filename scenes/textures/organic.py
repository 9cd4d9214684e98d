"""Noise-driven patterns: wood rings, marble veins and warped lines."""

from __future__ import annotations

import numpy as np

from scenes.texture_spec import MarbleTexture, WarpedTexture, WoodTexture
from scenes.textures.noise import value_noise
from scenes.textures.planes import blend, frac, signed, uv_axes, uv_grid


def wood_pattern(tex: WoodTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) rings of spacing ``scale`` about the UV centre, stretched along v and
    disturbed by ``turbulence`` times value noise, ``color2`` at their crests."""
    res = tex.resolution
    n = value_noise(res, 0.25, 3, np.random.default_rng(tex.seed))
    gu, gv = uv_grid(res)  # np.hypot on whole (res, res) arrays, not broadcasts
    r = np.hypot(gu - 0.5, (gv - 0.5) * 0.25) / tex.scale + tex.turbulence * 4 * n
    return blend(base, np.asarray(tex.color2, dtype=np.float64),
                 (0.5 + 0.5 * np.sin(2 * np.pi * r)) ** 3)


def marble_pattern(tex: MarbleTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) veins of sin((u + v) / scale + turbulence * noise) in ``color2``."""
    res = tex.resolution
    u, v = uv_axes(res)
    n = value_noise(res, 0.25, 5, np.random.default_rng(tex.seed))
    veins = np.abs(np.sin((u + v) / tex.scale + tex.turbulence * n))
    return blend(base, np.asarray(tex.color2, dtype=np.float64), (1.0 - veins) ** 4)


def warped_pattern(tex: WarpedTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) stripes or a grid of period ``scale`` at ``angle``, their UV displaced
    by value noise of amplitude ``warp``, lines in ``color2``."""
    res = tex.resolution
    rng = np.random.default_rng(tex.seed)
    u, v = uv_axes(res)
    u = signed(value_noise(res, 0.25, 3, rng), tex.warp) + u
    v = signed(value_noise(res, 0.25, 3, rng), tex.warp) + v
    a = np.radians(tex.angle)
    lines = frac((u * np.cos(a) + v * np.sin(a)) / tex.scale) < 0.3
    if tex.pattern == "grid":
        lines |= frac((v * np.cos(a) - u * np.sin(a)) / tex.scale) < 0.3
    return blend(base, np.asarray(tex.color2, dtype=np.float64), lines.astype(float))
