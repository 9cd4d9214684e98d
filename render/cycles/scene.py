"""SceneSpec -> Blender data for Cycles: meshes, Principled materials, lights, world, cameras.

Geometry: every object becomes a triangle mesh with its ``to_world`` applied to the
vertices (the Blender object stays at the identity, as Mitsuba's meshes do); primitives
use :mod:`render.cycles.primitives` (exact for planar ones, 128-segment tessellations of
the sphere, cylinder and disk) with Mitsuba's UVs. Blender's world frame is our world
frame unchanged (only the sky needs an "up", taken from ``spec.world_up``).

Cameras: Blender cameras look down -z with +y up, so the OpenCV camera-to-world of each
view is post-multiplied by diag(1, -1, -1). With ``sensor_fit = HORIZONTAL`` Blender's
view plane spans the image width ``W`` pixels: ``lens / sensor_width = fx / W``, and
``shift_x``, ``shift_y`` are in units of ``W`` (for both axes), positive moving the
window right / up, so ``shift_x = (W / 2 - cx) / W`` and ``shift_y = (cy - H / 2) / W``
with ``cx``, ``cy`` in our continuous convention (Cycles puts pixel centres at
``+ 0.5``, as we do). The right camera uses ``cx1 = cx + doffs``. Checked against the
exact ray caster by ``tests/test_cycles.py``.

Materials (the Principled BSDF of Blender 5):
    base colour  colour, or ``texture_image`` as a float image (linear, bilinear, repeat;
                 image row 0 at v = 0, as Mitsuba's bitmap reads it), photographs of
                 ``image`` textures included (resolved from the scene's folder)
    roughness, metallic, transmission -> Roughness, Metallic, Transmission Weight
    bump         Bump node (Strength 1, Distance = ``bump``) on the texture's luminance
                 into Normal: Mitsuba's ``bumpmap`` model (height along the normal)
    opaque       IOR 1.5 and Specular IOR Level = ``specular`` (F0 = 0.08 * specular,
                 Mitsuba's principled definition)
    transmissive IOR = ``ior``, IOR Level 0.5
    thin pane    no Principled: Transparent (undeflected) mixed with a sharp white
                 Glossy by the pane's two-interface reflectance 2 F / (1 + F), F the
                 dielectric Fresnel term at ``ior`` seen from outside on either side
                 (Mitsuba's ``thindielectric``)

Lights:
    constant     world background of that radiance
    envmap       Mitsuba's own ``envmap`` evaluated at the texel centres of a 1024 x 512
                 equirectangular world image (same file, rotation and intensity)
    sunsky       Mitsuba's own sun-sky evaluated: the sky (sun removed) as a 512 x 256
                 equirectangular world image, the sun as a Blender sun light with
                 Mitsuba's angular diameter and the irradiance (W/m^2) of Mitsuba's sun
                 disc (an approximation: Cycles sees a uniform disc, no limb darkening)
    point        point light of radius 0, power P = 4 pi I (Cycles: I = P / (4 pi) W/sr)
    spot         spot light, radius 0, P = 4 pi I, cone = 2 cutoff_angle; Blender's
                 smoothstep blend from beam_width to cutoff approximates Mitsuba's
                 linear-in-angle falloff
    area         the emitting rectangle itself as a mesh: Emission (strength 1 =
                 radiance in W/m^2/sr) on the front (+z) side, black diffuse behind,
                 like Mitsuba's one-sided area emitter; visible to the camera and in
                 the Z pass, as in the ground truth
Fog (``fog.mode: volumetric`` only; composited fog is added to the clear render by
render/imaging/fog.py for both backends): a tessellated ball of ``fog.radius`` around the left
camera holding a homogeneous volume with sigma_s = density * albedo and
sigma_a = density * (1 - albedo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from render.cycles.primitives import primitive_mesh
from render.rig import StereoRig
from render.sample_assets import SampleAssets
from render.world_light import world_light
from scenes.errors import SpecError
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

#: OpenCV camera axes -> Blender camera axes (x right, y up, looking down -z).
CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])
#: Camera clip range, metres (Mitsuba's near_clip / far_clip).
CLIP_START, CLIP_END = 1e-3, 1e6
#: Sensor width in mm given to Blender (any value works: only lens / width matters).
SENSOR_WIDTH_MM = 36.0


@dataclass
class BlenderScene:
    """What :func:`build_scene` made: the scene, its two cameras and its objects."""

    scene: Any
    cameras: tuple[Any, Any]
    objects: list[tuple[Any, ObjectSpec]]  # Blender object and the spec object it shows
    fog: Any | None
    opaque: Any  # plain diffuse material, the view-layer override for the Z pass


def _rgb(value: float | list[float]) -> np.ndarray:
    return np.full(3, float(value)) if isinstance(value, int | float) else np.asarray(value, float)


def _power(rgb: np.ndarray, per_unit: float) -> tuple[float, tuple[float, float, float]]:
    """Blender (energy, colour) for an RGB quantity: energy = per_unit * max channel."""
    peak = float(rgb.max())
    colour = rgb / peak if peak > 0 else np.ones(3)
    return per_unit * peak, tuple(float(c) for c in colour)


def _mesh_object(bpy, scene, name: str, vertices: np.ndarray, faces: np.ndarray,
                 uv: np.ndarray | None = None, normals: np.ndarray | None = None):
    """A mesh object (identity transform) linked into ``scene``; per-vertex uv/normals."""
    me = bpy.data.meshes.new(name)
    me.from_pydata(np.asarray(vertices, float), [], np.asarray(faces, np.int64))
    if uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", uv[np.asarray(faces).ravel()].astype(np.float32).ravel())
    if normals is not None:
        me.shade_smooth()
        me.normals_split_custom_set_from_vertices(normals.tolist())
    me.update()
    obj = bpy.data.objects.new(name, me)
    scene.collection.objects.link(obj)
    return obj


def _object_geometry(obj: ObjectSpec, assets: SampleAssets, field: str):
    """World-space (vertices, faces, uv or None, normals or None) of one spec object
    (``field`` names it, e.g. ``objects[3]``); the uv already times the material's
    ``texture_repeat`` (the image node wraps), as Mitsuba's bitmap ``to_uv`` scale does."""
    m = np.asarray(obj.to_world, float)
    normals = None
    if obj.shape.type == "mesh":
        tri = assets.mesh(obj, field)
        vertices, faces, uv = tri.transformed(m), tri.faces, tri.uv
    else:
        prim = primitive_mesh(obj.shape.type)
        vertices, faces, uv = prim.transformed(m), prim.faces, prim.uv
        if prim.normals is not None:  # normals transform with the inverse transpose
            normals = prim.normals @ np.linalg.inv(m[:3, :3])
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    if uv is not None and obj.material.repeat_uv != (1.0, 1.0):
        uv = uv * np.asarray(obj.material.repeat_uv)
    return vertices, faces, uv, normals


