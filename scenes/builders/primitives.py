"""Closed mesh primitives the builders assemble: tubes, boxes, grid slabs, superellipsoids.

Every function returns a watertight ``trimesh.Trimesh`` with outward winding (positive
volume), built without merging or reordering vertices so that outputs are reproducible.
What depends only on a primitive's topology (tube faces, a grid slab's quads per solid
pattern, the unit icospheres) is computed once and reused. Units: metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache, lru_cache

import numpy as np
import trimesh

from scenes.vectors import cross

#: The unit axes x, y, z as rows (read-only).
_AXES = np.eye(3)
_AXES.flags.writeable = False


def _mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64),
                           process=False)


def merge(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """One mesh holding all ``meshes`` as separate components (vertex order kept)."""
    if not meshes:
        raise ValueError("merge: no meshes")
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return _mesh(np.concatenate([m.vertices for m in meshes]),
                 np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]))


def _minimal_rotation(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``v`` rotated by the smallest rotation taking unit vector ``a`` to unit ``b``."""
    s = a + b
    return v + 2.0 * np.dot(a, v) * b - np.dot(s, v) / (1.0 + np.dot(a, b)) * s


def tube(path: np.ndarray, radius: float | np.ndarray, sides: int = 12) -> trimesh.Trimesh:
    """Capped tube (generalised cylinder) swept along a polyline.

    Args:
        path: (N, 3) centreline points, metres, N >= 2, consecutive points distinct and
            no segment reversing its predecessor.
        radius: tube radius in metres (> 0), a scalar or (N,) per centreline point.
        sides: vertices per cross-section ring (>= 3).

    Rings are perpendicular to the mean of the adjacent segment directions and oriented by
    parallel transport (no twist). Vertex ``k * sides + j`` is side ``j`` of ring ``k``, so
    every ring vertex lies exactly ``radius[k]`` from ``path[k]``; the last two vertices are
    the start and end cap centres.
    """
    path = np.asarray(path, np.float64)
    n = len(path)
    radius = np.asarray(radius, np.float64)
    r = np.full(n, radius) if radius.ndim == 0 else np.broadcast_to(radius, (n,))
    if path.ndim != 2 or path.shape[1] != 3 or n < 2:
        raise ValueError(f"tube: path must be (N >= 2, 3), got {path.shape}")
    if sides < 3 or not (r > 0).all():
        raise ValueError("tube: needs sides >= 3 and radius > 0")
    # np.diff and np.linalg.norm spelt out (the same operations, without their overhead)
    seg = path[1:] - path[:-1]
    seg_len = np.sqrt(np.add.reduce(seg * seg, axis=1))
    if not (seg_len > 0).all():
        raise ValueError("tube: consecutive path points must be distinct")
    seg /= seg_len[:, None]
    if n > 2 and np.min(np.sum(seg[1:] * seg[:-1], axis=1)) <= -1.0 + 1e-9:
        raise ValueError("tube: path reverses direction")
    tangents = np.concatenate([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    tangents /= np.sqrt(np.add.reduce(tangents * tangents, axis=1, keepdims=True))
    normals = np.empty_like(tangents)
    helper = _AXES[np.argmin(np.abs(tangents[0]))]
    normals[0] = cross(tangents[0], helper)
    normals[0] /= np.sqrt(normals[0].dot(normals[0]))
    for k in range(1, n):
        nk = _minimal_rotation(normals[k - 1], tangents[k - 1], tangents[k])
        nk -= np.dot(nk, tangents[k]) * tangents[k]
        normals[k] = nk / np.sqrt(nk.dot(nk))
    binormals = cross(tangents, normals)
    cos, sin = _ring_angles(sides)
    ring = cos[None, :, None] * normals[:, None, :] + sin[None, :, None] * binormals[:, None, :]
    vertices = (path[:, None, :] + r[:, None, None] * ring).reshape(-1, 3)
    vertices = np.concatenate([vertices, path[[0, -1]]])
    return _mesh(vertices, _tube_faces(n, sides).copy())


@cache
def _ring_angles(sides: int) -> tuple[np.ndarray, np.ndarray]:
    """Cosines and sines of a tube ring's ``sides`` angles (read-only)."""
    theta = 2.0 * np.pi * np.arange(sides) / sides
    cos, sin = np.cos(theta), np.sin(theta)
    cos.flags.writeable = sin.flags.writeable = False
    return cos, sin


@lru_cache(maxsize=256)
def _tube_faces(n: int, sides: int) -> np.ndarray:
    """(2 * (n - 1) * sides + 2 * sides, 3) faces of a :func:`tube` of ``n`` rings: the
    sides, then the start and end caps (read-only; the same for every such tube)."""
    k, j = np.meshgrid(np.arange(n - 1), np.arange(sides), indexing="ij")
    a = k * sides + j
    b = k * sides + (j + 1) % sides
    c, d = b + sides, a + sides
    start, end = n * sides, n * sides + 1
    side_faces = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    js = np.arange(sides)
    caps_start = np.stack([np.full(sides, start), (js + 1) % sides, js], 1)
    last = (n - 1) * sides
    caps_end = np.stack([np.full(sides, end), last + js, last + (js + 1) % sides], 1)
    faces = np.concatenate([side_faces, caps_start, caps_end]).astype(np.int64)
    faces.flags.writeable = False
    return faces


def box(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    """Axis-aligned box between corners ``lo`` and ``hi`` (3-vectors, metres, lo < hi)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if not np.all(hi > lo):
        raise ValueError(f"box: needs lo < hi on every axis (got {lo}, {hi})")
    return grid_slab(np.array([lo[0], hi[0]]), np.array([lo[2], hi[2]]),
                     np.ones((1, 1), bool), lo[1], hi[1])


def grid_slab(xs: np.ndarray, zs: np.ndarray, solid: np.ndarray, y0: float, y1: float
              ) -> trimesh.Trimesh:
    """Closed slab ``y0 <= y <= y1`` over the solid cells of a rectilinear x-z grid.

    Args:
        xs: (nx + 1,) strictly increasing x grid lines, metres.
        zs: (nz + 1,) strictly increasing z grid lines, metres.
        solid: (nx, nz) bool, cell (i, k) = [xs[i], xs[i+1]] x [zs[k], zs[k+1]] is material.
            No two solid cells may touch only at a corner (the surface would not be a
            manifold); empty cells enclosed by solid ones are through holes.
        y0, y1: front (normal -y) and back (normal +y) planes, y0 < y1.

    Grid vertices are shared between neighbouring cells, so the surface is watertight.
    """
    xs, zs = np.asarray(xs, np.float64), np.asarray(zs, np.float64)
    solid = np.asarray(solid, bool)
    nx, nz = len(xs) - 1, len(zs) - 1
    if solid.shape != (nx, nz) or np.any(np.diff(xs) <= 0) or np.any(np.diff(zs) <= 0):
        raise ValueError("grid_slab: xs, zs must increase and solid must be (len(xs)-1, "
                         "len(zs)-1)")
    if not y1 > y0 or not solid.any():
        raise ValueError("grid_slab: needs y0 < y1 and at least one solid cell")
    quads, axis, sign, used, inverse = _slab_topology(nx, nz, solid.tobytes())
    front = np.empty(((nx + 1) * (nz + 1), 3))  # grid vertex i * (nz + 1) + k at y0
    front[:, 0] = np.repeat(xs, nz + 1)
    front[:, 1] = y0
    front[:, 2] = np.tile(zs, nx + 1)
    vertices = np.concatenate([front, front + np.array([0.0, y1 - y0, 0.0])])
    p = vertices[quads]
    normal = cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = normal[np.arange(len(quads)), axis] * sign < 0  # quad wound inwards: reverse it
    quads = np.where(flip[:, None], quads[:, ::-1], quads)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return _mesh(vertices[used], inverse[faces])


@lru_cache(maxsize=4096)
def _slab_topology(nx: int, nz: int, solid_bytes: bytes) -> tuple[np.ndarray, ...]:
    """The quads of :func:`grid_slab` over the (nx, nz) bool cells ``solid_bytes``: (Q, 4)
    vertex indices (front grid vertex ``i * (nz + 1) + k``, the back grid after it), each
    quad's outward normal as an axis (0 x, 1 y, 2 z) and a sign, and the vertices used
    (bool) with their index among those used. Read-only; one computation per pattern
    (facades, boxes and frames repeat theirs)."""
    solid = np.frombuffer(solid_bytes, bool).reshape(nx, nz)
    diag = solid[:-1, :-1] & solid[1:, 1:] & ~solid[1:, :-1] & ~solid[:-1, 1:]
    anti = solid[1:, :-1] & solid[:-1, 1:] & ~solid[:-1, :-1] & ~solid[1:, 1:]
    if diag.any() or anti.any():
        raise ValueError("grid_slab: solid cells touch only at a corner")
    off = (nx + 1) * (nz + 1)

    def vid(i: np.ndarray, k: np.ndarray) -> np.ndarray:
        return i * (nz + 1) + k

    quads, axes, signs = [], [], []
    i, k = np.nonzero(solid)
    cell = np.stack([vid(i, k), vid(i + 1, k), vid(i + 1, k + 1), vid(i, k + 1)], 1)
    quads += [cell, cell + off]
    axes.append(np.full(2 * len(cell), 1))
    signs.append(np.repeat([-1.0, 1.0], len(cell)))
    padded = np.zeros((nx + 2, nz + 2), bool)
    padded[1:-1, 1:-1] = solid
    # walls on x grid lines: between padded cells (i, k+1) and (i+1, k+1), line x = xs[i]
    i, k = np.nonzero(padded[:-1, 1:-1] != padded[1:, 1:-1])
    e0, e1 = vid(i, k), vid(i, k + 1)
    quads.append(np.stack([e0, e1, e1 + off, e0 + off], 1))
    axes.append(np.zeros(len(i), int))
    signs.append(np.where(padded[i, k + 1], 1.0, -1.0))
    # walls on z grid lines: between padded cells (i+1, k) and (i+1, k+1), line z = zs[k]
    i, k = np.nonzero(padded[1:-1, :-1] != padded[1:-1, 1:])
    e0, e1 = vid(i, k), vid(i + 1, k)
    quads.append(np.stack([e0, e1, e1 + off, e0 + off], 1))
    axes.append(np.full(len(i), 2))
    signs.append(np.where(padded[i + 1, k], 1.0, -1.0))
    quads_a = np.concatenate(quads)
    used = np.zeros(2 * off, bool)  # the grid vertices some face uses, in order
    used[quads_a] = True
    out = (quads_a, np.concatenate(axes), np.concatenate(signs), used, np.cumsum(used) - 1)
    for a in out:
        a.flags.writeable = False
    return out


def superellipsoid(semi_axes: Sequence[float], exponent: float, subdivisions: int = 4
                   ) -> trimesh.Trimesh:
    """Superellipsoid ``sum_i |x_i / s_i| ** exponent = 1`` centred at the origin.

    Args:
        semi_axes: (3,) semi-axis lengths s_i, metres, > 0.
        exponent: >= 2 (2 = ellipsoid; larger = boxier with rounded edges).
        subdivisions: icosphere subdivision level (faces = 20 * 4 ** subdivisions).

    Built by radially projecting an icosphere, which keeps its topology and winding.
    """
    s = np.asarray(semi_axes, np.float64)
    if s.shape != (3,) or not np.all(s > 0) or exponent < 2:
        raise ValueError("superellipsoid: needs 3 positive semi-axes and exponent >= 2")
    u, faces = unit_icosphere(subdivisions)
    scale = np.sum(np.abs(u / s) ** exponent, axis=1) ** (-1.0 / exponent)
    return _mesh(u * scale[:, None], faces)


def unit_icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices and (F, 3) int64 faces of trimesh's icosphere of radius 1
    at ``subdivisions`` (fresh copies of arrays computed once per level)."""
    vertices, faces = _icosphere_arrays(subdivisions)
    return vertices.copy(), faces.copy()


@cache
def _icosphere_arrays(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.array(sphere.vertices, np.float64), np.array(sphere.faces, np.int64)


def rotation_z(angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` radians about +z (counter-clockwise seen from above)."""
    m = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def translation(offset: Sequence[float]) -> np.ndarray:
    """4x4 translation by ``offset`` (3-vector, metres)."""
    m = np.eye(4)
    m[:3, 3] = offset
    return m


def transformed(mesh: trimesh.Trimesh, matrix: np.ndarray) -> trimesh.Trimesh:
    """A copy of ``mesh`` moved by the 4x4 rigid ``matrix`` (vertex and face order kept)."""
    v = np.asarray(mesh.vertices) @ matrix[:3, :3].T + matrix[:3, 3]
    return _mesh(v, mesh.faces)
