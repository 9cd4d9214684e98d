"""The texture models of the scene format: procedural patterns, photographs, mixtures, and
what every texture may add (a colour jitter ``hsv``, fine ``grain``).

Data (and the octave count of a grain), validated strictly like the rest of the scene
(:mod:`scenes.spec`, whose ``MaterialSpec.texture`` is a :data:`Texture`);
:mod:`scenes.textures` paints them. The kinds are listed once, in
:data:`PROCEDURAL_MODELS`: the unions (:data:`Procedural`, :data:`Texture`) and the kind
names (:data:`PROCEDURAL_TYPES`, :data:`TEXTURE_TYPES`) derive from it. See
docs/scene-format.md for every key.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationInfo, model_validator

from scenes.strict import (
    RGB,
    OmitsNone,
    Seed,
    Strict,
    Unit,
    resolve_path,
    tagged_union,
    type_tags,
)

#: Largest span (UV units) of one copy of an ``image`` texture's photograph.
MAX_PHOTO_SPAN = 16.0

class HSVJitter(Strict):
    """Colour-space jitter of a texture's image, applied in HSV (of the linear RGB values)
    after the pattern: hue rotated by ``hue`` degrees plus a smooth field of up to
    ``hue_variation`` degrees (value noise of period ``scale`` in UV, ``seed``),
    saturation times ``saturation``, value times ``value`` (clipped to [0, 1])."""

    hue: float = Field(default=0.0, ge=-180.0, le=180.0)
    hue_variation: float = Field(default=0.0, ge=0.0, le=180.0)
    saturation: float = Field(default=1.0, ge=0.0, le=4.0)
    value: float = Field(default=1.0, ge=0.0, le=4.0)
    scale: float = Field(default=0.25, gt=0, le=1)
    seed: Seed = 0


class Grain(Strict):
    """Fine detail of a texture down to its texels: the image (after ``hsv``) times
    ``1 + amplitude (2 n - 1)``, n the multi-octave value noise (``seed``) whose coarsest
    period is ``period`` UV units and whose octaves halve it down to two texels of the
    texture's ``resolution`` (:func:`grain_octaves`), each weighing ``persistence`` times
    the one before: the brightness variation of real paint, plastic, paper and stone at
    the pixel scale, which a pattern's few octaves lack."""

    amplitude: float = Field(default=0.2, gt=0, le=1)
    period: float = Field(default=0.0625, gt=0, le=1)
    persistence: float = Field(default=0.7, gt=0, le=1)
    seed: Seed = 0


def grain_octaves(grain: Grain, resolution: int) -> int:
    """Octaves of ``grain`` on a ``resolution``-texel bitmap: the coarsest period
    ``grain.period`` halved until it is two texels (at least one octave)."""
    texels = grain.period * resolution
    return max(1, int(np.floor(np.log2(texels / 2.0))) + 1) if texels > 2.0 else 1


class TextureBase(OmitsNone):
    """What every texture has: its bitmap size ``resolution`` (texels per side over UV
    [0, 1]^2), an optional colour-space jitter ``hsv`` and optional fine ``grain``
    (left out of the dump when absent)."""

    resolution: int = Field(default=512, ge=8, le=8192)
    hsv: HSVJitter | None = None
    grain: Grain | None = None

    OMIT_NONE = ("grain",)


class NoiseTexture(TextureBase):
    """Multi-octave value noise modulating the base colour.

    ``scale`` is the period of the coarsest octave in UV units (UV spans [0, 1]);
    ``amplitude`` the relative brightness swing (0 = flat, 1 = full black-to-2x).
    """

    type: Literal["noise"]
    scale: float = Field(gt=0, le=1)
    seed: Seed = 0
    octaves: int = Field(default=4, ge=1, le=8)
    amplitude: Unit = 0.6


class CheckerTexture(TextureBase):
    """Checkerboard between ``base_color`` and ``color2``, ``scale`` = square size in UV."""

    type: Literal["checker"]
    scale: float = Field(gt=0, le=1)
    color2: RGB = Field(default_factory=lambda: [0.1, 0.1, 0.1])