# ------------------------------------------------------------------------- materials
def _new_material(bpy, name: str):
    mat = bpy.data.materials.new(name)
    mat.node_tree.nodes.clear()
    out = mat.node_tree.nodes.new("ShaderNodeOutputMaterial")
    return mat, mat.node_tree.nodes, mat.node_tree.links, out


def _math(nodes, links, op: str, *operands):
    """A Math node ``op(*operands)``; each operand a float or a node output socket."""
    node = nodes.new("ShaderNodeMath")
    node.operation = op
    for k, operand in enumerate(operands):
        if isinstance(operand, int | float):
            node.inputs[k].default_value = float(operand)
        else:
            links.new(operand, node.inputs[k])
    return node.outputs[0]


def _thin_pane(nodes, links, ior: float):
    """Shader socket of a thin dielectric pane (see the module docstring)."""
    geometry = nodes.new("ShaderNodeNewGeometry")
    fresnel = nodes.new("ShaderNodeFresnel")
    # Cycles inverts the IOR on back faces; pre-invert it there so both sides see ``ior``
    links.new(_math(nodes, links, "MULTIPLY_ADD", geometry.outputs["Backfacing"],
                    1.0 / ior - ior, ior), fresnel.inputs["IOR"])
    f = fresnel.outputs["Fac"]
    reflectance = _math(nodes, links, "DIVIDE", _math(nodes, links, "MULTIPLY", f, 2.0),
                        _math(nodes, links, "ADD", f, 1.0))
    glossy = nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.0
    glossy.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    mix = nodes.new("ShaderNodeMixShader")
    links.new(reflectance, mix.inputs["Fac"])
    links.new(nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    links.new(glossy.outputs[0], mix.inputs[2])
    return mix.outputs[0]


def _texture_node(bpy, nodes, image: np.ndarray, name: str):
    """Image Texture node of an (res, res, 3) float32 linear image (row 0 at v = 0)."""
    h, w = image.shape[:2]
    img = bpy.data.images.new(name, width=w, height=h, alpha=False, float_buffer=True)
    img.colorspace_settings.name = "Linear Rec.709"
    rgba = np.concatenate([image, np.ones((h, w, 1), np.float32)], -1)
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())
    img.pack()
    node = nodes.new("ShaderNodeTexImage")
    node.image, node.interpolation, node.extension = img, "Linear", "REPEAT"
    return node


