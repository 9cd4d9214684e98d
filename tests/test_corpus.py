"""Corpus generation: kill and resume, failures, worker deaths, Ray vs local, check,
export, preview."""

from __future__ import annotations

import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from resource import RUSAGE_SELF, getrusage

import numpy as np
import pytest
from PIL import Image

from render.corpus import engines
from render.corpus.dataset import Dataset
from render.corpus.engines import KILL_ENV, SceneJob, run_corpus
from train.cli.render_commands import _report

SMALL = """family: flying
rig: {width: 48, height: 36, fx: [40, 44], baseline: [0.1, 0.15]}
disparity: [3, 20]
spp: 4
flying: {objects: [3, 5]}
"""
N = 6


def cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=900, **kw)


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "small.yaml"
    p.write_text(SMALL)
    return p


@pytest.fixture(scope="module")
def reference(config, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ds"
    res = cli("generate", config, "--out", out, "-n", N, "--seed", 7)
    assert res.returncode == 0, res.stderr
    return out


def sample_files(root: Path) -> dict[str, bytes]:
    base = root / "samples"
    return {str(p.relative_to(base)): p.read_bytes() for p in sorted(base.rglob("*"))
            if p.is_file()}


def manifest_by_index(root: Path) -> dict[int, dict]:
    out = {}
    for e in Dataset(root).read_manifest():
        e = dict(e)
        e.pop("render_s", None)
        out[e["index"]] = e
    return out


def assert_same_dataset(a: Path, b: Path) -> None:
    fa, fb = sample_files(a), sample_files(b)
    assert sorted(fa) == sorted(fb)
    for name in fa:
        assert fa[name] == fb[name], name
    assert manifest_by_index(a) == manifest_by_index(b)


def wall_scene(spp: int) -> dict:
    """A tiny scene dict (24x18, one wall): for tests of the engines, not of images."""
    return {"rig": {"width": 24, "height": 18, "fx": 20.0, "fy": 20.0, "cx": 12.0, "cy": 9.0,
                    "baseline": 0.1},
            "objects": [{"name": "wall", "shape": {"type": "rectangle"},
                         "to_world": [[5, 0, 0, 0], [0, 5, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]}],
            "lights": [{"type": "constant"}], "render": {"spp": spp}}


def test_sigkill_then_resume_equals_an_uninterrupted_run(config, reference, tmp_path):
    out = tmp_path / "ds"
    args = [sys.executable, "-m", "train.cli", "generate", str(config), "--out", str(out),
            "-n", str(N), "--seed", "7", "--workers", "2"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    manifest = out / "manifest.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline:
        if manifest.exists() and len(manifest.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool workers, mid-job
    proc.wait()
    done_before = len(manifest.read_text().splitlines())
    assert 2 <= done_before < N, "the kill must land part way"
    res = cli("generate", config, "--out", out, "-n", N, "--seed", 7, "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert f"{done_before} already done" in res.stdout
    assert len(manifest.read_text().splitlines()) == N  # nothing duplicated
    assert cli("check", out).returncode == 0
    assert_same_dataset(reference, out)


def test_a_failing_sample_is_recorded_and_the_others_finish(tmp_path):
    good = wall_scene(spp=2)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 9\nend_header\n")
    bad = json.loads(json.dumps(good))
    bad["objects"].append({"name": "asset", "shape": {"type": "mesh",
                                                      "path": str(tmp_path / "bad.ply")}})
    jobs = [SceneJob(i, s) for i, s in enumerate([good, bad, good])]
    counts = run_corpus(tmp_path / "ds", jobs, {"kind": "test", "seed": 0, "config": {}})
    assert counts == {"done": 2, "skipped": 0, "failed": 1}
    lines = Dataset(tmp_path / "ds").read_manifest()
    failed = [x for x in lines if x["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["index"] == 1 and "bad.ply" in failed[0]["error"]
    assert not (tmp_path / "ds" / "samples" / "000001").exists()
    assert _report(tmp_path / "ds", counts) == 1  # the CLI exits non-zero
    res = cli("check", tmp_path / "ds")
    assert res.returncode == 1 and "FAILED" in res.stdout


def assert_killed_sample_recorded_then_rerun(config, reference, out: Path, *engine: str,
                                             cause: str) -> None:
    """Sample 2's worker SIGKILLs itself (every attempt): the run finishes with that
    sample failed (``cause`` in its error), the others ok and identical to
    ``reference``; a rerun renders it, and the corpus equals ``reference``."""
    args = ("generate", config, "--out", out, "-n", N, "--seed", 7, "--workers", 2, *engine)
    res = cli(*args, env={**os.environ, KILL_ENV: "2"})
    assert res.returncode == 1, res.stderr  # the run finished, with a failed sample
    assert "Traceback" not in res.stderr and "BrokenProcessPool" not in res.stderr
    assert f"{N - 1} rendered, 0 already done, 1 failed" in res.stdout
    status = {e["index"]: e for e in Dataset(out).read_manifest()}
    assert status[2]["status"] == "failed" and cause in status[2]["error"], status[2]
    assert all(status[i]["status"] == "ok" for i in range(N) if i != 2)
    assert not (out / "samples" / "000002").exists()
    ref_files = sample_files(reference)
    for name, data in sample_files(out).items():
        assert data == ref_files[name], name
    res = cli(*args)
    assert res.returncode == 0, res.stderr
    assert f"1 rendered, {N - 1} already done, 0 failed" in res.stdout
    assert_same_dataset(reference, out)  # the last line of index 2 is its ok line


def test_a_killed_pool_worker_is_recorded_and_a_rerun_renders_it(config, reference, tmp_path):
    assert_killed_sample_recorded_then_rerun(config, reference, tmp_path / "ds",
                                             cause="worker died: signal SIGKILL")


def recycled_pool_run(tmp_path: Path, monkeypatch, n: int) -> dict[int, list[int]]:
    """``n`` tiny jobs in process and on a 2-worker pool (with the caller's recycling
    settings): asserts the same sample files; returns the jobs each pool worker pid got,
    and asserts every replaced worker was stopped."""
    jobs = [SceneJob(i, wall_scene(spp=1)) for i in range(n)]
    meta = {"kind": "test", "seed": 0, "config": {}}
    assert run_corpus(tmp_path / "one", jobs, meta)["done"] == n
    served: dict[int, list[int]] = {}
    procs = []

    class Counted(engines._Worker):
        def __init__(self, *a):
            super().__init__(*a)
            served[self.proc.pid] = []
            procs.append(self.proc)

        def send(self, job):
            served[self.proc.pid].append(job.index)
            super().send(job)

    monkeypatch.setattr(engines, "_Worker", Counted)
    assert run_corpus(tmp_path / "two", jobs, meta, workers=2)["done"] == n
    assert sorted(i for got in served.values() for i in got) == list(range(n))
    assert not any(p.is_alive() for p in procs)
    assert sample_files(tmp_path / "one") == sample_files(tmp_path / "two")
    return served


def test_pool_workers_are_replaced_after_a_bounded_number_of_samples(tmp_path, monkeypatch):
    monkeypatch.setattr(engines, "SAMPLES_PER_WORKER", 2)
    monkeypatch.setattr(engines, "WORKER_GROWTH_MB", None)
    served = recycled_pool_run(tmp_path, monkeypatch, 5)
    assert max(map(len, served.values())) == 2
    assert len(served) == 3  # two at the start, one replacing the first to finish two


def test_pool_workers_are_replaced_when_their_memory_grows(tmp_path, monkeypatch):
    """A worker whose resident memory (faked: 100 MB more at every look) exceeds the
    pool's least after a first sample by more than WORKER_GROWTH_MB is replaced after
    its second sample."""
    assert 10 < engines.resident_mb(os.getpid()) <= getrusage(RUSAGE_SELF).ru_maxrss / 1024 + 1
    assert engines.resident_mb(2**22 + 1) is None  # above Linux's largest pid
    looks: dict[int, int] = {}

    def growing(pid: int) -> float:
        looks[pid] = looks.get(pid, 0) + 1
        return 100.0 * looks[pid]

    monkeypatch.setattr(engines, "resident_mb", growing)
    monkeypatch.setattr(engines, "WORKER_GROWTH_MB", 64.0)
    served = recycled_pool_run(tmp_path, monkeypatch, 5)
    assert max(map(len, served.values())) == 2 and len(served) == 3


def test_a_pool_worker_that_starts_large_is_replaced_after_one_sample(tmp_path, monkeypatch):
    """Fake memory: the first worker to report a sample stays at 100 MB, every other one
    is at 300 MB from its first sample on. The pool's least after a first sample is then
    100 MB when any other reports, so each of them is replaced after its one sample."""
    small: list[int] = []

    def by_worker(pid: int) -> float:
        small[:] = small or [pid]
        return 100.0 if pid == small[0] else 300.0

    monkeypatch.setattr(engines, "resident_mb", by_worker)
    monkeypatch.setattr(engines, "WORKER_GROWTH_MB", 64.0)
    served = recycled_pool_run(tmp_path, monkeypatch, 6)
    others = [len(got) for pid, got in served.items() if pid != small[0]]
    assert others and all(k == 1 for k in others), served


@pytest.mark.ray
def test_a_killed_ray_worker_is_recorded_and_a_rerun_renders_it(config, reference, tmp_path):
    assert_killed_sample_recorded_then_rerun(config, reference, tmp_path / "ray", "--engine",
                                             "ray", cause="worker died: ")


@pytest.mark.ray
def test_ray_engine_gives_the_same_corpus(config, reference, tmp_path):
    out = tmp_path / "ray"
    res = cli("generate", config, "--out", out, "-n", N, "--seed", 7, "--engine", "ray",
              "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert_same_dataset(reference, out)


def test_check_finds_corruption(reference, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(reference, copy)
    assert cli("check", copy).returncode == 0
    disp = copy / "samples" / "000002" / "disp1.pfm"
    raw = bytearray(disp.read_bytes())
    raw[-8:] = b"\x00\x00\x80\x7f" * 2  # two pixels become inf
    disp.write_bytes(bytes(raw))
    (copy / "samples" / "000004" / "im0.png").unlink()
    res = cli("check", copy)
    assert res.returncode == 1
    assert "sha256 mismatch disp1.pfm" in res.stdout and "missing im0.png" in res.stdout


def read_pfm_independently(path: str) -> np.ndarray:
    """A SceneFlow-style PFM reader (as in common stereo training code)."""
    with open(path, "rb") as f:
        header = f.readline().rstrip()
        w, h = map(int, f.readline().split())
        scale = float(f.readline().rstrip())
        data = np.fromfile(f, "<f" if scale < 0 else ">f")
    shape = (h, w, 3) if header == b"PF" else (h, w)
    return np.flipud(np.reshape(data, shape))


def test_export_sceneflow_and_kitti_read_by_independent_loaders(reference, tmp_path):
    res = cli("export", reference, "--layout", "sceneflow", "--out", tmp_path / "sf")
    assert res.returncode == 0, res.stderr
    lefts = sorted(glob.glob(str(tmp_path / "sf" / "frames_finalpass" / "*" / "*" / "*" /
                                 "left" / "*.png")))
    assert len(lefts) == N and sum("/TEST/" in p for p in lefts) == 1  # --test-fraction 0.1
    for left in lefts:
        right = left.replace("/left/", "/right/")
        disp = read_pfm_independently(left.replace("frames_finalpass", "disparity")
                                      .replace(".png", ".pfm"))
        assert np.asarray(Image.open(right)).shape[:2] == disp.shape
        finite = disp[np.isfinite(disp)]  # inf: no ground truth (sky)
        assert finite.max() > 3 and finite.min() >= 0
    assert cli("export", reference, "--layout", "kitti", "--out", tmp_path / "k").returncode == 0
    for left in sorted(glob.glob(str(tmp_path / "k" / "training" / "image_2" / "*_10.png"))):
        raw = np.asarray(Image.open(left.replace("image_2", "disp_occ_0")), dtype=np.float32)
        disp, valid = raw / 256.0, raw > 0
        ours = read_pfm_independently(str(reference / "samples" / Path(left).name[:6] /
                                          "disp0.pfm"))
        assert valid.mean() > 0.9
        assert np.abs(disp[valid] - ours[valid]).max() <= 0.5 / 256 + 1e-6
    res = cli("export", reference, "--layout", "middlebury", "--out", tmp_path / "mb")
    assert res.returncode == 0
    assert (tmp_path / "mb" / "trainingF" / "000000" / "disp0GT.pfm").exists()
    again = cli("export", reference, "--layout", "kitti", "--out", tmp_path / "k")
    assert again.returncode == 2 and "exists" in again.stderr


def test_preview_writes_a_sheet(reference, tmp_path):
    res = cli("preview", reference, "--out", tmp_path / "sheet.png", "-n", 3)
    assert res.returncode == 0, res.stderr
    with Image.open(tmp_path / "sheet.png") as im:
        assert im.size[0] > 500 and im.size[1] > 500


def test_dataset_json_records_config_seed_versions_and_conventions(reference, config):
    info = json.loads((reference / "dataset.json").read_text())
    assert info["seed"] == 7 and info["config"]["family"] == "flying"
    assert info["config"]["rig"]["width"] == 48  # the resolved config, defaults filled in
    assert "fx" in info["config"]["rig"] and info["config"]["flying"]["thin_fraction"] == 0.1
    assert info["versions"]["mitsuba"].startswith("3.")
    assert info["conventions"]["extrinsics"] == "X1 = R @ X0 + T"
    assert info["counts"] == {"samples": N, "done": N, "skipped": 0, "failed": 0}
