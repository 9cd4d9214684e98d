"""bench/data_value.py: two corpora (a family config and a mixture), the same model,
steps and seed, evaluated on the built-in real pair beside SGBM; bad input is one error."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

BENCH = REPO / "bench" / "data_value.py"
CONFIGS = REPO / "configs" / "families"


def bench(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCH), *map(str, args)], capture_output=True,
                          text=True, timeout=1500)


@pytest.mark.slow
def test_two_corpora_trained_alike_are_evaluated_beside_sgbm(tmp_path):
    mixture = f"{CONFIGS / 'indoor.yaml'},{CONFIGS / 'street.yaml'}"
    out = tmp_path / "dv.json"
    res = bench("--a", CONFIGS / "flying.yaml", "--b", mixture, "-n", 2, "--size", "64x48",
                "--steps", 2, "--spp", 1, "--work", tmp_path / "work", "--out", out)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(out.read_text())
    a, b = report["corpora"]["A"], report["corpora"]["B"]
    assert [s["weight"] for s in a["sources"]] == [2.0]
    assert [s["weight"] for s in b["sources"]] == [1.0, 1.0]  # -n split over the mixture
    for c in (a, b):
        assert np.isfinite(c["final_loss"])
        for s in c["sources"]:
            lines = (Path(s["path"]) / "manifest.jsonl").read_text().splitlines()
            assert len(lines) == s["weight"]
    builtin = report["results"]["Middlebury 2014 Motorcycle (built in)"]
    assert set(builtin) == {"SGBM", "A", "B"}
    for m in builtin.values():
        assert m["region"] == "all" and m["pixels"] > 0.9 * 741 * 500
        assert np.isfinite(m["epe"]) and 0.0 <= m["bad_2"] <= 1.0
    assert 0.02 < builtin["SGBM"]["bad_2"] < 0.5
    assert report["meta"]["steps"] == 2 and report["meta"]["seed"] == 0
    table = res.stdout
    assert "SGBM EPE" in table and "A bad2%" in table and "B bad2%" in table
    # the runs resume: a second call trains and generates nothing new
    again = bench("--a", CONFIGS / "flying.yaml", "--b", mixture, "-n", 2, "--size", "64x48",
                  "--steps", 2, "--spp", 1, "--work", tmp_path / "work", "--out", out)
    assert again.returncode == 0, again.stderr[-3000:]
    assert json.loads(out.read_text())["results"] == report["results"]


@pytest.mark.parametrize("args, needle", [
    (["--a", "no/such/thing", "--b", CONFIGS / "flying.yaml"], "--a no/such/thing: neither"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--size", "64"],
     "--size 64: expected"),
    (["--a", CONFIGS / "flying.yaml", "--b", CONFIGS / "flying.yaml", "--real", "/no/dir"],
     "--real /no/dir: folder not found"),
])
def test_bad_input_is_one_error_line_and_exit_code_2(args, needle):
    res = bench(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
