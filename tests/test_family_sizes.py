"""A family config rendered at another size (``FamilyConfigBase.at_size``, ``generate(size=)``):
the same cameras at another resolution, so the same scenes with every pixel quantity
scaled, and the disparity range a fixed fraction of the width."""

from __future__ import annotations

import json

import pytest
from conftest import REPO

from render.api import generate
from scenes.families import load_family_config, sample_scene

CONFIGS = REPO / "configs" / "families"


@pytest.mark.parametrize("family", ["flying", "street", "indoor"])
def test_a_smaller_size_samples_the_same_scenes_with_scaled_cameras(family):
    cfg = load_family_config(CONFIGS / f"{family}.yaml")
    small = cfg.at_size(160, 120)
    sx = 160 / cfg.rig.width
    assert (small.rig.width, small.rig.height) == (160, 120)
    assert small.rig.fx.low == pytest.approx(cfg.rig.fx.low * sx)
    assert small.rig.fx.high == pytest.approx(cfg.rig.fx.high * sx)
    assert small.rig.baseline == cfg.rig.baseline
    assert small.disparity.low == pytest.approx(cfg.disparity.low * sx)
    assert small.disparity.high == pytest.approx(cfg.disparity.high * sx)
    for index in range(3):
        spec, _ = sample_scene(cfg, 1, index)
        spec_small, _ = sample_scene(small, 1, index)
        assert spec_small.rig.fx == pytest.approx(spec.rig.fx * sx, rel=1e-12)
        assert spec_small.rig.baseline == spec.rig.baseline
        assert [o.model_dump() for o in spec_small.objects] == [
            o.model_dump() for o in spec.objects]  # the same geometry and materials
        assert [o.model_dump() for o in spec_small.lights] == [
            o.model_dump() for o in spec.lights]


def test_miscalibration_pixel_offsets_follow_the_height():
    cfg = load_family_config(CONFIGS / "flying.yaml")
    assert cfg.miscalibration is not None
    small = cfg.at_size(160, 60)
    sy = 60 / cfg.rig.height
    assert small.miscalibration.cy_offset.low == pytest.approx(
        cfg.miscalibration.cy_offset.low * sy)
    assert small.miscalibration.cy_offset.high == pytest.approx(
        cfg.miscalibration.cy_offset.high * sy)
    assert small.miscalibration.roll == cfg.miscalibration.roll  # angles are not pixels


def test_doffs_scales_with_the_width():
    cfg = load_family_config(CONFIGS / "flying.yaml")
    shifted = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"doffs": 3.0})})
    small = shifted.at_size(80, 60)
    assert small.rig.doffs == pytest.approx(3.0 * 80 / cfg.rig.width)
    spec, _ = sample_scene(shifted, 1, 0)
    spec_small, _ = sample_scene(small, 1, 0)
    assert spec_small.rig.doffs == pytest.approx(spec.rig.doffs * 80 / cfg.rig.width)
    assert spec.rig.doffs == pytest.approx(3.0)


def test_generate_with_a_size_records_the_scaled_config(tmp_path):
    out = tmp_path / "ds"
    generate(CONFIGS / "flying.yaml", out, 1, seed=0, spp=1, size=(64, 48))
    config = json.loads((out / "dataset.json").read_text())["config"]
    assert config["rig"]["width"] == 64 and config["rig"]["height"] == 48
    assert config["disparity"]["high"] == pytest.approx(96 * 64 / 320)
    calib = json.loads(next((out / "samples").iterdir()).joinpath("calib.json").read_text())
    fx = calib["K0"][0][0]
    assert 250 * 64 / 320 <= fx <= 320 * 64 / 320
