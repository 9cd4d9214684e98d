"""Asset import through bpy: ``.blend`` and ``.glb`` / ``.gltf`` files -> SceneSpec mesh objects.

``import_asset(path)`` returns one ObjectSpec dict per visible mesh-like object (meshes,
curves, surfaces, text; modifiers and instancing evaluated): its triangles inline
(``shape.vertices`` / ``shape.faces``, the object's world transform applied, vertices
not used by any triangle dropped) and, when its first material has a Principled BSDF,
that node's Base Color, Roughness and Metallic values (the unlinked values: a texture
plugged into an input is not followed). UVs and other material inputs are not carried.

Frames: ``.blend`` vertices are in Blender world coordinates (z up). For glTF, Blender's
importer turns the file's y-up frame into z-up; that is undone, so ``.glb`` vertices are
in the file's own coordinates, as ``scenes.meshes.load_mesh`` (trimesh) reads them.
Place the objects with their ``to_world``. Python scripts inside ``.blend`` files do not
run (Blender's default). Importing resets the process's Blender session, so a
:class:`render.cycles.renderer.CyclesRenderer` rebuilds its scene at its next render.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from render.cycles.session import fresh_session, quiet
from scenes.errors import SpecError
from scenes.spec import MaterialSpec, ObjectSpec, ShapeSpec

SUFFIXES = (".blend", ".glb", ".gltf")
#: Blender world (z up) -> glTF (y up): the inverse of the importer's conversion.
BLENDER_TO_GLTF = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])
_GEOMETRY_TYPES = ("MESH", "CURVE", "SURFACE", "META", "FONT")


def _unit(x: float) -> float:
    return float(np.clip(x, 0.0, 1.0))


def _principled(obj) -> dict:
    """MaterialSpec fields from the object's first material's first Principled BSDF."""
    slots = [s.material for s in obj.material_slots if s.material is not None]
    if not slots or slots[0].node_tree is None:
        return {}
    for node in slots[0].node_tree.nodes:
        if node.bl_idname == "ShaderNodeBsdfPrincipled":
            return {"base_color": [_unit(c) for c in node.inputs["Base Color"].default_value[:3]],
                    "roughness": _unit(node.inputs["Roughness"].default_value),
                    "metallic": _unit(node.inputs["Metallic"].default_value)}
    return {}


def _triangles(obj, to_world, to_frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices (``to_frame @ to_world`` applied) and (F, 3) int64 faces
    of an evaluated object, loose vertices dropped; empty arrays without triangles."""
    mesh = obj.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(3 * len(mesh.vertices))
        mesh.vertices.foreach_get("co", co)
        tris = np.empty(3 * len(mesh.loop_triangles), dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", tris)
    finally:
        obj.to_mesh_clear()
    used, faces = np.unique(tris, return_inverse=True)
    m = to_frame @ np.asarray(to_world, float)
    vertices = co.reshape(-1, 3)[used] @ m[:3, :3].T + m[:3, 3]
    return vertices, faces.reshape(-1, 3)


def import_asset(path: Path | str) -> list[dict]:
    """ObjectSpec dicts (JSON-ready) of every mesh-like object in a ``.blend`` / ``.glb``.

    Raises :class:`SpecError` with one line naming the file when it is missing, of
    another type, unreadable, or holds no triangles.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: asset file not found")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise SpecError(f"{path}: unsupported asset type '{suffix}' (use {', '.join(SUFFIXES)})")
    bpy = fresh_session(object())
    try:
        with quiet():
            if suffix == ".blend":
                bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
            else:
                bpy.ops.import_scene.gltf(filepath=str(path))
    except (RuntimeError, ValueError, KeyError) as exc:  # bpy ops raise RuntimeError
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SpecError(f"{path}: cannot import asset ({why})") from None
    to_frame = np.eye(4) if suffix == ".blend" else BLENDER_TO_GLTF
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out: list[dict] = []
    names: set[str] = set()
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in _GEOMETRY_TYPES or obj.original.hide_render:
            continue
        vertices, faces = _triangles(obj, inst.matrix_world, to_frame)
        if len(faces) == 0:
            continue
        name, k = obj.name, 1
        while name in names:
            name, k = f"{obj.name}.{k}", k + 1
        names.add(name)
        spec = ObjectSpec(name=name,
                          shape=ShapeSpec(type="mesh", vertices=vertices, faces=faces),
                          material=MaterialSpec(**_principled(obj)))
        out.append(spec.model_dump(mode="json", exclude_none=True))
    if not out:
        raise SpecError(f"{path}: asset holds no triangle meshes")
    return out
