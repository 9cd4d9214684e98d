"""The EDGE mask: pixels whose sub-pixel rays see disparities spread by more than
:data:`EDGE_SPREAD_PX`.

The definition (:func:`exhaustive_edge_mask`, kept as the reference): each pixel casts
:data:`EDGE_SUBSAMPLES` x :data:`EDGE_SUBSAMPLES` rays through the points
(u + (k + 0.5) / n, v + (l + 0.5) / n); a no-hit sub-ray counts as disparity 0; the pixel
is EDGE where max - min of the n^2 disparities exceeds :data:`EDGE_SPREAD_PX`. A sub-ray
that reaches the inside of a closed surface through the crack between two of its
triangles (float32 tracing) is cast again a hair away (:func:`subpixel_spread`).

What the pipeline runs (:func:`edge_mask`) casts those rays only for *candidate* pixels
(:func:`edge_candidates`), which provably include every EDGE pixel (docs/decisions.md,
"EDGE: a conservative adaptive test"; a test compares the two on adversarial scenes,
the families and the stress suites). A pixel is a candidate where

* its 3 x 3 neighbourhood of pixel-centre rays (those of the view, and a ring cast just
  outside the image) sees more than one instance (or the sky), whatever the
  disparities (:func:`_instance_changes`), or
* the disparities of that neighbourhood bound the sub-ray spread of a smooth surface
  above :data:`STEEP_PX` (:func:`_steep`), or
* it lies within 2 px of the visible image outline of any surface
  (:mod:`render.truth.outlines`: boundary and contour edges of meshes, tessellated
  primitives and area lights, sharp creases, thin steep faces), so that no tag is
  needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.rig import StereoRig
from render.sample_assets import SampleAssets
from render.truth.caster import RayCaster
from render.truth.outlines import (
    MeshEdges,
    Primitive,
    mesh_edges,
    outline_pixels,
    outline_segments,
)
from scenes.spec import AreaLight, SceneSpec

#: Disparity spread (pixels) among a pixel's sub-pixel rays that marks it EDGE.
EDGE_SPREAD_PX = 1.0
#: Sub-pixel rays per axis for the EDGE test.
EDGE_SUBSAMPLES = 4
#: Bound (pixels) on the sub-ray spread of a smooth surface above which a pixel is a
#: candidate (:func:`_steep`): a quarter pixel below EDGE_SPREAD_PX, for mild creases
#: and third-order terms (docs/decisions.md).
STEEP_PX = 0.75
#: Factor on the span of the residual of the affine fit over the 3 x 3 centres in the
#: bound of :func:`_steep` (a quadratic surface needs 0.70; docs/decisions.md).
RESIDUAL_FACTOR = 1.5
#: Pixels whose sub-pixel rays are cast in one batch (bounds memory at ~1M rays).
BATCH_PIXELS = (1 << 20) // EDGE_SUBSAMPLES**2
#: Offsets (pixels, along u and v) of the sub-ray cast again where one went through a
#: crack of a closed surface (:func:`subpixel_spread`), tried in turn.
CRACK_NUDGES_PX = ((1e-3, 0.0), (0.0, 1e-3), (-1e-3, -1e-3))
#: A sub-ray that sees this much less disparity (pixels) than all its neighbours in the
#: pixel is suspected of a crack (:func:`subpixel_spread`).
CRACK_GAP_PX = EDGE_SPREAD_PX / 2
#: Mitsuba primitives that bound a volume, their normals outward under a to_world of
#: positive determinant (inward under a mirroring one).
CLOSED_PRIMITIVES = ("sphere", "cube")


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


def _depths(caster: RayCaster, rig: StereoRig, view: int, u: np.ndarray, v: np.ndarray,
            closed: np.ndarray | None) -> np.ndarray:
    """(N,) camera-z depth seen through the points (u, v) (+inf: no hit). With
    ``closed`` ((S + 1,) int8 per surface index + 1: +1 / -1 a closed surface with
    outward / inward normals, 0 open), a ray whose first hit is a closed surface's back
    face entered it through a crack between two triangles (the camera is outside; a
    surface around the camera is open by :meth:`RiskyGeometry.from_spec`): it is cast
    again through the point moved by each of :data:`CRACK_NUDGES_PX` in turn until
    one lands on a front face (the last try stands)."""
    origin, dirs, norm = _rays(rig, view, u, v)
    if closed is None or not closed.any():
        return caster.distances(origin, dirs) / norm
    hits = caster.cast(origin, dirs)
    z = hits.t / norm

    def cracked(h, d) -> np.ndarray:
        side = closed[h.index + 1] * np.einsum("ij,ij->i", h.normal, d)
        return np.isfinite(h.t) & (side > 0)

    todo = np.nonzero(cracked(hits, dirs))[0]
    for du, dv in CRACK_NUDGES_PX:
        if not len(todo):
            break
        o2, d2, n2 = _rays(rig, view, u[todo] + du, v[todo] + dv)
        again = caster.cast(o2, d2)
        z[todo] = again.t / n2
        todo = todo[cracked(again, d2)]
    return z


def subpixel_spread(caster: RayCaster, rig: StereoRig, view: int, pixels: np.ndarray,
                    closed: np.ndarray | None = None) -> np.ndarray:
    """(N,) max - min disparity (pixels) of the n^2 sub-pixel rays of each of ``pixels``
    (N,) row-major pixel indices (the same bits whichever other pixels come with it);
    ``closed``: see :func:`_depths`. Cracks of open meshes too: a sub-ray that sees
    more than :data:`CRACK_GAP_PX` less disparity than every one of its 4-neighbours
    in the pixel is cast again through its point moved by each of
    :data:`CRACK_NUDGES_PX` in turn, and takes the first value that is not so isolated
    (a real gap that narrow, under 2e-3 px, is taken for a crack)."""
    offsets = subpixel_offsets()
    v, u = np.divmod(pixels.astype(np.int64), rig.width)
    su = (u[:, None] + offsets[None, :, 0]).ravel()
    sv = (v[:, None] + offsets[None, :, 1]).ravel()
    d = rig.disparity_from_depth(_depths(caster, rig, view, su, sv, closed))
    n = EDGE_SUBSAMPLES
    grid = d.reshape(len(pixels), n, n)
    near = np.full(grid.shape, np.inf)  # least disparity among each sub-ray's 4-neighbours
    near[:, 1:] = np.minimum(near[:, 1:], grid[:, :-1])
    near[:, :-1] = np.minimum(near[:, :-1], grid[:, 1:])
    near[:, :, 1:] = np.minimum(near[:, :, 1:], grid[:, :, :-1])
    near[:, :, :-1] = np.minimum(near[:, :, :-1], grid[:, :, 1:])
    floor = near.ravel() - CRACK_GAP_PX
    todo = np.nonzero(d < floor)[0]
    for du, dv in CRACK_NUDGES_PX:
        if not len(todo):
            break
        again = rig.disparity_from_depth(_depths(caster, rig, view, su[todo] + du,
                                                 sv[todo] + dv, closed))
        landed = again >= floor[todo]
        d[todo[landed]] = again[landed]
        todo = todo[~landed]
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


def exhaustive_edge_mask(caster: RayCaster, rig: StereoRig, view: int,
                         closed: np.ndarray | None = None) -> np.ndarray:
    """(H*W,) bool EDGE by definition: the sub-pixel rays of every pixel (the reference;
    ``closed`` as :attr:`RiskyGeometry.closed`, None: no crack is re-cast)."""
    n = rig.width * rig.height
    out = np.zeros(n, dtype=bool)
    for start in range(0, n, BATCH_PIXELS):
        px = np.arange(start, min(n, start + BATCH_PIXELS))
        out[px] = subpixel_spread(caster, rig, view, px, closed) > EDGE_SPREAD_PX
    return out


@dataclass(frozen=True)
class RiskyGeometry:
    """The scene's surfaces as the EDGE test needs them (world frame, metres).

    Attributes:
        meshes: edges and faces of every mesh object (:class:`MeshEdges`).
        primitives: every primitive object and area light, tessellated per view.
        closed: (S + 1,) int8 per surface index + 1 (objects, then area lights; 0 the
            sky): +1 / -1 a closed surface (a watertight, consistently wound mesh, a
            sphere or a cube) whose normals point out / in, 0 otherwise; 0 too where
            a camera is inside it.
    """

    meshes: MeshEdges
    primitives: tuple[Primitive, ...]
    closed: np.ndarray

    @classmethod
    def from_spec(cls, spec: SceneSpec, assets: SampleAssets) -> RiskyGeometry:
        import trimesh

        eyes = np.stack([assets.rig.camera_to_world(v)[:3, 3] for v in (0, 1)])
        parts, prims = [], []
        closed = np.zeros(1 + len(spec.objects) + sum(isinstance(li, AreaLight)
                                                      for li in spec.lights), np.int8)
        for i, obj in enumerate(spec.objects):
            if obj.is_particle:
                continue  # not in the ground truth's geometry
            m = np.asarray(obj.to_world, dtype=np.float64)
            if obj.shape.type == "mesh":
                tri = assets.mesh(obj, f"objects[{i}]")
                world = tri.transformed(m)
                parts.append(mesh_edges(world, tri.faces))
                mesh = trimesh.Trimesh(world, tri.faces, process=True)
                if mesh.is_watertight and mesh.is_winding_consistent and abs(mesh.volume) > 0:
                    inside = mesh.contains(eyes).any()
                    closed[i + 1] = 0 if inside else (1 if mesh.volume > 0 else -1)
            else:
                prims.append(Primitive(obj.shape.type, m))
                if obj.shape.type in CLOSED_PRIMITIVES:
                    local = (eyes - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
                    inside = (np.linalg.norm(local, axis=1) <= 1.0 if obj.shape.type == "sphere"
                              else np.abs(local).max(axis=1) <= 1.0).any()
                    closed[i + 1] = 0 if inside else int(np.sign(np.linalg.det(m[:3, :3])))
        for light in spec.lights:
            if isinstance(light, AreaLight):
                prims.append(Primitive("rectangle", np.asarray(light.to_world, float)))
        return cls(MeshEdges.concatenate(parts), tuple(prims), closed)

    def outline(self, rig: StereoRig, view: int, caster: RayCaster,
                covered: np.ndarray | None = None) -> np.ndarray:
        """(H, W) bool pixels near the visible image outline of any surface in camera
        ``view`` (:func:`render.truth.outlines.outline_pixels`; exact outside
        ``covered``)."""
        edges = MeshEdges.concatenate([self.meshes, *(p.edges(rig, view)
                                                      for p in self.primitives)])
        return outline_pixels(rig, view, outline_segments(rig, view, edges),
                              lambda u, v: _depths(caster, rig, view, u, v, None), covered)


#: The 4 neighbour offsets (dy, dx) that, each taken from both of its ends, are the 8.
_HALF_NEIGHBOURHOOD = ((0, 1), (1, 0), (1, 1), (1, -1))


def _ends(shape: tuple[int, int], dy: int, dx: int) -> tuple[tuple, tuple]:
    """Index slices of the first and second ends of the neighbour pairs (y, x),
    (y + dy, x + dx) that fit in a grid of ``shape``."""
    h, w = shape
    return ((slice(0, h - dy), slice(max(0, -dx), w - max(0, dx))),
            (slice(dy, h), slice(max(0, dx), w + min(0, dx))))


def _instance_changes(instance: np.ndarray) -> np.ndarray:
    """(H, W) bool: some 8-neighbour shows another instance (or the sky), whatever the
    disparities (two boards at one depth with a gap between them). Input (H + 2, W + 2),
    the image with a ring around."""
    out = np.zeros(instance.shape, dtype=bool)
    for dy, dx in _HALF_NEIGHBOURHOOD:
        first, second = _ends(instance.shape, dy, dx)
        flags = instance[first] != instance[second]
        out[first] |= flags
        out[second] |= flags
    return out[1:-1, 1:-1]


def _steep(padded: np.ndarray) -> np.ndarray:
    """(H, W) bool: the bound 0.75 (|a| + |b|) + RESIDUAL_FACTOR * span(r) on the
    sub-ray spread exceeds :data:`STEEP_PX`, with a, b the central differences of the
    pixel-centre disparities along u and v and r what the affine function
    d(c) + a du + b dv leaves of the 3 x 3 centres (exact for a plane: r = 0 and the
    sub-rays span 0.75 px along each axis; docs/decisions.md). ``padded``
    (H + 2, W + 2), the image with a ring around (float32 suffices for a candidate
    test: its rounding is far below the quarter pixel of margin)."""
    d = padded.astype(np.float32)
    h, w = d.shape[0] - 2, d.shape[1] - 2
    at = {(dy, dx): d[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
          for dy in (-1, 0, 1) for dx in (-1, 0, 1)}
    a = (at[0, 1] - at[0, -1]) / 2
    b = (at[1, 0] - at[-1, 0]) / 2
    r = [at[dy, dx] - at[0, 0] - a * dx - b * dy for dy, dx in at]
    span = np.maximum.reduce(r) - np.minimum.reduce(r)
    return 0.75 * (np.abs(a) + np.abs(b)) + RESIDUAL_FACTOR * span > STEEP_PX


def edge_candidates(caster: RayCaster, rig: StereoRig, view: int, disparity: np.ndarray,
                    instance: np.ndarray, risky: RiskyGeometry) -> np.ndarray:
    """(H*W,) bool candidate pixels of :func:`edge_mask` (see the module docstring), from
    the view's pixel-centre ``disparity`` (H*W,) float64 and ``instance`` (H*W,)."""
    pd, pi = _padded_centres(caster, rig, view, disparity, instance)
    cheap = _instance_changes(pi) | _steep(pd)
    return (cheap | risky.outline(rig, view, caster, covered=cheap)).ravel()


