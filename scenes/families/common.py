"""Pieces shared by the family samplers: rig, materials, sensor, weather, mesh parts.

Each function takes the config section and an explicit ``numpy.random.Generator``.
"""

from __future__ import annotations

import math

import numpy as np

from scenes import material_library as lib
from scenes import weather
from scenes.builders import MeshPart
from scenes.families.config import FamilyConfigBase, MaterialMix, Range, SensorRanges, Weights
from scenes.meshes import shape_from_trimesh
from scenes.placement import DepthRange, depth_range
from scenes.spec import MaterialSpec, ObjectSpec, RenderSpec, RigSpec, SceneSpec


def uniform(r: Range, rng: np.random.Generator) -> float:
    return float(rng.uniform(r.low, r.high))


def log_uniform(r: Range, rng: np.random.Generator) -> float:
    """A draw whose logarithm is uniform over ``[log r.low, log r.high]`` (``r.low > 0``)."""
    return float(np.exp(rng.uniform(np.log(r.low), np.log(r.high))))


def integer(r: Range, rng: np.random.Generator) -> int:
    return int(rng.integers(int(r.low), int(r.high) + 1))


def choose(weights: Weights | dict[str, float], rng: np.random.Generator) -> str:
    """A kind named by ``weights`` (a config's weights or a dict), drawn with
    probability weight / sum."""
    table = weights if isinstance(weights, dict) else weights.model_dump()
    names = list(table)
    w = np.array([table[n] for n in names], np.float64)
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def environment_light(cfg: FamilyConfigBase, rng: np.random.Generator) -> dict | None:
    """An ``envmap`` light drawn from ``cfg.environments`` (a built-in map, rotation
    uniform in [0, 360) degrees, log-uniform intensity), or None: without the section
    (nothing is drawn from ``rng`` then, so such configs sample as before) or when the
    draw against its ``probability`` fails."""
    env = cfg.environments
    if env is None or rng.random() >= env.probability:
        return None
    name = env.maps[int(rng.integers(len(env.maps)))]
    return {"type": "envmap", "builtin": name, "rotation": float(rng.uniform(0.0, 360.0)),
            "intensity": log_uniform(env.intensity, rng)}


def sample_rig(cfg: FamilyConfigBase, rng: np.random.Generator) -> RigSpec:
    f = uniform(cfg.rig.fx, rng)
    w, h = cfg.rig.width, cfg.rig.height
    return RigSpec(width=w, height=h, fx=f, fy=f, cx=w / 2, cy=h / 2,
                   baseline=uniform(cfg.rig.baseline, rng), doffs=cfg.rig.doffs)


def target_depths(cfg: FamilyConfigBase, rig: RigSpec) -> DepthRange:
    """Depths whose disparities are inside the requested ``cfg.disparity`` range."""
    return depth_range(rig, cfg.disparity.low, cfg.disparity.high)


def material(mix: MaterialMix, rng: np.random.Generator) -> MaterialSpec:
    """A random material: transparent, specular, or (textured) plastic by ``mix``."""
    u = rng.random()
    if u < mix.transparent:
        return lib.glass() if rng.random() < 0.5 else lib.glass_pane()
    if u < mix.transparent + mix.specular:
        return [lib.mirror, lib.polished_metal, lib.car_paint, lib.brushed_metal][
            int(rng.integers(4))](rng)
    textured = rng.random() < mix.textured
    return (lib.matte_plastic if rng.random() < 0.6 else lib.glossy_plastic)(rng, textured)


def sensor(cfg: SensorRanges, rng: np.random.Generator, dark: bool = False
           ) -> tuple[dict, dict]:
    """``SceneSpec.sensor`` and its manifest tags: metered exposure at a drawn key with a
    small jitter, jittered white balance, calibrated noise (or its heavy tail), optional
    JPEG, a left/right difference (a right camera drawn on its own, else the left one's
    twin with a slightly different gain and colour response), rarely a deliberate over- or
    under-exposure; ``dark``
    (night) meters at the night key and collects 4x fewer electrons.

    ``cfg.model == "off"``: the same draws (so the rest of the scene is unchanged), then
    :func:`ideal_sensor` keeps only the exposure of the left camera for both views."""
    tags: dict = {}
    bias = 0.0
    if rng.random() < cfg.deliberate_exposure:
        bias = float(rng.choice([-1.0, 1.0]) * uniform(cfg.deliberate_ev, rng))
        tags["exposure_bias_ev"] = bias
    heavy = rng.random() < cfg.heavy_noise
    if heavy:
        tags["heavy_noise"] = True
    key = uniform(cfg.night_key if dark else cfg.key, rng)

    def one() -> dict:
        s = {"metering": cfg.metering, "metering_key": key, "metering_clip": cfg.metering_clip,
             "exposure_ev": uniform(cfg.exposure_ev, rng), "exposure_bias_ev": bias,
             "white_balance": [float(x) for x in 1 + rng.uniform(-1, 1, 3)
                               * cfg.white_balance_jitter],
             "vignetting": uniform(cfg.vignetting, rng)}
        if dark or heavy or rng.random() < cfg.noise:
            well, read = ((cfg.heavy_full_well, cfg.heavy_read_noise) if heavy
                          else (cfg.full_well, cfg.read_noise))
            s["full_well"] = uniform(well, rng) / (4 if dark else 1)
            s["read_noise"] = uniform(read, rng)
        if rng.random() < cfg.jpeg:
            s["jpeg_quality"] = int(rng.integers(70, 96))
        return s

    left = one()
    asymmetric = rng.random() < cfg.left_right_asymmetry
    if asymmetric:
        pair = {"left": left, "right": one()}
    else:
        # Two cameras of one model still differ: the right one's gain and colour response
        # by a few per cent (sensor gain and lens transmission tolerances).
        g, c = cfg.camera_mismatch_gain, cfg.camera_mismatch_colour
        pair = {"left": left, "right": {
            **left, "gain": 1.0 + twin_departure(g, cfg.camera_mismatch_gain_min, rng),
            "white_balance": [w * (1.0 + float(rng.uniform(-c, c)))
                              for w in left["white_balance"]]}}
    if cfg.sharpen is not None:
        # Drawn after every other setting of both views, so that a config with and one
        # without it draw the same cameras (a twin has the left one's processor).
        left["sharpen"] = uniform(cfg.sharpen, rng)
        pair["right"]["sharpen"] = uniform(cfg.sharpen, rng) if asymmetric else left["sharpen"]
    if cfg.model == "off":
        tags.pop("heavy_noise", None)
        return ideal_sensor(left), tags
    return pair, tags


