"""Cell patterns: dead leaves (overlapping discs) and Voronoi cells, with the fast
rasterisers that give the same texels as testing every texel against every disc or
asking a tree about every texel (``tests/test_texture_kernels.py``)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from scenes.texture_spec import DeadLeavesTexture, VoronoiTexture
from scenes.textures.planes import planes

#: Side (texels) of the first blocks of :func:`voronoi_cells`, and the margin (UV) by
#: which a block's corners must clear a cell border to fill it unasked.
VORONOI_BLOCK, VORONOI_MARGIN = 32, 1e-9
#: Most discs a dead-leaves texture drops (the rest of the image keeps the base colour).
MAX_LEAVES = 6000
#: :func:`first_disc` takes discs in runs whose bounding boxes hold about this many images.
LEAF_BOXES = 2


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


def voronoi_pattern(tex: VoronoiTexture, base: np.ndarray) -> np.ndarray:
    """(3, res, res) Voronoi cells of about 1 / scale^2 sites, each ``base`` jittered by up
    to ``jitter``, borders ``edge`` wide in ``color2``."""
    rng = np.random.default_rng(tex.seed)
    sites = rng.random((max(2, round(1.0 / tex.scale**2)), 2))
    nearest, border = voronoi_cells(cKDTree(sites), tex.resolution, tex.edge)
    colours = base * (1.0 + tex.jitter * (2.0 * rng.random((len(sites), 3)) - 1.0))
    return np.where(border, planes(np.asarray(tex.color2, dtype=np.float64)),
                    colours.T[:, nearest])
