"""Painting a texture model: one table from model to painter, then the jitter and grain
that every kind may add, and :func:`texture_image`, the image both backends use."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from scenes.photos import photo_image
from scenes.spec import MaterialSpec
from scenes.texture_spec import (
    CheckerTexture,
    ColorNoiseTexture,
    DeadLeavesTexture,
    HalftoneTexture,
    ImageTexture,
    MarbleTexture,
    MixTexture,
    NoiseTexture,
    StripesTexture,
    TextTexture,
    TextureBase,
    TilesTexture,
    VoronoiTexture,
    WarpedTexture,
    WoodTexture,
    grain_octaves,
)
from scenes.textures.cells import dead_leaves, voronoi_pattern
from scenes.textures.hsv import hsv_jitter
from scenes.textures.noise import color_noise_pattern, noise_pattern, value_noise
from scenes.textures.organic import marble_pattern, warped_pattern, wood_pattern
from scenes.textures.planes import modulation
from scenes.textures.prints import halftone_pattern, text_pattern
from scenes.textures.regular import checker_pattern, stripes_pattern, tiles_pattern

#: Second seed word of a texture's grain (its first is the grain's ``seed``), so that
#: grain and a pattern with the same seed draw different lattices.
GRAIN_SALT = 0x6772


def mix_pattern(tex: MixTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) float64 blend of ``tex.a`` over ``base`` and ``tex.b`` over
    ``tex.color2`` by a smoothstep of value noise around ``threshold``."""
    res = tex.resolution
    n = value_noise(res, tex.scale, 3, np.random.default_rng(tex.seed))
    if tex.softness > 0:
        t = n  # clip((n - threshold + softness) / (2 softness), 0, 1), then smoothstep
        t -= tex.threshold
        t += tex.softness
        t /= 2 * tex.softness
        np.clip(t, 0.0, 1.0, out=t)
        w = t * t
        w *= 3 - 2 * t
    else:
        w = (n >= tex.threshold).astype(float)
    a = pattern_image(tex.a.model_copy(update={"resolution": res}), base)
    b = pattern_image(tex.b.model_copy(update={"resolution": res}),
                      np.asarray(tex.color2, dtype=np.float64))
    a *= 1 - w
    b *= w
    a += b
    return a


#: The painter of each procedural texture model and of the mixture: (texture, base colour
#: (3,)) -> (3, res, res) float64 image before the jitter and grain (:func:`finished`).
PAINTERS: dict[type[TextureBase], Callable[..., np.ndarray]] = {
    NoiseTexture: noise_pattern,
    CheckerTexture: checker_pattern,
    StripesTexture: stripes_pattern,
    WoodTexture: wood_pattern,
    MarbleTexture: marble_pattern,
    TilesTexture: tiles_pattern,
    DeadLeavesTexture: dead_leaves,
    ColorNoiseTexture: color_noise_pattern,
    VoronoiTexture: voronoi_pattern,
    WarpedTexture: warped_pattern,
    TextTexture: text_pattern,
    HalftoneTexture: halftone_pattern,
    MixTexture: mix_pattern,
}


def finished(img: np.ndarray, tex) -> np.ndarray:
    """(3, res, res) image ``img`` of texture ``tex`` with its ``hsv`` jitter, then its
    ``grain`` (:class:`scenes.texture_spec.Grain`), applied."""
    img = img if tex.hsv is None else hsv_jitter(img, tex.hsv)
    if tex.grain is None:
        return img
    g = tex.grain
    n = value_noise(img.shape[-1], g.period, grain_octaves(g, img.shape[-1]),
                    np.random.default_rng([g.seed, GRAIN_SALT]), g.persistence)
    return img * modulation(n, g.amplitude)


def pattern_image(tex, base: np.ndarray) -> np.ndarray:
    """(3, res, res) float64 image of a procedural texture spec (any kind but ``image``)
    over base colour ``base`` (3,), its ``hsv`` jitter and ``grain`` applied."""
    if (painter := PAINTERS.get(type(tex))) is None:
        raise TypeError(f"no painter for {type(tex).__name__} (photographs: scenes.photos)")
    return finished(painter(tex, base), tex)


def texture_image(material: MaterialSpec, base_dir: Path | None = None,
                  field: str = "material") -> np.ndarray | None:
    """The material's base-colour texture, (res, res, 3) float32 linear, or None if flat.

    ``base_dir`` is where a relative ``image`` path is resolved (the scene file's folder);
    ``field`` names the material in errors (``objects[3].material``): a missing or
    unreadable image raises :class:`scenes.errors.SpecError` naming
    ``<field>.texture.path`` and the file.
    """
    tex = material.texture
    if tex is None:
        return None
    base = np.asarray(material.base_color, dtype=np.float64)
    if isinstance(tex, ImageTexture):
        img = finished(photo_image(tex, base, base_dir, f"{field}.texture"), tex)
    else:
        img = pattern_image(tex, base)
    out = np.empty((*img.shape[1:], 3), np.float32)
    for c in range(3):  # clipped in float64, then rounded to float32
        np.clip(img[c], 0.0, 1.0, out=out[..., c])
    return out
