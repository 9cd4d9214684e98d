"""SceneSpec -> Mitsuba scene: shapes, BSDFs (shared per material), textures, lights, two sensors.

Shape keys in the Mitsuba scene are ``o<i>`` for object ``i`` and ``a<j>`` for area light
``j``; :func:`surface_index` maps a key back to the surface index used by the ground
truth (objects first, then area lights; instance id = index + 1, 0 = sky).

Sensors: Mitsuba's camera frame is x left, y up, z forward, so the OpenCV camera-to-world
of each view is post-multiplied by diag(-1, -1, 1). Mitsuba's perspective camera has
square pixels, ``fov`` along x gives fx, and its principal point offset (fraction of
the film, positive = towards the image's left/top) gives cx, cy:
``cx = W / 2 - offset_x * W``, ``cy = H / 2 - offset_y * H`` (checked by the tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import singledispatch

import numpy as np

from render.mitsuba.env import mitsuba
from render.rig import StereoRig
from render.sample_assets import SampleAssets
from scenes.colour import LUMA
from scenes.errors import SpecError
from scenes.placement import facing_camera
from scenes.spec import (
    AreaLight,
    ConstantLight,
    EnvmapLight,
    MaterialSpec,
    ObjectSpec,
    PointLight,
    SceneSpec,
    SpotLight,
    SunSkyLight,
)

#: OpenCV camera axes -> Mitsuba camera axes.
CV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0, 1.0])
#: Mitsuba's sun/sky model has +z as the zenith in its local frame (zero radiance below).
_SKY_LOCAL_UP = np.array([0.0, 0.0, 1.0])
#: Mitsuba's ``envmap`` has +y as the direction of the image's top row in its local frame.
_ENVMAP_LOCAL_UP = np.array([0.0, 1.0, 0.0])


def _transform(m: np.ndarray | list):
    mi = mitsuba()
    return mi.ScalarTransform4f(np.asarray(m, dtype=np.float64).tolist())


def _spectrum(value: float | list[float]) -> dict:
    v = [float(value)] * 3 if isinstance(value, int | float) else [float(x) for x in value]
    return {"type": "rgb", "value": v}


def sensor_dict(rig: StereoRig, view: int, spp: int) -> dict:
    """Perspective sensor of view 0/1 with box-filtered film of the rig's size."""
    if not math.isclose(rig.fx, rig.fy, rel_tol=1e-9):
        raise SpecError(f"rig.fy: Mitsuba renders square pixels only (fx={rig.fx}, fy={rig.fy})")
    k = rig.K(view)
    w, h = rig.width, rig.height
    return {
        "type": "perspective",
        "fov": math.degrees(2.0 * math.atan(w / (2.0 * k[0, 0]))),
        "fov_axis": "x",
        "principal_point_offset_x": (w / 2.0 - k[0, 2]) / w,
        "principal_point_offset_y": (h / 2.0 - k[1, 2]) / h,
        "near_clip": 1e-3,
        "far_clip": 1e6,
        "to_world": _transform(rig.camera_to_world(view) @ CV_TO_MITSUBA),
        "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "multijitter", "sample_count": spp},
    }


#: Roughness at or below which the principled model's GGX lobe is already its narrowest
#: (Mitsuba clamps alpha = roughness^2 to 1e-4, so every such roughness gives the same
#: BSDF): a blur of 1e-4 rad, far below a pixel, so a smooth ``dielectric`` has the same
#: appearance (see :func:`bsdf_dict`).
SMOOTH_ROUGHNESS = 0.01


def is_smooth_glass(m: MaterialSpec) -> bool:
    """Whether principled ``m`` is a smooth solid dielectric: fully transmissive, not
    metallic, untextured, not thin, roughness at most :data:`SMOOTH_ROUGHNESS`."""
    return (m.transmission == 1.0 and m.metallic == 0.0 and m.texture is None and not m.thin
            and m.roughness <= SMOOTH_ROUGHNESS)


