"""Textures as seeded numpy images (UV space), shared by every backend.

A texture is an image over UV in [0, 1]^2 (row 0 at v = 0, as Mitsuba's bitmap reads it).
Values are linear reflectances in [0, 1] (base colour times the pattern), RGB float32.
Procedural kinds are drawn here; ``image`` textures (photographs) in
:mod:`scenes.photos`; every kind may end with a colour-space jitter (``hsv``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from scipy.spatial import cKDTree

from scenes.photos import photo_image
from scenes.spec import (
    CheckerTexture,
    ColorNoiseTexture,
    DeadLeavesTexture,
    HalftoneTexture,
    HSVJitter,
    ImageTexture,
    MarbleTexture,
    MaterialSpec,
    MixTexture,
    NoiseTexture,
    StripesTexture,
    TextTexture,
    TilesTexture,
    VoronoiTexture,
    WarpedTexture,
    WoodTexture,
)

#: Most discs a dead-leaves texture drops (the rest of the image keeps the base colour).
MAX_LEAVES = 6000
#: Characters of the text texture's random words (and their share of capitals).
LETTERS, DIGITS = "abcdefghijklmnopqrstuvwxyz", "0123456789"
#: Least glyph height (texels) of the text texture; smaller sizes are drawn at this one.
MIN_GLYPH_PX = 4


def value_noise(res: int, period: float, octaves: int, rng: np.random.Generator) -> np.ndarray:
    """Tileable multi-octave value noise in [0, 1], shape (res, res), float64.

    ``period`` is the coarsest lattice spacing in UV units; each octave halves it and
    halves its weight. Interpolation is smoothstep-bilinear on a periodic lattice.
    """
    total = np.zeros((res, res))
    weight_sum = 0.0
    for octave in range(octaves):
        cells = max(1, round(1.0 / (period / 2**octave)))
        lattice = rng.random((cells, cells))
        coord = np.arange(res) * cells / res
        i0 = np.floor(coord).astype(int)
        f = coord - i0
        f = f * f * (3 - 2 * f)
        i1 = (i0 + 1) % cells
        rows0, rows1 = lattice[i0], lattice[i1]
        top = rows0[:, i0] * (1 - f)[None, :] + rows0[:, i1] * f[None, :]
        bottom = rows1[:, i0] * (1 - f)[None, :] + rows1[:, i1] * f[None, :]
        layer = top * (1 - f)[:, None] + bottom * f[:, None]
        w = 0.5**octave
        total += w * layer
        weight_sum += w
    return total / weight_sum


def _uv_grid(res: int) -> tuple[np.ndarray, np.ndarray]:
    """(res, res) texel-centre coordinates u (columns) and v (rows) in [0, 1]."""
    c = (np.arange(res) + 0.5) / res
    return np.meshgrid(c, c)


def _blend(base: np.ndarray, other: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(res, res, 3): base where weight = 0, other where weight = 1 (each colour (3,) or
    per texel (res, res, 3))."""
    w = np.clip(weight, 0.0, 1.0)[..., None]
    return base * (1 - w) + other * w


def dead_leaves(tex: DeadLeavesTexture, base: np.ndarray) -> np.ndarray:
    """(res, res, 3) dead-leaves image: discs with radius density ~ r^-3 on
    [min_radius, max_radius] (inverse-CDF draws), painted front to back (a disc only
    fills texels no earlier disc covered) until covered or :data:`MAX_LEAVES` discs."""
    res, rng = tex.resolution, np.random.default_rng(tex.seed)
    lo, hi = sorted((tex.min_radius * res, max(tex.max_radius, tex.min_radius) * res))
    lo = max(lo, 0.5)
    radii = (lo**-2 - rng.random(MAX_LEAVES) * (lo**-2 - hi**-2)) ** -0.5
    centres = rng.uniform(0, res, (MAX_LEAVES, 2))
    colours = base * (1.0 + tex.jitter * (2.0 * rng.random((MAX_LEAVES, 3)) - 1.0))
    img = np.repeat(base[None, None, :], res * res, 0).reshape(res, res, 3).copy()
    free = np.ones((res, res), bool)
    for k, (r, (cx, cy)) in enumerate(zip(radii, centres, strict=True)):
        if k % 256 == 0 and not free.any():
            break
        x0, x1 = max(0, int(cx - r)), min(res, int(cx + r) + 1)
        y0, y1 = max(0, int(cy - r)), min(res, int(cy + r) + 1)
        xs, ys = np.arange(x0, x1) + 0.5 - cx, np.arange(y0, y1) + 0.5 - cy
        window = free[y0:y1, x0:x1]
        hit = (ys[:, None] ** 2 + xs[None, :] ** 2 <= r * r) & window
        img[y0:y1, x0:x1][hit] = colours[k]
        window[hit] = False
    return img


