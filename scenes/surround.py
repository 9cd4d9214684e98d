"""Textured surroundings that close a scene around the camera.

Mirrors, metal and glass show what lies around and behind the camera. With nothing
there but the environment light, a mirror facing the camera shows a flat, textureless
panel, which tests no matcher. :func:`surround` adds textured walls behind the camera
and on both sides, so every reflection and refraction sees texture. The walls stand
where the camera does not see them directly, and the scene stays open above so that
sky light still comes in.

Scenes are in the left camera frame: x right, y down, z forward, metres.
"""

from __future__ import annotations

import numpy as np

from scenes import material_library as lib
from scenes.placement import facing_camera, pose
from scenes.spec import ObjectSpec, ShapeSpec


def _wall(name: str, normal, centre, half, rng: np.random.Generator) -> ObjectSpec:
    return ObjectSpec(name=name, shape=ShapeSpec(type="rectangle"),
                      material=lib.matte_plastic(rng, True),
                      to_world=pose(facing_camera(normal), (half[0], half[1], 1.0), centre))


def surround(rng: np.random.Generator, half_width: float, floor: float, height: float,
             behind: float, front: float) -> list[ObjectSpec]:
    """Three textured matte walls around the camera (``surround_*`` objects).

    One wall behind the camera at ``z = -behind``, and two side walls at
    ``x = -half_width`` and ``x = +half_width`` from ``z = -behind`` to ``z = front``.
    Each rises from the floor at ``y = floor`` to ``y = floor - height``. The walls face
    inwards. Their textures (:func:`scenes.material_library.matte_plastic`) come from
    ``rng``, three draws.
    """
    y = floor - height / 2
    depth = (front + behind) / 2
    return [
        _wall("surround_behind", [0, 0, 1], [0, y, -behind], (half_width, height / 2), rng),
        _wall("surround_left", [1, 0, 0], [-half_width, y, (front - behind) / 2],
              (depth, height / 2), rng),
        _wall("surround_right", [-1, 0, 0], [half_width, y, (front - behind) / 2],
              (depth, height / 2), rng),
    ]
