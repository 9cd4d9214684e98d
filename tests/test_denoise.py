"""render.imaging.denoise: OIDN on each view's radiance (albedo/normal AOVs), never on
ground truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import affine, rig_dict, scene_dict

from render.imaging.denoise import denoise
from render.io import read_exr
from render.mitsuba.renderer import MitsubaRenderer
from render.options import RenderOptions
from render.pipeline import render_sample
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec

TRUTH_FILES = ("disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr", "masks0.png",
               "masks1.png", "mask0nocc.png", "calib.json", "calib.txt")


def _scene(denoise_mode: str = "oidn", spp: int = 2) -> SceneSpec:
    """64x48: a checkered wall, a ball in front of it, a point light and a dim sky."""
    objects = [
        {"name": "wall", "shape": {"type": "rectangle"}, "to_world": affine((3, 3, 1), (0, 0, 5)),
         "material": {"base_color": [0.7, 0.5, 0.3],
                      "texture": {"type": "checker", "scale": 0.1}}},
        {"name": "ball", "shape": {"type": "sphere"}, "to_world": affine((0.5,) * 3, (0.3, 0, 3)),
         "material": {"base_color": [0.2, 0.6, 0.8], "roughness": 0.4}},
    ]
    lights = [{"type": "point", "position": [1, -1, 0], "intensity": 10.0},
              {"type": "constant", "radiance": 0.2}]
    data = scene_dict(rig_dict(64, 48, 55.0), objects, lights=lights, spp=spp)
    data["render"]["denoise"] = denoise_mode
    return SceneSpec.from_dict(data)


def _exr(folder, view: int) -> np.ndarray:
    ch = read_exr(folder / f"im{view}.exr")
    return np.stack([ch[c] for c in "RGB"], -1)


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    """The same scene rendered into sample folders with render.denoise off and oidn."""
    root = tmp_path_factory.mktemp("denoise")
    for mode in ("off", "oidn"):
        render_sample(_scene(mode), root / mode, RenderOptions(linear_exr=True))
    return root


def test_denoising_reduces_error_against_a_high_spp_reference():
    renderer = MitsubaRenderer(_scene())
    for view in (0, 1):
        reference = np.clip(renderer.render_view(view, spp=256), 0, 1)
        raw = renderer.render_view(view)
        albedo, normal = renderer.render_aovs(view)
        assert albedo.min() >= 0 and albedo.max() <= 1
        assert normal.min() >= -1 - 1e-6 and normal.max() <= 1 + 1e-6
        assert np.abs(normal).max() > 0.9  # unit normals where the wall is hit
        clean = renderer.denoised(view, raw)
        err_raw = np.mean((np.clip(raw, 0, 1) - reference) ** 2)
        err_clean = np.mean((np.clip(clean, 0, 1) - reference) ** 2)
        assert err_clean < 0.5 * err_raw, (view, err_raw, err_clean)
        assert clean.dtype == np.float32 and clean.shape == raw.shape


def test_both_views_are_denoised_alike_and_deterministically(pairs):
    """Each view's written radiance is denoise(its raw render, its own AOVs), bit for bit."""
    renderer = MitsubaRenderer(_scene())
    for view in (0, 1):
        raw = renderer.render_view(view)
        albedo, normal = renderer.render_aovs(view)
        once = denoise(raw, albedo, normal)
        np.testing.assert_array_equal(once, denoise(raw, albedo, normal))
        np.testing.assert_array_equal(_exr(pairs / "oidn", view), once)
        np.testing.assert_array_equal(_exr(pairs / "off", view), raw)
    other = renderer.render_aovs(1)
    assert not np.array_equal(renderer.render_aovs(0)[1], other[1])  # each view its own AOVs


def test_ground_truth_is_byte_identical_with_denoising_on_and_off(pairs):
    for name in TRUTH_FILES:
        assert (pairs / "off" / name).read_bytes() == (pairs / "oidn" / name).read_bytes(), name
    assert (pairs / "off" / "im0.png").read_bytes() != (pairs / "oidn" / "im0.png").read_bytes()


def test_render_denoise_round_trips_through_scene_json(pairs):
    saved = json.loads((pairs / "oidn" / "scene.json").read_text())
    assert saved["render"]["denoise"] == "oidn"
    assert SceneSpec.load(pairs / "oidn" / "scene.json").render.denoise == "oidn"
    assert SceneSpec.load(pairs / "off" / "scene.json").render.denoise == "off"
    spec = _scene()
    assert SceneSpec.from_dict(spec.to_dict()) == spec


def test_render_denoise_defaults_off_and_rejects_unknown_values():
    data = _scene().to_dict()
    del data["render"]["denoise"]
    assert SceneSpec.from_dict(data).render.denoise == "off"
    data["render"]["denoise"] = "bm3d"
    with pytest.raises(SpecError, match=r"render\.denoise"):
        SceneSpec.from_dict(data)


def test_denoise_checks_shapes():
    img = np.zeros((4, 5, 3), np.float32)
    with pytest.raises(ValueError, match="albedo"):
        denoise(img, np.zeros((4, 4, 3), np.float32), img)


def test_family_config_denoise_reaches_the_scene():
    cfg = load_family_config("configs/families/flying.yaml")
    for mode in ("off", "oidn"):
        spec, _ = sample_scene(cfg.model_copy(update={"denoise": mode}), 0, 0)
        assert spec.render.denoise == mode


@pytest.mark.bpy
def test_cycles_denoises_with_its_own_oidn():
    from render.cycles.renderer import CyclesRenderer

    def view0(mode: str, spp: int) -> np.ndarray:
        return np.clip(CyclesRenderer(_scene(mode, spp)).render_view(0), 0, 1)

    reference = view0("off", 128)
    err_raw = np.mean((view0("off", 2) - reference) ** 2)
    err_clean = np.mean((view0("oidn", 2) - reference) ** 2)
    # measured 0.52 (Cycles is less noisy than Mitsuba at 2 spp; both are deterministic)
    assert err_clean < 0.6 * err_raw, (err_raw, err_clean)


def test_denoising_does_not_import_torch_but_works_beside_it():
    """pyoidn would import torch (seconds per render process); ours hides it while
    pyoidn is imported, and a process that has torch already denoises the same."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, numpy as np\n"
            "{first}"
            "from render.imaging.denoise import denoise\n"
            "x = np.random.default_rng(0).random((16, 16, 3), dtype=np.float32)\n"
            "y = denoise(x, x, x)\n"
            "print('torch' in sys.modules, float(y.sum()))\n")
    root = Path(__file__).resolve().parents[1]
    outs = [subprocess.run([sys.executable, "-c", code.format(first=first)], cwd=root,
                           capture_output=True, text=True, check=True).stdout.split()
            for first in ("", "import torch\n")]
    assert outs[0][0] == "False" and outs[1][0] == "True"
    assert outs[0][1] == outs[1][1]  # the same OIDN result either way