def bsdf_dict(m: MaterialSpec, assets: SampleAssets, bitmaps: dict | None = None,
              field: str = "material", reference: bool = False) -> dict:
    """Mitsuba BSDF for the shared (principled) material model (``assets`` makes its
    texture image, ``field`` names ``m`` in errors).

    Opaque materials are two-sided (as in Blender), so a rectangle renders the same
    whichever way its normal points; transmissive ones stay one-sided for refraction.
    Thin transmissive materials (window panes) map to ``thindielectric``, which has no
    roughness or tint: light passes undeflected, reflected by Fresnel at ``ior``.
    Smooth solid glass (:func:`is_smooth_glass`: rain streaks, glass objects) maps to
    ``dielectric`` with the principled model's transmission tint ``sqrt(base_color)``
    and Fresnel reflection at ``ior``: what ``principled`` gives at its narrowest lobe,
    as a delta BSDF that the path tracer samples without shadow rays (``reference``:
    ``principled`` as before, the mapping the tests compare with).
    Everything else is ``principled``, inside a ``bumpmap`` where ``m.bump`` is set: its
    height is ``m.bump`` metres times the texture's luminance (a one-channel bitmap, the
    same lookup) along the front normal, the shading frame tilted by its gradient.
    ``bitmaps`` (:meth:`SampleAssets.texture_key` -> ``mi.Bitmap``) shares one bitmap
    between the objects and the scenes of a sample that have the same texture (whatever
    their ``texture_repeat``, which is the lookup's ``to_uv`` scale: meshes take it into
    their UVs instead, :func:`shape_value`, and pass ``m`` with ``texture_repeat`` 1).
    """
    mi = mitsuba()
    if m.transmission > 0.0 and m.thin:
        return {"type": "thindielectric", "int_ior": m.ior, "ext_ior": 1.0}
    if is_smooth_glass(m) and not reference:
        return {"type": "dielectric", "int_ior": m.ior, "ext_ior": 1.0,
                "specular_transmittance": _spectrum(np.sqrt(m.base_color).tolist())}
    bitmaps = {} if bitmaps is None else bitmaps
    key = assets.texture_key(m)
    if key is not None and key not in bitmaps:
        bitmaps[key] = mi.Bitmap(assets.texture(m, field))
    base = _spectrum(m.base_color) if key is None else _lookup(m, bitmaps[key])
    out = {
        "type": "principled",
        "base_color": base,
        "roughness": max(m.roughness, 1e-3),
        "metallic": m.metallic,
        "spec_trans": m.transmission,
    }
    # Mitsuba takes either eta or specular: transmissive materials are defined by their
    # IOR, opaque ones by the specular level (the two are tied by Fresnel at normal
    # incidence in the principled model).
    if m.transmission > 0.0:
        out["eta"] = m.ior  # refraction needs both sides distinct
    else:
        out["specular"] = m.specular
        out = {"type": "twosided", "bsdf": out}  # opaque surfaces look the same from behind
    if m.bump is None:
        return out
    # the relief is in the height bitmap's data, not in bumpmap's scale, which is a
    # constant of its code: one scale per material would make each its own kernel function
    height = f"height {m.bump!r} {key}"
    if height not in bitmaps:
        relief = assets.texture(m, field) @ (m.bump * LUMA).astype(np.float32)
        bitmaps[height] = mi.Bitmap(relief[..., None])
    # outside the twosided wrapper, so that a back face's frame is tilted before the flip
    return {"type": "bumpmap", "height": _lookup(m, bitmaps[height]), "scale": 1.0,
            "bsdf": out}


def _lookup(m: MaterialSpec, bitmap) -> dict:
    """A bilinear, repeating ``bitmap`` texture of ``bitmap`` at ``m``'s repeat."""
    out = {"type": "bitmap", "bitmap": bitmap, "raw": True, "filter_type": "bilinear",
           "wrap_mode": "repeat"}
    if m.repeat_uv != (1.0, 1.0):
        out["to_uv"] = mitsuba().ScalarTransform4f().scale([*m.repeat_uv, 1.0])
    return out


#: The BSDF of every surface of a geometry-only scene (the ground truth reads no BSDF).
GEOMETRY_BSDF = {"type": "diffuse"}


