"""The EDGE mask: pixels whose sub-pixel rays see disparities spread by more than
:data:`EDGE_SPREAD_PX`.

The definition (:func:`exhaustive_edge_mask`, kept as the reference): each pixel casts
:data:`EDGE_SUBSAMPLES` x :data:`EDGE_SUBSAMPLES` rays through the points
(u + (k + 0.5) / n, v + (l + 0.5) / n); a no-hit sub-ray counts as disparity 0; the pixel
is EDGE where max - min of the n^2 disparities exceeds :data:`EDGE_SPREAD_PX`.

What the pipeline runs (:func:`edge_mask`) casts those rays only for *candidate* pixels
and is bit-identical to the reference wherever every non-candidate pixel has a spread
of at most :data:`EDGE_SPREAD_PX` (a test compares the two on the families and the
stress suites). A pixel is a candidate where, among its 3 x 3 neighbourhood of
pixel-centre rays (those of the view, and a ring cast just outside the image),

* another instance shows at a disparity more than 0.25 px away (a silhouette, the
  sky's border), or
* the disparity is steep (:func:`_steep`): over a planar surface disparity is affine in
  (u, v), so the differences to the neighbours bound the spread of the sub-rays (which
  span 0.75 px along each axis); or

where it lies in the projected bounds (plus :data:`BOUNDS_MARGIN_PX`) of

* a triangle of a ``thin``-tagged mesh, or a piece of a ``thin`` primitive cut along
  its longer axes: wires thinner than a pixel that no pixel-centre ray hits, or
* an object (or area light) whose whole projection is narrower than :data:`SMALL_PX`,

both clipped to the part in front of the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.rig import StereoRig
from render.sample_assets import SampleAssets
from render.truth.caster import RayCaster
from scenes.spec import AreaLight, SceneSpec

#: Disparity spread (pixels) among a pixel's sub-pixel rays that marks it EDGE.
EDGE_SPREAD_PX = 1.0
#: Sub-pixel rays per axis for the EDGE test.
EDGE_SUBSAMPLES = 4
#: Sum of the largest horizontal and vertical pixel-centre disparity differences (pixels
#: per pixel) above which a pixel is a candidate (:func:`_steep`).
STEEP_SUM = 1.0
#: Disparity difference (pixels) to a neighbour of another instance that makes a pixel a
#: candidate (:func:`_silhouettes`).
SILHOUETTE_JUMP_PX = 0.25
#: Pixels whose sub-pixel rays are cast in one batch (bounds memory at ~1M rays).
BATCH_PIXELS = (1 << 20) // EDGE_SUBSAMPLES**2
#: Objects whose projected bounds are narrower than this (pixels) are candidates whole.
SMALL_PX = 4.0
#: Pixels added around every projected bound.
BOUNDS_MARGIN_PX = 1
#: Most pieces a ``thin`` primitive is cut into along one of its axes.
MAX_PIECES = 64
#: Depth (metres) at which geometry is clipped before projecting (the sensors' near clip).
NEAR_Z = 1e-3

#: Local bounding box (lower, upper corner) of each primitive (scenes/spec.py).
_UNIT_BOUNDS = {"rectangle": ((-1, -1, 0), (1, 1, 0)), "cube": ((-1, -1, -1), (1, 1, 1)),
                "sphere": ((-1, -1, -1), (1, 1, 1)), "cylinder": ((-1, -1, 0), (1, 1, 1)),
                "disk": ((-1, -1, 0), (1, 1, 0))}


def subpixel_offsets() -> np.ndarray:
    """(n^2, 2) sub-pixel offsets (du, dv) in pixels, du fastest."""
    c = (np.arange(EDGE_SUBSAMPLES) + 0.5) / EDGE_SUBSAMPLES
    dv, du = np.meshgrid(c, c, indexing="ij")
    return np.stack([du.ravel(), dv.ravel()], axis=1)


def _rays(rig: StereoRig, view: int, u: np.ndarray, v: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays of view ``view`` through the continuous pixel points (u, v), each (N,):
    origin (3,), unit world directions (N, 3), and the ray length per metre of camera-z
    depth (N,). Set up element by element from one inverse of K (no matrix product
    whose rounding could depend on N): a ray is the same bits in any batch."""
    ik = np.linalg.inv(rig.K(view))
    cam = np.stack([ik[r, 0] * u + ik[r, 1] * v + ik[r, 2] for r in range(3)], axis=1)
    norm = np.sqrt(cam[:, 0] ** 2 + cam[:, 1] ** 2 + cam[:, 2] ** 2)
    c2w = rig.camera_to_world(view)
    rot, unit = c2w[:3, :3], cam / norm[:, None]
    dirs = np.stack([rot[r, 0] * unit[:, 0] + rot[r, 1] * unit[:, 1] + rot[r, 2] * unit[:, 2]
                     for r in range(3)], axis=1)
    return c2w[:3, 3], dirs, norm