def _bump(nodes, links, colour, relief: float):
    """Normal socket of a Bump node whose height is ``relief`` metres times the
    luminance (RGB to BW, Rec. 709 in a linear Rec. 709 scene) of ``colour``: one
    displaced sheet seen from both sides, as Mitsuba's ``bumpmap`` (tests/test_bump.py
    renders both faces in both backends)."""
    grey = nodes.new("ShaderNodeRGBToBW")
    links.new(colour, grey.inputs["Color"])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 1.0
    bump.inputs["Distance"].default_value = relief
    links.new(grey.outputs["Val"], bump.inputs["Height"])
    return bump.outputs["Normal"]


def material(bpy, m: MaterialSpec, name: str, assets: SampleAssets,
             field: str = "material"):
    """The Blender material of the shared material model (see the module docstring);
    ``assets`` makes its texture image, ``field`` names ``m`` in errors."""
    mat, nodes, links, out = _new_material(bpy, name)
    if m.transmission > 0.0 and m.thin:
        links.new(_thin_pane(nodes, links, m.ior), out.inputs["Surface"])
        return mat
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    tex = assets.texture(m, field)
    if tex is None:
        bsdf.inputs["Base Color"].default_value = (*_rgb(m.base_color), 1.0)
    else:
        colour = _texture_node(bpy, nodes, tex, f"{name}.texture").outputs["Color"]
        links.new(colour, bsdf.inputs["Base Color"])
        if m.bump is not None:
            links.new(_bump(nodes, links, colour, m.bump), bsdf.inputs["Normal"])
    bsdf.inputs["Roughness"].default_value = m.roughness
    bsdf.inputs["Metallic"].default_value = m.metallic
    bsdf.inputs["Transmission Weight"].default_value = m.transmission
    transmissive = m.transmission > 0.0
    bsdf.inputs["IOR"].default_value = m.ior if transmissive else 1.5
    bsdf.inputs["Specular IOR Level"].default_value = 0.5 if transmissive else m.specular
    links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat


def _emitter_material(bpy, radiance: np.ndarray, name: str):
    """Front-side (+normal) emission of ``radiance`` W/m^2/sr, black diffuse behind."""
    mat, nodes, links, out = _new_material(bpy, name)
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (*radiance, 1.0)
    emission.inputs["Strength"].default_value = 1.0
    black = nodes.new("ShaderNodeBsdfDiffuse")
    black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    mix = nodes.new("ShaderNodeMixShader")
    links.new(nodes.new("ShaderNodeNewGeometry").outputs["Backfacing"], mix.inputs["Fac"])
    links.new(emission.outputs[0], mix.inputs[1])
    links.new(black.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], out.inputs["Surface"])
    mat.cycles.emission_sampling = "FRONT"
    return mat


