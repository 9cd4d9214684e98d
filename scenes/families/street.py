"""``street``: a driving-like view down a road with traffic lanes, parking lanes (parallel
or angled parked cars), kerbs, sidewalks, buildings of varied facades (storeys, window
grids, shop windows, balconies, setbacks, materials), poles, wires, signs, trees, bushes,
fences, cars and puddles, in any weather.

Built in the builders' local frame (x right, y forward along the road, z up, ground at
z = 0) and mapped to the camera frame by ``Z_UP_TO_WORLD`` after lifting the camera to
``camera_height``. Disparity targeting: buildings close the road at the far depth; the
camera height is chosen so that the ground seen by the bottom image row is at least the
near depth away; side buildings stand far enough out that they are never nearer than the
near depth where they are seen, and start at the near depth; everything else (cars
within ``CAR_HALF_DIAGONAL`` of their centre, 3 m inside both ends) lies between.
"""

from __future__ import annotations

from collections import Counter
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, Field, model_validator

from scenes import material_library as lib
from scenes.builders import (
    PARAPETS,
    Z_UP_TO_WORLD,
    building,
    bush,
    cables,
    car,
    chain_link_fence,
    pole,
    road,
    tree,
)
from scenes.families.common import (
    apply_weather,
    choose,
    environment_light,
    family_scene,
    integer,
    part_object,
    sample_rig,
    target_depths,
    uniform,
)
from scenes.families.config import (
    FAR_FRACTION,
    Count,
    Family,
    FamilyConfigBase,
    Prob,
    Range,
    default_range,
    inside,
    weights_model,
)
from scenes.families.pieces import Piece, block, rod, scaled, upright
from scenes.families.roles import role_material, sized
from scenes.placement import half_extent_at
from scenes.spec import MaterialSpec, ObjectSpec, SceneSpec, ShapeSpec
from scenes.strict import Strict
from scenes.weather import daylight

#: Half the corner-to-corner length (m) a street car may have: cars stand this far inside
#: both ends of the depth range (StreetConfig.min_depth_span) whichever way they are turned.
CAR_HALF_DIAGONAL = 3.0

FacadeMaterials = weights_model(
    "FacadeMaterials", __name__, "Wall materials of street buildings; ``glass``: curtain walls "
    "(full-storey glazing).", brick=1.0, concrete=1.0, plaster=1.0, glass=0.3)
Parking = weights_model("Parking", __name__,
                        "Parking arrangement along each kerb (drawn per side).",
                        none=0.3, parallel=0.45, angled=0.25)


class StreetParams(Strict):
    """``street`` draws (docs/scenes.md, Street); lengths in metres.

    Road: ``lanes`` per direction of ``lane_width``, ``sidewalk`` width (widened where the
    near depth needs), a parking lane per side drawn from ``parking`` with up to
    ``parked`` cars (angled ones at ``parking_angle_deg`` to the kerb), ``cars`` more in
    the traffic lanes; every car's size from ``car_length`` / ``car_width`` /
    ``car_height``. Buildings: ``storeys`` of ``storey_height``, window bays
    ``bay_width`` apart, wall material from ``facade``; ``balconies``, ``setbacks``
    (an upper block set back from the street) and ``shopfronts`` (ground-floor shop
    windows) are shares of buildings. Street furniture: ``poles`` (with ``wires`` between
    them), ``signs`` (posts with panels), ``trees`` (branching ``tree_levels`` times),
    ``bushes``, a chain-link ``fence``.
    """

    cars: Count = default_range(1, 4)
    lanes: Annotated[Range, AfterValidator(inside(1, 4))] = default_range(1, 2)
    lane_width: Annotated[Range, AfterValidator(inside(2.0, 5.0))] = default_range(3.0, 3.6)
    sidewalk: Annotated[Range, AfterValidator(inside(1.0, 10.0))] = default_range(2.0, 4.0)
    parking: Parking = Field(default_factory=Parking)
    parked: Count = default_range(2, 8)
    parking_angle_deg: Annotated[Range, AfterValidator(inside(20.0, 90.0))] = default_range(30, 90)
    car_length: Annotated[Range, AfterValidator(inside(3.0, 6.0))] = default_range(3.6, 5.0)
    car_width: Annotated[Range, AfterValidator(inside(1.4, 2.4))] = default_range(1.65, 1.95)
    car_height: Annotated[Range, AfterValidator(inside(1.2, 2.4))] = default_range(1.35, 1.9)
    poles: Count = default_range(2, 5)
    wires: Prob = 0.7
    signs: Count = default_range(1, 4)
    trees: Count = default_range(0, 3)
    tree_levels: Annotated[Range, AfterValidator(inside(1, 5))] = default_range(3, 4)
    bushes: Count = default_range(0, 6)
    fence: Prob = 0.3
    storeys: Annotated[Range, AfterValidator(inside(1, 30))] = default_range(2, 7)
    storey_height: Annotated[Range, AfterValidator(inside(2.4, 6.0))] = default_range(2.8, 3.8)
    bay_width: Annotated[Range, AfterValidator(inside(1.5, 8.0))] = default_range(2.2, 4.0)
    facade: FacadeMaterials = Field(default_factory=FacadeMaterials)
    balconies: Prob = 0.35
    setbacks: Prob = 0.3
    shopfronts: Prob = 0.4

    @model_validator(mode="after")
    def _cars_fit(self) -> StreetParams:
        if np.hypot(self.car_length.high, self.car_width.high) / 2 > CAR_HALF_DIAGONAL:
            raise ValueError(
                f"street.car_length high {self.car_length.high:g} and street.car_width high "
                f"{self.car_width.high:g} give cars longer than {2 * CAR_HALF_DIAGONAL:g} m "
                f"corner to corner (they stand {CAR_HALF_DIAGONAL:g} m inside the depth range)")
        return self


