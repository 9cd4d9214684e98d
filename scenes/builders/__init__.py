"""Geometry builders on trimesh: cables, fences, street furniture, buildings, trees and
FlyingThings-style shapes, each returning a list of :class:`MeshPart`.

Local frame of every builder: right-handed, x right, y forward (away from the camera),
z up, ground at z = 0, metres; :data:`Z_UP_TO_WORLD` maps it into the project's world
frame (x right, y down, z forward). Builders take keyword arguments only, draw randomness
from an explicit ``numpy.random.Generator`` where they use any, and return closed meshes
with outward winding; parts of thin structures carry the ``"thin"`` tag. Turn a part into
a scene object with :func:`scenes.meshes.shape_from_trimesh`. See docs/builders.md.
"""

from scenes.builders.buildings import FACADES, PARAPETS, building
from scenes.builders.cables import cables, catenary_constant, catenary_points, catenary_sag
from scenes.builders.fences import (
    chain_link_fence,
    perforated_panel,
    perforation_centres,
    railing,
)
from scenes.builders.flying import KINDS as FLYING_KINDS
from scenes.builders.flying import flying_shape, smooth_warp
from scenes.builders.parts import ROLES, Z_UP_TO_WORLD, MeshPart, radius_for_pixel_width
from scenes.builders.urban import car, pole, road
from scenes.builders.vegetation import bush, tree

__all__ = [
    "FACADES",
    "FLYING_KINDS",
    "PARAPETS",
    "ROLES",
    "Z_UP_TO_WORLD",
    "MeshPart",
    "building",
    "bush",
    "cables",
    "car",
    "catenary_constant",
    "catenary_points",
    "catenary_sag",
    "chain_link_fence",
    "flying_shape",
    "perforated_panel",
    "perforation_centres",
    "pole",
    "radius_for_pixel_width",
    "railing",
    "road",
    "smooth_warp",
    "tree",
]
