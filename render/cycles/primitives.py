"""Triangle tessellations of the canonical primitives, for renderers without analytic shapes.

Object space and UVs are exactly Mitsuba's (docs/architecture.md, ``scenes/spec.py``):

    rectangle  [-1, 1]^2 in z = 0, normal +z         uv = ((x + 1) / 2, (y + 1) / 2)
    cube       [-1, 1]^3, Mitsuba's 24-vertex table  uv = each face's unit square
    sphere     unit sphere                           uv = (phi / 2 pi, theta / pi)
    cylinder   radius 1, z in [0, 1], open           uv = (phi / 2 pi, z)
    disk       unit disk in z = 0, normal +z         uv = (r, phi / 2 pi)

with phi = atan2(y, x) in [0, 2 pi) and theta = acos(z). Rectangle, cube and disk edges
are exact; curved surfaces are inscribed polygons with :data:`SEGMENTS` segments around
the axis (and ``SEGMENTS / 2`` rings on the sphere), so their surface lies at most
``1 - cos(pi / SEGMENTS)`` (3.0e-4 for 128) of the radius inside the true one. Sphere
and cylinder carry their analytic normals for smooth shading; faces wind
counter-clockwise seen from outside (the side the normal points to).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.meshes import TriangleMesh

#: Segments around the axis of the sphere, cylinder and disk.
SEGMENTS = 128

_CUBE_VERTICES = np.array(
    [[1, -1, -1], [1, -1, 1], [-1, -1, 1], [-1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, 1, 1],
     [1, 1, 1], [1, -1, -1], [1, 1, -1], [1, 1, 1], [1, -1, 1], [1, -1, 1], [1, 1, 1],
     [-1, 1, 1], [-1, -1, 1], [-1, -1, 1], [-1, 1, 1], [-1, 1, -1], [-1, -1, -1], [1, 1, -1],
     [1, -1, -1], [-1, -1, -1], [-1, 1, -1]], dtype=np.float64)
_CUBE_UV = np.tile(np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=np.float64), (6, 1))
_CUBE_FACES = np.array([t for q in range(0, 24, 4) for t in ([q, q + 1, q + 2], [q + 3, q, q + 2])],
                       dtype=np.int64)


@dataclass(frozen=True)
class PrimitiveMesh(TriangleMesh):
    """Object-space triangles of a primitive: a :class:`TriangleMesh` whose ``uv`` follow
    Mitsuba's parametrisation, plus ``normals``, (V, 3) float64 unit analytic normals for
    smooth shading, or None (flat)."""

    normals: np.ndarray | None = None


def _grid_faces(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (a, b, c) and (a, c, d) of each cell of a (rows + 1) x (cols + 1) grid
    whose vertex (i, j) has index i * (cols + 1) + j; both (rows * cols, 3)."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b, c, d = a + cols + 1, a + cols + 2, a + 1
    return np.stack([a, b, c], 1), np.stack([a, c, d], 1)


def _sphere(segments: int) -> PrimitiveMesh:
    rings = segments // 2
    theta, phi = np.meshgrid(np.linspace(0, np.pi, rings + 1), np.linspace(0, 2 * np.pi,
                                                                            segments + 1),
                             indexing="ij")
    p = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)],
                 -1).reshape(-1, 3)
    uv = np.stack([phi / (2 * np.pi), theta / np.pi], -1).reshape(-1, 2)
    abc, acd = _grid_faces(rings, segments)
    ring = np.repeat(np.arange(rings), segments)
    # (a, c, d) collapses at the north pole (a = d), (a, b, c) at the south pole (b = c)
    faces = np.concatenate([abc[ring < rings - 1], acd[ring > 0]])
    return PrimitiveMesh(p, faces, uv, p.copy())


def _cylinder(segments: int) -> PrimitiveMesh:
    z, phi = np.meshgrid([0.0, 1.0], np.linspace(0, 2 * np.pi, segments + 1), indexing="ij")
    p = np.stack([np.cos(phi), np.sin(phi), z], -1).reshape(-1, 3)
    uv = np.stack([phi / (2 * np.pi), z], -1).reshape(-1, 2)
    abc, acd = _grid_faces(1, segments)
    faces = np.concatenate([abc, acd])[:, [0, 2, 1]]  # (a, b, c) = (z, z up, east): flip
    return PrimitiveMesh(p, faces, uv, p * np.array([1.0, 1.0, 0.0]))


def _disk(segments: int) -> PrimitiveMesh:
    phi = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], -1)
    centres = np.zeros((segments, 3))  # one centre vertex per segment, for its own uv
    uv = np.concatenate([np.stack([np.ones_like(phi), phi / (2 * np.pi)], -1),
                         np.stack([np.zeros(segments), (np.arange(segments) + 0.5) / segments],
                                  -1)])
    k = np.arange(segments)
    faces = np.stack([segments + 1 + k, k, k + 1], 1)
    return PrimitiveMesh(np.concatenate([ring, centres]), faces, uv)


def primitive_mesh(kind: str, segments: int = SEGMENTS) -> PrimitiveMesh:
    """The tessellation of canonical primitive ``kind`` (rectangle, cube, sphere, cylinder,
    disk) in object space."""
    if kind == "rectangle":
        p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
        return PrimitiveMesh(p, np.array([[0, 1, 2], [0, 2, 3]]), (p[:, :2] + 1) / 2)
    if kind == "cube":
        return PrimitiveMesh(_CUBE_VERTICES.copy(), _CUBE_FACES.copy(), _CUBE_UV.copy())
    if kind == "sphere":
        return _sphere(segments)
    if kind == "cylinder":
        return _cylinder(segments)
    if kind == "disk":
        return _disk(segments)
    raise ValueError(f"not a canonical primitive: {kind!r}")
