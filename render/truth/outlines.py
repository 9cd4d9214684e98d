"""Where the visible surface of a scene can jump: the image outlines of its geometry
(the EDGE test's geometric candidates, :mod:`render.truth.edges`).

Every surface the ground truth sees is a triangle mesh or a Mitsuba primitive
(rectangle, disk, open cylinder, sphere, cube; area lights are rectangles). For triangle
meshes the depth seen through a moving image point can change discontinuously only
where the point crosses the projection of

* a *boundary* edge (an edge of one face, or of more than two: the surface ends there),
* a *contour* edge (an edge between a face turned towards the camera and one turned
  away: the surface folds behind itself),

since across any other edge two faces that both face the camera (or both away) meet
without a gap. Primitives are tessellated for each view finely enough that their
polygon's outline lies within :data:`SAGITTA_PX` of the true one. The outlines of a
view are rasterised with a margin (:func:`outline_pixels`): a pixel left unmarked has
no outline anywhere in its 3 x 3 neighbourhood of pixel squares, so the disparity seen
there is continuous (docs/decisions.md, "EDGE: a conservative adaptive test").

Sharp creases (two faces turned alike whose disparity gradients differ by more than
:data:`CREASE_PX`: a kerb, a ledge) are outlined as well: the pixel-centre test
assumes the disparity smooth at the scale of a pixel (docs/decisions.md).

Thin *and* steep triangles (projected narrower than :data:`THIN_PX` with a disparity
range over their corners above :data:`THIN_RANGE_PX`) are outlined too: a steep facet
too narrow for any pixel centre to sample its slope.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from render.rig import StereoRig

#: Spacing (pixels) of the points sampled along each projected outline segment.
STEP_PX = 0.5
#: Largest distance (pixels) between a tessellated primitive's outline and its own.
SAGITTA_PX = 0.25
#: Most segments around a tessellated primitive.
MAX_SEGMENTS = 1024
#: Depth (metres) at which outline segments are clipped (the sensors' near clip).
NEAR_Z = 1e-3
#: Pixels (Chebyshev) marked around the pixel of every outline point: 2 = the pixel's
#: 3 x 3 neighbourhood and the pixels whose neighbourhood holds it (module docstring).
MARGIN_PX = 2
#: Triangles projected narrower than this (pixels, the least height) may be thin.
THIN_PX = 1.5
#: ... and are outlined when their corners' disparities span more than this (pixels).
THIN_RANGE_PX = 0.25
#: Folds whose faces' disparity gradients differ by more than this (pixels per pixel,
#: L1) are outlined as sharp creases (:func:`sharp_creases`).
CREASE_PX = 0.25
#: An outline sample is hidden where a surface lies nearer than it by more than this
#: fraction of its depth (float32 hits on the edge itself stay well inside).
HIDDEN_REL = 1e-3


@dataclass(frozen=True)
class MeshEdges:
    """World-space edges of triangle meshes.

    Attributes:
        boundary: (B, 2, 3) float64 endpoints (metres) of edges with one face or more
            than two: outlines from every viewpoint.
        folds: (F, 2, 3) float64 endpoints of edges shared by exactly two faces.
        normals: (F, 2, 3) float64 normals (unnormalised) of the two faces of each fold.
        triangles: (T, 3, 3) float64 corners of every face (for the thin, steep ones).
        creases: (F,) bool: the fold may be a crease of the surface (False for the folds
            of a smooth primitive's tessellation, which only outline its contour).
    """

    boundary: np.ndarray
    folds: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    creases: np.ndarray

    @classmethod
    def empty(cls) -> MeshEdges:
        z = np.zeros((0, 2, 3))
        return cls(z, z, z, np.zeros((0, 3, 3)), np.zeros(0, bool))

    def smooth(self) -> MeshEdges:
        """The same edges of a smooth surface's tessellation: no faces (no thin, steep
        face among them) and no creases."""
        return MeshEdges(self.boundary, self.folds, self.normals, np.zeros((0, 3, 3)),
                         np.zeros(len(self.folds), bool))

    @classmethod
    def concatenate(cls, parts: list[MeshEdges]) -> MeshEdges:
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                     ("boundary", "folds", "normals", "triangles", "creases")))


def mesh_edges(vertices: np.ndarray, faces: np.ndarray) -> MeshEdges:
    """Edges of the mesh ``vertices`` (V, 3) world metres, ``faces`` (F, 3), welded
    by position first (UV seams duplicate vertices without opening the surface)."""
    welded, inverse = np.unique(vertices, axis=0, return_inverse=True)
    f = inverse.reshape(-1)[faces]
    tri = welded[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a = f[:, [0, 1, 2]].ravel()
    b = f[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * len(welded) + hi
    face = np.repeat(np.arange(len(f)), 3)
    order = np.argsort(key, kind="stable")
    key, face, lo, hi = key[order], face[order], lo[order], hi[order]
    start = np.r_[0, np.nonzero(np.diff(key))[0] + 1]
    count = np.diff(np.r_[start, len(key)])
    two = start[count == 2]
    other = start[count != 2]
    ends = np.stack([welded[lo], welded[hi]], axis=1)
    return MeshEdges(boundary=ends[other], folds=ends[two],
                     normals=np.stack([normal[face[two]], normal[face[two + 1]]], axis=1),
                     triangles=tri, creases=np.ones(len(two), bool))


def primitive_mesh(kind: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of Mitsuba primitive ``kind`` in its own frame,
    ``n`` segments around: rectangle [-1, 1]^2 x {0}, disk of radius 1 at z = 0, open
    cylinder of radius 1 from z = 0 to 1, unit sphere, cube [-1, 1]^3. Round shapes are
    circumscribed (the polygon encloses the true surface, so that a ray through its
    outline passes outside the surface and finds what lies behind): rings at radius
    1 / cos(pi / n), the sphere's vertices at 1 / cos^2(pi / n) (its facets span pi / n
    either way in longitude and latitude); so every polygon lies within
    1 / cos^2(pi / n) - cos^2(pi / n) < 2.1 (pi / n)^2 of the unit radius (n >= 8)."""
    if kind == "rectangle":
        return (np.array([[-1.0, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]),
                np.array([[0, 1, 2], [0, 2, 3]]))
    if kind == "cube":
        v = np.array([[x, y, z] for x in (-1.0, 1) for y in (-1.0, 1) for z in (-1.0, 1)])
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                 (1, 5, 7, 3)]
        return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    phi = 2 * np.pi * np.arange(n) / n
    grow = 1.0 / np.cos(np.pi / n)
    ring = np.stack([np.cos(phi) * grow, np.sin(phi) * grow, np.zeros(n)], axis=1)
    k = np.arange(n)
    if kind == "disk":
        v = np.vstack([[0.0, 0, 0], ring])
        return v, np.stack([np.zeros(n, int), 1 + k, 1 + (k + 1) % n], axis=1)
    if kind == "cylinder":
        v = np.vstack([ring, ring + np.array([0.0, 0.0, 1.0])])
        a, b = k, (k + 1) % n
        return v, np.vstack([np.stack([a, b, n + b], 1), np.stack([a, n + b, n + a], 1)])
    if kind == "sphere":
        rows = max(2, n // 2)
        theta = np.pi * np.arange(1, rows) / rows
        body = (np.sin(theta)[:, None, None] * ring[None, :, :] / grow
                + np.cos(theta)[:, None, None] * np.array([0, 0, 1.0])).reshape(-1, 3)
        v = np.vstack([[0, 0, 1.0], body, [0, 0, -1.0]]) * grow**2
        south = len(v) - 1
        faces = [np.stack([np.zeros(n, int), 1 + k, 1 + (k + 1) % n], 1)]
        for r in range(rows - 2):
            a, b = 1 + r * n + k, 1 + r * n + (k + 1) % n
            faces += [np.stack([a, a + n, b + n], 1), np.stack([a, b + n, b], 1)]
        last = 1 + (rows - 2) * n
        faces.append(np.stack([last + k, np.full(n, south), last + (k + 1) % n], 1))
        return v, np.vstack(faces)
    raise ValueError(f"unknown primitive {kind}")


def segments_for(radius_px: float) -> int:
    """Segments around a circle of ``radius_px`` pixels for a polygon of
    :func:`primitive_mesh` within :data:`SAGITTA_PX` of it: 2.1 r (pi / n)^2 <= SAGITTA_PX."""
    need = np.pi * np.sqrt(2.1 * max(radius_px, 0.0) / SAGITTA_PX)
    return int(np.clip(np.ceil(need), 8, MAX_SEGMENTS))


@dataclass(frozen=True)
class Primitive:
    """A primitive surface: Mitsuba shape ``kind`` under the 4x4 ``to_world``."""

    kind: str
    to_world: np.ndarray

    def edges(self, rig: StereoRig, view: int) -> MeshEdges:
        """Its tessellated edges, fine enough for camera ``view`` (SAGITTA_PX)."""
        n = 4
        if self.kind not in ("rectangle", "cube"):
            m = self.to_world
            radius = float(np.linalg.norm(m[:3, :3], axis=0).max())
            reach = radius + float(np.linalg.norm(m[:3, 2]))  # the cylinder's axis too
            c2w = rig.camera_to_world(view)
            z = float((m[:3, 3] - c2w[:3, 3]) @ c2w[:3, 2])
            f = max(rig.K(view)[0, 0], rig.K(view)[1, 1])
            n = MAX_SEGMENTS if z - reach <= NEAR_Z else segments_for(f * radius / (z - reach))
        v, faces = primitive_mesh(self.kind, n)
        edges = mesh_edges(v @ self.to_world[:3, :3].T + self.to_world[:3, 3], faces)
        return edges if self.kind == "cube" else edges.smooth()


def _camera(rig: StereoRig, view: int, points: np.ndarray) -> np.ndarray:
    c2w = rig.camera_to_world(view)
    return (points - c2w[:3, 3]) @ c2w[:3, :3]


def outline_segments(rig: StereoRig, view: int, edges: MeshEdges) -> np.ndarray:
    """(N, 2, 3) world endpoints of the outline segments of ``edges`` seen from camera
    ``view``: boundary edges, contour edges (the two faces' normals on opposite sides of
    the ray to the edge, or one of them edge-on), sharp creases (:func:`sharp_creases`)
    and the edges of thin, steep faces."""
    o = rig.camera_to_world(view)[:3, 3]
    mid = edges.folds.mean(axis=1) - o
    s = np.einsum("ij,ij->i", edges.normals[:, 0], mid) * np.einsum(
        "ij,ij->i", edges.normals[:, 1], mid)
    contour = s <= 0
    sharp = ~contour & edges.creases
    sharp[sharp] = sharp_creases(rig, view, edges.folds[sharp], edges.normals[sharp])
    parts = [edges.boundary, edges.folds[contour | sharp]]
    if len(edges.triangles):
        parts.append(_thin_steep_edges(rig, view, edges.triangles))
    return np.concatenate(parts)


def disparity_gradient(rig: StereoRig, view: int, points: np.ndarray, normals: np.ndarray
                       ) -> np.ndarray:
    """(N, 2) image gradient (dd/du, dd/dv, pixels per pixel) of the disparity seen on
    the planes through world ``points`` (N, 3) with ``normals`` (N, 3) in camera
    ``view``. On a plane n . X = c (camera frame) 1 / Z = n . (x_n, y_n, 1) / c with
    x_n = (u - cx) / fx, so d = fx B / Z - doffs has dd/du = B n_x / c and
    dd/dv = fx B n_y / (fy c): exact, and affine d over each face."""
    c2w = rig.camera_to_world(view)
    n = normals @ c2w[:3, :3]
    c = np.einsum("ij,ij->i", n, _camera(rig, view, points))
    k = rig.K(view)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([rig.baseline * n[:, 0] / c,
                         k[0, 0] * rig.baseline * n[:, 1] / (k[1, 1] * c)], axis=1)


def sharp_creases(rig: StereoRig, view: int, folds: np.ndarray, normals: np.ndarray
                  ) -> np.ndarray:
    """(F,) bool: the disparity gradients of the two faces of each fold (both facing the
    camera alike) differ by more than :data:`CREASE_PX` (L1, pixels per pixel), or one
    face is seen edge-on (docs/decisions.md: milder creases are left to the
    pixel-centre test)."""
    mid = folds.mean(axis=1)
    g0, g1 = (disparity_gradient(rig, view, mid, normals[:, k]) for k in (0, 1))
    jump = np.abs(g0 - g1).sum(axis=1)
    return ~(jump <= CREASE_PX)  # NaN or inf (an edge-on face) counts as sharp


def _thin_steep_edges(rig: StereoRig, view: int, tri: np.ndarray) -> np.ndarray:
    """(3 M, 2, 3) edges of the M faces of ``tri`` (T, 3, 3) wholly in front of the
    camera, projected narrower than THIN_PX and spanning more than THIN_RANGE_PX of
    disparity over their corners."""
    cam = _camera(rig, view, tri)
    z = cam[..., 2]
    front = (z > NEAR_Z).all(axis=1)
    k = rig.K(view)
    cam, tri, z = cam[front], tri[front], z[front]
    u = k[0, 0] * cam[..., 0] / z + k[0, 2]
    v = k[1, 1] * cam[..., 1] / z + k[1, 2]
    e1u, e1v, e2u, e2v = u[:, 1] - u[:, 0], v[:, 1] - v[:, 0], u[:, 2] - u[:, 0], v[:, 2] - v[:, 0]
    twice_area = np.abs(e1u * e2v - e1v * e2u)
    longest = np.sqrt(np.max([(u[:, a] - u[:, b]) ** 2 + (v[:, a] - v[:, b]) ** 2
                              for a, b in ((0, 1), (1, 2), (2, 0))], axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.where(longest > 0, twice_area / longest, 0.0)
    d = rig.disparity_from_depth(z.ravel()).reshape(z.shape)
    pick = (height < THIN_PX) & (d.max(axis=1) - d.min(axis=1) > THIN_RANGE_PX)
    t = tri[pick]
    return np.concatenate([np.stack([t[:, a], t[:, b]], axis=1)
                           for a, b in ((0, 1), (1, 2), (2, 0))])


def outline_pixels(rig: StereoRig, view: int, segments: np.ndarray,
                   depth_at: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                   covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: pixels within :data:`MARGIN_PX` (Chebyshev) of a pixel holding a
    visible point of a projected segment of ``segments`` (N, 2, 3) world endpoints.

    Each segment is clipped to z >= NEAR_Z, projected (a straight segment stays
    straight), clipped to the image grown by the margin, and sampled every STEP_PX; a
    point of it lies within STEP_PX / 2 of a sample, so in the same pixel or the next.
    ``depth_at(u, v)`` (camera-z of the first hit through the continuous image points,
    +inf for none) drops the samples that a surface hides: nearer than the sample by
    more than :data:`HIDDEN_REL` of its depth. Where a hidden stretch of outline comes
    into view, the outline of what hid it crosses it there and is marked.
    ``covered`` (H, W) bool, pixels that are candidates already: samples whose whole
    margin is covered are skipped (the result is then exact outside ``covered`` only).
    """
    h, w = rig.height, rig.width
    pad = MARGIN_PX + 2
    grid = np.zeros((h + 2 * pad, w + 2 * pad), dtype=bool)
    if len(segments):
        p0, p1 = (_camera(rig, view, segments[:, i]) for i in (0, 1))
        z0, z1 = p0[:, 2], p1[:, 2]
        keep = (z0 >= NEAR_Z) | (z1 >= NEAR_Z)
        p0, p1, z0, z1 = p0[keep], p1[keep], z0[keep], z1[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.clip((NEAR_Z - z0) / (z1 - z0), 0.0, 1.0)
        cross = p0 + s[:, None] * (p1 - p0)  # where the segment meets z = NEAR_Z
        a = np.where((z0 < NEAR_Z)[:, None], cross, p0)
        b = np.where((z1 < NEAR_Z)[:, None], cross, p1)
        k = rig.K(view)
        ua, va = k[0, 0] * a[:, 0] / a[:, 2] + k[0, 2], k[1, 1] * a[:, 1] / a[:, 2] + k[1, 2]
        ub, vb = k[0, 0] * b[:, 0] / b[:, 2] + k[0, 2], k[1, 1] * b[:, 1] / b[:, 2] + k[1, 2]
        za, zb = a[:, 2], b[:, 2]
        (ua, va, ub, vb, ok), (t0, t1) = _clip_2d(ua, va, ub, vb, -pad + 1.0, w + pad - 1.0,
                                                  -pad + 1.0, h + pad - 1.0)
        ua, va, ub, vb = ua[ok], va[ok], ub[ok], vb[ok]
        # 1 / z is affine along a projected segment: at the clipped ends, then samples
        iza, izb = 1.0 / za[ok], 1.0 / zb[ok]
        iza, izb = iza + t0[ok] * (izb - iza), iza + t1[ok] * (izb - iza)
        n = np.ceil(np.hypot(ub - ua, vb - va) / STEP_PX).astype(np.int64) + 1
        seg = np.repeat(np.arange(len(n)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.maximum(n - 1, 1)[seg]
        su = ua[seg] + t * (ub - ua)[seg]
        sv = va[seg] + t * (vb - va)[seg]
        iu = np.clip(np.floor(su).astype(np.int64) + pad, 0, grid.shape[1] - 1)
        iv = np.clip(np.floor(sv).astype(np.int64) + pad, 0, grid.shape[0] - 1)
        if covered is not None:  # samples that could add no pixel
            full = np.zeros(grid.shape, dtype=bool)
            full[pad:pad + h, pad:pad + w] = ndimage.binary_erosion(
                covered, np.ones((2 * MARGIN_PX + 1,) * 2, bool), border_value=0)
            need = ~full[iv, iu]
            seg, t, su, sv, iu, iv = seg[need], t[need], su[need], sv[need], iu[need], iv[need]
        if depth_at is not None and len(su):
            z = 1.0 / (iza[seg] + t * (izb - iza)[seg])
            seen = depth_at(su, sv) >= z * (1.0 - HIDDEN_REL)
            iu, iv = iu[seen], iv[seen]
        grid[iv, iu] = True
        grid = ndimage.binary_dilation(grid, np.ones((2 * MARGIN_PX + 1,) * 2, bool))
    return grid[pad:pad + h, pad:pad + w]


def _clip_2d(u0, v0, u1, v1, xmin, xmax, ymin, ymax):
    """Liang-Barsky: the parts of the segments (u0, v0)-(u1, v1) inside the rectangle,
    and whether any part is (the others' endpoints are meaningless); and the
    parameters (t0, t1) of those parts' ends along the segments."""
    du, dv = u1 - u0, v1 - v0
    t0, t1 = np.zeros_like(u0), np.ones_like(u0)
    ok = np.ones(len(u0), dtype=bool)
    for p, q in ((-du, u0 - xmin), (du, xmax - u0), (-dv, v0 - ymin), (dv, ymax - v0)):
        parallel = p == 0
        ok &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    ok &= t0 <= t1
    return (u0 + t0 * du, v0 + t0 * dv, u0 + t1 * du, v0 + t1 * dv, ok), (t0, t1)
