"""Stress suites: small fixed-seed scene sets that target one failure mode each.

Each suite is a function ``(rig, seed) -> list[StressCase]`` registered under its name by
``@suite(name)`` where it is defined; ``SUITES`` maps names to them and ``all`` is their
union. Every case is a complete scene (built as a validated
``SceneSpec`` and kept as its JSON-ready dict, the payload of a stress job) plus the
suite parameters that go into its manifest line. Scenes live in the left camera frame
(x right, y down, z forward); the camera stands 1.5 m above a ground plane.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from scenes import material_library as lib
from scenes import weather
from scenes.placement import facing_camera, pose
from scenes.spec import MaterialSpec, ObjectSpec, RigSpec, SceneSpec, ShapeSpec
from scenes.suite_names import SUITE_NAMES
from scenes.surround import surround
from scenes.tags import THIN

CAMERA_HEIGHT = 1.5
#: Depth of the thin suite's wires and the widths it sweeps (pixels).
WIRE_DEPTH = 5.0
WIRE_WIDTHS_PX = (0.5, 1.0, 2.0, 4.0)
FOG_DENSITIES = (0.0, 0.02, 0.05, 0.1, 0.2)
#: Full-well capacities (photo-electrons at 1.0) of the ``noise`` sweep: a clean sensor,
#: the families' calibrated range, then the heavy tail and beyond.
NOISE_FULL_WELLS = (0.0, 20000.0, 2000.0, 500.0, 150.0)
#: Deliberate exposure biases (stops, after metering) of the ``exposure`` sweep.
EXPOSURE_BIASES_EV = (-3.0, -1.5, 0.0, 1.5, 3.0)
#: Textured walls around the camera in the reflective and transparent suites
#: (:func:`scenes.surround.surround`): half the distance between the side walls, how far
#: behind the camera the back wall stands, and their height (m). With the stage's back
#: wall 12 m ahead and the rig's field of view (fx = 0.875 W: 60 by 46 degrees), the
#: camera does not see them directly; mirrors, metal and glass do.
SURROUND_HALF_WIDTH = 8.0
SURROUND_BEHIND = 4.0
SURROUND_HEIGHT = 10.0


@dataclass
class StressCase:
    name: str
    scene: dict
    params: dict = field(default_factory=dict)


#: A suite's builder: ``(rig, seed) -> cases``.
Suite = Callable[[RigSpec, int], list[StressCase]]
_BUILDERS: dict[str, Suite] = {}


def suite(name: str) -> Callable[[Suite], Suite]:
    """Register the decorated builder as the stress suite ``name``, one of
    :data:`scenes.suite_names.SUITE_NAMES` (the CLI's light list of choices)."""
    if name not in SUITE_NAMES or name in _BUILDERS:
        raise ValueError(f"stress suite {name!r}: not in SUITE_NAMES, or registered twice")

    def register(builder: Suite) -> Suite:
        _BUILDERS[name] = builder
        return builder
    return register


def default_rig(width: int = 320, height: int = 240) -> RigSpec:
    f = 0.875 * width
    return RigSpec(width=width, height=height, fx=f, fy=f, cx=width / 2, cy=height / 2,
                   baseline=0.12)


def _object(name: str, shape: str, to_world: list[list[float]], material: MaterialSpec,
            tags: tuple[str, ...] = ()) -> ObjectSpec:
    """An object of canonical primitive ``shape`` (``cube``, ``rectangle``, ...)."""
    return ObjectSpec(name=name, shape=ShapeSpec(type=shape), to_world=to_world,
                      material=material, tags=list(tags))


def stage(rng: np.random.Generator, wall_depth: float = 12.0, ground=None) -> list[ObjectSpec]:
    """A textured back wall and a ground plane 1.5 m below the camera."""
    ground = ground or lib.asphalt(rng)
    return [
        _object("back_wall", "rectangle",
                pose(None, (30, 12, 1), (0, CAMERA_HEIGHT - 12, wall_depth)),
                lib.matte_plastic(rng)),
        _object("ground", "rectangle", pose(facing_camera([0, -1, 0]), (30, wall_depth, 1),
                                            (0, CAMERA_HEIGHT, wall_depth / 2)), ground),
    ]


def boxes(rng: np.random.Generator, count: int, depths=(4.0, 9.0), textured=True
          ) -> list[ObjectSpec]:
    """Boxes standing on the ground at random depths and lateral positions."""
    out = []
    for k in range(count):
        z = float(rng.uniform(*depths))
        half = rng.uniform(0.2, 0.6, 3)
        x = float(rng.uniform(-0.35, 0.35) * z)
        out.append(_object(f"box{k}", "cube",
                           pose(facing_camera([rng.uniform(-0.5, 0.5), 0, -1]), half,
                                (x, CAMERA_HEIGHT - half[1], z)),
                           lib.matte_plastic(rng, textured)))
    return out


def scene(rig: RigSpec, objects: list[ObjectSpec], lights=None, spp: int = 32, seed: int = 0,
          **extra) -> dict:
    """The JSON-ready dict of a validated scene (the payload of a stress job)."""
    return SceneSpec(rig=rig, objects=objects,
                     lights=lights or [{"type": "constant", "radiance": 1.0}],
                     render={"spp": spp, "seed": seed}, **extra).to_dict()


def _surroundings(rng: np.random.Generator, front: float = 12.0) -> list[ObjectSpec]:
    """The textured walls around the camera (:data:`SURROUND_HALF_WIDTH`, ...), up to
    ``front``: the depth of the stage's back wall."""
    return surround(rng, SURROUND_HALF_WIDTH, CAMERA_HEIGHT, SURROUND_HEIGHT, SURROUND_BEHIND,
                    front)


@suite("reflective")
def reflective(rig: RigSpec, seed: int) -> list[StressCase]:
    """A mirror turned towards one side, a polished metal ball and a car-paint box, in
    textured surroundings (so the mirror shows texture at another depth)."""
    cases = []
    for k in range(3):
        rng = np.random.default_rng([seed, 1, k])
        angle = float(rng.uniform(0.4, 0.9)) * (1 if k % 2 else -1)
        objs = stage(rng) + boxes(rng, 2)
        objs.append(_object("mirror", "rectangle", pose(
            facing_camera([np.sin(angle), 0, -np.cos(angle)]), (0.8, 0.6, 1),
            (0.6 * np.sign(angle), 0.3, 4.0)), lib.mirror()))
        objs.append(_object("metal_ball", "sphere", pose(
            None, (0.45,) * 3, (-0.9 * np.sign(angle), 0.9, 5.0)), lib.polished_metal(rng)))
        objs.append(_object("car_paint_box", "cube", pose(
            facing_camera([0.5, 0, -1]), (0.5, 0.3, 0.5), (0.0, 1.2, 7.0)), lib.car_paint(rng)))
        objs += _surroundings(rng)
        cases.append(StressCase(f"reflective_{k}", scene(rig, objs, seed=seed + k),
                                {"mirror_angle_rad": angle}))
    return cases


@suite("transparent")
def transparent(rig: RigSpec, seed: int) -> list[StressCase]:
    """A glass ball, a window pane and a glass block, in textured surroundings."""
    cases = []
    for k in range(3):
        rng = np.random.default_rng([seed, 2, k])
        objs = stage(rng) + boxes(rng, 2) + [
            _object("glass_ball", "sphere", pose(None, (0.5,) * 3, (-0.7, 0.6, 4.0)),
                    lib.glass()),
            _object("window_pane", "rectangle", pose(facing_camera([0.2, 0, -1]),
                                                     (0.7, 0.9, 1), (0.8, 0.2, 3.5)),
                    lib.glass_pane()),
            _object("glass_block", "cube", pose(facing_camera([rng.uniform(-1, 1), 0, -1]),
                                                (0.3, 0.3, 0.3), (0.1, 1.2, 6.0)),
                    lib.glass()),
        ] + _surroundings(rng)
        cases.append(StressCase(f"transparent_{k}", scene(rig, objs, seed=seed + k)))
    return cases


def wire_radius(width_px: float, depth: float, fx: float) -> float:
    """Radius (m) of a wire whose silhouette is ``width_px`` wide at camera depth ``depth``."""
    return width_px * depth / fx / 2.0


@suite("thin")
def thin(rig: RigSpec, seed: int) -> list[StressCase]:
    """One sample per wire width: three nearly horizontal wires at WIRE_DEPTH."""
    cases = []
    for width in WIRE_WIDTHS_PX:
        rng = np.random.default_rng([seed, 3, int(width * 10)])
        r = wire_radius(width, WIRE_DEPTH, rig.fx)
        wires = []
        for k, y in enumerate((-0.6, 0.0, 0.6)):
            slope = float(rng.uniform(0.01, 0.03))  # crosses pixel rows at every phase
            axis = np.array([1.0, slope, 0.0])
            rot = facing_camera(axis)  # cylinder axis (local z) along the wire
            wires.append(_object(f"wire{k}", "cylinder",
                                 pose(rot, (r, r, 16.0), -8.0 * axis / np.linalg.norm(axis)
                                      + np.array([0, y, WIRE_DEPTH])),
                                 lib.brushed_metal(rng), (THIN,)))
        objs = stage(rng, wall_depth=14.0) + wires
        cases.append(StressCase(f"thin_{width:g}px", scene(rig, objs, seed=seed),
                                {"wire_width_px": width, "wire_depth_m": WIRE_DEPTH,
                                 "wire_radius_m": r}))
    return cases


@suite("textureless")
def textureless(rig: RigSpec, seed: int) -> list[StressCase]:
    cases = []
    for k in range(2):
        rng = np.random.default_rng([seed, 4, k])
        objs = stage(rng, ground=lib.textureless(rng)) + boxes(rng, 4, textured=False)
        objs[0] = objs[0].updated(material=lib.textureless(rng))
        cases.append(StressCase(f"textureless_{k}", scene(rig, objs, seed=seed + k)))
    return cases


@suite("repetitive")
def repetitive(rig: RigSpec, seed: int) -> list[StressCase]:
    cases = []
    for k, kind in enumerate(("tiles", "stripes", "checker")):
        rng = np.random.default_rng([seed, 5, k])
        objs = stage(rng) + boxes(rng, 3)
        for j, obj in enumerate(objs):
            texture = lib.random_texture(rng, kind)
            texture["scale"] = float(rng.uniform(0.01, 0.03))
            objs[j] = obj.updated(material=obj.material.updated(texture=texture))
        cases.append(StressCase(f"repetitive_{kind}", scene(rig, objs, seed=seed + k),
                                {"pattern": kind}))
    return cases


def _street_base(rng: np.random.Generator, ground=None) -> list[ObjectSpec]:
    return stage(rng, wall_depth=25.0, ground=ground) + boxes(rng, 5, depths=(4.0, 20.0))


@suite("fog")
def fog_sweep(rig: RigSpec, seed: int) -> list[StressCase]:
    """The same scene at increasing fog density (0 = clear reference)."""
    cases = []
    for density in FOG_DENSITIES:
        rng = np.random.default_rng([seed, 6])
        extra = {"fog": weather.fog(density, radius=30.0)} if density > 0 else {}
        case = scene(rig, _street_base(rng), seed=seed, **extra)
        cases.append(StressCase(f"fog_{density:g}", case, {"fog_density": density}))
    return cases


@suite("noise")
def noise_sweep(rig: RigSpec, seed: int) -> list[StressCase]:
    """The same metered scene through ever noisier sensors (shot noise at
    :data:`NOISE_FULL_WELLS` electrons, read noise growing alike)."""
    cases = []
    for well in NOISE_FULL_WELLS:
        rng = np.random.default_rng([seed, 10])
        read = 0.0 if well == 0 else 20.0 / well
        sensor = {"left": {"metering": "auto", "full_well": well, "read_noise": read}}
        cases.append(StressCase(f"noise_{well:g}", scene(rig, _street_base(rng), seed=seed,
                                                         sensor=sensor),
                                {"full_well": well, "read_noise": read}))
    return cases


@suite("exposure")
def exposure_sweep(rig: RigSpec, seed: int) -> list[StressCase]:
    """The same metered scene deliberately under- and over-exposed
    (:data:`EXPOSURE_BIASES_EV`, applied after the highlight cap: clipping on purpose)."""
    cases = []
    for bias in EXPOSURE_BIASES_EV:
        rng = np.random.default_rng([seed, 11])
        sensor = {"left": {"metering": "auto", "exposure_bias_ev": bias,
                           "full_well": 20000.0, "read_noise": 0.001}}
        cases.append(StressCase(f"exposure_{bias:+g}", scene(rig, _street_base(rng), seed=seed,
                                                             sensor=sensor),
                                {"exposure_bias_ev": bias}))
    return cases


@suite("rain")
def rain(rig: RigSpec, seed: int) -> list[StressCase]:
    cases = []
    for k in range(2):
        rng = np.random.default_rng([seed, 7, k])
        objs = _street_base(rng, ground=lib.asphalt(rng, wet=True))
        objs += [_object(f"puddle{j}", "disk", pose(
            facing_camera([0, -1, 0]), (rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.8), 1),
            (rng.uniform(-2, 2), CAMERA_HEIGHT - 0.005, rng.uniform(4, 12))), lib.puddle())
            for j in range(3)]
        objs += weather.rain_streaks(rig, rng, 150, 1.0, 8.0)
        objs += weather.lens_droplets(rig, rng, 3)
        cases.append(StressCase(f"rain_{k}", scene(rig, objs, seed=seed + k),
                                {"streaks": 150, "droplets_per_view": 3}))
    return cases