def subpixel_spread(caster: RayCaster, rig: StereoRig, view: int, pixels: np.ndarray
                    ) -> np.ndarray:
    """(N,) max - min disparity (pixels) of the n^2 sub-pixel rays of each of ``pixels``
    (N,) row-major pixel indices (the same bits whichever other pixels come with it)."""
    offsets = subpixel_offsets()
    v, u = np.divmod(pixels.astype(np.int64), rig.width)
    origin, dirs, norm = _rays(rig, view, (u[:, None] + offsets[None, :, 0]).ravel(),
                               (v[:, None] + offsets[None, :, 1]).ravel())
    d = rig.disparity_from_depth(caster.distances(origin, dirs) / norm)
    d = d.reshape(len(pixels), -1)
    return d.max(axis=1) - d.min(axis=1)


def _padded_centres(caster: RayCaster, rig: StereoRig, view: int, disparity: np.ndarray,
                    instance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H + 2, W + 2) disparity and instance of the pixel centres, with the ring of
    centres just outside the image cast too (an edge may lie between the first row and
    the one above it)."""
    h, w = rig.height, rig.width
    pd = np.zeros((h + 2, w + 2))
    pi = np.zeros((h + 2, w + 2), dtype=np.int64)
    pd[1:-1, 1:-1] = disparity.reshape(h, w)
    pi[1:-1, 1:-1] = instance.reshape(h, w)
    ring = np.ones((h + 2, w + 2), dtype=bool)
    ring[1:-1, 1:-1] = False
    rv, ru = np.nonzero(ring)
    origin, dirs, norm = _rays(rig, view, ru - 1 + 0.5, rv - 1 + 0.5)
    hits = caster.cast(origin, dirs)
    pd[ring] = rig.disparity_from_depth(hits.t / norm)
    pi[ring] = np.where(np.isfinite(hits.t), hits.index + 1, 0)
    return pd, pi


def exhaustive_edge_mask(caster: RayCaster, rig: StereoRig, view: int) -> np.ndarray:
    """(H*W,) bool EDGE by definition: the sub-pixel rays of every pixel (the reference)."""
    n = rig.width * rig.height
    out = np.zeros(n, dtype=bool)
    for start in range(0, n, BATCH_PIXELS):
        px = np.arange(start, min(n, start + BATCH_PIXELS))
        out[px] = subpixel_spread(caster, rig, view, px) > EDGE_SPREAD_PX
    return out


@dataclass(frozen=True)
class RiskyGeometry:
    """World-space pieces that may hide between pixel centres.

    Attributes:
        thin: (T, 8, 3) float64 corner points of T pieces: a triangle of a thin mesh (its
            first corner repeated to fill 8) or a box of a thin primitive.
        small: (S, 8, 3) float64 bounding-box corners of every object and area light
            (tested for a projection narrower than :data:`SMALL_PX` per view).
    """

    thin: np.ndarray
    small: np.ndarray

    @classmethod
    def from_spec(cls, spec: SceneSpec, assets: SampleAssets) -> RiskyGeometry:
        thin, boxes = [], []
        for i, obj in enumerate(spec.objects):
            if "particle" in obj.tags:
                continue  # not in the ground truth's geometry
            m = np.asarray(obj.to_world, dtype=np.float64)
            if obj.shape.type == "mesh":
                tri = assets.mesh(obj, f"objects[{i}]")
                world = tri.transformed(m)
                lo, hi = world.min(axis=0), world.max(axis=0)
                boxes.append(_box_corners(lo, hi, np.eye(4)))
                if "thin" in obj.tags:  # triangles, as 8 corners (the first repeated)
                    tris = world[tri.faces]
                    thin.append(np.concatenate([tris, np.repeat(tris[:, :1], 5, 1)], 1))
            else:
                lo, hi = (np.asarray(b, float) for b in _UNIT_BOUNDS[obj.shape.type])
                boxes.append(_box_corners(lo, hi, m))
                if "thin" in obj.tags:
                    thin.append(_pieces(lo, hi, m))
        for light in spec.lights:
            if isinstance(light, AreaLight):
                boxes.append(_box_corners(np.array([-1.0, -1, 0]), np.array([1.0, 1, 0]),
                                          np.asarray(light.to_world, float)))
        return cls(np.concatenate(thin) if thin else np.zeros((0, 8, 3)),
                   np.stack(boxes) if boxes else np.zeros((0, 8, 3)))


def _box_corners(lo: np.ndarray, hi: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(8, 3) world corners of the local box [lo, hi] under the 4x4 affine ``m``."""
    idx = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)])
    local = np.where(idx == 1, hi, lo)
    return local @ m[:3, :3].T + m[:3, 3]


