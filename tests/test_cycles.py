"""Cycles backend (bpy) against the exact ground truth and Mitsuba; asset import through bpy."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import trimesh
from conftest import affine, rig_dict, rotation_xyz, scene_dict

from render.cycles.assets import import_asset
from render.cycles.renderer import CyclesRenderer
from render.cycles.session import fresh_session
from render.masks import Mask
from render.mitsuba.renderer import MitsubaRenderer
from render.options import RenderOptions
from render.pipeline import ground_truth
from scenes.errors import SpecError
from scenes.spec import SceneSpec

pytestmark = pytest.mark.bpy

SPP = 16


def _scene(lights: list[dict] | None = None) -> SceneSpec:
    """A moved rig with an off-centre principal point and doffs; a textured tilted wall,
    a rotated box, a textured sphere, a cylinder and a disk in front; constant light unless
    ``lights`` is given (positions in the left camera's frame)."""
    pose = np.eye(4)
    pose[:3, :3] = rotation_xyz(0.1, -0.2, 0.05)
    pose[:3, 3] = (0.5, -0.3, 1.0)
    rig = rig_dict(width=64, height=48, f=55.0, cx=29.3, cy=26.1, baseline=0.25, doffs=3.5,
                   to_world=pose)

    def world(m):
        return (pose @ np.asarray(m)).tolist()

    objects = [
        {"name": "wall", "shape": {"type": "rectangle"},
         "to_world": world(affine((3, 3, 1), (0, 0, 5), rotation_xyz(0.4, 0.3, 0.2))),
         "material": {"base_color": [0.7, 0.5, 0.3],
                      "texture": {"type": "stripes", "scale": 0.1, "angle": 30}}},
        {"name": "box", "shape": {"type": "cube"},
         "to_world": world(affine((0.5, 0.4, 0.3), (-0.6, 0.2, 3.0), rotation_xyz(0.5, 0.7, 0.1))),
         "material": {"base_color": [0.2, 0.6, 0.3], "roughness": 0.3}},
        {"name": "ball", "shape": {"type": "sphere"},
         "to_world": world(affine((0.45,) * 3, (0.8, -0.3, 3.3))),
         "material": {"base_color": [0.8, 0.2, 0.2], "roughness": 0.4,
                      "texture": {"type": "checker", "scale": 0.125}}},
        {"name": "pipe", "shape": {"type": "cylinder"},
         "to_world": world(affine((0.2, 0.2, 1.0), (0.2, -0.9, 3.8), rotation_xyz(1.5, 0.3, 0))),
         "material": {"base_color": [0.3, 0.4, 0.8]}},
        {"name": "plate", "shape": {"type": "disk"},
         "to_world": world(affine((0.4, 0.4, 1), (-0.3, 0.9, 4.0), rotation_xyz(0.3, -0.4, 0))),
         "material": {"base_color": [0.9, 0.8, 0.2]}},
    ]
    lights = copy.deepcopy(lights)
    for light in lights or []:
        for key in ("position", "target"):
            if key in light:
                light[key] = (pose @ [*light[key], 1.0])[:3].tolist()
        if "to_world" in light:
            light["to_world"] = world(light["to_world"])
    return SceneSpec.from_dict(scene_dict(rig, objects, lights=lights, spp=SPP))


@pytest.fixture(scope="module")
def renderers():
    spec = _scene()
    mitsuba = MitsubaRenderer(spec)
    return mitsuba, CyclesRenderer(spec), ground_truth(spec, images=mitsuba)


@pytest.mark.parametrize("view", [0, 1])
def test_z_pass_is_the_exact_camera_z_depth(renderers, view):
    _, cycles, ground = renderers
    truth = ground.truth(view)
    z = cycles.depth_pass(view)
    assert z.shape == truth.depth.shape and z.dtype == np.float32
    inner = (truth.masks & Mask.EDGE) == 0
    valid = inner & ((truth.masks & Mask.VALID) > 0)
    # every object is compared (Cycles sees 128-segment tessellations of the curved ones)
    assert set(np.unique(truth.instance[valid])) == {1, 2, 3, 4, 5}
    rel = np.abs(z[valid] - truth.depth[valid]) / truth.depth[valid]
    assert rel.max() < 5e-3, f"view {view}: max relative depth error {rel.max():.2e}"
    assert np.array_equal(np.isinf(z[inner]), np.isinf(truth.depth[inner]))  # same sky


@pytest.mark.parametrize("view", [0, 1])
def test_mean_brightness_matches_mitsuba(renderers, view):
    mitsuba, cycles, _ = renderers
    a = cycles.render_view(view, SPP)
    b = mitsuba.render_view(view, SPP)
    assert a.shape == b.shape == (48, 64, 3) and a.dtype == np.float32
    ratio = a.reshape(-1, 3).mean(0) / b.reshape(-1, 3).mean(0)
    assert np.all(np.abs(ratio - 1.0) < 0.10), f"view {view}: Cycles / Mitsuba = {ratio}"


@pytest.mark.parametrize("light", [
    {"type": "point", "position": [0, -1, 1], "intensity": 8.0},
    {"type": "spot", "position": [0, -1, 0], "target": [0, 0, 5], "intensity": 20.0,
     "cutoff_angle": 25.0, "beam_width": 15.0},
    {"type": "area", "to_world": affine((1, 1, 1), (0, -2, 2.5), rotation_xyz(-1.3, 0, 0)),
     "radiance": 6.0},
    {"type": "sunsky"},
], ids=lambda light: light["type"])
def test_light_units_match_mitsuba(light):
    """Point/spot power 4 pi I, area emission = radiance, Mitsuba's own sky and sun."""
    spec = _scene([light])
    a = CyclesRenderer(spec).render_view(0, SPP)
    b = MitsubaRenderer(spec).render_view(0, SPP)
    ratio = a.reshape(-1, 3).mean(0) / b.reshape(-1, 3).mean(0)
    assert np.all(np.abs(ratio - 1.0) < 0.10), f"{light['type']}: Cycles / Mitsuba = {ratio}"


def test_renderer_rebuilds_after_the_session_was_reset(renderers):
    _, cycles, _ = renderers
    before = cycles.depth_pass(0)
    fresh_session(object())  # what an asset import or another renderer does
    np.testing.assert_array_equal(cycles.depth_pass(0), before)


def _bounds(obj: dict) -> np.ndarray:
    v = np.asarray(obj["shape"]["vertices"])
    return np.stack([v.min(0), v.max(0)])


def test_import_glb_written_by_trimesh(tmp_path):
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    box.apply_translation((1.0, 2.0, 3.0))
    box.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[255, 0, 0, 255], roughnessFactor=0.25, metallicFactor=0.0))
    path = tmp_path / "box.glb"
    box.export(path)
    objs = import_asset(path)
    assert len(objs) == 1
    obj = objs[0]
    assert len(obj["shape"]["faces"]) == 12
    np.testing.assert_allclose(_bounds(obj), [[0.5, 1.0, 1.5], [1.5, 3.0, 4.5]], atol=1e-6)
    np.testing.assert_allclose(obj["material"]["base_color"], [1.0, 0.0, 0.0], atol=1e-3)
    assert obj["material"]["roughness"] == pytest.approx(0.25, abs=1e-3)
    assert SceneSpec.from_dict(scene_dict(rig_dict(), objs)).objects[0].shape.type == "mesh"


