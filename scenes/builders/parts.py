"""Shared types of the geometry builders: parts, material roles, frames and thin-wire sizing.

Builders work in a local frame: right-handed, x right, y forward (away from the camera),
z up, ground at z = 0, metres. :data:`Z_UP_TO_WORLD` takes that frame into the project's
world frame (OpenCV-like: x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

#: Material slots a part can name; the caller maps each role to a material.
ROLES = ("wire", "metal", "paint", "glass", "concrete", "asphalt", "kerb", "wood", "bark",
         "leaf", "plastic", "rubber", "brick", "frame", "fabric", "mirror", "plaster")

#: 4x4 affine taking builder-local (x, y, z) to world (x, -z, y); rotation, det +1.
Z_UP_TO_WORLD = np.array([[1.0, 0.0, 0.0, 0.0],
                          [0.0, 0.0, -1.0, 0.0],
                          [0.0, 1.0, 0.0, 0.0],
                          [0.0, 0.0, 0.0, 1.0]])
Z_UP_TO_WORLD.setflags(write=False)


@dataclass(frozen=True)
class MeshPart:
    """One builder output: a closed triangle mesh in the local frame with a material role.

    Attributes:
        name: object name, unique within one builder call (``"<prefix>_<part>"``).
        mesh: triangles; vertices (V, 3) float64 metres, faces (F, 3) int64, outward winding.
        role: material slot, one of :data:`ROLES`.
        tags: object tags for the scene description, e.g. ``("thin",)``.
    """

    name: str
    mesh: trimesh.Trimesh
    role: str
    tags: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"MeshPart {self.name!r}: unknown role {self.role!r} "
                             f"(one of {', '.join(ROLES)})")
        if not isinstance(self.tags, tuple):
            raise TypeError(f"MeshPart {self.name!r}: tags must be a tuple of str")


def radius_for_pixel_width(width_px: float, depth_m: float, fx_px: float) -> float:
    """Radius (metres) of a cylinder whose silhouette is ``width_px`` pixels wide.

    The cylinder lies at camera-z depth ``depth_m`` (metres), seen by a pinhole with focal
    length ``fx_px`` (pixels); small-angle exact: ``width_px * depth_m / fx_px / 2``.
    """
    if width_px <= 0 or depth_m <= 0 or fx_px <= 0:
        raise ValueError("radius_for_pixel_width: width_px, depth_m and fx_px must be > 0 "
                         f"(got {width_px}, {depth_m}, {fx_px})")
    return width_px * depth_m / fx_px / 2.0