class SceneBsdfs:
    """The loaded BSDFs of one sample's Mitsuba scenes: one per distinct material.

    Objects with equal materials share one BSDF instance, and textured meshes share the
    BSDF of their texture whatever their ``texture_repeat`` (it is in their UVs). The
    path tracer's BSDF calls dispatch over distinct BSDF code, and a bitmap's ``to_uv``
    is a constant of its code: one BSDF per repeat made every repeated texture its own
    function in the kernel (about 4x the kernel's size and compile time on a street
    scene; docs/performance.md). ``reference``: the mapping before that (one BSDF per
    object, ``to_uv`` per material, ``principled`` for smooth glass), kept for the
    tests that compare images and ground truth with it.
    """

    def __init__(self, assets: SampleAssets, reference: bool = False):
        self.assets = assets
        self.bitmaps: dict = {}  # texture key -> mi.Bitmap, shared by the BSDFs
        self.reference = reference
        #: Set when a primitive was built as a mesh (:func:`shape_value`).
        self.tessellated = False
        self._loaded: dict[str, object] = {}

    def mesh_uv_scale(self, m: MaterialSpec) -> tuple[float, float] | None:
        """The (u, v) scale a textured mesh of material ``m`` puts into its UVs (None:
        none, the BSDF's ``to_uv`` does it)."""
        if self.reference or m.texture is None or m.repeat_uv == (1.0, 1.0):
            return None
        return m.repeat_uv

    def get(self, m: MaterialSpec | None, field: str = "material", mesh: bool = False):
        """The ``mi.BSDF`` of material ``m`` (None: :data:`GEOMETRY_BSDF`) on a mesh
        (``mesh``, see :meth:`mesh_uv_scale`) or a primitive."""
        mi = mitsuba()
        if m is None:
            return mi.load_dict(GEOMETRY_BSDF) if self.reference else self._shared(
                "geometry", lambda: GEOMETRY_BSDF)
        if mesh and self.mesh_uv_scale(m) is not None:
            m = m.model_copy(update={"texture_repeat": 1.0})
        make = lambda: bsdf_dict(m, self.assets, self.bitmaps, field,  # noqa: E731
                                 self.reference)
        return mi.load_dict(make()) if self.reference else self._shared(m.model_dump_json(),
                                                                         make)

    def _shared(self, key: str, make: Callable[[], dict]):
        if key not in self._loaded:
            self._loaded[key] = mitsuba().load_dict(make())
        return self._loaded[key]


#: Primitives that are flat-faced meshes of exactly their own surface
#: (:func:`render.cycles.primitives.primitive_mesh`): a textured one with a repeat is
#: built as that mesh in image scenes, so that its repeat can go into its UVs.
_FLAT_PRIMITIVES = ("rectangle", "cube")


def _triangles(obj: ObjectSpec, field: str, bsdfs: SceneBsdfs, geometry_only: bool):
    """(triangles in object space, whether they stand in for a primitive) of ``obj``, or
    None for a Mitsuba primitive."""
    if obj.shape.type == "mesh":
        return bsdfs.assets.mesh(obj, field), False
    if (geometry_only or obj.shape.type not in _FLAT_PRIMITIVES
            or bsdfs.mesh_uv_scale(obj.material) is None):
        return None
    from render.cycles.primitives import primitive_mesh  # numpy only, no bpy

    return primitive_mesh(obj.shape.type), True


def shape_value(obj: ObjectSpec, field: str, bsdfs: SceneBsdfs, geometry_only: bool = False):
    """Mitsuba shape (dict or built mesh) for one object, its BSDF from ``bsdfs``
    (``geometry_only``: :data:`GEOMETRY_BSDF`, no texture made, no UVs).

    A textured rectangle or cube with a ``texture_repeat`` becomes the triangle mesh of
    the same surface and UVs (not in ``geometry_only`` scenes, nor with ``reference``),
    and ``bsdfs.tessellated`` is set: such a scene is no longer the exact geometry that
    the ground truth casts against."""
    mi = mitsuba()
    material = None if geometry_only else obj.material
    made = _triangles(obj, field, bsdfs, geometry_only)
    if made is None:
        return {"type": obj.shape.type, "to_world": _transform(obj.to_world),
                "bsdf": bsdfs.get(material, f"{field}.material")}
    tri, stand_in = made
    bsdfs.tessellated |= stand_in
    props = mi.Properties()
    props["bsdf"] = bsdfs.get(material, f"{field}.material", mesh=True)
    has_uv = tri.uv is not None and not geometry_only
    mesh = mi.Mesh(obj.name, len(tri.vertices), len(tri.faces), props=props,
                   has_vertex_normals=False, has_vertex_texcoords=has_uv)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(
        tri.transformed(np.asarray(obj.to_world)).astype(np.float32).ravel())
    params["faces"] = mi.UInt32(tri.faces.astype(np.uint32).ravel())
    if has_uv:
        uv = tri.uv.astype(np.float32)
        scale = bsdfs.mesh_uv_scale(obj.material)
        if scale is not None:  # the repeat in the UVs (the BSDF has no to_uv)
            uv = uv * np.asarray(scale, dtype=np.float32)
        params["vertex_texcoords"] = mi.Float(uv.ravel())
    params.update()
    return mesh


