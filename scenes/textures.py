"""Textures as seeded numpy images (UV space), shared by every backend.

A texture is an image over UV in [0, 1]^2 (row 0 at v = 0, as Mitsuba's bitmap reads it).
Values are linear reflectances in [0, 1] (base colour times the pattern), RGB float32.
Procedural kinds are drawn here; ``image`` textures (photographs) in
:mod:`scenes.photos`; every kind may end with a colour-space jitter (``hsv``).

While a texture is drawn its colour images are planar, (3, res, res) float64 (R, G, B
planes: numpy then runs whole planes, not three values at a time); a colour that is the
same everywhere is (3,). :func:`texture_image` returns (res, res, 3).
"""

from __future__ import annotations

from collections.abc import Callable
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
    grain_octaves,
)

#: Second seed word of a texture's grain (its first is the grain's ``seed``), so that
#: grain and a pattern with the same seed draw different lattices.
GRAIN_SALT = 0x6772
#: Texels per block of rows over which value noise sums its octaves (a block's two
#: float64 buffers stay in the CPU cache).
NOISE_BLOCK = 1 << 15
#: Side (texels) of the first blocks of :func:`voronoi_cells`, and the margin (UV) by
#: which a block's corners must clear a cell border to fill it unasked.
VORONOI_BLOCK, VORONOI_MARGIN = 32, 1e-9
#: Most discs a dead-leaves texture drops (the rest of the image keeps the base colour).
MAX_LEAVES = 6000
#: :func:`first_disc` takes discs in runs whose bounding boxes hold about this many images.
LEAF_BOXES = 2
#: Characters of the text texture's random words (and their share of capitals).
LETTERS, DIGITS = "abcdefghijklmnopqrstuvwxyz", "0123456789"
#: Least glyph height (texels) of the text texture; smaller sizes are drawn at this one.
MIN_GLYPH_PX = 4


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


def _frac(x: np.ndarray) -> np.ndarray:
    """``x % 1.0`` (Python's modulo: in [0, 1] for any sign) as ``x - floor(x)``: the same
    float64 values (numpy's remainder adds 1 to the exact ``fmod`` for negative x, here
    the exact difference is rounded once, the same number), many times faster. Of an
    integer-valued k, ``2 * _frac(k / 2)`` is ``k % 2``."""
    out = np.floor(x)
    return np.subtract(x, out, out=out)


def _uv_axes(res: int) -> tuple[np.ndarray, np.ndarray]:
    """Texel-centre coordinates in [0, 1], u (1, res) along the columns and v (res, 1)
    along the rows: they broadcast to the (res, res) grid."""
    c = (np.arange(res) + 0.5) / res
    return c[None, :], c[:, None]


def _uv_grid(res: int) -> tuple[np.ndarray, np.ndarray]:
    """(res, res) texel-centre coordinates u (columns) and v (rows) in [0, 1], as
    C-contiguous arrays."""
    c = (np.arange(res) + 0.5) / res
    return np.meshgrid(c, c)


def _signed(n: np.ndarray, amplitude: float) -> np.ndarray:
    """``amplitude * (2 n - 1)`` of noise ``n`` in [0, 1], computed in n's memory."""
    n *= 2.0
    n -= 1.0
    n *= amplitude
    return n


def _modulation(n: np.ndarray, amplitude: float) -> np.ndarray:
    """``1 + amplitude * (2 n - 1)`` of noise ``n`` in [0, 1], computed in n's memory."""
    n = _signed(n, amplitude)
    n += 1.0
    return n


def _planes(colour: np.ndarray) -> np.ndarray:
    """A colour (3,) as (3, 1, 1), to broadcast over planes; planes (3, res, res) as they are."""
    return colour if colour.ndim == 3 else colour[:, None, None]


