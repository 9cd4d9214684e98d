"""``mocha-synth stats``: each statistic on a constructed image with a known answer, and
the command on a tiny generated corpus, the built-in pair and (when present) MiddEval3."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import real_data

from render.api import generate
from scenes.errors import SpecError
from train.cli import main
from train.datasets.builtin import BuiltinMotorcycle
from train.datasets.sample import make_sample, rectified_calib
from train.stats import (
    dark_share,
    disparity_percentiles,
    noise_sigma,
    pair_statistics,
    photometric_residual,
    resolve_datasets,
    saturated_share,
)

REPO = Path(__file__).resolve().parents[1]


def pattern(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A smooth texture (levels, (H, W, 3)), so that bilinear sampling is near exact."""
    base = 128 + 50 * np.sin(0.15 * x + 0.05 * y) + 30 * np.cos(0.11 * x - 0.13 * y)
    return np.stack([base, base * 0.8 + 20, 255 - base], -1)


@pytest.mark.parametrize("background", ["flat", "ramp"])
def test_noise_sigma_recovered(background):
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:240, 0:320].astype(np.float64)
    clean = np.full((240, 320), 128.0) if background == "flat" else 60 + 0.3 * x + 0.2 * y
    image = np.repeat(clean[..., None], 3, -1) + rng.normal(0.0, 3.0, (240, 320, 3))
    assert noise_sigma(image) == pytest.approx(3.0, rel=0.1)
    assert noise_sigma(np.repeat(clean[..., None], 3, -1)) < 0.3
    assert noise_sigma(np.zeros((16, 16, 3))) == 0.0   # all-zero band: NaN in skimage


@pytest.mark.parametrize("shift", [4.0, 3.4])
def test_residual_of_a_shifted_pair(shift):
    h, w = 60, 120
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    left, right = pattern(x, y), pattern(x + shift, y)   # x1 = x0 - d
    everywhere = np.ones((h, w), bool)
    right_d = np.full((h, w), shift)
    assert photometric_residual(left, right, right_d, everywhere) < 0.3
    assert photometric_residual(left, right, right_d + 3.0, everywhere) > 10.0
    assert photometric_residual(left, right, right_d, np.zeros((h, w), bool)) is None
    sample = make_sample("shift", left, right, right_d.astype(np.float32), everywhere,
                         rectified_calib(100.0, 100.0, w / 2, h / 2, 0.1))
    assert pair_statistics(sample, sgbm=False)["lr_residual"] < 0.3


def test_saturated_and_dark_shares_exact():
    image = np.full((10, 10, 3), 100.0)
    image[0, :7, 1] = 255.0      # 7 pixels with one saturated channel
    image[1, :3, 0] = 254.0      # 3 at the threshold
    image[1, 3:5, 0] = 253.9     # 2 just below
    image[2, :5] = 0.0           # 5 dark
    image[3, :4] = 2.0           # 4 dark at the threshold
    image[4, :6] = (0.0, 0.0, 3.0)   # 6 not dark: one channel above
    assert saturated_share(image) == pytest.approx(10 / 100, abs=0)
    assert dark_share(image) == pytest.approx(9 / 100, abs=0)


def test_disparity_percentiles_exact():
    disp = np.full((4, 50), 1e6)
    valid = np.zeros((4, 50), bool)
    disp.flat[:101] = np.arange(101.0)[::-1]    # 0 .. 100: p5 = 5, p50 = 50, p95 = 95
    valid.flat[:101] = True
    p = disparity_percentiles(disp, valid)
    assert p == {"disp_p5": 5 / 50, "disp_p50": 50 / 50, "disp_p95": 95 / 50}
    assert disparity_percentiles(disp, np.zeros_like(valid))["disp_p50"] is None
    sample = make_sample("d", np.zeros((4, 50, 3)), np.zeros((4, 50, 3)),
                         disp.astype(np.float32), valid, rectified_calib(1, 1, 25, 2, 0.1))
    stats = pair_statistics(sample, sgbm=False)
    assert stats["valid"] == pytest.approx(101 / 200)
    assert stats["disp_p95"] == pytest.approx(95 / 50)


def test_resolve_datasets(tmp_path):
    (tmp_path / "mb" / "trainingQ").mkdir(parents=True)
    got = resolve_datasets(Path("ds"), [("format", "kitti"), ("reference", "a:middlebury"),
                                        ("reference", "b"), ("format", "eth3d"),
                                        ("reference", str(tmp_path / "mb"))])
    assert got == [(Path("ds"), "kitti"), (Path("a"), "middlebury"), (Path("b"), "eth3d"),
                   (tmp_path / "mb", "middlebury")]
    assert resolve_datasets(Path("ds"), []) == [(Path("ds"), "ours")]
    with pytest.raises(SpecError, match="cannot tell the layout"):
        resolve_datasets(Path("ds"), [("reference", str(tmp_path))])
    with pytest.raises(SpecError, match="already has format"):
        resolve_datasets(Path("ds"), [("reference", "a:kitti"), ("format", "eth3d")])
    with pytest.raises(SpecError, match="unknown format"):
        resolve_datasets(Path("ds"), [("reference", "a"), ("format", "nope")])


def test_builtin_reference_is_plausible():
    stats = pair_statistics(BuiltinMotorcycle()[0])
    assert 0.5 < stats["noise_sigma"] < 4.0
    assert stats["saturated"] < 0.05
    assert stats["lr_residual"] < 6.0
    assert 0.0 <= stats["sgbm_bad2"] < 0.5


@pytest.fixture(scope="module")
def tiny_corpus(tmp_path_factory):
    out = tmp_path_factory.mktemp("stats") / "tiny"
    counts = generate(REPO / "configs/families/flying.yaml", out, 2, seed=11, spp=4,
                      size=(128, 48))
    assert counts["failed"] == 0
    return out


def test_cli_writes_json_figure_and_table(tiny_corpus, tmp_path, capsys):
    assert main(["stats", str(tiny_corpus), "--out", str(tmp_path / "s")]) == 0
    table = capsys.readouterr().out
    rows = [line for line in table.splitlines() if line.startswith("| ")]
    assert rows[1].startswith("| tiny (ours) | 2 | 128x48 |")
    assert rows[2].startswith("| Motorcycle (builtin) | 1 | 741x500 |")
    result = json.loads((tmp_path / "s" / "stats.json").read_text())
    corpus = result["datasets"][0]
    assert len(corpus["pairs"]) == 2 and corpus["summary"]["noise_sigma"]["n"] == 2
    assert corpus["summary"]["sgbm_bad2"]["median"] is not None
    assert (tmp_path / "s" / "stats.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_against_middeval3(tiny_corpus, tmp_path, capsys):
    mb = real_data("MiddEval3")
    assert main(["stats", str(tiny_corpus), "--reference", str(mb), "--format", "middlebury",
                 "--limit", "1", "--no-builtin", "--out", str(tmp_path / "s")]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert [r.split(" | ")[0] for r in rows[1:]] == ["| tiny (ours)", "| MiddEval3 (middlebury)"]
    result = json.loads((tmp_path / "s" / "stats.json").read_text())
    assert [len(d["pairs"]) for d in result["datasets"]] == [1, 1]