def _look_at(position: list[float], target: list[float]) -> np.ndarray:
    """(4, 4) transform at ``position`` whose +z points at ``target``."""
    m = np.eye(4)
    m[:3, :3] = facing_camera(np.asarray(target, float) - np.asarray(position, float))
    m[:3, 3] = position
    return m


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(4, 4) rotation taking unit vector ``a`` onto unit vector ``b`` (Rodrigues)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    m = np.eye(4)
    if c < -1 + 1e-12:  # opposite: rotate pi about any axis orthogonal to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        m[:3, :3] = 2.0 * np.outer(axis, axis) - np.eye(3)
        return m
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    m[:3, :3] = np.eye(3) + vx + vx @ vx / (1.0 + c)
    return m


def envmap_to_world(light: EnvmapLight, world_up: list[float]) -> np.ndarray:
    """(4, 4) local-to-world rotation of Mitsuba's ``envmap`` for ``light``: the map's up
    (local +y) onto ``world_up``, then ``light.rotation`` degrees about ``world_up``."""
    up = np.asarray(world_up, float)
    up /= np.linalg.norm(up)
    a = np.radians(light.rotation)
    k = np.array([[0, -up[2], up[1]], [up[2], 0, -up[0]], [-up[1], up[0], 0]])
    turn = np.eye(4)
    turn[:3, :3] = np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)  # Rodrigues
    return turn @ _rotation_between(_ENVMAP_LOCAL_UP, up)


#: Key prefixes of a scene's shapes and emitters: ``o<i>`` for ``spec.objects[i]``,
#: ``l<j>`` / ``a<j>`` for ``spec.lights[j]`` (``a``: an area light, a shape of its own).
OBJECT_PREFIX, EMITTER_PREFIX, AREA_PREFIX = "o", "l", "a"