def test_import_blend_saved_by_bpy(tmp_path):
    bpy = fresh_session(object())
    mesh = bpy.data.meshes.new("cube")
    corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh.from_pydata(corners, [], quads)
    obj = bpy.data.objects.new("cube", mesh)
    obj.location, obj.scale = (0.0, 0.0, 1.0), (2.0, 1.0, 0.5)
    mat = bpy.data.materials.new("paint")
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.2, 0.4, 0.6, 1.0)
    bsdf.inputs["Metallic"].default_value = 0.5
    mesh.materials.append(mat)
    bpy.context.scene.collection.objects.link(obj)
    path = tmp_path / "cube.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    objs = import_asset(path)
    assert [o["name"] for o in objs] == ["cube"]
    assert len(objs[0]["shape"]["faces"]) == 12  # six quads, triangulated
    np.testing.assert_allclose(_bounds(objs[0]), [[-2, -1, 0.5], [2, 1, 1.5]], atol=1e-6)
    np.testing.assert_allclose(objs[0]["material"]["base_color"], [0.2, 0.4, 0.6], atol=1e-6)
    assert objs[0]["material"]["metallic"] == pytest.approx(0.5)


@pytest.mark.parametrize("name, content", [("missing.glb", None), ("junk.glb", b"not glb"),
                                           ("junk.blend", b"not a blend"),
                                           ("model.obj", b"v 0 0 0\n")])
def test_bad_assets_raise_one_line_naming_the_file(tmp_path, name, content):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SpecError) as err:
        import_asset(path)
    assert name in str(err.value) and "\n" not in str(err.value)


@pytest.mark.bpy
def test_generate_with_cycles_images_passes_check(tmp_path):
    """End to end: Cycles images with the exact ground truth pass the photometric QA."""
    import subprocess
    import sys

    cfg = tmp_path / "small.yaml"
    cfg.write_text("family: flying\nrig: {width: 48, height: 36, fx: [40, 44]}\n"
                   "disparity: [3, 20]\nspp: 8\nflying: {objects: [3, 4]}\n"
                   "materials: {specular: 0.0, transparent: 0.0}\n")
    out = tmp_path / "ds"
    res = subprocess.run([sys.executable, "-m", "train.cli", "generate", str(cfg), "--out",
                          str(out), "-n", "2", "--backend", "cycles"], capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    check = subprocess.run([sys.executable, "-m", "train.cli", "check", str(out)],
                           capture_output=True, text=True, timeout=600)
    assert check.returncode == 0, check.stdout
    assert '"backend": "cycles"' in (out / "dataset.json").read_text()


@pytest.mark.bpy
def test_pool_workers_start_after_bpy_was_imported_here(tmp_path):
    """A driver that rendered with Cycles in-process can still start Cycles workers."""
    from render.corpus.engines import SceneJob, run_corpus

    fresh_session(object())  # bpy imported here: its script folders join sys.path
    scene = scene_dict(rig_dict(width=24, height=18), [{
        "name": "wall", "shape": {"type": "rectangle"},
        "to_world": affine((4, 4, 1), (0, 0, 3))}], spp=2)
    jobs = [SceneJob(i, scene) for i in range(2)]
    counts = run_corpus(tmp_path / "ds", jobs, {"kind": "test", "seed": 0, "config": {}},
                        RenderOptions(backend="cycles"), workers=2)
    assert counts == {"done": 2, "skipped": 0, "failed": 0}
