"""The world light of a sample as a description any image backend can read: a constant
radiance, or an equirectangular radiance image (constant, skies without their suns,
environment maps) and the suns as directional lights.

The evaluator is Mitsuba's own emitters (``sunsky``, ``envmap``), loaded from the same
dicts the Mitsuba adapter renders with (:func:`render.mitsuba.scene.emitter_entry`) and
evaluated at the image's texel centres and around each sun, so that a backend reading
this description shows the sky and the environment maps as Mitsuba does (the Cycles
adapter, render/cycles/scene.py). The Mitsuba adapter renders those emitters directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from render.mitsuba.scene import emitter_entry
from scenes.placement import facing_camera
from scenes.spec import ConstantLight, EnvmapLight, SceneSpec, SunSkyLight

#: Equirectangular size (width, height) of the sky image.
SKY_SIZE = (512, 256)
#: Equirectangular size (width, height) of the image when it holds an environment map
#: (the built-in maps are 1024 x 512).
ENVMAP_SIZE = (1024, 512)
#: Half-width (degrees) of the window sampled around the sun (its radius is ~0.27).
SUN_WINDOW_DEG = 0.5


@dataclass(frozen=True)
class Sun:
    """The sun of sun-sky ``spec.lights[index]``: unit ``direction`` towards it (world),
    RGB ``irradiance`` on a surface facing it (W/m^2), angular diameter ``aperture``
    (radians)."""

    index: int
    direction: np.ndarray
    irradiance: np.ndarray
    aperture: float


@dataclass(frozen=True)
class WorldLight:
    """A sample's world light. ``constant``: (3,) the sum of its constant lights' radiance
    (W/m^2/sr). ``image``: None when that is all; else the (H, W, 3) equirectangular
    radiance (:func:`equirect_directions`' layout) of the constant, the skies without their
    suns and the environment maps, with ``suns`` the skies' suns (a sun too faint to light
    anything is left out)."""

    constant: np.ndarray
    image: np.ndarray | None
    suns: tuple[Sun, ...]


def world_light(spec: SceneSpec, base_dir=None) -> WorldLight:
    """The world light of ``spec`` (relative environment map paths from ``base_dir``)."""
    constant = sum((np.broadcast_to(np.asarray(lt.radiance, float), (3,))
                    for lt in spec.lights if isinstance(lt, ConstantLight)), np.zeros(3))
    skies = [j for j, lt in enumerate(spec.lights) if isinstance(lt, SunSkyLight)]
    envs = [j for j, lt in enumerate(spec.lights) if isinstance(lt, EnvmapLight)]
    if not skies and not envs:
        return WorldLight(constant, None, ())
    w, h = ENVMAP_SIZE if envs else SKY_SIZE
    image = np.zeros((h, w, 3)) + constant
    for j in envs:
        image += emitter_radiance(emitter_entry(spec, j, base_dir),
                                  equirect_directions(w, h)).reshape(h, w, 3)
    suns = []
    for j in skies:
        sky, direction, irradiance, aperture = sunsky_parts(spec, j)
        image += sky
        if irradiance.max() > 0:
            suns.append(Sun(j, direction, irradiance, aperture))
    return WorldLight(constant, image, tuple(suns))


def equirect_directions(width: int, height: int) -> np.ndarray:
    """(H * W, 3) world directions of the texel centres of the equirectangular layout
    (Cycles' environment texture: u = (pi - atan2(y, x)) / 2 pi, v = elevation / pi + 1/2;
    image row 0 at v = 0)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi, elevation = np.meshgrid(np.pi - 2 * np.pi * u, (v - 0.5) * np.pi)
    return np.stack([np.cos(elevation) * np.cos(phi), np.cos(elevation) * np.sin(phi),
                     np.sin(elevation)], -1).reshape(-1, 3)


def emitter_radiance(entry: dict, directions: np.ndarray) -> np.ndarray:
    """(N, 3) radiance of a Mitsuba environment emitter seen along world ``directions``."""
    from render.mitsuba.env import is_vectorised, mitsuba

    mi = mitsuba()
    emitter = mi.load_dict(entry)
    if not is_vectorised():  # scalar_rgb: one direction at a time
        out = np.empty((len(directions), 3))
        for k, d in enumerate(directions):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*(-d).tolist())
            out[k] = np.asarray(emitter.eval(si))
        return out
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(directions))
    d32 = -directions.astype(np.float32)
    si.wi = mi.Vector3f(*(mi.Float(np.ascontiguousarray(d32[:, k])) for k in range(3)))
    return np.asarray(emitter.eval(si), dtype=np.float64).T


def sunsky_parts(spec: SceneSpec, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       float]:
    """Mitsuba's sun-sky ``spec.lights[index]`` split into its sky and its sun.

    Returns the sky without the sun as an (H, W, 3) equirectangular radiance image
    (W/m^2/sr, :func:`equirect_directions`' layout), the unit direction towards the sun,
    the sun's RGB irradiance on a surface facing it (W/m^2), and its angular diameter in
    radians.
    """
    light = spec.lights[index]
    entry = emitter_entry(spec, index)
    w, h = SKY_SIZE
    sky = emitter_radiance({**entry, "sun_scale": 0.0}, equirect_directions(w, h))
    sun = np.asarray(light.sun_direction, float)
    sun /= np.linalg.norm(sun)
    # the sun disc: Mitsuba's radiance on a fine grid of directions within SUN_WINDOW of it
    half, n = math.radians(SUN_WINDOW_DEG), 96
    e1, e2 = facing_camera(sun)[:, :2].T  # an orthonormal basis across the sun direction
    a, b = (g.reshape(-1, 1) for g in np.meshgrid(*(np.linspace(-half, half, n),) * 2))
    dirs = sun + a * e1 + b * e2
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    disc = emitter_radiance({**entry, "sky_scale": 0.0}, dirs)
    irradiance = disc.sum(0) * (2 * half / (n - 1)) ** 2
    lit = disc.max(1) > 0
    aperture = 2.0 * float(np.hypot(a, b)[lit].max()) if lit.any() else 0.0
    return sky.reshape(h, w, 3), sun, irradiance, aperture
