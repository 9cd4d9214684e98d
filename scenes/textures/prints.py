"""Print-like patterns: text columns and halftone screens, as ink coverage blended from the
base colour to the ink's ``color2``."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from scenes.texture_spec import HalftoneTexture, TextTexture
from scenes.textures.noise import value_noise
from scenes.textures.planes import blend, frac, uv_axes

#: Characters of the text texture's random words (and their share of capitals).
LETTERS, DIGITS = "abcdefghijklmnopqrstuvwxyz", "0123456789"
#: Least glyph height (texels) of the text texture; smaller sizes are drawn at this one.
MIN_GLYPH_PX = 4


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
    u, v = uv_axes(res)
    a = np.radians(tex.angle)
    x = (u * np.cos(a) + v * np.sin(a)) / tex.scale
    y = (v * np.cos(a) - u * np.sin(a)) / tex.scale
    dist = np.hypot(frac(x) - 0.5, frac(y) - 0.5)  # cell units
    n = value_noise(res, tex.tone_scale, 3, np.random.default_rng(tex.seed))
    tone = np.clip(1.8 * (n - 0.5) + 0.5, 0.0, 1.0)
    texel = 1.0 / (tex.scale * res)  # a texel in cell units
    return np.clip((np.sqrt(tone / np.pi) - dist) / texel + 0.5, 0.0, 1.0)


def text_pattern(tex: TextTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) text in ``color2`` ink on ``base``."""
    return blend(base, np.asarray(tex.color2, dtype=np.float64), text_image(tex))


def halftone_pattern(tex: HalftoneTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) halftone dots in ``color2`` ink on ``base``."""
    return blend(base, np.asarray(tex.color2, dtype=np.float64), halftone_image(tex))
