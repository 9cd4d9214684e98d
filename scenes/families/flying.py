"""``flying``: FlyingThings3D-like random objects in front of a textured backdrop.

Disparity targeting: the backdrop stands at the far depth of the requested range and
every object's bounding sphere lies between the near and far depths. Objects (12-30 by
default) are drawn at log-uniform depths over the range, with log-uniform sizes relative
to the view width at their depth; their centres may lie outside the frame
(``flying.outside``), so many are cut by the image border.
"""

from __future__ import annotations

import numpy as np

from scenes.builders import Z_UP_TO_WORLD, flying_shape
from scenes.families.common import (
    apply_weather,
    environment_light,
    family_scene,
    integer,
    log_uniform,
    material,
    part_object,
    sample_rig,
    target_depths,
    uniform,
)
from scenes.families.config import FAR_FRACTION, FamilyConfig, Range
from scenes.material_library import matte_plastic
from scenes.placement import DepthRange, frustum_point, half_extent_at, pose, random_rotation
from scenes.spec import ObjectSpec, RigSpec, SceneSpec, ShapeSpec
from scenes.tags import THIN


def object_depth(cfg: FamilyConfig, rig: RigSpec, depths: DepthRange,
                 rng: np.random.Generator) -> float:
    """Camera-z of an object: log-uniform over ``depths`` (``flying.depth: log``) or at a
    disparity uniform over ``cfg.disparity`` (``flying.depth: disparity``)."""
    if cfg.flying.depth == "disparity":
        return rig.fx * rig.baseline / (uniform(cfg.disparity, rng) + rig.doffs)
    return log_uniform(Range(low=depths.near, high=depths.far), rng)


def sample(cfg: FamilyConfig, rng: np.random.Generator) -> tuple[SceneSpec, dict]:
    """One scene and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    far = depths.far * FAR_FRACTION  # >= near (config validation)
    x0, x1, y0, y1 = half_extent_at(rig, far)
    objects = [ObjectSpec(name="backdrop", shape=ShapeSpec(type="rectangle"),
                          to_world=pose(None, ((x1 - x0) * 0.6, (y1 - y0) * 0.6, 1.0),
                                        ((x0 + x1) / 2, (y0 + y1) / 2, far)),
                          material=matte_plastic(rng, True))]
    n = integer(cfg.flying.objects, rng)
    for k in range(n):
        # depth log-uniform (or uniform in disparity) over the range; size a log-uniform
        # fraction of the view width at that depth, capped by the depth range
        # (config.smallest_flying_object keeps it >= MIN_OBJECT_SIZE); the bounding
        # sphere (radius <= size) stays inside [near, far]
        z = object_depth(cfg, rig, depths, rng)
        size = log_uniform(cfg.flying.size, rng) * (x1 - x0) / far * z
        size = min(size, 0.45 * (depths.far - depths.near))
        z = float(np.clip(z, depths.near + size, depths.far - size))
        centre = frustum_point(rig, z, rng, margin=-cfg.flying.outside)
        mat = material(cfg.materials, rng)
        if rng.random() < cfg.flying.thin_fraction:
            r, length = size * 0.02, size * 1.8
            rot = random_rotation(rng)  # the cylinder's axis is its local z, z in [0, 1]
            objects.append(ObjectSpec(name=f"rod{k}", shape=ShapeSpec(type="cylinder"),
                                      tags=[THIN], material=mat, to_world=pose(
                                          rot, (r, r, length), centre - rot[:, 2] * length / 2)))
            continue
        part = flying_shape(rng=rng, size=1.0)[0]
        placement = np.asarray(pose(random_rotation(rng), (size,) * 3, centre))
        objects.append(part_object(f"shape{k}", part, placement @ Z_UP_TO_WORLD, mat))
    lights = [environment_light(cfg, rng)  # the world light: an HDR map or a constant
              or {"type": "constant", "radiance": float(rng.uniform(0.6, 1.2))}]
    if rng.random() < 0.5:
        lights.append({"type": "point", "position": frustum_point(rig, depths.near, rng).tolist(),
                       "intensity": float(rng.uniform(2, 8)) * depths.near**2})
    lamps = [frustum_point(rig, float(rng.uniform(depths.near, far)), rng) for _ in range(3)]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, [])
    return family_scene(cfg, rig, objects, lights, extra), {"objects": n, **params}
