"""The fast data path keeps the same bits: adaptive EDGE against the exhaustive reference,
the geometry-only truth scene against the image scene, textures and meshes made once."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import affine, rig_dict, scene_dict

import render.sample_assets
from render.corpus.dataset import Dataset, sha256
from render.masks import Mask, has
from render.mitsuba.geometry import mitsuba_ground_truth
from render.mitsuba.renderer import MitsubaRenderer
from render.options import RenderOptions
from render.pipeline import ground_truth, render_sample
from render.sample_assets import SampleAssets
from render.truth.edges import RiskyGeometry, edge_mask, exhaustive_edge_mask
from render.truth.outlines import MeshEdges
from render.truth.views import pixel_rays, view_truth
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec
from scenes.stress import SUITES, default_rig, suite_cases

REPO = Path(__file__).resolve().parents[1]
W, H = 80, 60


def _both_edges(spec: SceneSpec):
    """(adaptive, exhaustive) full mask bitfields of both views of ``spec``."""
    g = ground_truth(spec)
    for view in (0, 1):
        fast = g.truth(view)
        ref = view_truth(g.caster, g.rig.nominal(), view, g.table, g.particles[view],
                         spec.fog, risky=g.risky, exhaustive=True)
        yield view, fast, ref


def _family_specs():
    for family in ("flying", "street", "indoor"):
        cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
        cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"width": W,
                                                                        "height": H})})
        for index in range(3):
            yield f"{family}/{index}", sample_scene(cfg, 5, index)[0]


@pytest.mark.slow
@pytest.mark.parametrize("name,spec", list(_family_specs()), ids=lambda x: x
                         if isinstance(x, str) else "")
def test_adaptive_edge_equals_the_exhaustive_mask_on_the_families(name, spec):
    for view, fast, ref in _both_edges(spec):
        np.testing.assert_array_equal(fast.masks, ref.masks, err_msg=f"{name} view {view}")


@pytest.mark.slow
@pytest.mark.parametrize("suite", list(SUITES))
def test_adaptive_edge_equals_the_exhaustive_mask_on_the_stress_suites(suite):
    for case_name, case in suite_cases(suite, default_rig(64, 48), 0):
        for view, fast, ref in _both_edges(SceneSpec.from_dict(case.scene)):
            np.testing.assert_array_equal(fast.masks, ref.masks,
                                          err_msg=f"{suite}/{case_name} view {view}")


def _wire_scene(y: float, radius: float, thin: bool) -> SceneSpec:
    """A wall at z = 8 and a horizontal wire at z = 4, height ``y`` (rig 96x72, f 80)."""
    rot = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # local z (the axis) -> world x
    wire = {"name": "wire", "shape": {"type": "cylinder"}, "tags": ["thin"] if thin else [],
            "to_world": affine((radius, radius, 6.0), (-3.0, y, 4.0), rot)}
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((8, 8, 1), (0, 0, 8.0))}
    return SceneSpec.from_dict(scene_dict(rig_dict(baseline=0.3), [wall, wire]))


@pytest.mark.parametrize("thin", [True, False])
def test_a_wire_between_pixel_centres_is_found_through_its_outline(thin):
    """A wire 0.3 px thick on the line v = 30 between centre rows 29.5 and 30.5: no
    centre ray hits it, the sub-pixel rays of rows 29 and 30 do (disparity 6 against the
    wall's 3). Its outline (the tessellated cylinder's contour) makes those pixels
    candidates, tagged ``thin`` or not; without any geometry the adaptive test would
    miss the wire."""
    f, z = 80.0, 4.0
    spec = _wire_scene(y=(30.0 - 36.0) * z / f, radius=0.15 * z / f, thin=thin)
    g = ground_truth(spec)
    rig = g.rig.nominal()
    origin, dirs, z_per_t = pixel_rays(rig, 0)
    hits = g.caster.cast(origin, dirs)
    assert not (hits.index == 1).any()  # the wire is between the centres
    disparity = rig.disparity_from_depth(hits.t * z_per_t)
    instance = np.where(np.isfinite(hits.t), hits.index + 1, 0)
    ref = exhaustive_edge_mask(g.caster, rig, 0, g.risky.closed).reshape(rig.height, rig.width)
    rows = np.nonzero(ref.any(axis=1))[0]
    assert set(rows) == {29, 30} and ref[29].sum() > 40
    fast = edge_mask(g.caster, rig, 0, disparity, instance, g.risky)
    np.testing.assert_array_equal(fast.reshape(ref.shape), ref)
    blind = dataclasses.replace(g.risky, meshes=MeshEdges.empty(), primitives=())
    assert not edge_mask(g.caster, rig, 0, disparity, instance, blind).any()


def test_an_edge_just_outside_the_first_row_is_found():
    """An occluder covering v < 0.2: the centres of row 0 (v = 0.5) miss it, its top
    sub-rays (v = 0.125) hit it; the ring of centres cast above the image finds it."""
    f, z = 80.0, 2.0
    top = (0.2 - 36.0) * z / f  # the occluder's lower border, world y (image v = 0.2)
    board = {"name": "board", "shape": {"type": "rectangle"},
             "to_world": affine((4, 1, 1), (0, top - 1.0, z))}
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((8, 8, 1), (0, 0, 8.0))}
    spec = SceneSpec.from_dict(scene_dict(rig_dict(baseline=0.3), [wall, board]))
    for view, fast, ref in _both_edges(spec):
        assert not (fast.instance == 2).any()  # no centre ray sees the board
        assert has(ref.masks, Mask.EDGE)[0].sum() > 40, view
        np.testing.assert_array_equal(fast.masks, ref.masks)


def _textured_scene() -> SceneSpec:
    """Two meshes sharing a texture, a sphere with another, a left-only droplet."""
    quad = {"type": "mesh", "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
            "faces": [[0, 1, 2], [0, 2, 3]]}
    noise = {"type": "noise", "scale": 0.2, "resolution": 32, "seed": 3}
    objects = [
        {"name": "a", "shape": quad, "to_world": affine((1, 1, 1), (-1, 0, 4)),
         "material": {"texture": noise}},
        {"name": "b", "shape": quad, "to_world": affine((1, 1, 1), (1, 0, 5)),
         "material": {"texture": noise, "texture_repeat": 2.0}},
        {"name": "c", "shape": {"type": "sphere"}, "to_world": affine((0.5,) * 3, (0, 1, 3)),
         "material": {"texture": {**noise, "seed": 4}}},
        {"name": "drop", "shape": {"type": "sphere"}, "tags": ["particle", "view0"],
         "to_world": affine((0.05,) * 3, (0, 0, 1)), "material": {"transmission": 1.0}},
    ]
    return SceneSpec.from_dict(scene_dict(rig_dict(width=48, height=36, f=40.0), objects,
                                          spp=2))


@pytest.mark.parametrize("backend", ["mitsuba", pytest.param("cycles", marks=pytest.mark.bpy)])
def test_each_texture_and_mesh_is_made_once_per_sample(tmp_path, monkeypatch, backend):
    """Per-view image scenes, the geometry-only truth scene and the particles' scene (or
    the Cycles scene) share one texture per distinct texture and one load per mesh."""
    made, loaded = [], []

    def counted_texture(m, base_dir, field):
        made.append(field)
        return real_texture(m, base_dir, field)

    def counted_mesh(shape, base_dir, field):
        loaded.append(field)
        return real_mesh(shape, base_dir, field=field)

    real_texture, real_mesh = render.sample_assets.texture_image, render.sample_assets.load_mesh
    monkeypatch.setattr(render.sample_assets, "texture_image", counted_texture)
    monkeypatch.setattr(render.sample_assets, "load_mesh", counted_mesh)
    render_sample(_textured_scene(), tmp_path / "s", RenderOptions(backend=backend))
    assert sorted(made) == ["objects[0].material", "objects[2].material"]
    assert sorted(loaded) == ["objects[0].shape", "objects[1].shape"]
    assert (tmp_path / "s" / "disp0.pfm").exists()


def test_the_geometry_only_scene_gives_the_truth_of_the_image_scene():
    """Ground truth cast against the geometry-only scene (no BSDFs, textures, UVs or
    environment) equals, bit for bit, the truth cast against the full image scene."""
    spec = _textured_scene()
    spec = spec.model_copy(update={"objects": spec.objects[:3]})  # no particle: shareable
    spec = SceneSpec.from_dict(spec.model_dump(mode="json"))
    images = MitsubaRenderer(spec)
    assert images.solid_scene is not None
    shared = mitsuba_ground_truth(spec, SampleAssets(spec), images.solid_scene)
    own = mitsuba_ground_truth(spec, SampleAssets(spec))
    assert own.caster.scene is not images.solid_scene
    for view in (0, 1):
        a, b = shared.truth(view), own.truth(view)
        for field in ("depth", "disparity", "normal", "instance", "material", "masks"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert has(a.masks, Mask.VALID).mean() > 0.3


def test_risky_geometry_holds_every_surface_and_which_are_closed():
    """Primitives and area lights are kept for tessellation per view; mesh edges are
    welded (a quad's diagonal is a fold, its four sides its boundary); a cube is
    closed with outward normals, a rectangle is not."""
    quad = {"type": "mesh", "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
            "faces": [[0, 1, 2], [0, 2, 3]]}
    objects = [{"name": "wall", "shape": {"type": "rectangle"},
                "to_world": affine((8, 8, 1), (0, 0, 8.0))},
               {"name": "box", "shape": {"type": "cube"}, "to_world": affine((1, 1, 1),
                                                                             (0, 0, 4.0))},
               {"name": "quad", "shape": quad, "to_world": affine((1, 1, 1), (2, 0, 5.0))}]
    lights = [{"type": "constant"}, {"type": "area", "to_world": affine((1, 1, 1), (0, 3, 5))}]
    spec = SceneSpec.from_dict(scene_dict(rig_dict(), objects, lights=lights))
    risky = RiskyGeometry.from_spec(spec, SampleAssets(spec))
    assert [p.kind for p in risky.primitives] == ["rectangle", "cube", "rectangle"]
    assert risky.meshes.boundary.shape == (4, 2, 3) and risky.meshes.folds.shape == (1, 2, 3)
    assert risky.closed.tolist() == [0, 0, 1, 0, 0]


def test_file_hashes_come_from_the_bytes_written(tmp_path):
    """``render_sample`` hashes each file as it writes it: the digests name exactly the
    folder's files and equal a fresh hash of each; the manifest entry takes them as
    they are and refuses a set that is not the folder's."""
    stats = render_sample(_textured_scene(), tmp_path / "samples" / "000000")
    folder = tmp_path / "samples" / "000000"
    on_disk = {p.relative_to(folder).as_posix(): sha256(p)
               for p in folder.rglob("*") if p.is_file()}
    assert stats.files == on_disk and "meshes/000.ply" in on_disk
    ds = Dataset(tmp_path)
    assert ds.entry_for(0, {}, stats.files)["files"] == ds.entry_for(0, {})["files"]
    with pytest.raises(RuntimeError, match="not the files in the folder"):
        ds.entry_for(0, {}, {k: v for k, v in stats.files.items() if k != "im0.png"})
