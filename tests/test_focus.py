"""Failure-driven generation: ``generate --focus METRICS.json`` reweights a family config
toward the mask classes with the highest error (docs/focus.md)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from render.api import generate
from render.corpus.dataset import mask_shares
from render.io import read_png
from render.masks import Mask
from scenes.errors import SpecError
from scenes.families import load_family_config, validate_family_config
from scenes.families.focus import CLAMP, KNOBS, class_factors, focus_config, read_focus_metrics
from train.metrics import CLASSES

CONFIGS = REPO / "configs" / "families"


def metrics_file(path, errors: dict[str, float], n: int = 100):
    """An ``evaluate`` metrics.json (one method) with the given per-class EPE."""
    regions = {"all": {"n": 10 * n, "epe": 1.0}}
    regions.update({c: {"n": n, "epe": e} for c, e in errors.items()})
    path.write_text(json.dumps({"MoCha-V2": {"format": "ours", "regions": regions}}))
    return path


def odds(p: float, f: float) -> float:
    return p * f / (p * f + 1 - p)


def test_every_focus_class_is_a_metrics_region():
    assert set(KNOBS) <= set(CLASSES)


def test_the_rule_by_hand(tmp_path):
    """thin 6, specular 1, transparent 2 (mean 3): factors 2, 1/3, 2/3 by e / mean; the
    other classes are absent (factor 1). Flying knobs change by the documented kinds."""
    cfg = load_family_config(CONFIGS / "flying.yaml")
    m = metrics_file(tmp_path / "m.json", {"thin": 6.0, "specular": 1.0, "transparent": 2.0})
    focused, record = focus_config(cfg, m)
    assert record["mean_error"] == pytest.approx(3.0)
    f = record["factors"]
    assert f["thin"] == pytest.approx(2.0) and f["specular"] == pytest.approx(1 / 3)
    assert f["transparent"] == pytest.approx(2 / 3) and f["edge"] == 1.0 == f["occluded"]
    assert focused.flying.thin_fraction == pytest.approx(odds(0.1, 2.0))
    # the material mix: T 0.10 * 2/3, S 0.15 * 1/3, the rest 0.75 * 1, renormalised
    t, s, rest = 0.1 * 2 / 3, 0.15 / 3, 0.75
    assert focused.materials.transparent == pytest.approx(t / (t + s + rest))
    assert focused.materials.specular == pytest.approx(s / (t + s + rest))
    assert focused.materials.textured == cfg.materials.textured  # textureless absent
    assert focused.flying.objects == cfg.flying.objects  # edge absent
    assert focused.disparity == cfg.disparity  # occluded absent
    # only the knobs the family uses are touched or recorded
    assert not any(k.startswith(("street.", "indoor.")) for k in record["knobs"])
    assert type(focused) is type(cfg)  # (a flying config holds no other family's block)
    assert record["knobs"]["flying.thin_fraction"]["before"] == 0.1
    assert record["metrics"] == "m.json" and len(record["metrics_sha256"]) == 64


def test_factors_are_clamped_and_probabilities_stay_probabilities(tmp_path):
    errors = {"particle": 100.0, "low_visibility": 0.0, "textureless": 1.0, "edge": 1.0,
              "occluded": 1.0}
    mean, f = class_factors(errors)
    assert mean == pytest.approx(20.6)
    assert f["particle"] == CLAMP and f["low_visibility"] == 1 / CLAMP
    cfg = load_family_config(CONFIGS / "street.yaml")
    focused, _ = focus_config(cfg, metrics_file(tmp_path / "m.json", errors))
    w0, w1 = cfg.weather, focused.weather
    assert w1.rain == pytest.approx(odds(w0.rain, CLAMP)) and w1.rain < 1
    assert w1.fog == pytest.approx(odds(w0.fog, 1 / CLAMP))
    assert focused.materials.textured == pytest.approx(1 - odds(1 - 0.9, f["textureless"]))
    # occluded below the mean: the disparity range is never narrowed
    assert focused.disparity == cfg.disparity


def test_disparity_widens_only_where_the_config_still_validates(tmp_path):
    errors = {"occluded": 10.0, "edge": 1.0, "thin": 1.0}
    m = metrics_file(tmp_path / "m.json", errors)
    cfg = load_family_config(CONFIGS / "indoor.yaml")
    focused, record = focus_config(cfg, m)
    f = record["factors"]["occluded"]
    assert f == pytest.approx(2.5)
    lo, hi = cfg.disparity.low, cfg.disparity.high
    assert focused.disparity.high == pytest.approx(lo + (hi - lo) * f)
    assert focused.indoor.objects.high == round(cfg.indoor.objects.high * record["factors"]["edge"])
    # a flying config at 32 px width cannot take a wider range (objects below 2 mm)
    data = load_family_config(CONFIGS / "flying.yaml").model_dump(mode="json")
    data["rig"]["width"], data["rig"]["height"] = 32, 24
    data["disparity"] = {"low": 4.0, "high": 40.0}
    tiny = validate_family_config(data)
    kept, record = focus_config(tiny, m)
    assert kept.disparity.high == 40.0 and "kept" in record["knobs"]["disparity.high"]["note"]


def test_same_metrics_same_focus(tmp_path):
    cfg = load_family_config(CONFIGS / "flying.yaml")
    m = metrics_file(tmp_path / "m.json", {"thin": 3.0, "specular": 0.5, "edge": 1.2})
    a, b = focus_config(cfg, m), focus_config(cfg, m)
    assert a[0].model_dump_json() == b[0].model_dump_json()
    assert json.dumps(a[1], sort_keys=True) == json.dumps(b[1], sort_keys=True)


@pytest.mark.parametrize("content, needle", [
    (None, "metrics file not found"),
    ("{not json", "not a JSON metrics file"),
    (json.dumps({"a": {"regions": {}}, "b": {"regions": {}}}), "one method"),
    (json.dumps([1, 2]), "no 'regions'"),
    (json.dumps({"regions": {"thin": {"n": 5, "epe": "high"}}}), "regions.thin.epe"),
    (json.dumps({"regions": {"thin": {"n": -1, "epe": 1.0}}}), "regions.thin.n"),
    (json.dumps({"regions": {"thin": {"n": 0, "epe": None}}}), "nothing to focus on"),
])
def test_bad_metrics_file_is_one_error_line_and_exit_2(tmp_path, content, needle):
    path = tmp_path / "metrics.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(SpecError, match=needle):
        read_focus_metrics(path)
    res = subprocess.run([sys.executable, "-m", "train.cli", "generate",
                          str(CONFIGS / "flying.yaml"), "--out", str(tmp_path / "ds"), "-n", "1",
                          "--focus", str(path)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0]
    assert not (tmp_path / "ds" / "dataset.json").exists()


#: A flying config whose specular pixels come from many equal-sized objects (sizes are a
#: fixed fraction of the view width), so their share of pixels follows the specular share
#: of materials closely: 0.1 here.
SPECULAR_CORPUS = {
    "family": "flying", "rig": {"width": 48, "height": 36}, "spp": 1, "denoise": "off",
    "materials": {"textured": 1.0, "specular": 0.1, "transparent": 0.0},
    "flying": {"objects": [15, 20], "size": [0.12, 0.12], "outside": 0.0,
               "thin_fraction": 0.0},
}


@pytest.mark.slow
def test_focus_raises_the_share_of_the_failing_class_and_is_byte_identical(tmp_path):
    """Specular EPE 40 against 1 for thin, textureless and transparent: mean 10.75, factor
    40 / 10.75 = 3.72 for specular, so its share of materials goes from 0.1 to
    0.372 / (0.372 + 0.9) = 0.292 (2.9x); the transparent share is 0 and textured 1, so
    nothing else changes. The specular share of all pixels, counted in masks0.png, rises
    by at least 1.8x (the documented bound; its expectation is 2.9x). The same inputs
    give byte-identical corpora."""
    config = tmp_path / "specular.yaml"
    config.write_text(json.dumps(SPECULAR_CORPUS))
    m = metrics_file(tmp_path / "metrics.json", {"specular": 40.0, "thin": 1.0,
                                                 "textureless": 1.0, "transparent": 1.0})
    n = 4
    for name, focus in (("base", None), ("focused", m), ("again", m)):
        assert generate(config, tmp_path / name, n, seed=2, focus=focus)["failed"] == 0
    info = json.loads((tmp_path / "focused" / "dataset.json").read_text())
    knob = info["focus"]["knobs"]["materials.specular"]
    assert knob["before"] == 0.1 and knob["after"] == pytest.approx(0.372093 / 1.272093)
    assert info["config"]["materials"]["specular"] == knob["after"]
    changed = {k for k, v in info["focus"]["knobs"].items() if v["after"] != v["before"]}
    assert changed == {"materials.specular"}

    def specular_share(name: str) -> float:
        hit = total = 0
        for folder in sorted((tmp_path / name / "samples").iterdir()):
            masks = read_png(folder / "masks0.png")
            hit += int(np.count_nonzero(masks & Mask.SPECULAR))
            total += masks.size
        return hit / total

    base, focused = specular_share("base"), specular_share("focused")
    assert base > 0 and focused > 1.8 * base, (base, focused)
    assert mask_shares([tmp_path / "focused"], CLASSES)["specular"] == pytest.approx(focused)
    # byte-identical: dataset.json and every sample file (the manifest differs only in
    # the render time of each line)
    a, b = tmp_path / "focused", tmp_path / "again"
    assert (a / "dataset.json").read_bytes() == (b / "dataset.json").read_bytes()
    files = sorted(p.relative_to(a) for p in (a / "samples").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in (b / "samples").rglob("*") if p.is_file())
    assert all((a / f).read_bytes() == (b / f).read_bytes() for f in files)
    lines = [[{k: v for k, v in json.loads(x).items() if k != "render_s"}
              for x in (d / "manifest.jsonl").read_text().splitlines()] for d in (a, b)]
    assert lines[0] == lines[1]