def _rich_pattern(tex, base: np.ndarray) -> np.ndarray | None:
    """Images of the dead-leaves, coloured-noise, Voronoi and warped kinds (else None)."""
    res = tex.resolution
    if isinstance(tex, DeadLeavesTexture):
        return dead_leaves(tex, base)
    if isinstance(tex, ColorNoiseTexture):
        rng = np.random.default_rng(tex.seed)
        n = np.stack([value_noise(res, tex.scale, tex.octaves, rng) for _ in range(3)], -1)
        return base[None, None, :] * (1.0 + tex.amplitude * (2.0 * n - 1.0))
    if not isinstance(tex, VoronoiTexture | WarpedTexture):
        return None
    u, v = _uv_grid(res)
    other = np.asarray(tex.color2, dtype=np.float64)
    if isinstance(tex, VoronoiTexture):
        rng = np.random.default_rng(tex.seed)
        sites = rng.random((max(2, round(1.0 / tex.scale**2)), 2))
        dist, idx = cKDTree(sites).query(np.stack([u.ravel(), v.ravel()], 1), k=2)
        colours = base * (1.0 + tex.jitter * (2.0 * rng.random((len(sites), 3)) - 1.0))
        img = colours[idx[:, 0]].reshape(res, res, 3)
        edge = ((dist[:, 1] - dist[:, 0]) < tex.edge).reshape(res, res, 1)
        return np.where(edge, other[None, None, :], img)
    if isinstance(tex, WarpedTexture):
        rng = np.random.default_rng(tex.seed)
        u = u + tex.warp * (2.0 * value_noise(res, 0.25, 3, rng) - 1.0)
        v = v + tex.warp * (2.0 * value_noise(res, 0.25, 3, rng) - 1.0)
        a = np.radians(tex.angle)
        lines = ((u * np.cos(a) + v * np.sin(a)) / tex.scale) % 1.0 < 0.3
        if tex.pattern == "grid":
            lines |= ((v * np.cos(a) - u * np.sin(a)) / tex.scale) % 1.0 < 0.3
        return _blend(base, other, lines.astype(float))
    return None  # pragma: no cover