class StripesTexture(TextureBase):
    """Parallel stripes of period ``scale`` (UV units) at ``angle`` degrees from the u axis."""

    type: Literal["stripes"]
    scale: float = Field(gt=0, le=1)
    angle: float = 0.0
    duty: float = Field(default=0.5, gt=0, lt=1)
    color2: RGB = Field(default_factory=lambda: [0.1, 0.1, 0.1])


class WoodTexture(TextureBase):
    """Wood-like rings: concentric bands of spacing ``scale`` (UV) warped by noise."""

    type: Literal["wood"]
    scale: float = Field(gt=0, le=1)
    seed: Seed = 0
    turbulence: Unit = 0.3
    color2: RGB = Field(default_factory=lambda: [0.35, 0.2, 0.08])


class MarbleTexture(TextureBase):
    """Marble-like veins: sin(u / scale + turbulence * noise), blended to ``color2``."""

    type: Literal["marble"]
    scale: float = Field(gt=0, le=1)
    seed: Seed = 0
    turbulence: float = Field(default=4.0, ge=0, le=20)
    color2: RGB = Field(default_factory=lambda: [0.25, 0.25, 0.28])


class TilesTexture(TextureBase):
    """Repetitive tiles or bricks: cells of ``scale`` (UV) separated by ``color2`` mortar.

    ``offset`` shifts every other row by that fraction of a cell (0.5 = running bond).
    ``jitter``: each cell's colour is the base colour times its own random factor in
    ``1 +- jitter`` (drawn from ``seed``; the cells repeat with the tile, so the pattern
    stays periodic where ``1 / scale`` and the row count are integers).
    """

    type: Literal["tiles"]
    scale: float = Field(gt=0, le=1)
    aspect: float = Field(default=1.0, gt=0, le=8)
    mortar: float = Field(default=0.08, ge=0, lt=0.5)
    offset: Unit = 0.0
    color2: RGB = Field(default_factory=lambda: [0.15, 0.15, 0.15])
    jitter: Unit = 0.0
    seed: Seed = 0


class DeadLeavesTexture(TextureBase):
    """Dead-leaves occlusion model: discs of radius ``r`` in [``min_radius``, ``max_radius``]
    (UV) with density ~ r^-3 (scale invariant, 1/f-like spectrum) dropped front to back
    until the image is covered; each disc is ``base_color`` times a random factor per
    channel in ``1 +- jitter``."""

    type: Literal["dead_leaves"]
    min_radius: float = Field(default=0.008, gt=0, le=0.5)
    max_radius: float = Field(default=0.15, gt=0, le=1)
    seed: Seed = 0
    jitter: Unit = 0.7


class ColorNoiseTexture(NoiseTexture):
    """Multi-scale coloured value noise: :class:`NoiseTexture`'s fields, but each channel
    its own octaves, modulating the base colour by ``1 +- amplitude`` per channel."""

    type: Literal["color_noise"]


class VoronoiTexture(TextureBase):
    """Cellular (Voronoi) pattern: random sites about ``scale`` (UV) apart, each cell the
    base colour times a random factor per channel in ``1 +- jitter``, cell borders of
    width ``edge`` (UV) in ``color2``."""

    type: Literal["voronoi"]
    scale: float = Field(gt=0, le=1)
    seed: Seed = 0
    jitter: Unit = 0.6
    edge: float = Field(default=0.004, ge=0, le=0.2)
    color2: RGB = Field(default_factory=lambda: [0.1, 0.1, 0.1])


class WarpedTexture(TextureBase):
    """Stripes or a grid of period ``scale`` (UV) at ``angle`` degrees, the UV coordinates
    displaced by value noise of amplitude ``warp`` (UV); lines in ``color2``."""

    type: Literal["warped"]
    pattern: Literal["stripes", "grid"] = "stripes"
    scale: float = Field(gt=0, le=1)
    angle: float = 0.0
    warp: float = Field(default=0.05, ge=0, le=1)
    seed: Seed = 0
    color2: RGB = Field(default_factory=lambda: [0.1, 0.1, 0.1])