@suite("snow")
def snow(rig: RigSpec, seed: int) -> list[StressCase]:
    cases = []
    for k in range(2):
        rng = np.random.default_rng([seed, 8, k])
        objs = _street_base(rng, ground=lib.snow()) + weather.snow_flakes(rig, rng, 200, 1.0, 10.0)
        cases.append(StressCase(f"snow_{k}", scene(rig, objs, seed=seed + k), {"flakes": 200}))
    return cases


@suite("night")
def night(rig: RigSpec, seed: int) -> list[StressCase]:
    cases = []
    for k in range(2):
        rng = np.random.default_rng([seed, 9, k])
        objs = _street_base(rng)
        lamps = [np.array([x, -2.5, z]) for x, z in ((-3, 6), (3, 12), (-3, 18))]
        heads = [(np.array([sx, 0.9, 2.0]), np.array([sx, 1.5, 15.0])) for sx in (-0.6, 0.6)]
        sensor = {"left": {"exposure_ev": 0.0, "gain": 1.0, "full_well": 300.0,
                           "read_noise": 0.01}}
        cases.append(StressCase(f"night_{k}", scene(rig, objs, weather.night_lights(lamps, heads,
                                                                                    rng),
                                                    spp=64, seed=seed + k, sensor=sensor),
                                {"lamps": len(lamps), "headlights": len(heads)}))
    return cases


#: Each suite of :data:`scenes.suite_names.SUITE_NAMES` and its builder, in that order
#: (the job order of ``all``).
SUITES: dict[str, Suite] = {name: _BUILDERS[name] for name in SUITE_NAMES}


def suite_cases(name: str, rig: RigSpec, seed: int = 0) -> list[tuple[str, StressCase]]:
    """(suite, case) pairs of one suite, or of every suite for ``all``."""
    names = list(SUITES) if name == "all" else [name]
    return [(n, c) for n in names for c in SUITES[n](rig, seed)]