@singledispatch
def _emitter(light, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    """(key prefix, Mitsuba dict) of one light of ``spec`` (``field`` names it in errors);
    each light model registers its own below."""
    raise TypeError(f"{field}: no Mitsuba emitter for {type(light).__name__}")


@_emitter.register(EnvmapLight)
def _(light: EnvmapLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    from scenes.environments import environment_path

    return EMITTER_PREFIX, {
        "type": "envmap", "filename": str(environment_path(light, base_dir, field)),
        "scale": light.intensity, "to_world": _transform(envmap_to_world(light, spec.world_up))}


@_emitter.register(ConstantLight)
def _(light: ConstantLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    return EMITTER_PREFIX, {"type": "constant", "radiance": _spectrum(light.radiance)}


@_emitter.register(SunSkyLight)
def _(light: SunSkyLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    up = np.asarray(spec.world_up, float)
    to_world = _rotation_between(_SKY_LOCAL_UP, up)
    sun = np.asarray(light.sun_direction, float)  # world frame, as Mitsuba takes it
    return EMITTER_PREFIX, {"type": "sunsky", "to_world": _transform(to_world),
                            "sun_direction": (sun / np.linalg.norm(sun)).tolist(),
                            "turbidity": light.turbidity, "albedo": light.albedo,
                            "sun_scale": light.sun_scale, "sky_scale": light.sky_scale}


@_emitter.register(PointLight)
def _(light: PointLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    return EMITTER_PREFIX, {"type": "point", "position": list(light.position),
                            "intensity": _spectrum(light.intensity)}


@_emitter.register(SpotLight)
def _(light: SpotLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    return EMITTER_PREFIX, {"type": "spot", "intensity": _spectrum(light.intensity),
                            "to_world": _transform(_look_at(light.position, light.target)),
                            "cutoff_angle": light.cutoff_angle,
                            "beam_width": min(light.beam_width, light.cutoff_angle)}


@_emitter.register(AreaLight)
def _(light: AreaLight, spec: SceneSpec, base_dir, field: str) -> tuple[str, dict]:
    return AREA_PREFIX, {"type": "rectangle", "to_world": _transform(light.to_world),
                         "emitter": {"type": "area", "radiance": _spectrum(light.radiance)},
                         "bsdf": {"type": "diffuse", "reflectance": _spectrum(0.0)}}


def emitter_entry(spec: SceneSpec, j: int, base_dir=None) -> dict:
    """The Mitsuba dict of ``spec.lights[j]`` (what :func:`light_entries` keys by ``j``;
    the Cycles adapter evaluates skies and environment maps through it)."""
    return _emitter(spec.lights[j], spec, base_dir, f"lights[{j}]")[1]


def light_entries(spec: SceneSpec, base_dir=None, environments: bool = True
                  ) -> dict[str, dict]:
    """Mitsuba emitters (and emitting rectangles for area lights), keyed ``l<j>`` (``a<j>``
    for area lights) by their index in ``spec.lights``; ``base_dir`` resolves relative
    environment map paths. ``environments=False`` leaves the ``envmap`` lights out (their
    files are then never read: the ground truth's scenes need only the area lights)."""
    out: dict[str, dict] = {}
    for j, light in enumerate(spec.lights):
        if isinstance(light, EnvmapLight) and not environments:
            continue
        prefix, entry = _emitter(light, spec, base_dir, f"lights[{j}]")
        out[f"{prefix}{j}"] = entry
    return out


@dataclass(frozen=True)
class SurfaceKeys:
    """Which Mitsuba shape key stands for which ground-truth surface index (objects
    0..n-1, then the area lights in the order of ``spec.lights``)."""

    indices: dict[str, int]

    def index(self, key: str) -> int:
        """Surface index of a Mitsuba shape key."""
        return self.indices[key]


def surface_keys(spec: SceneSpec) -> SurfaceKeys:
    objects = {f"{OBJECT_PREFIX}{i}": i for i in range(len(spec.objects))}
    areas = [j for j, light in enumerate(spec.lights) if isinstance(light, AreaLight)]
    return SurfaceKeys({**objects, **{f"{AREA_PREFIX}{j}": len(objects) + k
                                      for k, j in enumerate(areas)}})


def fog_medium(spec: SceneSpec):
    """The homogeneous Mitsuba medium of ``spec.fog`` (None without fog, and for
    ``fog.mode: composite``, whose fog render/imaging/fog.py adds to the clear render)."""
    if spec.fog is None or spec.fog.mode != "volumetric":
        return None
    return mitsuba().load_dict({"type": "homogeneous", "sigma_t": spec.fog.density,
                                "albedo": _spectrum(spec.fog.albedo)})


def build_scene(spec: SceneSpec, assets: SampleAssets,
                include: Callable[[ObjectSpec], bool], sensors: tuple[int, ...] = (),
                lights: bool = True, geometry_only: bool = False,
                bsdfs: SceneBsdfs | None = None):
    """Load a Mitsuba scene with the objects for which ``include(obj)`` is true.

    Args:
        assets: the sample's rig, textures and meshes (made once for all of its scenes).
        sensors: views whose cameras are added (in this order: ``mi.render(sensor=k)``
            renders ``sensors[k]``), with the path integrator (volpath with fog) and,
            with fog, the fog ball; empty for a ground-truth-only scene.
        lights: add emitters (area lights are surfaces: the ground truth needs them).
        bsdfs: the BSDFs (and their texture bitmaps) shared with the sample's other
            scenes (a new :class:`SceneBsdfs` of ``assets`` when None).
        geometry_only: what ray casting needs and nothing else: every surface with
            :data:`GEOMETRY_BSDF` (no textures, no UVs) and, of the lights, only the area
            lights' rectangles (still emitting: they are surfaces of the ground truth).
    """
    mi = mitsuba()
    scene: dict = {"type": "scene"}
    if sensors:
        medium = fog_medium(spec)
        scene["integrator"] = {"type": "path" if medium is None else "volpath",
                               "max_depth": spec.render.max_depth}
        for view in sensors:
            scene[f"cam{view}"] = sensor_dict(assets.rig, view, spec.render.spp)
            if medium is not None:
                scene[f"cam{view}"]["medium"] = medium
        if medium is not None:
            scene["fog"] = {"type": "sphere", "center": assets.rig.to_world[:3, 3].tolist(),
                            "radius": spec.fog.radius, "bsdf": {"type": "null"},
                            "interior": medium}
    bsdfs = SceneBsdfs(assets) if bsdfs is None else bsdfs
    for i, obj in enumerate(spec.objects):
        if include(obj):
            scene[f"{OBJECT_PREFIX}{i}"] = shape_value(obj, f"objects[{i}]", bsdfs,
                                                      geometry_only)
    if lights:
        entries = light_entries(spec, assets.base_dir, environments=not geometry_only)
        scene.update({k: v for k, v in entries.items()
                      if not geometry_only or k.startswith(AREA_PREFIX)})
    try:
        # optimize=False: Mitsuba would otherwise merge meshes that share a material into
        # one shape, and the ground truth needs one shape per object (instance ids).
        return mi.load_dict(scene, optimize=False)
    except RuntimeError as exc:
        raise SpecError(f"mitsuba could not build the scene: {str(exc).splitlines()[0]}") from None