def _pieces(lo: np.ndarray, hi: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(P, 8, 3) corners of the local box [lo, hi] cut into pieces along the axes that are
    longer in the world than its shortest non-zero one (at most :data:`MAX_PIECES` each)."""
    lengths = np.linalg.norm(m[:3, :3], axis=0) * (hi - lo)
    shortest = lengths[lengths > 0].min() if (lengths > 0).any() else 1.0
    counts = np.clip(np.ceil(lengths / shortest), 1, MAX_PIECES).astype(int)
    edges = [np.linspace(lo[a], hi[a], counts[a] + 1) for a in range(3)]
    out = []
    for i in range(counts[0]):
        for j in range(counts[1]):
            for k in range(counts[2]):
                a = np.array([edges[0][i], edges[1][j], edges[2][k]])
                b = np.array([edges[0][i + 1], edges[1][j + 1], edges[2][k + 1]])
                out.append(_box_corners(a, b, m))
    return np.stack(out)


def _projected_bounds(rig: StereoRig, view: int, pieces: np.ndarray) -> np.ndarray:
    """(P, 4) float (u_min, u_max, v_min, v_max) of each piece's convex hull clipped to
    z >= :data:`NEAR_Z` in camera ``view`` (NaN rows where it lies wholly behind).

    Clipping: the hull's part in front is the hull of its corners in front and of the
    points where the segments between a front and a back corner cross z = NEAR_Z.
    """
    c2w = rig.camera_to_world(view)
    cam = (pieces - c2w[:3, 3]) @ c2w[:3, :3]  # (P, K, 3) camera frame
    z = cam[..., 2]
    front = z >= NEAR_Z
    a, b = np.triu_indices(pieces.shape[1], 1)
    za, zb = z[:, a], z[:, b]
    cross = (za >= NEAR_Z) != (zb >= NEAR_Z)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(cross, (NEAR_Z - za) / (zb - za), 0.0)
    pts = np.concatenate([cam, cam[:, a] + s[..., None] * (cam[:, b] - cam[:, a])], axis=1)
    keep = np.concatenate([front, cross], axis=1)
    k = rig.K(view)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k[0, 0] * pts[..., 0] / pts[..., 2] + k[0, 2]
        v = k[1, 1] * pts[..., 1] / pts[..., 2] + k[1, 2]
    out = np.full((len(pieces), 4), np.nan)
    any_front = keep.any(axis=1)
    if any_front.any():
        uk = np.where(keep, u, np.nan)[any_front]
        vk = np.where(keep, v, np.nan)[any_front]
        out[any_front] = np.stack([np.nanmin(uk, 1), np.nanmax(uk, 1),
                                   np.nanmin(vk, 1), np.nanmax(vk, 1)], axis=1)
    return out


def _mark_bounds(rig: StereoRig, bounds: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels [u, u + 1) x [v, v + 1) that meet any of ``bounds`` (P, 4),
    grown by :data:`BOUNDS_MARGIN_PX` (one summed-area pass over all of them)."""
    h, w = rig.height, rig.width
    bounds = bounds[~np.isnan(bounds).any(axis=1)]
    m = BOUNDS_MARGIN_PX
    x0 = np.floor(bounds[:, 0]) - m
    x1 = np.floor(bounds[:, 1]) + m
    y0 = np.floor(bounds[:, 2]) - m
    y1 = np.floor(bounds[:, 3]) + m
    inside = (x1 >= 0) & (x0 < w) & (y1 >= 0) & (y0 < h)
    x0, x1 = (np.clip(a[inside], 0, w - 1).astype(np.int64) for a in (x0, x1))
    y0, y1 = (np.clip(a[inside], 0, h - 1).astype(np.int64) for a in (y0, y1))
    acc = np.zeros((h + 1, w + 1), dtype=np.int64)
    np.add.at(acc, (y0, x0), 1)
    np.add.at(acc, (y0, x1 + 1), -1)
    np.add.at(acc, (y1 + 1, x0), -1)
    np.add.at(acc, (y1 + 1, x1 + 1), 1)
    return acc.cumsum(0).cumsum(1)[:h, :w] > 0


#: The 4 neighbour offsets (dy, dx) that, each taken from both of its ends, are the 8.
_HALF_NEIGHBOURHOOD = ((0, 1), (1, 0), (1, 1), (1, -1))


def _ends(shape: tuple[int, int], dy: int, dx: int) -> tuple[tuple, tuple]:
    """Index slices of the first and second ends of the neighbour pairs (y, x),
    (y + dy, x + dx) that fit in a grid of ``shape``."""
    h, w = shape
    return ((slice(0, h - dy), slice(max(0, -dx), w - max(0, dx))),
            (slice(dy, h), slice(max(0, dx), w + min(0, dx))))


def _pairs(padded: np.ndarray, dy: int, dx: int) -> tuple[np.ndarray, np.ndarray]:
    """The values at both ends of every (dy, dx) neighbour pair of ``padded``."""
    first, second = _ends(padded.shape, dy, dx)
    return padded[first], padded[second]


def _flag_pairs(shape: tuple[int, int], pairs) -> np.ndarray:
    """(H, W) bool: pixels at either end of a flagged neighbour pair; ``pairs`` yields
    ((dy, dx), flags over the pairs of that offset) for the offsets of
    :data:`_HALF_NEIGHBOURHOOD`."""
    out = np.zeros((shape[0] + 2, shape[1] + 2), dtype=bool)
    for (dy, dx), flags in pairs:
        first, second = _ends(out.shape, dy, dx)
        out[first] |= flags
        out[second] |= flags
    return out[1:-1, 1:-1]


def _silhouettes(instance: np.ndarray, disparity: np.ndarray) -> np.ndarray:
    """(H, W) bool: some 8-neighbour shows another instance at a disparity more than
    :data:`SILHOUETTE_JUMP_PX` away (two surfaces that meet, e.g. a kerb and the road,
    are left to :func:`_steep`). Inputs (H + 2, W + 2), the image with a ring around."""
    def flags():
        for dy, dx in _HALF_NEIGHBOURHOOD:
            ia, ib = _pairs(instance, dy, dx)
            da, db = _pairs(disparity, dy, dx)
            yield (dy, dx), (ia != ib) & (np.abs(da - db) > SILHOUETTE_JUMP_PX)
    return _flag_pairs((instance.shape[0] - 2, instance.shape[1] - 2), flags())


def _steep(padded: np.ndarray) -> np.ndarray:
    """(H, W) bool: disparity steep enough that the sub-pixel rays might spread by more
    than EDGE_SPREAD_PX. With g_u, g_v the largest one-sided differences to the
    horizontal and vertical neighbours (pixels per pixel), a planar surface spreads
    0.75 (|g_u| + |g_v|) over the sub-rays; pixels with |g_u| + |g_v| above
    :data:`STEEP_SUM` (0.75 x that = 0.75 px, a quarter pixel below the threshold for
    curvature), or with a diagonal neighbour that far (a plane's diagonal difference is
    g_u + g_v: a corner of a jump between diagonal neighbours only), are candidates.
    ``padded`` (H + 2, W + 2) is the image with a ring around (float32 suffices: a
    candidate test, with margins far above its rounding)."""
    d = padded.astype(np.float32)
    across = np.abs(np.diff(d, axis=1))  # (H + 2, W + 1): |d(x + 1) - d(x)|
    down = np.abs(np.diff(d, axis=0))  # (H + 1, W + 2)
    gu = np.maximum(across[1:-1, 1:], across[1:-1, :-1])
    gv = np.maximum(down[1:, 1:-1], down[:-1, 1:-1])
    out = gu + gv > STEEP_SUM

    def diagonals():
        for dy, dx in _HALF_NEIGHBOURHOOD[2:]:
            a, b = _pairs(d, dy, dx)
            yield (dy, dx), np.abs(a - b) > STEEP_SUM
    return out | _flag_pairs(out.shape, diagonals())


def edge_candidates(caster: RayCaster, rig: StereoRig, view: int, disparity: np.ndarray,
                    instance: np.ndarray, risky: RiskyGeometry) -> np.ndarray:
    """(H*W,) bool candidate pixels of :func:`edge_mask` (see the module docstring), from
    the view's pixel-centre ``disparity`` (H*W,) float64 and ``instance`` (H*W,)."""
    pd, pi = _padded_centres(caster, rig, view, disparity, instance)
    cand = _silhouettes(pi, pd) | _steep(pd)
    if len(risky.thin):
        cand |= _mark_bounds(rig, _projected_bounds(rig, view, risky.thin))
    if len(risky.small):
        b = _projected_bounds(rig, view, risky.small)
        narrow = np.minimum(b[:, 1] - b[:, 0], b[:, 3] - b[:, 2]) < SMALL_PX
        cand |= _mark_bounds(rig, b[narrow])
    return cand.ravel()


def edge_mask(caster: RayCaster, rig: StereoRig, view: int, disparity: np.ndarray,
              instance: np.ndarray, risky: RiskyGeometry) -> np.ndarray:
    """(H*W,) bool EDGE, sub-pixel rays cast for the candidates only
    (:func:`edge_candidates`); the reference is :func:`exhaustive_edge_mask`."""
    out = np.zeros(rig.width * rig.height, dtype=bool)
    px = np.nonzero(edge_candidates(caster, rig, view, disparity, instance, risky))[0]
    for start in range(0, len(px), BATCH_PIXELS):
        part = px[start:start + BATCH_PIXELS]
        out[part] = subpixel_spread(caster, rig, view, part) > EDGE_SPREAD_PX
    return out
