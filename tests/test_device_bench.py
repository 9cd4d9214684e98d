"""bench/device.py, the one-GPU script: without a GPU it refuses in one line and writes
nothing; bad arguments are one error line; ``--cpu-check`` runs every stage at toy size
on the CPU and names its CPU fallbacks; a stage that fails leaves the others' numbers."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import REPO

BENCH = REPO / "bench" / "device.py"
NO_GPU = {**os.environ, "CUDA_VISIBLE_DEVICES": ""}  # torch sees none, GPU machine or not


def bench(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH), *map(str, args)], capture_output=True,
                          text=True, timeout=600, env=env or NO_GPU)


def one_error_line(res: subprocess.CompletedProcess) -> str:
    assert res.returncode == 2, res.stderr[-3000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


def test_without_a_gpu_it_refuses_in_one_line_and_writes_no_json(tmp_path):
    out = tmp_path / "device.json"
    res = bench("--out", out)
    line = one_error_line(res)
    assert line.startswith(f"error: bench/device.py needs a CUDA GPU (torch {torch.__version__}")
    assert "sees none" in line and "--cpu-check" in line
    assert res.stdout == "" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, needle", [
    (["--size", "320"], "--size 320: expected WIDTHxHEIGHT"),
    (["--size", "16x240"], "--size 16x240: width and height must be >= 32"),
    (["--train-steps", "-3"], "--train-steps -3: must be >= 1"),
    (["--train-steps", "abc"], "argument --train-steps: invalid int value"),
    (["--pairs", "1"], "--pairs 1: must be >= 2"),
    (["--budget-s", "0"], "--budget-s 0.0: must be > 0"),
    (["--weights", "/no/such/weights.pth"], "--weights /no/such/weights.pth: file not found"),
    (["--skip", "render,paint"], "--skip render,paint: unknown stage paint"),
    (["--cpu-check", "--weights", BENCH], "--weights: not with --cpu-check"),
])
def test_bad_arguments_are_one_error_line_before_the_gpu_check(tmp_path, args, needle):
    out = tmp_path / "device.json"
    line = one_error_line(bench(*args, "--out", out))
    assert needle in line and "needs a CUDA GPU" not in line, line
    assert not out.exists()


def test_an_existing_work_folder_is_refused(tmp_path):
    line = one_error_line(bench("--cpu-check", "--work", tmp_path, "--out", tmp_path / "d.json"))
    assert f"{tmp_path}: output folder exists" in line


def rows(stdout: str, stage: str) -> list[str]:
    return [x for x in stdout.splitlines() if x.startswith(stage + " ")]


@pytest.mark.slow
def test_cpu_check_runs_every_stage_and_names_the_cpu_fallbacks(tmp_path):
    out, work = tmp_path / "device.json", tmp_path / "work"
    res = bench("--cpu-check", "--out", out, "--work", work)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(out.read_text())
    assert report["mode"] == "cpu-check" and report["failed"] == []
    assert report["device"]["torch"] == torch.__version__
    stages = report["stages"]
    assert list(stages) == ["render", "train", "torchrun", "eval"]
    assert all(s["status"] == "ok" and s["seconds"] > 0 for s in stages.values())

    llvm, cuda = stages["render"]["parts"]["llvm_ad_rgb"], stages["render"]["parts"]["cuda_ad_rgb"]
    assert llvm["variant"] == "llvm_ad_rgb" and llvm["pairs"] == 2 and llvm["pairs_per_s"] > 0
    assert len((work / "llvm_ad_rgb" / "corpus" / "manifest.jsonl").read_text().splitlines()) == 2
    assert cuda == {"status": "skipped", "reason": "no GPU: --cpu-check"}
    assert "cuda_vs_llvm" not in stages["render"]

    train = stages["train"]
    assert train["data"] == "rendered corpus (llvm_ad_rgb, 2 pairs)"
    assert train["model"]["backbone"] == "test_efficientnet"
    for amp in ("bf16", "fp16"):
        run = train["parts"][amp]
        assert run["amp"] == "off (CPU)" and run["precision"] == "fp32 on CPU"
        assert run["peak_memory_mib"] is None and run["steps"] == 2 and not run["capped"]
        assert run["steps_per_s"] > 0 and np.isfinite(run["final_loss"])
        steps = [json.loads(x)["step"] for x in
                 (work / f"train_{amp}" / "metrics.jsonl").read_text().splitlines()]
        assert steps == [1, 2]  # the probe step, then the run resumed for the second
    # the CPU ignores AMP: the "bf16" and "fp16" runs are the same fp32 run
    assert train["parts"]["bf16"]["final_loss"] == train["parts"]["fp16"]["final_loss"]

    tr = stages["torchrun"]["parts"]["nproc 1"]
    rank0 = work / "torchrun" / "ranks" / "rank0.json"
    assert tr["exit_code"] == 0 and tr["rank0"] == str(rank0)
    assert json.loads(rank0.read_text()) == {"step": 2,
                                             "parameters_sha256": tr["parameters_sha256"]}
    assert "--nproc_per_node 1 -m train.cli train" in tr["command"]

    ev = stages["eval"]["parts"]
    assert ev["MoCha-V2"]["trained"] == "bf16 run, 2 steps" and ev["MoCha-V2"]["device"] == "cpu"
    for m in ev.values():
        assert m["pixels"] > 0.9 * 741 * 500 and np.isfinite(m["epe"]) and 0 <= m["bad_2"] <= 1
    assert 0.02 < ev["SGBM"]["bad_2"] < 0.5

    table = res.stdout
    assert "skipped (no GPU: --cpu-check)" in rows(table, "render")[1]
    assert all("fp32 on CPU (amp off)" in r and "peak GPU memory n/a (CPU)" in r
               for r in rows(table, "train")[2:])
    assert "ranks/rank0.json at step 2" in rows(table, "torchrun")[-1]
    assert f"wrote {out}" in table


@pytest.mark.slow
def test_a_failed_render_keeps_the_other_stages_and_training_falls_back_to_random_pairs(
        tmp_path):
    out = tmp_path / "device.json"
    env = {**NO_GPU, "MOCHA_SYNTH_LLVM_DIRS": str(tmp_path / "no-llvm")}  # llvm cannot start
    res = bench("--cpu-check", "--skip", "torchrun,eval", "--out", out, env=env)
    assert res.returncode == 1, res.stderr[-3000:]
    report = json.loads(out.read_text())
    render, train = report["stages"]["render"], report["stages"]["train"]
    assert render["status"] == "failed"
    llvm = render["parts"]["llvm_ad_rgb"]
    assert llvm["status"] == "failed" and "LLVM" in llvm["error"] and llvm["traceback"]
    assert report["failed"] == [f"render/llvm_ad_rgb: {llvm['error']}"]
    assert train["status"] == "ok" and train["data"] == "random image pairs (render stage failed)"
    assert all(np.isfinite(r["final_loss"]) for r in train["parts"].values())
    for name in ("torchrun", "eval"):
        assert report["stages"][name] == {"status": "skipped", "reason": "--skip",
                                          "seconds": 0.0, "parts": {}}
    assert "FAILED: exit code 1" in rows(res.stdout, "render")[0]
    assert "skipped (--skip)" in rows(res.stdout, "eval")[0]


@pytest.mark.gpu
@pytest.mark.slow
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_on_a_gpu_every_stage_runs_with_cuda_and_amp(tmp_path):
    out = tmp_path / "device.json"
    res = bench("--train-steps", 20, "--pairs", 2, "--budget-s", 400, "--out", out,
                env=dict(os.environ))
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    report = json.loads(out.read_text())
    stages = report["stages"]
    assert report["mode"] == "gpu" and report["device"]["cuda"] == torch.version.cuda
    assert stages["render"]["parts"]["cuda_ad_rgb"]["variant"] == "cuda_ad_rgb"
    assert stages["render"]["cuda_vs_llvm"] > 0
    assert stages["train"]["model"]["backbone"] == "tf_efficientnetv2_l"
    for amp in ("bf16", "fp16"):
        run = stages["train"]["parts"][amp]
        assert run["amp"] == amp and run["peak_memory_mib"] > 100 and run["steps"] >= 10
    assert stages["torchrun"]["parts"]["nproc 1"]["steps"] == 5
    assert stages["eval"]["parts"]["MoCha-V2"]["device"] == "cuda"
