"""``envmap`` lights (HDR environment maps): the built-in set found in the installed bpy,
both backends, the exact ground truth unchanged (sky stays SKY), a mirror that shows the
environment, self-contained sample folders, and bad input as one ``error:`` line.

No environment map is committed: the built-in ones are read from the installed bpy, the
others are written by the tests into a temporary folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import rig_dict
from test_bad_input import assert_one_error
from test_cli import cli
from test_layered_data import reflected_index

from render.api import render_file, render_sample
from render.io import read_exr, read_pfm, read_png, write_exr
from render.masks import Mask, has
from render.mitsuba.scene import envmap_to_world
from render.options import RenderOptions
from render.pipeline import ground_truth
from scenes.environments import BUILTIN_ENVIRONMENTS, builtin_environments
from scenes.errors import SpecError
from scenes.photos import file_sha256
from scenes.spec import EnvmapLight, SceneSpec

TRUTH_FILES = ("disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr", "masks0.png",
               "masks1.png", "mask0nocc.png")
MIRROR = "mirror"


def scene(light: dict) -> dict:
    """A grey floor below the horizon, a mirror ball in front and open sky above."""
    floor = [[20, 0, 0, 0], [0, 0, 1, 1.0], [0, -20, 0, 10], [0, 0, 0, 1]]  # y = 1, facing -y
    ball = [[0.6, 0, 0, 0], [0, 0.6, 0, 0.1], [0, 0, 0.6, 3.0], [0, 0, 0, 1]]
    return {"rig": rig_dict(width=64, height=48, f=40.0, baseline=0.2),
            "objects": [
                {"name": "floor", "shape": {"type": "rectangle"}, "to_world": floor,
                 "material": {"base_color": [0.5, 0.5, 0.5]}},
                {"name": MIRROR, "shape": {"type": "sphere"}, "to_world": ball,
                 "material": {"base_color": [0.95, 0.95, 0.95], "metallic": 1.0,
                              "roughness": 0.0}}],
            "lights": [light], "render": {"spp": 4}}


def write_scene(folder: Path, data: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.json").write_text(json.dumps(data))
    return folder / "scene.json"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """(constant-light sample, envmap sample) folders of the same geometry."""
    root = tmp_path_factory.mktemp("envmap")
    const = SceneSpec.from_dict(scene({"type": "constant", "radiance": 0.8}))
    env = SceneSpec.from_dict(scene({"type": "envmap", "builtin": "forest",
                                     "rotation": 30.0, "intensity": 1.5}))
    render_sample(const, root / "const", RenderOptions(linear_exr=True))
    render_sample(env, root / "env", RenderOptions(linear_exr=True))
    return root / "const", root / "env"


def test_the_built_in_environments_are_found_in_the_installed_bpy():
    found = builtin_environments()
    assert sorted(found) == sorted(BUILTIN_ENVIRONMENTS)
    for path in found.values():
        assert path.suffix == ".exr" and path.parent.name == "world"
        assert "studiolights" in path.parts and path.read_bytes()[:4] == b"\x76\x2f\x31\x01"


def test_doctor_lists_the_built_in_environments():
    from render.doctor import _environments_line  # doctor_report also starts bpy (slow)

    line = _environments_line()
    assert line.startswith("environments: 8 built-in")
    assert all(name in line for name in BUILTIN_ENVIRONMENTS)


def test_envmap_up_and_rotation_map_to_the_world():
    up = [0.0, -1.0, 0.0]
    for rot in (0.0, 30.0, -90.0):
        m = envmap_to_world(EnvmapLight(type="envmap", builtin="city", rotation=rot), up)
        np.testing.assert_allclose(m[:3, :3] @ [0, 1, 0], up, atol=1e-12)
        np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)
    a = envmap_to_world(EnvmapLight(type="envmap", builtin="city", rotation=0.0), up)
    b = envmap_to_world(EnvmapLight(type="envmap", builtin="city", rotation=90.0), up)
    x = a[:3, :3] @ [1, 0, 0]  # the map's local x in the world, turned 90 deg about up
    np.testing.assert_allclose(b[:3, :3] @ [1, 0, 0], np.cross(up, x), atol=1e-12)


def test_envmap_keeps_the_exact_ground_truth_and_sky_stays_sky(rendered):
    const, env = rendered
    for name in TRUTH_FILES:
        assert (const / name).read_bytes() == (env / name).read_bytes(), name
    masks = read_png(env / "masks0.png")
    depth = read_exr(env / "depth0.exr")["Z"]
    sky = (masks & int(Mask.SKY)) != 0
    assert 0.2 < sky.mean() < 0.8  # the scene is built to show both sky and surfaces
    np.testing.assert_array_equal(sky, ~np.isfinite(depth))
    # the light did change the images: the sky is the forest, not a constant
    lin = read_exr(env / "im0.exr")
    rgb = np.stack([lin[c] for c in "RGB"], -1)
    assert rgb[sky].std(0).max() > 0.02
    assert (const / "im0.png").read_bytes() != (env / "im0.png").read_bytes()


def test_the_ground_truth_never_reads_the_map(rendered):
    """The truth's scenes leave the environment out: a map that is nowhere to be found
    still gives the same exact truth (the images would fail, the truth does not)."""
    from render.pipeline import ground_truth

    const, _ = rendered
    spec = SceneSpec.from_dict(scene({"type": "envmap", "path": "/nonexistent/map.exr"}))
    truth = ground_truth(spec).truth(0)
    np.testing.assert_array_equal(truth.disparity, read_pfm(const / "disp0.pfm"))
    np.testing.assert_array_equal(truth.masks, read_png(const / "masks0.png"))


def test_a_mirror_shows_the_environment(rendered):
    const, env = rendered
    ball = read_exr(env / "depth0.exr")["instance"] == 2  # object 1 = the mirror ball
    assert ball.sum() > 50
    spread = {}
    for name, folder in (("const", const), ("env", env)):
        lin = read_exr(folder / "im0.exr")
        grey = np.mean([lin[c] for c in "RGB"], 0)[ball]
        spread[name] = grey.std() / grey.mean()
    # a constant world mirrors as (nearly) one colour plus the floor; the forest does not
    assert spread["env"] > 2.0 * spread["const"], spread


def test_sample_keeps_a_copy_of_the_map_and_rerenders_alone(rendered, tmp_path):
    _, env = rendered
    recorded = json.loads((env / "scene.json").read_text())["lights"][0]
    digest = file_sha256(builtin_environments()["forest"])
    assert recorded["builtin"] is None and recorded["sha256"] == digest
    assert recorded["path"] == f"textures/{digest[:16]}.exr"
    assert file_sha256(env / recorded["path"]) == digest
    assert (recorded["rotation"], recorded["intensity"]) == (30.0, 1.5)
    render_file(env / "scene.json", tmp_path / "again")
    for name in ("im0.png", "im1.png", *TRUTH_FILES):
        assert (env / name).read_bytes() == (tmp_path / "again" / name).read_bytes(), name


def test_envmap_file_path_renders_like_the_built_in(tmp_path):
    """A user's own EXR by relative path: a two-colour map (bright sky, dark ground)."""
    h, w = 16, 32
    img = np.zeros((h, w, 3), np.float32)
    img[: h // 2] = [0.2, 0.4, 2.0]  # top half (towards world_up): blue sky
    img[h // 2:] = [0.3, 0.2, 0.1]
    (tmp_path / "maps").mkdir()
    write_exr(tmp_path / "maps" / "two.exr", {c: img[..., k] for k, c in enumerate("RGB")})
    path = write_scene(tmp_path, scene({"type": "envmap", "path": "maps/two.exr"}))
    render_file(path, tmp_path / "out", RenderOptions(linear_exr=True))
    lin = read_exr(tmp_path / "out" / "im0.exr")
    sky = (read_png(tmp_path / "out" / "masks0.png") & int(Mask.SKY)) != 0
    top = np.stack([lin[c] for c in "RGB"], -1)[sky]
    # sky pixels above the horizon see the top half of the map exactly (no scene light)
    np.testing.assert_allclose(np.median(top, 0), [0.2, 0.4, 2.0], rtol=1e-3)


@pytest.mark.parametrize("light, needles", [
    ({"type": "envmap", "builtin": "moon"}, ("lights[0].builtin", "'moon'", "forest")),
    ({"type": "envmap", "path": "maps/none.exr"}, ("lights[0]", "not found", "none.exr")),
    ({"type": "envmap", "path": "maps/sky.png"}, ("lights[0].path", "sky.png",
                                                   "not an OpenEXR file")),
])
def test_bad_envmap_is_one_error_line(tmp_path, light, needles):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "sky.png").write_bytes(b"\x89PNG\r\n\x1a\n not an exr")
    path = write_scene(tmp_path, scene(light))
    res = cli("render", str(path), "--out", str(tmp_path / "out"))
    assert_one_error(res, *needles)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("light", [{"type": "envmap"},
                                   {"type": "envmap", "builtin": "city", "path": "a.exr"}])
def test_envmap_needs_exactly_one_source(light):
    with pytest.raises(SpecError, match=r"^scene: lights\[0\]: give exactly one of 'builtin'"):
        SceneSpec.from_dict(scene(light))


def test_envmap_with_another_environment_light_is_an_error():
    data = scene({"type": "envmap", "builtin": "city"})
    data["lights"].append({"type": "constant", "radiance": 1.0})
    with pytest.raises(SpecError, match="one environment emitter"):
        SceneSpec.from_dict(data)


@pytest.mark.bpy
def test_cycles_renders_the_envmap_like_mitsuba(tmp_path):
    """Cycles bakes Mitsuba's own envmap into its world: the sky pixels away from the
    horizon and the ball (direct views of the environment) agree pixel by pixel. The map
    is a user's file by relative path (a copy of the built-in forest in a temporary
    folder), resolved from the scene's folder in both backends."""
    import shutil

    from scipy import ndimage

    from render.cycles.renderer import CyclesRenderer
    from render.mitsuba.renderer import MitsubaRenderer
    from render.pipeline import ground_truth
    from render.sample_assets import SampleAssets

    (tmp_path / "maps").mkdir()
    shutil.copyfile(builtin_environments()["forest"], tmp_path / "maps" / "forest.exr")
    spec = SceneSpec.from_dict(scene({"type": "envmap", "path": "maps/forest.exr",
                                      "rotation": 30.0, "intensity": 1.5}))
    grey = [r(spec, SampleAssets(spec, tmp_path)).render_view(0, 16).mean(-1)
            for r in (CyclesRenderer, MitsubaRenderer)]
    inner = ndimage.binary_erosion(~np.isfinite(ground_truth(spec).truth(0).depth),
                                   iterations=3)
    assert inner.sum() > 300
    a, b = (g[inner] for g in grey)
    assert abs(a.mean() / b.mean() - 1.0) < 0.05, a.mean() / b.mean()
    assert np.corrcoef(a, b)[0, 1] > 0.95  # the same structure in the same place


def test_the_docs_example_mirror_shows_the_environment():
    """docs/examples/envmap-mirror.json (docs/images/environment_mirror.png): most of its
    mirror's reflections leave the scene, so the mirror shows the HDR map; the truth keeps
    them as sky (no second layer there)."""
    path = Path(__file__).resolve().parents[1] / "docs" / "examples" / "envmap-mirror.json"
    spec = SceneSpec.load(path)
    assert spec.lights[0].type == "envmap" and spec.lights[0].builtin == "city"
    renderer = ground_truth(spec)
    truth = renderer.truth(0)
    mirror = truth.instance == [o.name for o in spec.objects].index(MIRROR) + 1
    assert mirror.mean() > 0.03  # the mirror is a large part of the picture
    seen = reflected_index(renderer, mirror)
    assert np.mean(seen < 0) > 0.6  # reflections that reach the environment
    assert not truth.layer2.valid[mirror.reshape(truth.layer2.valid.shape)][seen < 0].any()
    assert has(truth.masks[mirror], Mask.SPECULAR).all()