def _fog_material(bpy, density: float, albedo: np.ndarray):
    """Volume-only material: sigma_s = density * albedo, sigma_a = density * (1 - albedo)."""
    mat, nodes, links, out = _new_material(bpy, "fog")
    add = nodes.new("ShaderNodeAddShader")
    for k, kind in enumerate(("ShaderNodeVolumeScatter", "ShaderNodeVolumeAbsorption")):
        node = nodes.new(kind)  # Cycles: scatter = density * colour, absorb = density * (1 - c)
        node.inputs["Color"].default_value = (*albedo, 1.0)
        node.inputs["Density"].default_value = density
        links.new(node.outputs[0], add.inputs[k])
    links.new(add.outputs[0], out.inputs["Volume"])
    return mat


# ---------------------------------------------------------------------------- lights
def _world(bpy, scene, spec: SceneSpec, base_dir=None):
    """World background from the sample's :class:`~render.world_light.WorldLight`: a
    constant colour, or its equirectangular image (constant radiance, skies without
    their suns, environment maps; relative paths from ``base_dir``); a sun light per
    sun."""
    world = bpy.data.worlds.new("world")
    scene.world = world
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    background = nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = 1.0
    links.new(background.outputs[0], nodes.new("ShaderNodeOutputWorld").inputs["Surface"])
    light = world_light(spec, base_dir)
    if light.image is None:
        background.inputs["Color"].default_value = (*light.constant, 1.0)
        return
    for sun in light.suns:
        data = bpy.data.lights.new(f"sun{sun.index}", "SUN")
        data.energy, data.color = _power(sun.irradiance, 1.0)  # sun strength = W/m^2
        data.angle = sun.aperture
        _light_object(bpy, scene, data, None, sun.direction)
    h, w = light.image.shape[:2]
    img = bpy.data.images.new("sky", width=w, height=h, alpha=False, float_buffer=True)
    img.colorspace_settings.name = "Linear Rec.709"
    rgba = np.concatenate([light.image, np.ones((h, w, 1))], -1).astype(np.float32)
    img.pixels.foreach_set(rgba.ravel())
    img.pack()
    env = nodes.new("ShaderNodeTexEnvironment")
    env.image, env.interpolation = img, "Linear"
    links.new(env.outputs["Color"], background.inputs["Color"])


def _light_object(bpy, scene, data, position, backwards) -> None:
    """Link a light whose emission axis (local -z) points along ``-backwards``."""
    from mathutils import Vector

    obj = bpy.data.objects.new(data.name, data)
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = Vector(tuple(-np.asarray(backwards, float))).to_track_quat(
        "-Z", "Y")
    if position is not None:
        obj.location = tuple(float(x) for x in position)
    scene.collection.objects.link(obj)


def _point_or_spot(bpy, scene, light: PointLight | SpotLight, j: int) -> None:
    data = bpy.data.lights.new(f"light{j}", light.type.upper())
    data.energy, data.color = _power(_rgb(light.intensity), 4.0 * math.pi)
    data.shadow_soft_size = 0.0
    towards = np.array([0.0, 0.0, -1.0])
    if isinstance(light, SpotLight):
        towards = np.asarray(light.target, float) - np.asarray(light.position, float)
        cos_cut = math.cos(math.radians(light.cutoff_angle))
        cos_beam = math.cos(math.radians(min(light.beam_width, light.cutoff_angle)))
        data.spot_size = 2.0 * math.radians(light.cutoff_angle)
        data.spot_blend = (cos_beam - cos_cut) / (1.0 - cos_cut)
    _light_object(bpy, scene, data, light.position, -towards)


