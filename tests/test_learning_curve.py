"""The held-out learning curve (train.learning_curve): evenly spread evaluation steps, a
chunked run that ends with the weights of an uninterrupted one, step 0 evaluated on the
seeded initial network, and a second call that adds nothing."""

from __future__ import annotations

import json

import pytest
from test_train_loop import corpus, digest, run, write_config  # noqa: F401 (fixture)

from train.config import load_train_config
from train.evaluate import ModelMethod, evaluate
from train.learning_curve import curve_steps, plot_curve, read_curve, train_with_curve
from train.loop import initial_model


@pytest.mark.parametrize("steps, points, expected", [
    (10, 4, [2, 5, 8, 10]), (3, 5, [1, 2, 3]), (150, 1, [150]), (7, 7, list(range(1, 8)))])
def test_curve_steps_are_spread_evenly_and_end_at_the_last_step(steps, points, expected):
    assert curve_steps(steps, points) == expected


@pytest.mark.parametrize("steps, points", [(0, 3), (5, 0)])
def test_curve_steps_refuse_empty_schedules(steps, points):
    with pytest.raises(ValueError, match="must be >= 1"):
        curve_steps(steps, points)


def test_chunked_training_with_a_curve_equals_an_uninterrupted_run(corpus, tmp_path):  # noqa: F811
    path = write_config(tmp_path, corpus, steps=4)
    full = tmp_path / "full"
    assert run(str(path), "--out", str(full)).returncode == 0
    cfg = load_train_config(path)
    logged = []
    curve = train_with_curve(cfg, tmp_path / "chunked", corpus, "ours", 2, logged.append)
    assert [r["step"] for r in curve] == [0, 2, 4]
    assert digest(tmp_path / "chunked") == digest(full)  # same weights as one run
    assert len(logged) == 2 and "held-out EPE" in logged[0]
    start = evaluate(ModelMethod(initial_model(cfg).eval()), corpus, "ours")["regions"]["all"]
    assert curve[0]["epe"] == start["epe"] and curve[0]["train_s"] == 0.0
    assert curve[0]["pixels"] == start["n"] > 0
    assert curve[1]["train_s"] <= curve[2]["train_s"]
    assert curve[2]["epe"] != curve[0]["epe"]  # the trained network predicts otherwise
    again = train_with_curve(cfg, tmp_path / "chunked", corpus, "ours", 2, logged.append)
    assert again == curve and len(logged) == 2  # nothing trained or evaluated again
    lines = (tmp_path / "chunked" / "curve.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [0, 2, 4]
    assert read_curve(tmp_path / "chunked") == curve
    with open(tmp_path / "chunked" / "curve.jsonl", "a") as f:
        f.write('{"step": 6, "train_')  # a line cut short by a kill
    assert train_with_curve(cfg, tmp_path / "chunked", corpus, "ours", 2) == curve
    assert len((tmp_path / "chunked" / "curve.jsonl").read_text().splitlines()) == 3
    png = tmp_path / "curve.png"
    plot_curve(tmp_path / "chunked", curve, 3.0, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
