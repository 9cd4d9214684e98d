"""``indoor``: a room with shelves, boxes, mirrors, glass and (often) textureless walls.

Disparity targeting: the back wall stands at the far depth; side walls, floor and
ceiling are placed so that where the view sees them their depth is at least the near
depth (a wall at x = X is seen at depth fx * X / (u - cx) >= near at the image edge);
furniture lies between the two depths.
"""

from __future__ import annotations

import numpy as np

from scenes import material_library as lib
from scenes.families.common import (
    apply_weather,
    integer,
    material,
    sample_rig,
    target_depths,
)
from scenes.families.config import FAR_FRACTION, FamilyConfig
from scenes.placement import facing_camera, half_extent_at, pose


def _wall(name, normal, centre, half, mat) -> dict:
    return {"name": name, "shape": {"type": "rectangle"}, "material": mat.model_dump(mode="json"),
            "to_world": pose(facing_camera(normal), (half[0], half[1], 1.0), centre)}


def sample(cfg: FamilyConfig, rng: np.random.Generator) -> tuple[dict, dict]:
    """One scene dict and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    p = cfg.indoor
    far = depths.far * FAR_FRACTION  # >= near (config validation)
    # Room half-sizes: large enough that side walls, floor and ceiling are >= near deep
    # wherever they are seen, and cover the frustum at the back wall.
    xl, xr, yt, yb = (abs(v) for v in half_extent_at(rig, depths.near))
    fx0, fx1, fy0, fy1 = (abs(v) for v in half_extent_at(rig, far))
    left, right = max(xl * 1.02, 1.0), max(xr * 1.02, 1.0)
    top, floor = max(yt * 1.02, 1.0), max(yb * 1.02, 0.8)
    plain = rng.random() < p.textureless_walls
    def wall_mat():
        return lib.textureless(rng) if plain else lib.matte_plastic(rng, True)
    half_w, half_h = max(left, right, fx0, fx1) * 1.05, max(top, floor, fy0, fy1) * 1.05
    objects = [
        _wall("back_wall", [0, 0, -1], [0, 0, far], (half_w, half_h), wall_mat()),
        _wall("left_wall", [1, 0, 0], [-left, 0, far / 2], (far / 2, half_h), wall_mat()),
        _wall("right_wall", [-1, 0, 0], [right, 0, far / 2], (far / 2, half_h), wall_mat()),
        _wall("floor", [0, -1, 0], [0, floor, far / 2], (half_w, far / 2),
              lib.matte_plastic(rng, True)),
        _wall("ceiling", [0, 1, 0], [0, -top, far / 2], (half_w, far / 2), wall_mat()),
    ]
    span = far - depths.near
    for k in range(integer(p.shelves, rng)):  # a shelf unit against a side wall
        side = -1 if rng.random() < 0.5 else 1
        x_wall = -left if side < 0 else right
        depth_c = float(rng.uniform(depths.near + 0.3 * span, far - 0.1 * span))
        w, h, d = 0.3, float(rng.uniform(0.8, 1.8)), float(min(0.8, 0.15 * span))
        for j, y in enumerate(np.linspace(floor - 0.05, floor - h, 4)):
            objects.append({"name": f"shelf{k}_{j}", "shape": {"type": "cube"},
                            "to_world": pose(None, (w / 2, 0.02, d / 2),
                                             (x_wall - side * w / 2, y, depth_c)),
                            "material": lib.matte_plastic(rng, True).model_dump(mode="json")})
    for k in range(integer(p.objects, rng)):  # boxes and balls on the floor
        size = float(rng.uniform(0.1, 0.35)) * min(1.0, span)
        z = float(rng.uniform(depths.near + size, far - size))
        x = float(rng.uniform(-left + size, right - size))
        mat = material(cfg.materials, rng).model_dump(mode="json")
        kind = "sphere" if rng.random() < 0.4 else "cube"
        objects.append({"name": f"thing{k}", "shape": {"type": kind}, "material": mat,
                        "to_world": pose(facing_camera([rng.uniform(-1, 1), 0, -1])
                                         if kind == "cube" else None, (size,) * 3,
                                         (x, floor - size, z))})
    if rng.random() < p.mirror:
        z = float(rng.uniform(depths.near + 0.4 * span, far - 0.05 * span))
        objects.append(_wall("mirror", [1, 0, 0], [-left + 0.01, floor - 1.2, z],
                             (min(0.6, 0.1 * span), 0.5), lib.mirror()))
    if rng.random() < p.glass:
        z = float(rng.uniform(depths.near + 0.1 * span, far - 0.3 * span))
        objects.append(_wall("glass_pane", [rng.uniform(-0.3, 0.3), 0, -1],
                             [float(rng.uniform(-0.5, 0.5)), floor - 0.6, z],
                             (0.4, 0.5), lib.glass_pane()))
    lamps = [np.array([float(rng.uniform(-left, right)) * 0.5, -top + 0.1,
                       float(rng.uniform(depths.near, far))]) for _ in range(2)]
    lights = [{"type": "constant", "radiance": float(rng.uniform(0.2, 0.5))}] + [
        {"type": "point", "position": lamp.tolist(),
         "intensity": float(rng.uniform(0.1, 0.3)) * far**2} for lamp in lamps]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, [])
    scene = {"rig": rig.model_dump(mode="json"), "objects": objects, "lights": lights,
             "render": {"spp": cfg.spp, "max_depth": cfg.max_depth}, **extra}
    return scene, {"textureless_walls": plain, **params}