class StreetConfig(FamilyConfigBase):
    """A ``family: street`` config: the common blocks and ``street``. Its depth interval
    must span :attr:`min_depth_span` 6 m: cars stand 3 m inside both ends (trees 2 m /
    3 m, poles 1 m / 2 m, puddles < 1 m)."""

    min_depth_span = 6.0

    family: Literal["street"]
    street: StreetParams = Field(default_factory=StreetParams)

#: Across-street depth (m) of the buildings lining the street.
BLOCK_DEPTH = 12.0
#: Kerb width (m), as road() builds it.
KERB = 0.15


def _at(x: float, y: float, heading: float = 0.0, lift: float = 0.0) -> np.ndarray:
    """4x4 placement in the local z-up street frame (rotation about z, then offset)."""
    c, s = np.cos(heading), np.sin(heading)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [x, y, lift]
    return m


def _facade_style(p: StreetParams, rng: np.random.Generator, length: float
                  ) -> tuple[dict, int]:
    """``building`` keyword arguments of one building ``length`` m along its front (window
    grid, materials, shop windows, balconies; all but the height) and its storeys."""
    material = choose(p.facade, rng)
    fh, bay = uniform(p.storey_height, rng), uniform(p.bay_width, rng)
    storeys = integer(p.storeys, rng)
    if material == "glass":  # curtain wall: glazing over nearly the whole storey
        ww, wh, sill, recess = 0.9 * bay, 0.82 * fh, 0.08 * fh, 0.12
        wall, frame = "concrete", "metal"
    else:
        ww, wh = float(rng.uniform(0.35, 0.75)) * bay, float(rng.uniform(0.35, 0.6)) * fh
        sill, recess = float(rng.uniform(0.3, 0.7)) * (fh - wh), float(rng.uniform(0.12, 0.3))
        wall, frame = material, "frame"
    style = {"floor_height": fh, "bay_width": bay, "window_width": ww, "window_height": wh,
             "sill_height": sill, "recess": recess, "wall_role": wall, "frame_role": frame}
    if rng.random() < p.shopfronts:
        style["shopfront"] = (0.85 * bay, 0.72 * fh, 0.12 * fh)
    bays = int(length // bay)
    if material != "glass" and rng.random() < p.balconies and storeys >= 2 and bays:
        chosen = [(b, f) for b in range(bays) for f in range(1, storeys) if rng.random() < 0.5]
        if chosen:
            style.update(balconies=chosen, balcony_depth=float(rng.uniform(0.8, 1.4)),
                         parapet=str(rng.choice(PARAPETS)))
    return style, storeys


def _car_shape(p: StreetParams, rng: np.random.Generator) -> dict:
    """``car`` keyword arguments: saloon- to van-like proportions within the config."""
    cabin = float(rng.uniform(0.45, 0.85))
    room = 0.5 - cabin / 2
    return {"length": uniform(p.car_length, rng), "width": uniform(p.car_width, rng),
            "height": uniform(p.car_height, rng), "wheel_radius": float(rng.uniform(0.28, 0.38)),
            "clearance": float(rng.uniform(0.12, 0.22)), "roundness": float(rng.uniform(2.5, 6.0)),
            "body": float(rng.uniform(0.45, 0.6)), "cabin_length": cabin,
            "cabin_shift": float(rng.uniform(-room, room)), "subdivisions": 3}


def _parking_width(kind: str, angle: float, p: StreetParams) -> float:
    """Width (m) of a parking lane of ``kind`` for cars at ``angle`` (rad) to the kerb."""
    if kind == "none":
        return 0.0
    if kind == "parallel":
        return p.car_width.high + 0.4
    return p.car_length.high * np.sin(angle) + p.car_width.high * np.cos(angle) + 0.3


def _sign(rng: np.random.Generator) -> tuple[list[Piece], float]:
    """A sign post with a panel (rectangle, disk, diamond or a street-name plate) in the
    local frame (panel facing -y); returns the pieces and the post height (m)."""
    height = float(rng.uniform(2.2, 3.2))
    r = float(rng.uniform(0.015, 0.05))  # thin below THIN_RADIUS
    kind = str(rng.choice(["rectangle", "round", "diamond", "plate"]))
    size = float(rng.uniform(0.4, 0.9))
    pieces = [rod(0.0, 0.0, 0.0, height, r, "metal")]
    y = -r - 0.012
    if kind == "round":
        pieces.append(Piece("disk", scaled(upright()[:3, :3], (size / 2, size / 2, 1.0),
                                           (0.0, y, height - size / 2)), "plastic"))
    elif kind == "diamond":
        turn = upright() @ _at(0.0, 0.0, np.pi / 4)  # a square turned in its plane
        pieces.append(Piece("cube", scaled(turn[:3, :3], (size / 2.8, size / 2.8, 0.01),
                                           (0.0, y, height - size / 2)), "plastic"))
    else:
        w, h = (1.6 * size, 0.3 * size) if kind == "plate" else (size, 0.8 * size)
        pieces.append(block([-w / 2, y - 0.01, height - h], [w / 2, y + 0.01, height],
                            "plastic"))
    if rng.random() < 0.3:  # a second, smaller panel below
        pieces.append(Piece("disk", scaled(upright()[:3, :3], (0.2, 0.2, 1.0),
                                           (0.0, y, height - size - 0.3)), "plastic"))
    return pieces, height


def sample(cfg: StreetConfig, rng: np.random.Generator) -> tuple[SceneSpec, dict]:
    """One scene and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    p = cfg.street
    near, far = depths.near, depths.far * FAR_FRACTION  # far - near >= StreetConfig.min_depth_span
    wet = rng.random() < cfg.weather.rain
    snowy = rng.random() < cfg.weather.snow
    # Camera height: the image's bottom edge sees the ground at fy * h / (H - cy), 2 % past
    # the near depth.
    h = 1.02 * near * (rig.height - rig.cy) / rig.fy
    xl, xr, _, _ = half_extent_at(rig, near)
    lanes, lane_w = integer(p.lanes, rng), uniform(p.lane_width, rng)
    parking = [choose(p.parking, rng) for _ in range(2)]  # left, right
    angles = [np.radians(uniform(p.parking_angle_deg, rng)) for _ in range(2)]
    park_w = [_parking_width(k, a, p) for k, a in zip(parking, angles, strict=True)]
    lanes_half = lanes * lane_w
    road_half = lanes_half + max(park_w)
    side = max(max(abs(xl), xr) * 1.05, road_half + KERB + uniform(p.sidewalk, rng))
    # street frame (z up, ground at z = 0) -> camera frame: lower by h, then Z_UP_TO_WORLD
    street_to_world = Z_UP_TO_WORLD.copy()
    street_to_world[:3, 3] = Z_UP_TO_WORLD[:3, :3] @ [0.0, 0.0, -h]

    objects: list[ObjectSpec] = []

    def add(name: str, built, placement: np.ndarray) -> None:
        """Builder parts as objects, one material per role for this call."""
        mats: dict[str, MaterialSpec] = {}
        for part in built:
            if part.role not in mats:
                mats[part.role] = role_material(part.role, rng, wet=wet, snow=snowy)
            objects.append(part_object(f"{name}_{part.name}", part, street_to_world @ placement,
                                       sized(mats[part.role], part.role, part.mesh)))

    def add_pieces(name: str, pieces: list[Piece], placement: np.ndarray) -> None:
        mats: dict[str, MaterialSpec] = {}
        for j, piece in enumerate(pieces):
            if piece.role not in mats:
                mats[piece.role] = (lib.matte_plastic(rng, True) if piece.role == "plastic"
                                    else role_material(piece.role, rng))
            objects.append(ObjectSpec(
                name=f"{name}_{j}", shape=ShapeSpec(type=piece.shape),
                to_world=(street_to_world @ placement @ piece.matrix).tolist(),
                material=mats[piece.role], tags=list(piece.tags)))

    add("road", road(length=far, road_width=2 * road_half, kerb_width=KERB,
                     sidewalk_width=side - road_half - KERB), np.eye(4))
    facades: Counter = Counter()
    storeys, balconies, setbacks, shops = [], 0, 0, 0
    for k, sgn in enumerate((-1.0, 1.0)):  # buildings lining the street, fronts at |x| = side
        y = near
        while y < far - 4.0:
            length = float(min(rng.uniform(6, 16), far - y))
            style, n = _facade_style(p, rng, length)
            heading = -sgn * np.pi / 2  # the front facade faces the street
            setback = float(rng.uniform(2.0, 5.0)) if rng.random() < p.setbacks else 0.0
            base = n * style["floor_height"]
            if setback and n >= 3:  # upper storeys on a block set back from the street
                low = int(rng.integers(1, n))
                upper = {k2: v for k2, v in style.items() if k2 not in ("shopfront",)}
                upper["balconies"] = [(b, f - low) for b, f in style.get("balconies", ())
                                      if f - low >= 1]
                add(f"side{k}_{int(y)}_upper", building(
                    width=length, depth=BLOCK_DEPTH - setback, height=(n - low) * style[
                        "floor_height"], facades=("front",), **upper),
                    _at(sgn * (side + setback + (BLOCK_DEPTH - setback) / 2), y + length / 2,
                        heading, low * style["floor_height"]))
                style["balconies"] = [(b, f) for b, f in style.get("balconies", ()) if f < low]
                base = low * style["floor_height"]
                setbacks += 1
            add(f"side{k}_{int(y)}", building(width=length, depth=BLOCK_DEPTH, height=base,
                                              facades=("front",), **style),
                _at(sgn * (side + BLOCK_DEPTH / 2), y + length / 2, heading))
            facades[style["wall_role"] if style["frame_role"] == "frame" else "glass"] += 1
            storeys.append(n)
            balconies += len(style.get("balconies", ()))
            shops += "shopfront" in style
            y += length + float(rng.uniform(0.0, 1.5))
    # the street's end: a row of buildings facing the camera, tall enough to close the view
    top = far * (rig.cy / rig.fy) + h + 1.0
    x, x_end = -(3 * side + 15), 3 * side + 15
    while x < x_end - 1.0:
        width = float(min(rng.uniform(8, 20), x_end - x))
        style, _ = _facade_style(p, rng, width)
        for key in ("balconies", "balcony_depth", "parapet"):
            style.pop(key, None)
        n_end = int(np.ceil(top / style["floor_height"]))
        # front face at far - recess: the recessed windows stay inside the range
        add(f"end{int(x)}", building(width=width, depth=4.0, height=n_end * style[
            "floor_height"], facades=("front",), **style),
            _at(x + width / 2, far - style["recess"] + 2.0))
        x += width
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
    n_signs = integer(p.signs, rng)
    for k in range(n_signs):
        sgn = float(rng.choice([-1.0, 1.0]))
        pieces, _ = _sign(rng)
        facing = float(rng.choice([0.0, -sgn * np.pi / 2, np.pi], p=[0.6, 0.25, 0.15]))
        x = sgn * (road_half + KERB + float(rng.uniform(0.3, 0.8)))
        add_pieces(f"sign{k}", pieces, _at(x, float(rng.uniform(near + 1.0, far - 2.0)), facing))
    n_trees = integer(p.trees, rng)
    for k in range(n_trees):
        sgn = float(rng.choice([-1.0, 1.0]))
        x = sgn * (road_half + KERB + float(rng.uniform(0.6, 1.2)))
        add(f"tree{k}", tree(rng=rng, trunk_height=float(rng.uniform(2, 4)),
                             levels=integer(p.tree_levels, rng),
                             spread=float(rng.uniform(0.4, 0.8)),
                             leaf_size=float(rng.uniform(0.25, 0.5))),
            _at(x, float(rng.uniform(near + 2.0, far - 3.0))))
    n_bushes = integer(p.bushes, rng)
    for k in range(n_bushes):  # along the building fronts
        sgn = float(rng.choice([-1.0, 1.0]))
        length, width = float(rng.uniform(0.8, 3.0)), float(rng.uniform(0.5, 1.0))
        add(f"bush{k}", bush(rng=rng, length=length, width=width,
                             height=float(rng.uniform(0.5, 1.3))),
            _at(sgn * (side - width / 2 - 0.1), float(rng.uniform(near + 1.5, far - 2.0)),
                np.pi / 2, 0.15))
    if rng.random() < p.fence:
        y0 = float(rng.uniform(near + 0.5, max(near + 0.6, far - 12.0)))
        add("fence", chain_link_fence(length=min(10.0, far - y0 - 0.5), height=1.5),
            _at(-side + 0.3, y0, heading=np.pi / 2))
    cars = []
    for k in range(integer(p.cars, rng)):  # traffic in the lanes
        y = float(rng.uniform(near + CAR_HALF_DIAGONAL, far - CAR_HALF_DIAGONAL))
        x = float(rng.choice([-1, 1]) * lane_w * (int(rng.integers(lanes)) + 0.5))
        add(f"car{k}", car(**_car_shape(p, rng)), _at(x, y, heading=0.0 if x > 0 else np.pi))
        cars.append((x, y))
    parked = 0
    for k, sgn in enumerate((-1.0, 1.0)):  # parking lanes along both kerbs
        if parking[k] == "none":
            continue
        x = sgn * (lanes_half + park_w[k] / 2)
        y, budget = near + CAR_HALF_DIAGONAL, integer(p.parked, rng)
        angled = parking[k] == "angled"
        turn = -sgn * angles[k] if angled else float(rng.choice([0.0, np.pi]))
        while budget > 0 and y <= far - CAR_HALF_DIAGONAL:
            shape = _car_shape(p, rng)
            step = (shape["width"] / np.sin(angles[k]) if angled else shape["length"])
            if rng.random() < 0.8:  # some slots stay empty
                add(f"parked{k}_{parked}", car(**shape), _at(x, y, turn))
                parked += 1
                budget -= 1
            y += step + float(rng.uniform(0.3, 1.0) if angled else rng.uniform(0.6, 2.5))
    if wet:
        for k in range(3):
            objects.append(_puddle(k, rng, lanes_half, near, far, h))

    # one environment emitter: an HDR map (``environments``), else sun and sky (70 %) or
    # an overcast constant sky
    env = environment_light(cfg, rng)
    lights = [env] if env is not None else (
        daylight(rng) if rng.random() < 0.7 else
        [{"type": "constant", "radiance": float(rng.uniform(0.5, 1.2))}])
    # lamps at the street-light heads, headlights of the cars (in the camera frame)
    lamps = [np.array([pole_x - 2.0, h - 7.9, float(y)]) for y in pole_ys[1::2]]
    heads = [(np.array([x, h - 0.7, y - 2.3 * np.sign(x)]),
              np.array([x, h, y - 20 * np.sign(x)])) for x, y in cars]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, heads)
    scene = family_scene(cfg, rig, objects, lights, extra)
    return scene, {"camera_height_m": h, "lanes": lanes, "lane_width_m": lane_w,
                   "parking": parking, "parked": parked, "cars": len(cars), "poles": n_poles,
                   "signs": n_signs, "trees": n_trees, "bushes": n_bushes,
                   "buildings": len(storeys), "storeys": storeys,
                   "facades": dict(sorted(facades.items())), "balconies": balconies,
                   "setbacks": setbacks, "shopfronts": shops, "wet": wet,
                   "snow_cover": snowy, **params}


def _puddle(k: int, rng: np.random.Generator, road_half: float, near: float, far: float,
            h: float) -> ObjectSpec:
    rx, rz = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.3, 0.8))
    z = float(rng.uniform(near + rz, far - rz))
    # a disk lying on the road (normal up = -y in the camera frame), 5 mm above it
    return ObjectSpec(name=f"puddle{k}", shape=ShapeSpec(type="disk"), material=lib.puddle(),
                      to_world=[[rx, 0, 0, float(rng.uniform(-road_half, road_half) * 0.7)],
                                [0, 0, -1, h - 0.005], [0, rz, 0, z], [0, 0, 0, 1]])


#: The street family's registration (scenes/families/__init__.py).
FAMILY = Family(StreetConfig, sample)