def _area(bpy, scene, light: AreaLight, j: int) -> None:
    prim = primitive_mesh("rectangle")
    obj = _mesh_object(bpy, scene, f"area{j}",
                       prim.transformed(np.asarray(light.to_world, float)), prim.faces)
    obj.data.materials.append(_emitter_material(bpy, _rgb(light.radiance), f"area{j}"))


#: The lights that are Blender objects, by model, and those the world holds (:func:`_world`).
_LIGHT_OBJECTS = {PointLight: _point_or_spot, SpotLight: _point_or_spot, AreaLight: _area}
_WORLD_LIGHTS = (ConstantLight, SunSkyLight, EnvmapLight)


def _lights(bpy, scene, spec: SceneSpec) -> None:
    """Point, spot and area lights (:data:`_LIGHT_OBJECTS`); a light model in neither
    table is an error, not a light left out."""
    for j, light in enumerate(spec.lights):
        if (make := _LIGHT_OBJECTS.get(type(light))) is not None:
            make(bpy, scene, light, j)
        elif type(light) not in _WORLD_LIGHTS:
            raise TypeError(f"lights[{j}]: no Cycles light for {type(light).__name__}")


# --------------------------------------------------------------------------- cameras
def _camera(bpy, scene, rig: StereoRig, view: int):
    k = rig.K(view)
    w, h = rig.width, rig.height
    cam = bpy.data.cameras.new(f"cam{view}")
    cam.type, cam.sensor_fit, cam.sensor_width = "PERSP", "HORIZONTAL", SENSOR_WIDTH_MM
    cam.lens = k[0, 0] * SENSOR_WIDTH_MM / w
    cam.shift_x = (w / 2.0 - k[0, 2]) / w
    cam.shift_y = (k[1, 2] - h / 2.0) / w
    cam.clip_start, cam.clip_end = CLIP_START, CLIP_END
    obj = bpy.data.objects.new(f"cam{view}", cam)
    obj.matrix_world = (rig.camera_to_world(view) @ CV_TO_BLENDER).T.tolist()
    scene.collection.objects.link(obj)
    return obj


def build_scene(bpy, spec: SceneSpec, assets: SampleAssets) -> BlenderScene:
    """Fill the (freshly reset) Blender session's scene with ``spec`` (its rig, textures
    and meshes from ``assets``)."""
    rig = assets.rig
    if not math.isclose(rig.fx, rig.fy, rel_tol=1e-9):
        raise SpecError(f"rig.fy: the Cycles backend renders square pixels only "
                        f"(fx={rig.fx}, fy={rig.fy})")
    scene = bpy.context.scene
    objects = []
    # objects with equal materials share one, as in Mitsuba (the repeat is in the UVs)
    shared: dict[str, object] = {}
    for i, obj in enumerate(spec.objects):
        vertices, faces, uv, normals = _object_geometry(obj, assets, f"objects[{i}]")
        b = _mesh_object(bpy, scene, f"o{i}", vertices, faces, uv, normals)
        key = obj.material.model_copy(update={"texture_repeat": 1.0}).model_dump_json()
        if key not in shared:
            shared[key] = material(bpy, obj.material, f"o{i}", assets, f"objects[{i}].material")
        b.data.materials.append(shared[key])
        objects.append((b, obj))
    _world(bpy, scene, spec, assets.base_dir)
    _lights(bpy, scene, spec)
    fog = None
    if spec.fog is not None and spec.fog.mode == "volumetric":
        ball = primitive_mesh("sphere")
        centre = rig.to_world[:3, 3]
        fog = _mesh_object(bpy, scene, "fog", ball.vertices * spec.fog.radius + centre,
                           ball.faces)
        fog.data.materials.append(_fog_material(bpy, spec.fog.density, _rgb(spec.fog.albedo)))
    cameras = (_camera(bpy, scene, rig, 0), _camera(bpy, scene, rig, 1))
    opaque, nodes, links, out = _new_material(bpy, "opaque")
    links.new(nodes.new("ShaderNodeBsdfDiffuse").outputs[0], out.inputs["Surface"])
    return BlenderScene(scene, cameras, objects, fog, opaque)
