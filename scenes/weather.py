"""Weather and lighting conditions as scene-description pieces (seeded): objects as
``ObjectSpec``, lights and fog as dicts.

* fog / haze: :func:`fog` gives the ``SceneSpec.fog`` dict (homogeneous medium).
* rain: :func:`rain_streaks` (thin transparent streaks, tagged ``particle``), plus wet
  materials and puddles chosen by the families (scenes/material_library.py).
* snow: :func:`snow_flakes` (small white particles); snow cover is a material choice.
* lens droplets: :func:`lens_droplets` puts water drops a few centimetres in front of
  each camera, tagged ``particle`` and ``view0`` or ``view1``: left and right differ.
* night: :func:`night_lights` (street lamps, headlights, a dark sky).
* daylight: :func:`daylight` (Mitsuba's sun/sky).

Particles never enter the geometric ground truth; they set the PARTICLE bit.
"""

from __future__ import annotations

import numpy as np
import trimesh

from scenes.material_library import glass
from scenes.meshes import shape_from_trimesh
from scenes.placement import facing_camera, frustum_point, pose, random_rotation
from scenes.spec import MaterialSpec, ObjectSpec, RigSpec, ShapeSpec
from scenes.tags import PARTICLE, VIEW_TAGS

#: Mitsuba's sky radiance is dim next to its sun in our exposure units: lift the sky so
#: shadowed surfaces stay visible at exposure 0.
SKY_SCALE = 4.0
_FLAKE = trimesh.creation.icosphere(subdivisions=1, radius=1.0)


def fog(density: float, albedo: float = 0.98, radius: float = 60.0) -> dict:
    """``SceneSpec.fog``: extinction ``density`` in 1/m (visibility ~ 3 / density)."""
    return {"density": float(density), "albedo": [float(albedo)] * 3, "radius": float(radius)}


def _water() -> MaterialSpec:
    return glass().updated(ior=1.33)


def rain_streaks(rig: RigSpec, rng: np.random.Generator, count: int, near: float, far: float,
                 length: float = 0.12, radius: float = 0.0015, wind: float = 0.15
                 ) -> list[ObjectSpec]:
    """``count`` rain streaks (open cylinders along the fall direction, slanted by
    ``wind`` radians) at depths in [near, far], inside the left view, sharing one shape
    and one material."""
    out = []
    shape, water = ShapeSpec(type="cylinder"), _water()
    tilt = np.array([np.sin(wind), np.cos(wind), 0.0])  # falling: +y is down
    for k in range(count):
        centre = frustum_point(rig, float(rng.uniform(near, far)), rng)
        axis_rot = facing_camera(tilt + rng.normal(0, 0.02, 3))  # local z -> fall axis
        out.append(ObjectSpec(name=f"rain{k}", shape=shape, tags=[PARTICLE], material=water,
                              to_world=pose(axis_rot, (radius, radius, length),
                                            centre - axis_rot[:, 2] * length / 2)))
    return out


def snow_flakes(rig: RigSpec, rng: np.random.Generator, count: int, near: float, far: float,
                size: tuple[float, float] = (0.004, 0.012)) -> list[ObjectSpec]:
    """``count`` snow flakes (white low-poly spheres) at depths in [near, far], all
    sharing one shape and one material."""
    shape = shape_from_trimesh(_FLAKE)
    material = MaterialSpec(base_color=[0.95, 0.95, 0.97], roughness=0.8)
    return [ObjectSpec(name=f"flake{k}", shape=shape, tags=[PARTICLE], material=material,
                       to_world=pose(random_rotation(rng), (float(rng.uniform(*size)),) * 3,
                                     frustum_point(rig, float(rng.uniform(near, far)), rng)))
            for k in range(count)]


def lens_droplets(rig: RigSpec, rng: np.random.Generator, per_view: int,
                  distance: tuple[float, float] = (0.02, 0.05),
                  radius: tuple[float, float] = (0.001, 0.004)) -> list[ObjectSpec]:
    """Water drops just in front of each camera (``view0`` / ``view1`` objects)."""
    out = []
    for view in (0, 1):
        centre = np.array([rig.baseline * view, 0.0, 0.0])
        for k in range(per_view):
            z = float(rng.uniform(*distance))
            p = frustum_point(rig, z, rng, margin=0.05) + centre
            r = float(rng.uniform(*radius))
            out.append(ObjectSpec(name=f"droplet{view}_{k}", shape=ShapeSpec(type="sphere"),
                                  tags=[PARTICLE, VIEW_TAGS[view]], material=_water(),
                                  to_world=pose(None, (r, r, r), p)))
    return out


def night_lights(lamps: list[np.ndarray], headlights: list[tuple[np.ndarray, np.ndarray]],
                 rng: np.random.Generator, sky: float = 0.003) -> list[dict]:
    """Street lamps (warm point lights at ``lamps``), headlight pairs (spots from
    position towards target) and a dark constant sky."""
    lights: list[dict] = [{"type": "constant", "radiance": [sky * 0.6, sky * 0.7, sky]}]
    for p in lamps:
        power = float(rng.uniform(15, 40))
        lights.append({"type": "point", "position": [float(x) for x in p],
                       "intensity": [power, power * 0.8, power * 0.55]})
    for position, target in headlights:
        lights.append({"type": "spot", "position": [float(x) for x in position],
                       "target": [float(x) for x in target], "intensity": 60.0,
                       "cutoff_angle": 25.0, "beam_width": 15.0})
    return lights


def daylight(rng: np.random.Generator) -> list[dict]:
    """Sun and sky from a random direction above the horizon (world up = -y)."""
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = rng.uniform(np.radians(15), np.radians(70))
    d = [np.cos(elevation) * np.cos(azimuth), -np.sin(elevation),
         np.cos(elevation) * np.sin(azimuth)]
    return [{"type": "sunsky", "sun_direction": [float(x) for x in d],
             "turbidity": float(rng.uniform(2, 6)), "sun_scale": 1.0,
             "sky_scale": SKY_SCALE}]

