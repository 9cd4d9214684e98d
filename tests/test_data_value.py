"""bench/data_value.py: the demo's recipe on two corpora (a family config and an edited
mixture) with several training seeds, evaluated beside SGBM on a held-out synthetic set
and the built-in real pair; mean and spread over seeds, the two-sigma verdict, runs
reused by a later invocation, overrides reaching the generated corpus; bad input is one
error."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from bench.arguments import fit_crop

BENCH = REPO / "bench" / "data_value.py"
CONFIGS = REPO / "configs" / "families"
TINY = ["--model", "quick", "-n", 2, "--size", "64x48", "--steps", 2, "--spp", 1,
        "--seeds", "0,1", "--held-out", 1]
HELD_OUT = "held-out synthetic (flying, 1 pairs)"
BUILTIN = "Middlebury 2014 Motorcycle (built in)"


def bench(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH), *map(str, args)], capture_output=True,
                          text=True, timeout=1500)


def recomputed(values: list[float]) -> tuple[float, float]:
    mean = float(np.mean(values))
    return mean, float(np.std(values, ddof=1))


@pytest.mark.slow
def test_seeded_runs_are_summarised_judged_against_noise_and_reused(tmp_path):
    mixture = f"{CONFIGS / 'flying.yaml'},{CONFIGS / 'indoor.yaml'}"
    work, out = tmp_path / "work", tmp_path / "dv.json"
    res = bench("--a", CONFIGS / "flying.yaml", "--b", mixture, "--set-b", "sensor.model=off",
                *TINY, "--work", work, "--out", out)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(out.read_text())
    meta = report["meta"]
    assert meta["seeds"] == [0, 1] and meta["steps"] == 2 and meta["plan"]["name"] == "quick"
    assert meta["size"] == [64, 48] and meta["held_out"]["seed"] == 1000
    assert meta["command"][1:3] == ["--a", str(CONFIGS / "flying.yaml")]
    a, b = report["corpora"]["A"], report["corpora"]["B"]
    assert [s["weight"] for s in a["sources"]] == [2.0]
    assert [s["weight"] for s in b["sources"]] == [1.0, 1.0]  # -n split over the mixture
    assert b["overrides"] == ["sensor.model=off"] and a["overrides"] == []
    for corpus, model in ((a, None), (b, "off")):  # the switch reached the generated data
        for s in corpus["sources"]:
            dataset = json.loads((Path(s["path"]) / "dataset.json").read_text())
            assert dataset["config"]["sensor"].get("model") == model
            lines = (Path(s["path"]) / "manifest.jsonl").read_text().splitlines()
            assert len(lines) == s["weight"]
    sets = {HELD_OUT, BUILTIN}
    assert set(report["sgbm"]) == sets and set(report["aggregate"]) == sets
    assert 0.02 < report["sgbm"][BUILTIN]["bad_2"] < 0.5
    for label in ("A", "B"):
        runs = report["runs"][label]
        assert [r["seed"] for r in runs] == [0, 1] and len({r["key"] for r in runs}) == 2
        for r in runs:
            assert not r["reused"] and np.isfinite(r["final_loss"]) and r["train_s"] > 0
            assert r["held_out_epe"] == r["results"][HELD_OUT]["epe"]
            assert r["results"][HELD_OUT]["region"] == "all"
            assert r["results"][BUILTIN]["pixels"] > 0.9 * 741 * 500
            assert meta["stages"]["runs"][f"{label} seed {r['seed']}"]["train_s"] == r["train_s"]
    for name, row in report["aggregate"].items():
        assert row["SGBM"] == report["sgbm"][name]
        for metric in ("epe", "bad_2"):
            stats = {}
            for label in ("A", "B"):
                values = [r["results"][name][metric] for r in report["runs"][label]]
                got = row[label][metric]
                mean, sd = recomputed(values)
                assert got["values"] == values and got["n"] == 2
                assert got["mean"] == pytest.approx(mean) and got["sd"] == pytest.approx(sd)
                assert (got["min"], got["max"]) == (min(values), max(values))
                stats[label] = (mean, sd)
            (ma, sa), (mb, sb) = stats["A"], stats["B"]
            noise = math.sqrt(sa ** 2 / 2 + sb ** 2 / 2)
            want = ("no difference above noise" if abs(ma - mb) <= 2 * noise
                    else "A better" if ma < mb else "B better")
            v = row["verdict"][metric]
            assert v["verdict"] == want and v["difference"] == pytest.approx(ma - mb)
            assert v["noise"] == pytest.approx(noise)
    table = res.stdout
    assert "| eval set | region | metric | SGBM |" in table and "two-sigma" in table
    assert "reused run" not in table
    # another invocation with the same --work trains nothing: every run is reused
    again = bench("--a", CONFIGS / "flying.yaml", "--b", mixture, "--set-b", "sensor.model=off",
                  *TINY, "--work", work, "--out", out)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stdout.count("reused run") == 4 and "training 2 steps" not in again.stdout
    second = json.loads(out.read_text())
    assert second["aggregate"] == report["aggregate"] and second["sgbm"] == report["sgbm"]
    for label in ("A", "B"):
        for r, r0 in zip(second["runs"][label], report["runs"][label], strict=True):
            assert r["reused"] and r["key"] == r0["key"] and r["results"] == r0["results"]
    # another recipe (one more step) is another run: A trains again (B, the same corpus
    # and recipe as A, shares A's new run)
    longer = bench("--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", *TINY,
                   "--seeds", "0", "--steps", "3", "--work", work, "--out", tmp_path / "dv3.json")
    assert longer.returncode == 0, longer.stderr[-3000:]
    assert "A seed 0: reused" not in longer.stdout and "training 3 steps" in longer.stdout


@pytest.mark.parametrize("args, needle", [
    (["--a", "no/such/thing", "--b", CONFIGS / "flying.yaml"], "--a no/such/thing: neither"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--size", "64"],
     "--size 64: expected"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--real", "/no/dir"],
     "--real /no/dir: folder not found"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--seeds", "0,x"],
     "--seeds 0,x: expected"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--seeds", "0,-1"],
     "--seeds 0,-1: seeds must lie in"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--out", "/"],
     "/: is a folder, not a file"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml",
      "--set-b", "sensor.nonsense=1"], "flying.yaml (with --set-b): sensor.nonsense"),
])
def test_bad_input_is_one_error_line_and_exit_code_2(args, needle):
    res = bench(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr


def test_samples_smaller_than_the_recipes_crop_are_cropped_not_upscaled():
    assert fit_crop((96, 160), (160, 120)) == (96, 160)  # the demo's size: kept
    assert fit_crop((96, 160), (96, 64)) == (64, 96)
    assert fit_crop((96, 160), (100, 70)) == (64, 96)  # down to multiples of 32
    assert fit_crop((96, 160), (40, 40)) == (32, 32)