def _blend(base: np.ndarray, other: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(3, res, res) ``base * (1 - w) + other * w``, w = ``weight`` (res, res) clipped to
    [0, 1] in place (the weight is used up): base where w = 0, other where it is 1 (each
    a colour (3,) or planes (3, res, res)); channel by channel, in few buffers."""
    w = np.clip(weight, 0.0, 1.0, out=weight)
    rest, part = 1 - w, np.empty_like(w)
    base, other = _planes(base), _planes(other)
    img = np.empty((3, *w.shape))
    for c in range(3):
        np.multiply(base[c], rest, out=img[c])
        img[c] += np.multiply(other[c], w, out=part)
    return img


def _runs(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For runs of ``lengths`` (n,) ints laid end to end: each element's run and its place
    in the run, both (lengths.sum(),) ints."""
    run = np.repeat(np.arange(len(lengths)), lengths)
    return run, np.arange(len(run)) - (np.cumsum(lengths) - lengths)[run]


def _run_end(end: np.ndarray, bound: np.ndarray, step: int,
             inside: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """The last texel x, going from a run's middle by ``step`` (-1 or 1) no further than
    ``bound``, with ``inside(x)`` true, from guesses ``end`` (each (m,) ints) between
    the middle and ``bound``: each guess moves texel by texel to where the test
    changes (``inside`` is true from the middle up to the end and false beyond)."""
    while True:
        back = ~inside(end)
        on = (end != bound) & inside(end + step)
        if not (back.any() or on.any()):
            return end
        end = end + step * (on.astype(int) - back)


def _disc_rows(cx: np.ndarray, cy: np.ndarray, r2: np.ndarray, box: tuple, res: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The texels of discs (centres cx, cy and squared radii r2 in texel units) within
    their bounding boxes ``box`` = (x0, x1, y0, y1), all (n,): for each row of a disc that
    holds one, (disc, index y * res + x of its first texel, texel count), each (m,) ints.

    Texel (x, y) is in a disc when (y + 0.5 - cy)^2 + (x + 0.5 - cx)^2 <= r2 in float64.
    Along a row that sum falls and then rises with x (each rounding is monotone), so the
    row's texels in the disc are one run about x = floor(cx), the texel nearest the
    centre; its ends are guessed with a square root and then set by that very test.
    """
    x0, x1, y0, y1 = box
    disc, dy = _runs(y1 - y0)
    y, mid = y0[disc] + dy, np.floor(cx[disc]).astype(int)
    keep = (y + 0.5 - cy[disc]) ** 2 + (mid + 0.5 - cx[disc]) ** 2 <= r2[disc]
    disc, y, mid = disc[keep], y[keep], mid[keep]
    dy2, ccx, rr = (y + 0.5 - cy[disc]) ** 2, cx[disc], r2[disc]

    def inside(x: np.ndarray) -> np.ndarray:
        return dy2 + (x + 0.5 - ccx) ** 2 <= rr

    half = np.sqrt(np.maximum(rr - dy2, 0.0))
    left, right = x0[disc], x1[disc] - 1
    first = _run_end(np.clip(np.ceil(ccx - 0.5 - half), left, mid).astype(int), left, -1,
                     inside)
    last = _run_end(np.clip(np.floor(ccx - 0.5 + half), mid, right).astype(int), right, 1,
                    inside)
    return disc, y * res + first, last - first + 1


def first_disc(cx: np.ndarray, cy: np.ndarray, radii: np.ndarray, res: int) -> np.ndarray:
    """(res * res,) ints, row-major: for each texel of a (res, res) grid the first of n
    discs (centres cx, cy and radii, each (n,), texel units) that holds it, n where none.

    Texel (x, y) is in disc k when (y + 0.5 - cy)^2 + (x + 0.5 - cx)^2 <= r^2 in float64,
    tested within the disc's bounding box (x from max(0, int(cx - r)) up to
    min(res, int(cx + r) + 1), y alike). Discs are taken in runs whose boxes hold about
    :data:`LEAF_BOXES` res^2 texels, each run drawn on the texels that no earlier run
    covered (:func:`_disc_rows`); once all are covered the rest is skipped.
    """
    x0, x1 = np.maximum(0, np.trunc(cx - radii).astype(int)), np.minimum(
        res, np.trunc(cx + radii).astype(int) + 1)
    y0, y1 = np.maximum(0, np.trunc(cy - radii).astype(int)), np.minimum(
        res, np.trunc(cy + radii).astype(int) + 1)
    discs = (cx, cy, radii**2, x0, x1, y0, y1)
    area = np.cumsum((x1 - x0) * (y1 - y0))  # bounding-box texels of discs 0..k
    n = len(cx)
    front = np.full(res * res, n)
    bare = np.ones(res * res, bool)
    before = np.zeros(res * res + 1, int)  # bare texels before each texel
    start = 0
    while start < n and bare.any():
        stop = max(start + 1, int(np.searchsorted(area, area[start] + LEAF_BOXES * res * res)))
        cut = [a[start:stop] for a in discs]
        disc, first, count = _disc_rows(*cut[:3], tuple(cut[3:]), res)
        np.cumsum(bare, out=before[1:])
        run, place = _runs(before[first + count] - before[first])
        texel = np.flatnonzero(bare)[before[first][run] + place]
        np.minimum.at(front, texel, disc[run] + start)
        bare[texel] = False
        start = stop
    return front


def dead_leaves(tex: DeadLeavesTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) dead-leaves image: discs with radius density ~ r^-3 on
    [min_radius, max_radius] (inverse-CDF draws), painted front to back (a texel takes
    the colour of the first disc that covers it, :func:`first_disc`) until covered or
    :data:`MAX_LEAVES` discs."""
    res, rng = tex.resolution, np.random.default_rng(tex.seed)
    lo, hi = sorted((tex.min_radius * res, max(tex.max_radius, tex.min_radius) * res))
    lo = max(lo, 0.5)
    radii = (lo**-2 - rng.random(MAX_LEAVES) * (lo**-2 - hi**-2)) ** -0.5
    centres = rng.uniform(0, res, (MAX_LEAVES, 2))
    colours = base * (1.0 + tex.jitter * (2.0 * rng.random((MAX_LEAVES, 3)) - 1.0))
    front = first_disc(centres[:, 0], centres[:, 1], radii, res)
    img = np.repeat(base[:, None], res * res, 1)
    covered = front < MAX_LEAVES
    img[:, covered] = colours[front[covered]].T
    return img.reshape(3, res, res)


def voronoi_cells(tree: cKDTree, res: int, edge: float) -> tuple[np.ndarray, np.ndarray]:
    """The nearest site of each texel centre ((x + 0.5) / res, (y + 0.5) / res) of the
    (res, res) grid and whether it lies on a cell border (the second-nearest site less
    than ``edge`` farther), each (res, res): what ``tree.query(centres, k=2)`` gives,
    with the tree asked about block corners and the texels near borders only.

    Within a Voronoi cell, the points where every other site is at least e farther form
    a convex set (the intersection of hyperbola interiors). So a block of texels whose
    four corner texels share their nearest site, each clearing the border by
    ``edge +`` :data:`VORONOI_MARGIN` (more than the tree's rounding), lies wholly in that
    cell and off its borders. Blocks start :data:`VORONOI_BLOCK` texels wide; the others
    are split in four down to single texels, which keep the tree's own answer.
    """
    c = (np.arange(res) + 0.5) / res
    nearest, gap = np.zeros(res * res, int), np.zeros(res * res)
    asked, site = np.zeros(res * res, bool), np.full(res * res, -1)
    x0, y0 = (a.ravel() for a in np.meshgrid(*[np.arange(0, res, VORONOI_BLOCK)] * 2))
    size = VORONOI_BLOCK
    while len(x0):
        x1, y1 = np.minimum(x0 + size, res) - 1, np.minimum(y0 + size, res) - 1
        corners = np.stack([y0 * res + x0, y0 * res + x1, y1 * res + x0, y1 * res + x1])
        new = np.unique(corners[~asked[corners]])
        dist, idx = tree.query(np.stack([c[new % res], c[new // res]], 1), k=2)
        nearest[new], gap[new], asked[new] = idx[:, 0], dist[:, 1] - dist[:, 0], True
        inside = ((nearest[corners] == nearest[corners[0]]).all(0)
                  & (gap[corners] >= edge + VORONOI_MARGIN).all(0))
        span = np.arange(size)
        xs = np.minimum(x0[inside, None] + span, x1[inside, None])  # repeats at the grid edge
        ys = np.minimum(y0[inside, None] + span, y1[inside, None])
        site[ys[:, :, None] * res + xs[:, None, :]] = nearest[corners[0, inside], None, None]
        size //= 2
        x0, y0 = x0[~inside], y0[~inside]
        x0, y0 = np.concatenate([x0, x0 + size, x0, x0 + size]), np.concatenate(
            [y0, y0, y0 + size, y0 + size])
        keep = (x0 < res) & (y0 < res) & (size > 0)
        x0, y0 = x0[keep], y0[keep]
    single = site < 0  # texels the tree was asked about, in no filled block
    site[single] = nearest[single]
    return site.reshape(res, res), (single & (gap < edge)).reshape(res, res)


def _rich_pattern(tex, base: np.ndarray) -> np.ndarray | None:
    """Images of the dead-leaves, coloured-noise, Voronoi and warped kinds (else None)."""
    res = tex.resolution
    if isinstance(tex, DeadLeavesTexture):
        return dead_leaves(tex, base)
    if isinstance(tex, ColorNoiseTexture):
        rng = np.random.default_rng(tex.seed)
        n = np.stack([value_noise(res, tex.scale, tex.octaves, rng) for _ in range(3)])
        return _planes(base) * _modulation(n, tex.amplitude)
    if not isinstance(tex, VoronoiTexture | WarpedTexture):
        return None
    other = np.asarray(tex.color2, dtype=np.float64)
    if isinstance(tex, VoronoiTexture):
        rng = np.random.default_rng(tex.seed)
        sites = rng.random((max(2, round(1.0 / tex.scale**2)), 2))
        nearest, border = voronoi_cells(cKDTree(sites), res, tex.edge)
        colours = base * (1.0 + tex.jitter * (2.0 * rng.random((len(sites), 3)) - 1.0))
        return np.where(border, _planes(other), colours.T[:, nearest])
    if isinstance(tex, WarpedTexture):
        rng = np.random.default_rng(tex.seed)
        u, v = _uv_axes(res)
        u = _signed(value_noise(res, 0.25, 3, rng), tex.warp) + u
        v = _signed(value_noise(res, 0.25, 3, rng), tex.warp) + v
        a = np.radians(tex.angle)
        lines = _frac((u * np.cos(a) + v * np.sin(a)) / tex.scale) < 0.3
        if tex.pattern == "grid":
            lines |= _frac((v * np.cos(a) - u * np.sin(a)) / tex.scale) < 0.3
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
    u, v = _uv_axes(res)
    a = np.radians(tex.angle)
    x = (u * np.cos(a) + v * np.sin(a)) / tex.scale
    y = (v * np.cos(a) - u * np.sin(a)) / tex.scale
    dist = np.hypot(_frac(x) - 0.5, _frac(y) - 0.5)  # cell units
    n = value_noise(res, tex.tone_scale, 3, np.random.default_rng(tex.seed))
    tone = np.clip(1.8 * (n - 0.5) + 0.5, 0.0, 1.0)
    texel = 1.0 / (tex.scale * res)  # a texel in cell units
    return np.clip((np.sqrt(tone / np.pi) - dist) / texel + 0.5, 0.0, 1.0)


def mix_image(tex: MixTexture, base: np.ndarray) -> np.ndarray:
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
    h = _frac(h)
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
        shift += _signed(n, jitter.hue_variation / 360.0)
    shift += h  # h + shift
    return hsv_to_rgb(_frac(shift), np.clip(s * jitter.saturation, 0.0, 1.0),
                      np.clip(v * jitter.value, 0.0, 1.0))


def finished(img: np.ndarray, tex) -> np.ndarray:
    """(3, res, res) image ``img`` of texture ``tex`` with its ``hsv`` jitter, then its
    ``grain`` (:class:`scenes.spec.Grain`), applied."""
    img = img if tex.hsv is None else hsv_jitter(img, tex.hsv)
    if tex.grain is None:
        return img
    g = tex.grain
    n = value_noise(img.shape[-1], g.period, grain_octaves(g, img.shape[-1]),
                    np.random.default_rng([g.seed, GRAIN_SALT]), g.persistence)
    return img * _modulation(n, g.amplitude)


def pattern_image(tex, base: np.ndarray) -> np.ndarray:
    """(3, res, res) float64 image of a procedural texture spec (any kind but ``image``)
    over base colour ``base`` (3,), its ``hsv`` jitter and ``grain`` applied."""
    return finished(_pattern(tex, base), tex)


def _pattern(tex, base: np.ndarray) -> np.ndarray:
    """(3, res, res) float64 image of a procedural texture before its ``hsv`` jitter."""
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
        return _planes(base) * _modulation(n, tex.amplitude)
    u, v = _uv_axes(res)
    if isinstance(tex, CheckerTexture):
        odd = _frac((np.floor(u / tex.scale) + np.floor(v / tex.scale)) / 2) == 0.5
        return _blend(base, other, odd.astype(float))
    if isinstance(tex, StripesTexture):
        a = np.radians(tex.angle)
        phase = _frac((u * np.cos(a) + v * np.sin(a)) / tex.scale)
        return _blend(base, other, (phase >= tex.duty).astype(float))
    if isinstance(tex, WoodTexture):
        n = value_noise(res, 0.25, 3, np.random.default_rng(tex.seed))
        gu, gv = _uv_grid(res)  # np.hypot on whole (res, res) arrays, not broadcasts
        r = np.hypot(gu - 0.5, (gv - 0.5) * 0.25) / tex.scale + tex.turbulence * 4 * n
        return _blend(base, other, (0.5 + 0.5 * np.sin(2 * np.pi * r)) ** 3)
    if isinstance(tex, MarbleTexture):
        n = value_noise(res, 0.25, 5, np.random.default_rng(tex.seed))
        veins = np.abs(np.sin((u + v) / tex.scale + tex.turbulence * n))
        return _blend(base, other, (1.0 - veins) ** 4)
    if isinstance(tex, TilesTexture):
        rows = v / (tex.scale / tex.aspect)
        shift = 2 * _frac(np.floor(rows) / 2) * tex.offset
        fu, fv = _frac(u / tex.scale + shift), _frac(rows)
        m = tex.mortar / 2
        mortar = (fu < m) | (fu > 1 - m) | (fv < m * tex.aspect) | (fv > 1 - m * tex.aspect)
        cells = base
        if tex.jitter > 0:
            ncols = max(1, round(1.0 / tex.scale))
            nrows = max(1, round(tex.aspect / tex.scale))
            factor = 1.0 + tex.jitter * (2.0 * np.random.default_rng(tex.seed).random(
                (nrows, ncols)) - 1.0)
            col = np.floor(u / tex.scale + shift).astype(int) % ncols
            cells = _planes(base) * factor[np.floor(rows).astype(int) % nrows, col]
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
        img = finished(photo_image(tex, base, base_dir, f"{field}.texture"), tex)
    else:
        img = pattern_image(tex, base)
    out = np.empty((*img.shape[1:], 3), np.float32)
    for c in range(3):  # clipped in float64, then rounded to float32
        np.clip(img[c], 0.0, 1.0, out=out[..., c])
    return out