class PrintTexture(TextureBase):
    """What the print-like textures share: a ``seed`` and the ``color2`` of their ink,
    printed on the base colour."""

    seed: Seed = 0
    color2: RGB = Field(default_factory=lambda: [0.05, 0.05, 0.05])


class TextTexture(PrintTexture):
    """Print-like text: lines of random words (letters and digits) in Pillow's built-in
    font, characters ``size`` (UV) high, lines ``line_spacing`` * ``size`` apart,
    ``columns`` columns per UV width."""

    type: Literal["text"]
    size: float = Field(default=0.03, ge=0.005, le=0.5)
    line_spacing: float = Field(default=1.4, ge=1.0, le=4.0)
    columns: int = Field(default=1, ge=1, le=8)


class HalftoneTexture(PrintTexture):
    """Print-like halftone: ink dots on a square screen of period ``scale`` (UV) at
    ``angle`` degrees, each dot's area the local tone of value noise (period
    ``tone_scale``, ``seed``), as printed pictures are made."""

    type: Literal["halftone"]
    scale: float = Field(gt=0, le=1)
    angle: float = 45.0
    tone_scale: float = Field(default=0.25, gt=0, le=1)


class ImageTexture(TextureBase):
    """A photograph (PNG or JPEG, ``path`` relative to the scene file's folder), its sRGB
    values decoded to linear and multiplied by the base colour. One copy of the image
    spans ``scale`` of the UV width (its height keeps the photo's aspect ratio) and
    repeats; ``rotation`` (degrees) turns it about the UV centre. ``sha256``, when given,
    must be the file's hash (a re-render then sees the same file or fails)."""

    type: Literal["image"]
    path: str = Field(min_length=1)
    scale: float = Field(default=1.0, gt=0, le=MAX_PHOTO_SPAN)
    rotation: float = Field(default=0.0, ge=-360.0, le=360.0)
    sha256: Annotated[str, Field(pattern="^[0-9a-f]{64}$")] | None = None

    @model_validator(mode="after")
    def _readable(self, info: ValidationInfo) -> ImageTexture:
        base = (info.context or {}).get("base_dir")
        if base is not None and not resolve_path(self.path, base).is_file():
            raise ValueError(f"texture image not found: {self.path}")
        return self


#: The procedural texture models (every texture but ``image`` and ``mix``): the one list
#: the unions and kinds derive from. Its order is the families' draw order
#: (``material_library.random_texture`` picks from :data:`PROCEDURAL_TYPES`).
PROCEDURAL_MODELS = (NoiseTexture, CheckerTexture, StripesTexture, WoodTexture, MarbleTexture,
                     TilesTexture, DeadLeavesTexture, ColorNoiseTexture, VoronoiTexture,
                     WarpedTexture, TextTexture, HalftoneTexture)


#: The procedural textures a mixture blends.
Procedural = tagged_union(*PROCEDURAL_MODELS)


class MixTexture(TextureBase):
    """Two procedural textures blended by a value-noise mask (period ``scale`` in UV,
    ``seed``): ``a`` over the base colour where the mask is below ``threshold``, ``b``
    over ``color2`` above it, a smooth transition ``softness`` wide. Both are drawn at
    the mixture's ``resolution``."""

    type: Literal["mix"]
    a: Procedural
    b: Procedural
    color2: RGB = Field(default_factory=lambda: [0.5, 0.5, 0.5])
    scale: float = Field(default=0.3, gt=0, le=1)
    threshold: Unit = 0.5
    softness: float = Field(default=0.05, ge=0.0, le=0.5)
    seed: Seed = 0


#: Every texture model, and the kinds of the procedural ones (those the families draw at
#: random, ``material_library.random_texture``) and of all.
TEXTURE_MODELS = (*PROCEDURAL_MODELS, MixTexture, ImageTexture)
PROCEDURAL_TYPES = tuple(type_tags(m)[0] for m in PROCEDURAL_MODELS)
TEXTURE_TYPES = tuple(type_tags(m)[0] for m in TEXTURE_MODELS)
Texture = tagged_union(*TEXTURE_MODELS)
