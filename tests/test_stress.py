"""Stress suites: every suite renders, the expected mask bits fire, thin-wire widths."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

from render.io import read_exr, read_png
from render.masks import Mask, has
from render.pipeline import ground_truth
from scenes.spec import SceneSpec
from scenes.stress import SUITES, WIRE_WIDTHS_PX, default_rig, suite, thin
from scenes.suite_names import SUITE_NAMES


@pytest.fixture(scope="module")
def all_suites(tmp_path_factory):
    out = tmp_path_factory.mktemp("stress") / "all"
    res = subprocess.run([sys.executable, "-m", "train.cli", "stress", "--suite", "all",
                          "--out", str(out), "--width", "64", "--height", "48", "--spp", "2"],
                         capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stderr
    lines = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    return out, lines


def case_masks(out, line):
    folder = out / "samples" / line["id"]
    depth = read_exr(folder / "depth0.exr")
    spec = SceneSpec.load(folder / "scene.json")
    names = ["sky"] + [o.name for o in spec.objects]
    return read_png(folder / "masks0.png"), depth["instance"], names, folder


def test_every_suite_renders_with_its_parameters(all_suites):
    out, lines = all_suites
    assert {x["suite"] for x in lines} == set(SUITES)
    assert all(x["status"] == "ok" and x["family"] == f"stress/{x['suite']}" for x in lines)
    thin_params = sorted(x["params"]["wire_width_px"] for x in lines if x["suite"] == "thin")
    assert thin_params == sorted(WIRE_WIDTHS_PX)
    fog = sorted(x["params"]["fog_density"] for x in lines if x["suite"] == "fog")
    assert fog[0] == 0.0 and len(fog) >= 4
    info = json.loads((out / "dataset.json").read_text())
    assert info["counts"]["samples"] == len(lines) and info["config"]["suite"] == "all"


@pytest.mark.parametrize("suite,objects,bit", [
    ("reflective", ("mirror", "metal_ball", "car_paint_box"), Mask.SPECULAR),
    ("transparent", ("glass_ball", "window_pane", "glass_block"), Mask.TRANSPARENT),
    ("thin", ("wire0", "wire1", "wire2"), Mask.THIN),
    ("textureless", ("box0", "back_wall"), Mask.TEXTURELESS),
])
def test_material_bits_fire_where_the_objects_are(all_suites, suite, objects, bit):
    out, lines = all_suites
    seen = 0
    for line in (x for x in lines if x["suite"] == suite):
        masks, inst, names, _ = case_masks(out, line)
        for k, name in enumerate(names):
            sel = inst == k
            if name in objects and sel.any():
                assert np.all(has(masks[sel], bit)), (line["case"], name)
                seen += int(sel.sum())
            elif sel.any() and name in ("back_wall", "ground") and bit != Mask.TEXTURELESS:
                assert not np.any(has(masks[sel], bit)), (line["case"], name)
    assert seen > 0


def test_fog_sweep_transmittance_and_low_visibility(all_suites):
    out, lines = all_suites
    fog = sorted((x for x in lines if x["suite"] == "fog"),
                 key=lambda x: x["params"]["fog_density"])
    means = []
    for line in fog[1:]:
        folder = out / "samples" / line["id"]
        t = read_exr(folder / "transmittance0.exr")["T"]
        masks = read_png(folder / "masks0.png")
        assert t.max() < 1.0
        np.testing.assert_array_equal(has(masks, Mask.LOW_VISIBILITY), t < 0.25)
        means.append(t.mean())
    assert all(a > b for a, b in itertools.pairwise(means))  # denser, less transmitted
    assert has(read_png(out / "samples" / fog[-1]["id"] / "masks0.png"), Mask.LOW_VISIBILITY).any()
    assert not (out / "samples" / fog[0]["id"] / "transmittance0.exr").exists()


@pytest.mark.parametrize("suite", ["rain", "snow"])
def test_particles_are_flagged(all_suites, suite):
    out, lines = all_suites
    for line in (x for x in lines if x["suite"] == suite):
        masks, *_ = case_masks(out, line)
        assert has(masks, Mask.PARTICLE).sum() > 0, line["case"]


def test_night_is_dark_and_noisy(all_suites):
    out, lines = all_suites
    night = [x for x in lines if x["suite"] == "night"]
    day = [x for x in lines if x["suite"] == "fog" and x["params"]["fog_density"] == 0]
    dark = np.mean([read_png(out / "samples" / x["id"] / "im0.png").mean() for x in night])
    light = np.mean([read_png(out / "samples" / x["id"] / "im0.png").mean() for x in day])
    assert dark < 0.6 * light


def test_stress_resumes_without_rendering_again(all_suites):
    out, lines = all_suites
    res = subprocess.run([sys.executable, "-m", "train.cli", "stress", "--suite", "all",
                          "--out", str(out), "--width", "64", "--height", "48", "--spp", "2"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and f"0 rendered, {len(lines)} already done" in res.stdout
    assert len((out / "manifest.jsonl").read_text().splitlines()) == len(lines)


def test_unknown_suite_is_a_clear_error(tmp_path):
    res = subprocess.run([sys.executable, "-m", "train.cli", "stress", "--suite", "hail",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2 and "unknown suite 'hail'" in res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("case", thin(default_rig(), 0), ids=lambda c: c.name)
def test_thin_wire_width_in_the_mask_matches_the_request(case):
    """At 320x240 the mean count of a wire's THIN pixels per image column is its width."""
    truth = ground_truth(SceneSpec.from_dict(case.scene)).truth(0)
    spec_names = [o["name"] for o in case.scene["objects"]]
    widths = []
    for k in range(3):
        sel = (truth.instance == spec_names.index(f"wire{k}") + 1) & has(truth.masks, Mask.THIN)
        cols = sel.sum(axis=0)
        widths.append(cols[5:-5].mean())  # away from the image borders
    requested = case.params["wire_width_px"]
    for w in widths:
        assert abs(w - requested) <= 0.5, (requested, widths)


def test_suites_register_where_defined_in_the_order_of_the_cli_list():
    """``SUITES`` holds every name of the CLI's light list, in its order (the job order of
    ``all``), each bound to the builder that registered it; a builder under an unknown or
    taken name is refused at import."""
    assert tuple(SUITES) == SUITE_NAMES
    assert SUITES["thin"] is thin and SUITES["fog"].__name__ == "fog_sweep"
    for name in ("thin", "wavelet"):
        with pytest.raises(ValueError, match=f"stress suite '{name}'"):
            suite(name)
