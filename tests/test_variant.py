"""Variant choice: newest usable libLLVM, never 15/16, scalar fallback with the same truth."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from test_spec import EXAMPLE

from render.io import read_pfm, read_png
from render.mitsuba.env import choose_variant, find_libllvm


def fake_libs(folder, names):
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_bytes(b"\x7fELF")
    return [str(folder)]


def test_finds_newest_and_rejects_15_and_16(tmp_path):
    dirs = fake_libs(tmp_path / "a", ["libLLVM-15.so.1", "libLLVM-16.so", "libLLVM-19.so",
                                      "libLLVM.so.18", "libLLVM-17.0.6.so", "libfoo.so"])
    found = find_libllvm(dirs)
    assert [c.major for c in found] == [19, 18, 17, 16, 15]
    assert [c.usable for c in found] == [True, True, True, False, False]
    only_bad = find_libllvm(fake_libs(tmp_path / "b", ["libLLVM-15.so", "libLLVM-16.so"]))
    assert not any(c.usable for c in only_bad)


def test_this_process_uses_a_jit_variant_with_a_good_llvm():
    choice = choose_variant()
    assert choice.variant in ("llvm_ad_rgb", "cuda_ad_rgb")
    assert choice.llvm is not None and choice.llvm.major >= 17
    assert os.environ["DRJIT_LIBLLVM_PATH"] == choice.llvm.path


def render_subprocess(out, env_extra, tmp_path):
    scene = json.loads(EXAMPLE.read_text())
    scene["rig"].update(width=48, height=36, fx=42.0, fy=42.0, cx=24.0, cy=18.0)
    p = tmp_path / "small.json"
    p.write_text(json.dumps(scene))
    env = {**os.environ, **env_extra}
    env.pop("DRJIT_LIBLLVM_PATH", None)
    return subprocess.run([sys.executable, "-m", "train.cli", "render", str(p), "--out", str(out),
                           "--spp", "4"], capture_output=True, text=True, env=env, timeout=600)


def test_scalar_fallback_warns_once_and_gives_identical_ground_truth(tmp_path):
    bad = fake_libs(tmp_path / "llvm", ["libLLVM-15.so", "libLLVM-16.so"])[0]
    scalar = render_subprocess(tmp_path / "scalar", {"MOCHA_SYNTH_LLVM_DIRS": bad}, tmp_path)
    assert scalar.returncode == 0, scalar.stderr
    warnings = [ln for ln in scalar.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "scalar_rgb" in warnings[0] and "libllvm19" in warnings[0]
    assert "scalar_rgb" in scalar.stdout
    jit = render_subprocess(tmp_path / "jit", {}, tmp_path)
    assert jit.returncode == 0, jit.stderr
    assert "llvm_ad_rgb" in jit.stdout or "cuda_ad_rgb" in jit.stdout
    # Same geometry, two ray casters: identical masks, disparity equal to float32 rounding.
    for name in ("masks0.png", "masks1.png", "mask0nocc.png"):
        np.testing.assert_array_equal(read_png(tmp_path / "scalar" / name),
                                      read_png(tmp_path / "jit" / name))
    for name in ("disp0.pfm", "disp1.pfm"):
        np.testing.assert_allclose(read_pfm(tmp_path / "scalar" / name),
                                   read_pfm(tmp_path / "jit" / name), atol=1e-4)
    # Both renderers see the same picture (different noise): mean colours agree.
    a = read_png(tmp_path / "scalar" / "im0.png").astype(float)
    b = read_png(tmp_path / "jit" / "im0.png").astype(float)
    assert np.abs(a.mean((0, 1)) - b.mean((0, 1))).max() < 4.0
