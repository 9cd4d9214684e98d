"""The end-to-end demo (quick mode, as CI runs it), evaluate and predict."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import REAL_DATA, REPO, real_data
from PIL import Image

from render.io import read_pfm
from render.rig import read_calib_txt

BUILTIN = "Middlebury 2014 Motorcycle (real, built in)"


def cli(*args, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=1500, cwd=cwd)


def readme_main_command() -> list[str]:
    """The ``mocha-synth demo ...`` part of the README's main command (the part after
    ``bash .ci/install &&``, which CI runs verbatim in a fresh clone)."""
    text = (REPO / "README.md").read_text()
    line = next(ln for ln in text.splitlines() if "mocha-synth demo" in ln
                and ln.startswith("bash .ci/install && "))
    return shlex.split(line.removeprefix("bash .ci/install && "))


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """The README's main command with ``--quick``, run through the installed console
    script from a fresh empty working directory, so its relative ``--out`` is
    resolved there (and once); the shared real folders are added with ``--real`` when
    present (the built-in pair is always evaluated), and the optional focus round runs
    too."""
    cwd = tmp_path_factory.mktemp("fresh")
    command = readme_main_command()
    assert command[:2] == ["mocha-synth", "demo"] and "--out" in command
    out = Path(command[command.index("--out") + 1])
    assert not out.is_absolute()
    extra = ["--real", f"{REAL_DATA / 'MiddEval3'}:middlebury"] if REAL_DATA.is_dir() else []
    exe = shutil.which("mocha-synth")
    assert exe is not None, "the mocha-synth console script is not installed"
    res = subprocess.run([exe, *command[1:], "--quick", "--focus-round", *extra], cwd=cwd,
                         capture_output=True, text=True, timeout=1500)
    assert res.returncode == 0, res.stderr[-3000:]
    assert not (cwd / out / out).exists()  # the relative path was not resolved twice
    return cwd / out


def test_demo_quick_writes_a_report_with_tables(demo):
    report = (demo / "report.md").read_text()
    assert "![learning](pictures/learning.png)" in report
    assert (demo / "pictures" / "learning.png").exists()
    rows = [ln for ln in report.splitlines() if ln.startswith("| MoCha-V2 |")]
    sgbm = [ln for ln in report.splitlines() if ln.startswith("| SGBM |")]
    assert len(rows) >= 4 and len(sgbm) >= 4  # held-out, two stress suites, real pair
    metrics = json.loads((demo / "metrics.json").read_text())
    held_out = metrics["held-out synthetic (flying)"]["MoCha-V2"]["regions"]["all"]
    assert held_out["n"] > 0 and np.isfinite(held_out["epe"])
    thin = metrics["stress: thin"]["SGBM"]["regions"]["thin"]
    assert thin["n"] > 0  # the per-class tables are filled from the masks
    assert "search [0, ndisp)" in report  # the baseline's parameters are stated


def test_demo_report_shows_the_held_out_error_before_and_after_training(demo):
    """The learning section: the held-out curve from step 0 (the seeded initial network)
    to the last step, the same numbers in its table, and the quick mode's warning that
    it is too short to learn."""
    report = (demo / "report.md").read_text()
    section = report.split("## Learning")[1].split("\n## ")[0]
    metrics = json.loads((demo / "metrics.json").read_text())
    curve = metrics["learning curve"]
    assert [r["step"] for r in curve] == [0, 6, 12]  # QUICK: 12 steps, 2 points
    final = metrics["held-out synthetic (flying)"]["MoCha-V2"]["regions"]["all"]
    assert curve[-1]["epe"] == pytest.approx(final["epe"])  # the same checkpoint
    before = next(ln for ln in section.splitlines() if ln.startswith("| MoCha-V2 before"))
    after = next(ln for ln in section.splitlines() if ln.startswith("| MoCha-V2 after"))
    assert f"{curve[0]['epe']:.3f}" in before and f"{curve[-1]['epe']:.3f}" in after
    assert f"EPE after / before training: {curve[-1]['epe'] / curve[0]['epe']:.2f}" in section
    assert "far too short to learn" in section
    assert (demo / "run" / "curve.jsonl").is_file()


def test_demo_focus_round_reports_per_class_errors_before_and_after(demo):
    """The second round: focused corpora generated from the held-out metrics (their
    dataset.json records the weights), a model trained on from the first one, and the
    per-class table with shares and EPE before and after."""
    report = (demo / "report.md").read_text()
    section = report.split("## Focus round")[1]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "---" not in ln]
    assert len(rows) == 1 + 8  # header, one row per mask class
    metrics = json.loads((demo / "metrics.json").read_text())
    round2 = metrics["focus round"]
    assert round2["before"] == metrics["held-out synthetic (flying)"]["MoCha-V2"]
    assert round2["after"]["regions"]["all"]["n"] == round2["before"]["regions"]["all"]["n"]
    assert round2["after"]["regions"]["all"]["epe"] != round2["before"]["regions"]["all"]["epe"]
    for family in ("flying", "street", "indoor"):
        info = json.loads((demo / "data" / f"focus_{family}" / "dataset.json").read_text())
        assert info["focus"]["metrics"] == "metrics.json" and info["seed"] == 3
        assert info["config"]["materials"] == {
            k.split(".")[1]: v["after"] for k, v in info["focus"]["knobs"].items()
            if k.startswith("materials.")}
    assert (demo / "run_focus" / "checkpoints" / "last.pt").is_file()


def test_demo_report_has_numbers_for_the_builtin_real_pair(demo):
    """The real-data section exists on every machine: the Motorcycle pair of scikit-image
    (741x500, about 93 % of its pixels with ground truth)."""
    report = (demo / "report.md").read_text()
    section = report.split(f"## {BUILTIN}")[1].split("\n## ")[0]
    row = next(ln for ln in section.splitlines() if ln.startswith("| SGBM | all |"))
    pixels, epe = (float(x) for x in re.split(r"\s*\|\s*", row)[3:5])
    assert 0.9 * 741 * 500 < pixels < 741 * 500 and np.isfinite(epe)
    sgbm = json.loads((demo / "metrics.json").read_text())[BUILTIN]["SGBM"]
    assert 0.02 < sgbm["benchmark"]["value"] < 0.5  # SGBM on Motorcycle: decent, not perfect
    assert "Not evaluated" not in report


def test_demo_evaluates_real_folders_given_with_real(demo):
    real_data("MiddEval3")
    metrics = json.loads((demo / "metrics.json").read_text())
    name = next(k for k in metrics if k.startswith("Middlebury MiddEval3 (real"))
    assert metrics[name]["SGBM"]["samples"] == 3


def test_evaluate_sgbm_on_real_middlebury(tmp_path):
    """The headline number of the Middlebury rule comes out in the expected range."""
    root = real_data("MiddEval3")
    res = cli("evaluate", "--method", "sgbm", "--data", root, "--format", "middlebury",
              "--out", tmp_path / "ev")
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())["sgbm"]
    assert m["samples"] == 3 and m["benchmark"]["metric"] == "bad_2"
    assert 0.02 < m["benchmark"]["value"] < 0.6  # SGBM is decent, not perfect, on Q
    assert "| sgbm | nocc |" in (tmp_path / "ev" / "metrics.md").read_text()


def direct_sgbm(left: np.ndarray, right: np.ndarray, ndisp: int) -> np.ndarray:
    """OpenCV SGBM called directly with the documented baseline parameters."""
    num = int(np.ceil(ndisp / 16) * 16)
    matcher = cv2.StereoSGBM_create(minDisparity=0, numDisparities=num, blockSize=5, P1=600,
                                    P2=2400, uniquenessRatio=10, speckleWindowSize=100,
                                    speckleRange=2, disp12MaxDiff=1,
                                    mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    return np.maximum(matcher.compute(left, right).astype(np.float32) / 16.0, 0.0)


def bad2(pred: np.ndarray, gt: np.ndarray, region: np.ndarray) -> tuple[int, int]:
    return int((np.abs(pred - gt)[region] > 2.0).sum()), int(region.sum())


def test_evaluate_sgbm_agrees_with_direct_opencv_on_middlebury_q(tmp_path):
    """Each scene searched over its own calib.txt ndisp on the colour images: the pooled
    bad-2.0 (nocc) of ``evaluate`` equals the one of a direct OpenCV call."""
    root = real_data("MiddEval3")
    res = cli("evaluate", "--method", "sgbm", "--data", root, "--format", "middlebury",
              "--out", tmp_path / "ev")
    assert res.returncode == 0, res.stderr
    bad = total = 0
    for scene in sorted((root / "trainingQ").iterdir()):
        left = np.asarray(Image.open(scene / "im0.png").convert("RGB"))
        right = np.asarray(Image.open(scene / "im1.png").convert("RGB"))
        _, extras = read_calib_txt(scene / "calib.txt")
        gt = read_pfm(scene / "disp0GT.pfm")
        nocc = np.isfinite(gt) & (np.asarray(Image.open(scene / "mask0nocc.png")) == 255)
        b, n = bad2(direct_sgbm(left, right, int(extras["ndisp"])), np.nan_to_num(gt), nocc)
        bad, total = bad + b, total + n
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())["sgbm"]
    assert m["regions"]["nocc"]["n"] == total
    assert m["benchmark"]["value"] == pytest.approx(bad / total, abs=1e-9)


def test_evaluate_sgbm_on_the_builtin_pair_agrees_with_direct_opencv(tmp_path):
    from skimage.data import stereo_motorcycle

    res = cli("evaluate", "--method", "sgbm", "--format", "builtin", "--out", tmp_path / "ev")
    assert res.returncode == 0, res.stderr
    left, right, gt = stereo_motorcycle()
    valid = np.isfinite(gt)
    b, n = bad2(direct_sgbm(left, right, int(np.ceil(gt[valid].max())) + 1),
                np.nan_to_num(gt, posinf=0), valid)
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())["sgbm"]
    assert m["samples"] == 1 and m["regions"]["all"]["n"] == n
    assert m["benchmark"]["value"] == pytest.approx(b / n, abs=1e-9)


def test_builtin_pair_follows_the_disparity_convention():
    """A photometric warp through the ground truth with x1 = x0 - d matches the right
    image far better than with the opposite sign (the loader keeps the convention)."""
    from train.datasets import BuiltinMotorcycle

    s = BuiltinMotorcycle()[0]
    left, right = s["left"].mean(0).numpy(), s["right"].mean(0).numpy()
    v, u = np.nonzero(s["valid"][0].numpy())
    d = s["disparity"][0].numpy()[v, u]
    residual = {}
    for sign in (-1, 1):
        x = u + 0.5 + sign * d - 0.5
        ok = (x >= 0) & (x < left.shape[1] - 1)
        x0 = np.floor(x[ok]).astype(int)
        a = x[ok] - x0
        warped = (1 - a) * right[v[ok], x0] + a * right[v[ok], x0 + 1]
        residual[sign] = np.median(np.abs(left[v[ok], u[ok]] - warped))
    assert residual[-1] < 5 and residual[1] > 3 * residual[-1]
    k0, k1 = s["calib"]["K0"].numpy(), s["calib"]["K1"].numpy()
    assert k1[0, 2] - k0[0, 2] == pytest.approx(31.086, abs=1e-4)  # doffs
    assert k0[0, 2] == pytest.approx(311.693, abs=1e-4)  # 0-based 311.193 + 0.5


def builtin_scene(folder: Path) -> Path:
    """The built-in pair as im0.png, im1.png and a Middlebury calib.txt in ``folder``."""
    from skimage.data import stereo_motorcycle

    left, right, _ = stereo_motorcycle()
    folder.mkdir(parents=True)
    Image.fromarray(left).save(folder / "im0.png")
    Image.fromarray(right).save(folder / "im1.png")
    (folder / "calib.txt").write_text(
        "cam0=[994.978 0 311.193; 0 994.978 254.877; 0 0 1]\n"
        "cam1=[994.978 0 342.279; 0 994.978 254.877; 0 0 1]\n"
        "doffs=31.086\nbaseline=193.001\nwidth=741\nheight=500\nndisp=61\n")
    return folder


def test_predict_writes_disparity_and_depth(demo, tmp_path):
    scene = builtin_scene(tmp_path / "motorcycle")
    ckpt = demo / "run" / "checkpoints" / "last.pt"
    res = cli("predict", "--checkpoint", ckpt, scene / "im0.png", scene / "im1.png",
              "--calib", scene / "calib.txt", "--out", tmp_path / "p")
    assert res.returncode == 0, res.stderr
    disp, depth = read_pfm(tmp_path / "p" / "disparity.pfm"), read_pfm(tmp_path / "p" / "depth.pfm")
    with Image.open(scene / "im0.png") as im:
        assert disp.shape == (im.height, im.width) == depth.shape
    rig, _ = read_calib_txt(scene / "calib.txt")
    ok = np.isfinite(depth)
    np.testing.assert_allclose(depth[ok], rig.fx * rig.baseline / (disp[ok] + rig.doffs),
                               rtol=1e-5)
    with Image.open(tmp_path / "p" / "disparity.png") as im:
        assert im.mode == "RGB"


def test_predict_rejects_pairs_of_different_sizes(demo, tmp_path):
    Image.new("RGB", (40, 30)).save(tmp_path / "a.png")
    Image.new("RGB", (41, 30)).save(tmp_path / "b.png")
    res = cli("predict", "--checkpoint", demo / "run" / "checkpoints" / "last.pt",
              tmp_path / "a.png", tmp_path / "b.png", "--out", tmp_path / "p")
    assert res.returncode == 2 and "differs" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "p").exists()
    res = cli("predict", "--checkpoint", tmp_path / "none.pt", tmp_path / "a.png",
              tmp_path / "a.png", "--out", tmp_path / "p")
    assert res.returncode == 2 and "checkpoint not found" in res.stderr
    (tmp_path / "calib.json").write_text('{"K0": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}')
    res = cli("predict", "--checkpoint", demo / "run" / "checkpoints" / "last.pt",
              tmp_path / "a.png", tmp_path / "a.png", "--calib", tmp_path / "calib.json",
              "--out", tmp_path / "p")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip() == (f"error: {tmp_path / 'calib.json'}: not a readable "
                                  "calib.json (no key 'K1')")
    assert not (tmp_path / "p").exists()