def edge_mask(caster: RayCaster, rig: StereoRig, view: int, disparity: np.ndarray,
              instance: np.ndarray, risky: RiskyGeometry) -> np.ndarray:
    """(H*W,) bool EDGE, sub-pixel rays cast for the candidates only
    (:func:`edge_candidates`); the reference is :func:`exhaustive_edge_mask`."""
    out = np.zeros(rig.width * rig.height, dtype=bool)
    px = np.nonzero(edge_candidates(caster, rig, view, disparity, instance, risky))[0]
    for start in range(0, len(px), BATCH_PIXELS):
        part = px[start:start + BATCH_PIXELS]
        out[part] = subpixel_spread(caster, rig, view, part, risky.closed) > EDGE_SPREAD_PX
    return out


def compare_with_reference(caster: RayCaster, rig: StereoRig, view: int,
                           risky: RiskyGeometry) -> dict[str, int]:
    """The adaptive test against the reference on one view (tests, bench/edge_masks.py):
    EDGE pixels of :func:`exhaustive_edge_mask`, candidates of :func:`edge_candidates`,
    reference EDGE pixels that are no candidate (``missed``), pixels where
    :func:`edge_mask` differs from the reference (``differ``), and reference EDGE
    pixels that the pixel-centre rules alone (no outlines) would miss (``centre_missed``,
    what the scene asks of the outlines)."""
    u, v = (np.arange(rig.width * rig.height) % rig.width + 0.5,
            np.arange(rig.width * rig.height) // rig.width + 0.5)
    origin, dirs, norm = _rays(rig, view, u, v)
    hits = caster.cast(origin, dirs)
    disparity = rig.disparity_from_depth(hits.t / norm)
    instance = np.where(np.isfinite(hits.t), hits.index + 1, 0)
    ref = exhaustive_edge_mask(caster, rig, view, risky.closed)
    cand = edge_candidates(caster, rig, view, disparity, instance, risky)
    fast = edge_mask(caster, rig, view, disparity, instance, risky)
    pd, pi = _padded_centres(caster, rig, view, disparity, instance)
    centre = (_instance_changes(pi) | _steep(pd)).ravel()
    return {"pixels": rig.width * rig.height, "edge": int(ref.sum()),
            "candidates": int(cand.sum()), "missed": int((ref & ~cand).sum()),
            "differ": int((ref != fast).sum()), "centre_missed": int((ref & ~centre).sum())}
