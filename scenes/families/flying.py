"""``flying``: FlyingThings3D-like random objects in front of a textured backdrop.

Disparity targeting: the backdrop stands at the far depth of the requested range and
every object's bounding sphere lies between the near and far depths, inside the view.
"""

from __future__ import annotations

import numpy as np

from scenes.builders import Z_UP_TO_WORLD, flying_shape
from scenes.families.common import (
    apply_weather,
    integer,
    material,
    part_object,
    sample_rig,
    target_depths,
    uniform,
)
from scenes.families.config import FAR_FRACTION, FamilyConfig
from scenes.material_library import matte_plastic
from scenes.placement import frustum_point, half_extent_at, pose, random_rotation


def sample(cfg: FamilyConfig, rng: np.random.Generator) -> tuple[dict, dict]:
    """One scene dict and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    far = depths.far * FAR_FRACTION  # >= near (config validation)
    x0, x1, y0, y1 = half_extent_at(rig, far)
    objects = [{"name": "backdrop", "shape": {"type": "rectangle"},
                "to_world": pose(None, ((x1 - x0) * 0.6, (y1 - y0) * 0.6, 1.0),
                                 ((x0 + x1) / 2, (y0 + y1) / 2, far)),
                "material": matte_plastic(rng, True).model_dump(mode="json")}]
    n = integer(cfg.flying.objects, rng)
    for k in range(n):
        # size is a fraction of the far depth's view width, capped by the depth range
        # (config.smallest_flying_object keeps it >= MIN_OBJECT_SIZE)
        size = uniform(cfg.flying.size, rng) * (x1 - x0) * 0.3
        size = min(size, 0.45 * (depths.far - depths.near))
        z = float(rng.uniform(depths.near + size, depths.far - size))
        centre = frustum_point(rig, z, rng, margin=0.05)
        mat = material(cfg.materials, rng)
        if rng.random() < cfg.flying.thin_fraction:
            r, length = size * 0.02, size * 1.8
            rot = random_rotation(rng)  # the cylinder's axis is its local z, z in [0, 1]
            objects.append({"name": f"rod{k}", "shape": {"type": "cylinder"}, "tags": ["thin"],
                            "to_world": pose(rot, (r, r, length), centre - rot[:, 2] * length / 2),
                            "material": mat.model_dump(mode="json")})
            continue
        part = flying_shape(rng=rng, size=1.0)[0]
        placement = np.asarray(pose(random_rotation(rng), (size,) * 3, centre))
        objects.append(part_object(f"shape{k}", part, placement @ Z_UP_TO_WORLD, mat))
    lights = [{"type": "constant", "radiance": float(rng.uniform(0.6, 1.2))}]
    if rng.random() < 0.5:
        lights.append({"type": "point", "position": frustum_point(rig, depths.near, rng).tolist(),
                       "intensity": float(rng.uniform(2, 8)) * depths.near**2})
    lamps = [frustum_point(rig, float(rng.uniform(depths.near, far)), rng) for _ in range(3)]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, [])
    scene = {"rig": rig.model_dump(mode="json"), "objects": objects, "lights": lights,
             "render": {"spp": cfg.spp, "max_depth": cfg.max_depth}, **extra}
    return scene, {"objects": n, **params}
