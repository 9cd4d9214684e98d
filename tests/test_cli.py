"""The ``mocha-synth`` command: render's sample layout, doctor, and bad input handling."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from test_spec import EXAMPLE

from render.io import read_exr, read_pfm, read_png
from render.masks import Mask, has
from render.sample_folder import SAMPLE_FILES
from render.truth.layers import LAYER_FILES


def cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def test_console_script_is_installed():
    assert shutil.which("mocha-synth"), "pip install -e . provides the mocha-synth command"


def test_render_issue_example_writes_the_sample_layout(tmp_path):
    out = tmp_path / "sample"
    res = cli("render", str(EXAMPLE), "--out", str(out), "--spp", "4")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(SAMPLE_FILES + LAYER_FILES)
    im0 = read_png(out / "im0.png")
    assert im0.shape == (240, 320, 3) and im0.dtype == np.uint8
    disp = read_pfm(out / "disp0.pfm")
    masks = read_png(out / "masks0.png")
    assert masks.dtype == np.uint16 and disp.shape == (240, 320)
    depth = read_exr(out / "depth0.exr")
    assert set(depth) == {"Z", "N.X", "N.Y", "N.Z", "instance", "material"}
    # Wall at Z = 6: d = 280 * 0.12 / 6 = 5.6 px where the wall is seen.
    wall = depth["instance"] == 1
    np.testing.assert_allclose(disp[wall], 5.6, atol=1e-3)
    np.testing.assert_allclose(depth["Z"][wall], 6.0, rtol=1e-6)
    # The metallic ball is SPECULAR, the untextured ball TEXTURELESS, the wall neither.
    ball = depth["instance"] == 2
    assert np.all(has(masks[ball], Mask.SPECULAR) & has(masks[ball], Mask.TEXTURELESS))
    assert not np.any(has(masks[wall], Mask.SPECULAR) | has(masks[wall], Mask.TEXTURELESS))
    sky = depth["instance"] == 0
    assert sky.any() and np.all(has(masks[sky], Mask.SKY)) and np.all(disp[sky] == 0)
    nocc = read_png(out / "mask0nocc.png")
    assert set(np.unique(nocc)) <= {0, 128, 255} and np.all(nocc[sky] == 0)
    calib = json.loads((out / "calib.json").read_text())
    assert calib["baseline"] == 0.12 and calib["T"] == [-0.12, 0.0, 0.0]
    scene = json.loads((out / "scene.json").read_text())
    assert scene["render"]["spp"] == 4
    # Re-rendering into an existing folder is refused unless --force.
    again = cli("render", str(EXAMPLE), "--out", str(out), "--spp", "4")
    assert again.returncode == 2 and "exists" in again.stderr
    assert cli("render", str(EXAMPLE), "--out", str(out), "--spp", "2", "--force").returncode == 0
    assert json.loads((out / "scene.json").read_text())["render"]["spp"] == 2


def test_doctor_reports_llvm_variant_bpy_and_torch():
    """Each line states what works, with the installed versions (a broken install, e.g.
    "torch: not installed" or "bpy ...: import failed", fails this test)."""
    import importlib.metadata as md

    import torch

    res = cli("doctor")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert any(ln.startswith("libLLVM ") and ln.endswith("[usable]") for ln in lines)
    variant = next(ln for ln in lines if ln.startswith("mitsuba variant in use: "))
    assert variant.split()[4] in ("llvm_ad_rgb", "cuda_ad_rgb"), variant  # never scalar here
    bpy = next(ln for ln in lines if ln.startswith("bpy "))
    assert bpy.startswith(f"bpy {md.version('bpy')}: Blender 5.0"), bpy
    device = "cuda" if torch.cuda.is_available() else "cpu"
    torch_line = next(ln for ln in lines if ln.startswith("torch "))
    assert torch_line.startswith(f"torch {torch.__version__}: device {device}"), torch_line


def write_scene(tmp_path, mutate) -> str:
    data = json.loads(EXAMPLE.read_text())
    mutate(data)
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(data))
    return str(p)


def add_mesh(path):
    def mutate(d):
        d["objects"].append({"name": "m", "shape": {"type": "mesh", "path": path}})
    return mutate


@pytest.mark.parametrize("mutate,needle", [
    (add_mesh("assets/missing.obj"), "mesh file not found: assets/missing.obj"),
    (lambda d: d["rig"].update(baseline=-0.12), "rig.baseline"),
    (lambda d: d["objects"][0]["material"].update(glossiness=0.3),
     "objects[0].material.glossiness: unknown key"),
    (lambda d: d["objects"][1].update(to_world=[[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3],
                                                [0, 0, 0, 1]]),
     "objects[1].to_world: matrix is not invertible"),
    (add_mesh("corrupt.ply"), "corrupt.ply"),
])
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path, mutate, needle):
    (tmp_path / "corrupt.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement "
                                           b"vertex 99\nproperty float x\nend_header\n\x00")
    scene = write_scene(tmp_path, mutate)
    out = tmp_path / "out"
    res = cli("render", scene, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_missing_and_malformed_scene_files(tmp_path):
    res = cli("render", str(tmp_path / "none.json"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "none.json: file not found" in res.stderr
    (tmp_path / "broken.json").write_text("{\"rig\": ")
    res = cli("render", str(tmp_path / "broken.json"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "broken.json: not valid JSON" in res.stderr
    assert not (tmp_path / "o").exists()
