"""``street``: a driving-like view down a road with kerbs, sidewalks, buildings, poles,
wires, trees, fences, cars and puddles, in any weather.

Built in the builders' local frame (x right, y forward along the road, z up, ground at
z = 0) and mapped to the camera frame by ``Z_UP_TO_WORLD`` after lifting the camera to
``camera_height``. Disparity targeting: a building closes the road at the far depth;
the camera height is chosen so that the ground seen by the bottom image row is at
least the near depth away; side buildings stand far enough out that they are never
nearer than the near depth where they are seen; everything else lies between.
"""

from __future__ import annotations

import numpy as np

from scenes import material_library as lib
from scenes.builders import Z_UP_TO_WORLD, building, cables, car, chain_link_fence, pole, road, tree
from scenes.families.common import (
    apply_weather,
    integer,
    part_object,
    sample_rig,
    target_depths,
)
from scenes.families.config import FAR_FRACTION, FamilyConfig
from scenes.families.roles import role_material
from scenes.placement import half_extent_at
from scenes.spec import MaterialSpec
from scenes.weather import daylight


def _at(x: float, y: float, heading: float = 0.0, lift: float = 0.0) -> np.ndarray:
    """4x4 placement in the local z-up street frame (rotation about z, then offset)."""
    c, s = np.cos(heading), np.sin(heading)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [x, y, lift]
    return m


def sample(cfg: FamilyConfig, rng: np.random.Generator) -> tuple[dict, dict]:
    """One scene dict and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    p = cfg.street
    near, far = depths.near, depths.far * FAR_FRACTION  # far - near >= MIN_DEPTH_SPAN
    wet = rng.random() < cfg.weather.rain
    snowy = rng.random() < cfg.weather.snow
    # Camera height: the bottom row sees the ground at fy * h / (H - cy) >= near.
    h = min(1.6, 0.98 * near * (rig.height - rig.cy) / rig.fy)
    xl, xr, _, _ = half_extent_at(rig, near)
    road_half = 3.5
    side = max(max(abs(xl), xr) * 1.05, road_half + 2.5)  # building fronts at |x| = side
    # street frame (z up, ground at z = 0) -> camera frame: lower by h, then Z_UP_TO_WORLD
    street_to_world = Z_UP_TO_WORLD.copy()
    street_to_world[:3, 3] = Z_UP_TO_WORLD[:3, :3] @ [0.0, 0.0, -h]

    parts: list[tuple[str, object, np.ndarray, MaterialSpec]] = []

    def add(name: str, built, placement: np.ndarray) -> None:
        for part in built:
            mat = role_material(part.role, rng, wet=wet, snow=snowy)
            parts.append((f"{name}_{part.name}", part, street_to_world @ placement, mat))

    add("road", road(length=far, road_width=2 * road_half,
                     sidewalk_width=side - road_half - 0.15), np.eye(4))
    for k, x in enumerate((-side - 6.0, side + 6.0)):  # buildings lining the street
        y = near
        while y < far - 4.0:
            depth = float(min(rng.uniform(6, 14), far - y))
            add(f"side{k}_{int(y)}", building(width=12.0, depth=depth,
                                              height=float(rng.uniform(8, 20))),
                _at(x, y + depth / 2))
            y += depth + float(rng.uniform(0.0, 1.5))
    add("end", building(width=6 * side + 30, depth=4.0, height=30.0), _at(0.0, far + 2.0))
    n_poles = integer(p.poles, rng)
    pole_ys = np.sort(rng.uniform(near + 1.0, far - 2.0, n_poles))
    pole_x = road_half + 0.6
    for k, y in enumerate(pole_ys):
        add(f"pole{k}", pole(height=8.0, kind="street_light" if k % 2 else "utility",
                             heading=np.pi if k % 2 else np.pi / 2), _at(pole_x, float(y)))
    if rng.random() < p.wires and n_poles >= 2:
        for k in range(n_poles - 1):
            radius = float(rng.uniform(0.005, 0.02))
            add(f"wire{k}", cables(start=[pole_x, float(pole_ys[k]), 7.8],
                                   end=[pole_x, float(pole_ys[k + 1]), 7.8], radius=radius,
                                   sag=float(rng.uniform(0.2, 0.8)), wires=3, spacing=0.6),
                np.eye(4))
    for k in range(integer(p.trees, rng)):
        add(f"tree{k}", tree(rng=rng, trunk_height=float(rng.uniform(2, 4))),
            _at(-road_half - 1.2, float(rng.uniform(near + 2.0, far - 3.0))))
    if rng.random() < p.fence:
        y0 = float(rng.uniform(near + 0.5, max(near + 0.6, far - 12.0)))
        add("fence", chain_link_fence(length=min(10.0, far - y0 - 0.5), height=1.5),
            _at(-side + 0.3, y0, heading=np.pi / 2))
    cars = []
    for k in range(integer(p.cars, rng)):
        y = float(rng.uniform(near + 3.0, far - 3.0))
        x = float(rng.choice([-1, 1]) * road_half * 0.5)
        add(f"car{k}", car(), _at(x, y, heading=0.0 if x > 0 else np.pi))
        cars.append((x, y))
    objects = [part_object(name, part, placement, mat) for name, part, placement, mat in parts]
    if wet:
        for k in range(3):
            objects.append(_puddle(k, rng, road_half, near, far, h))

    # one environment emitter: sun and sky (70 %) or an overcast constant sky
    lights = (daylight(rng) if rng.random() < 0.7 else
              [{"type": "constant", "radiance": float(rng.uniform(0.5, 1.2))}])
    # lamps at the street-light heads, headlights of the cars (in the camera frame)
    lamps = [np.array([pole_x - 2.0, h - 7.9, float(y)]) for y in pole_ys[1::2]]
    heads = [(np.array([x, h - 0.7, y - 2.3 * np.sign(x)]),
              np.array([x, h, y - 20 * np.sign(x)])) for x, y in cars]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, heads)
    scene = {"rig": rig.model_dump(mode="json"), "objects": objects, "lights": lights,
             "render": {"spp": cfg.spp, "max_depth": cfg.max_depth}, **extra}
    return scene, {"camera_height_m": h, "cars": len(cars), "poles": n_poles, "wet": wet,
                   "snow_cover": snowy, **params}


def _puddle(k: int, rng: np.random.Generator, road_half: float, near: float, far: float,
            h: float) -> dict:
    rx, rz = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.3, 0.8))
    z = float(rng.uniform(near + rz, far - rz))
    # a disk lying on the road (normal up = -y in the camera frame), 5 mm above it
    return {"name": f"puddle{k}", "shape": {"type": "disk"},
            "material": lib.puddle().model_dump(mode="json"),
            "to_world": [[rx, 0, 0, float(rng.uniform(-road_half, road_half) * 0.7)],
                         [0, 0, -1, h - 0.005], [0, rz, 0, z], [0, 0, 0, 1]]}