def text_image(tex: TextTexture) -> np.ndarray:
    """(res, res) float64 ink coverage in [0, 1] of a text texture: ragged lines of random
    words (1-9 characters, some capitalised or digits) in Pillow's built-in font, columns
    side by side, an empty line now and then between paragraphs."""
    res, rng = tex.resolution, np.random.default_rng(tex.seed)
    px = max(MIN_GLYPH_PX, round(tex.size * res))
    font = ImageFont.load_default(size=px)
    canvas = Image.new("L", (res, res), 0)
    draw = ImageDraw.Draw(canvas)
    step, width = max(1, round(tex.line_spacing * px)), res / tex.columns
    for col in range(tex.columns):
        x0, limit = col * width + px / 2, width - px
        for y in range(-px // 2, res, step):
            if rng.random() < 0.08:
                continue  # paragraph break
            words: list[str] = []
            fill = limit * float(rng.uniform(0.6, 1.0))  # ragged right edge
            while True:
                n = int(rng.integers(1, 10))
                chars = rng.choice(list(DIGITS if rng.random() < 0.1 else LETTERS), n)
                word = "".join(chars)
                word = word.capitalize() if rng.random() < 0.2 else word
                if draw.textlength(" ".join([*words, word]), font=font) > fill:
                    break
                words.append(word)
            draw.text((x0, y), " ".join(words), fill=255, font=font)
    return np.asarray(canvas, dtype=np.float64) / 255.0


def halftone_image(tex: HalftoneTexture) -> np.ndarray:
    """(res, res) float64 ink coverage of a halftone screen: round dots on a square grid
    of period ``scale`` at ``angle``, each of area ``tone`` (value noise stretched to
    [0, 1]) of its cell, edges anti-aliased over one texel."""
    res = tex.resolution
    u, v = _uv_grid(res)
    a = np.radians(tex.angle)
    x = (u * np.cos(a) + v * np.sin(a)) / tex.scale
    y = (v * np.cos(a) - u * np.sin(a)) / tex.scale
    dist = np.hypot(x % 1.0 - 0.5, y % 1.0 - 0.5)  # cell units
    n = value_noise(res, tex.tone_scale, 3, np.random.default_rng(tex.seed))
    tone = np.clip(1.8 * (n - 0.5) + 0.5, 0.0, 1.0)
    texel = 1.0 / (tex.scale * res)  # a texel in cell units
    return np.clip((np.sqrt(tone / np.pi) - dist) / texel + 0.5, 0.0, 1.0)


def mix_image(tex: MixTexture, base: np.ndarray) -> np.ndarray:
    """(res, res, 3) float64 blend of ``tex.a`` over ``base`` and ``tex.b`` over
    ``tex.color2`` by a smoothstep of value noise around ``threshold``."""
    res = tex.resolution
    n = value_noise(res, tex.scale, 3, np.random.default_rng(tex.seed))
    if tex.softness > 0:
        t = np.clip((n - tex.threshold + tex.softness) / (2 * tex.softness), 0.0, 1.0)
        w = t * t * (3 - 2 * t)
    else:
        w = (n >= tex.threshold).astype(float)
    a = pattern_image(tex.a.model_copy(update={"resolution": res}), base)
    b = pattern_image(tex.b.model_copy(update={"resolution": res}),
                      np.asarray(tex.color2, dtype=np.float64))
    return a * (1 - w[..., None]) + b * w[..., None]


def hsv_jitter(img: np.ndarray, jitter: HSVJitter) -> np.ndarray:
    """(res, res, 3) float64: ``img`` (clipped to [0, 1]) with its hue turned by
    ``jitter.hue`` plus a smooth field of up to ``jitter.hue_variation`` degrees, its
    saturation and value scaled (clipped), through scikit-image's HSV conversion."""
    from skimage.color import hsv2rgb, rgb2hsv

    hsv = rgb2hsv(np.clip(img, 0.0, 1.0))
    shift = np.full(img.shape[:2], jitter.hue / 360.0)
    if jitter.hue_variation > 0:
        n = value_noise(img.shape[0], jitter.scale, 2, np.random.default_rng(jitter.seed))
        shift += jitter.hue_variation / 360.0 * (2.0 * n - 1.0)
    hsv[..., 0] = (hsv[..., 0] + shift) % 1.0
    hsv[..., 1] = np.clip(hsv[..., 1] * jitter.saturation, 0.0, 1.0)
    hsv[..., 2] = np.clip(hsv[..., 2] * jitter.value, 0.0, 1.0)
    return hsv2rgb(hsv)


def pattern_image(tex, base: np.ndarray) -> np.ndarray:
    """(res, res, 3) float64 image of a procedural texture spec (any kind but ``image``)
    over base colour ``base`` (3,), its ``hsv`` jitter applied."""
    img = _pattern(tex, base)
    return img if tex.hsv is None else hsv_jitter(img, tex.hsv)


def _pattern(tex, base: np.ndarray) -> np.ndarray:
    """(res, res, 3) float64 image of a procedural texture before its ``hsv`` jitter."""
    res = tex.resolution
    if (rich := _rich_pattern(tex, base)) is not None:
        return rich
    if isinstance(tex, MixTexture):
        return mix_image(tex, base)
    other = np.asarray(getattr(tex, "color2", base), dtype=np.float64)
    if isinstance(tex, TextTexture):
        return _blend(base, other, text_image(tex))
    if isinstance(tex, HalftoneTexture):
        return _blend(base, other, halftone_image(tex))
    if isinstance(tex, NoiseTexture):
        n = value_noise(res, tex.scale, tex.octaves, np.random.default_rng(tex.seed))
        return base[None, None, :] * (1.0 + tex.amplitude * (2.0 * n - 1.0))[..., None]
    u, v = _uv_grid(res)
    if isinstance(tex, CheckerTexture):
        odd = (np.floor(u / tex.scale) + np.floor(v / tex.scale)) % 2 == 1
        return _blend(base, other, odd.astype(float))
    if isinstance(tex, StripesTexture):
        a = np.radians(tex.angle)
        phase = ((u * np.cos(a) + v * np.sin(a)) / tex.scale) % 1.0
        return _blend(base, other, (phase >= tex.duty).astype(float))
    if isinstance(tex, WoodTexture):
        n = value_noise(res, 0.25, 3, np.random.default_rng(tex.seed))
        r = np.hypot(u - 0.5, (v - 0.5) * 0.25) / tex.scale + tex.turbulence * 4 * n
        return _blend(base, other, (0.5 + 0.5 * np.sin(2 * np.pi * r)) ** 3)
    if isinstance(tex, MarbleTexture):
        n = value_noise(res, 0.25, 5, np.random.default_rng(tex.seed))
        veins = np.abs(np.sin((u + v) / tex.scale + tex.turbulence * n))
        return _blend(base, other, (1.0 - veins) ** 4)
    if isinstance(tex, TilesTexture):
        rows = v / (tex.scale / tex.aspect)
        shift = (np.floor(rows) % 2) * tex.offset
        fu, fv = (u / tex.scale + shift) % 1.0, rows % 1.0
        m = tex.mortar / 2
        mortar = (fu < m) | (fu > 1 - m) | (fv < m * tex.aspect) | (fv > 1 - m * tex.aspect)
        cells = base
        if tex.jitter > 0:
            ncols = max(1, round(1.0 / tex.scale))
            nrows = max(1, round(tex.aspect / tex.scale))
            factor = 1.0 + tex.jitter * (2.0 * np.random.default_rng(tex.seed).random(
                (nrows, ncols)) - 1.0)
            col = np.floor(u / tex.scale + shift).astype(int) % ncols
            cells = cells * factor[np.floor(rows).astype(int) % nrows, col][..., None]
        return _blend(cells, other, mortar.astype(float))
    raise TypeError(f"unknown texture {type(tex).__name__}")  # pragma: no cover


def texture_image(material: MaterialSpec, base_dir: Path | None = None,
                  field: str = "material") -> np.ndarray | None:
    """The material's base-colour texture, (res, res, 3) float32 linear, or None if flat.

    ``base_dir`` is where a relative ``image`` path is resolved (the scene file's folder);
    ``field`` names the material in errors (``objects[3].material``): a missing or
    unreadable image raises :class:`SpecError` naming ``<field>.texture.path`` and the file.
    """
    tex = material.texture
    if tex is None:
        return None
    base = np.asarray(material.base_color, dtype=np.float64)
    if isinstance(tex, ImageTexture):
        img = photo_image(tex, base, base_dir, f"{field}.texture")
        img = img if tex.hsv is None else hsv_jitter(img, tex.hsv)
    else:
        img = pattern_image(tex, base)
    return np.clip(img, 0.0, 1.0).astype(np.float32)