def twin_departure(most: float, least: float | None, rng: np.random.Generator) -> float:
    """The twin's relative gain departure: uniform in ``[-most, most]``, or, with
    ``least``, of a magnitude uniform in ``[least, most]`` and a random sign (one uniform
    draw either way, so the draws after it are the same)."""
    if least is None:
        return float(rng.uniform(-most, most))
    u = float(rng.uniform(-1.0, 1.0))
    return math.copysign(least + (most - least) * abs(u), u)


#: The exposure settings of a view that an ideal camera keeps (``sensor.model: off``).
EXPOSURE_KEYS = ("metering", "metering_key", "metering_clip", "exposure_ev", "exposure_bias_ev")


def ideal_sensor(left: dict) -> dict:
    """``SceneSpec.sensor`` of an ideal camera pair with ``left``'s exposure: no noise,
    vignetting, white balance, gain or JPEG, the right view the same as the left."""
    return {"left": {k: left[k] for k in EXPOSURE_KEYS}}


def part_object(name: str, part: MeshPart, to_world: np.ndarray, mat: MaterialSpec
                ) -> ObjectSpec:
    """The object of a builder part; ``to_world`` maps its local z-up frame to the world
    (e.g. ``world_pose @ Z_UP_TO_WORLD`` for a part posed in the camera frame)."""
    return ObjectSpec(name=name, shape=shape_from_trimesh(part.mesh),
                      to_world=np.asarray(to_world).tolist(), material=mat, tags=list(part.tags))


def family_scene(cfg: FamilyConfigBase, rig: RigSpec, objects: list[ObjectSpec], lights: list[dict],
                 extra: dict) -> SceneSpec:
    """A family sample's scene: the config's render settings, the ``extra`` keys of
    :func:`apply_weather` (``fog``, ``sensor``)."""
    return SceneSpec(rig=rig, objects=objects, lights=lights,
                     render=RenderSpec(spp=cfg.spp, max_depth=cfg.max_depth), **extra)


def apply_weather(cfg: FamilyConfigBase, rig: RigSpec, rng: np.random.Generator, depths: DepthRange,
                  objects: list[ObjectSpec], lights: list[dict], lamps: list[np.ndarray],
                  headlights: list[tuple[np.ndarray, np.ndarray]]) -> tuple[dict, dict]:
    """Draw the conditions; extend ``objects`` / replace ``lights`` in place.

    Returns (extra SceneSpec keys, manifest parameters).
    """
    w = cfg.weather
    extra: dict = {}
    params: dict = {}
    night = rng.random() < w.night
    if night:
        lights[:] = weather.night_lights(lamps, headlights, rng)
        params["night"] = True
    env = next((lt for lt in lights if lt["type"] == "envmap"), None)
    if env is not None:
        params["environment"] = env["builtin"]
    if rng.random() < w.fog:
        density = uniform(w.fog_density, rng)
        extra["fog"] = weather.fog(density, radius=max(30.0, 1.5 * depths.far))
        params["fog_density"] = density
    mid = min(depths.far, depths.near * 4)
    if rng.random() < w.rain:
        objects += weather.rain_streaks(rig, rng, int(rng.integers(80, 200)), depths.near, mid)
        params["rain"] = True
    if rng.random() < w.snow:
        objects += weather.snow_flakes(rig, rng, int(rng.integers(80, 250)), depths.near, mid)
        params["snow"] = True
    if rng.random() < w.droplets:
        objects += weather.lens_droplets(rig, rng, int(rng.integers(1, 5)))
        params["droplets"] = True
    extra["sensor"], tags = sensor(cfg.sensor, rng, dark=night)
    params.update(tags)
    return extra, params
