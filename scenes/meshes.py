"""Triangle meshes for ``shape.type == "mesh"``: loading files and wrapping trimesh objects."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from scenes.errors import SpecError
from scenes.spec import ShapeSpec
from scenes.strict import resolve_path


@dataclass(frozen=True)
class TriangleMesh:
    """Object-space triangles.

    Attributes:
        vertices: (V, 3) float64, metres.
        faces: (F, 3) int64 vertex indices, counter-clockwise seen from the front.
        uv: (V, 2) float64 texture coordinates in [0, 1], or None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None

    def transformed(self, to_world: np.ndarray) -> np.ndarray:
        """(V, 3) float64 vertices after the 4x4 affine ``to_world``."""
        return self.vertices @ to_world[:3, :3].T + to_world[:3, 3]


def shape_from_trimesh(mesh: trimesh.Trimesh) -> ShapeSpec:
    """An inline mesh shape from a trimesh object (its arrays copied, no lists made)."""
    return ShapeSpec(type="mesh", vertices=mesh.vertices, faces=mesh.faces)


def box_projected(mesh: TriangleMesh) -> TriangleMesh:
    """``mesh`` if it has texture coordinates, else its triangles with box-projected ones
    (per face corner: every face gets its own three vertices, at the same positions, so
    the surface is unchanged). Both backends texture a UV-less mesh through this.

    Each face is projected along the axis its normal is closest to, onto the other two
    axes; coordinates are measured from the mesh's bounding-box corner in units of its
    largest extent, so one UV unit spans the whole mesh (as UV [0, 1] spans a primitive).
    """
    if mesh.uv is not None:
        return mesh
    vertices, faces = mesh.vertices, mesh.faces
    corners = vertices[faces]  # (F, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    axis = np.argmax(np.abs(normal), axis=1)
    lo = vertices.min(axis=0)
    extent = max(float(np.ptp(vertices, axis=0).max()), 1e-12)
    planes = np.array([[1, 2], [2, 0], [0, 1]])[axis]  # the two axes other than ``axis``
    local = (corners - lo) / extent
    uv = np.take_along_axis(local, planes[:, None, :].repeat(3, 1), axis=2)
    return TriangleMesh(corners.reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3),
                        uv.reshape(-1, 2))


def load_mesh(shape: ShapeSpec, base_dir: Path | None, field: str = "shape") -> TriangleMesh:
    """Triangles of a mesh shape (file through trimesh, or inline arrays), validated.

    Raises :class:`SpecError` naming the file or field when the file is missing,
    unreadable, empty, or has faces that index missing vertices or non-finite vertices.
    """
    if shape.path is not None:
        path = resolve_path(shape.path, base_dir)
        name = f"{field}.path: {shape.path}"  # errors name the field and the file
        if not path.is_file():
            raise SpecError(f"{field}.path: mesh file not found: {name}")
        try:
            loaded = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types for malformed files
            why = str(exc).splitlines()[0] if str(exc) else ""
            raise SpecError(f"{name}: cannot read mesh ({type(exc).__name__}: {why})") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise SpecError(f"{name}: mesh file holds no triangles")
        vertices = np.asarray(loaded.vertices, dtype=np.float64)
        faces = np.asarray(loaded.faces, dtype=np.int64)
        uv = getattr(loaded.visual, "uv", None)
        uv = None if uv is None or len(uv) != len(vertices) else np.asarray(uv, np.float64)
    else:
        name = field
        vertices, faces = shape.vertices, shape.faces  # (V, 3) float64, (F, 3) int64
        uv = None
    if len(faces) == 0 or len(vertices) < 3:
        raise SpecError(f"{name}: mesh has no triangles")
    if not np.all(np.isfinite(vertices)):
        raise SpecError(f"{name}: mesh has non-finite vertex coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise SpecError(f"{name}: mesh faces index vertices that do not exist")
    return TriangleMesh(vertices, faces, uv)
