"""``fit-camera --family``: pilot renders set the sharpening and the noise level
(train/fit_pilot.py, issue 27)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_bad_input import assert_one_error
from test_fit_camera import (
    DISPARITIES,
    FULL_WELL,
    READ_NOISE,
    WIDTH,
    clean_content,
    cli,
    write_pairs,
)

from render.imaging.sensor import apply_sensor
from scenes.families.camera import load_camera
from scenes.spec import SensorPair, SensorSpec
from train.fit_pilot import (
    CLIP_BOUNDS,
    FIT_SHARPEN,
    Pilot,
    Saturation,
    Setting,
    fit_on_pilots,
    pilot_columns,
)
from train.stats import gradient_statistics, noise_sigma

SHARPEN, SOFTER, NOISE_FACTOR = 1.2, -0.6, 0.7


def test_the_search_recovers_a_known_sharpening_and_noise_level():
    """Pilots whose content is the real pairs' (other noise draws): the searched sharpness
    and noise factor are the ones the "real" images were made with, within 10 % (for a
    softer lens, 0.1)."""
    sensor = SensorSpec(full_well=FULL_WELL, read_noise=READ_NOISE)
    k = np.eye(3)
    pilots = []
    for i in range(3):
        x = clean_content(np.random.default_rng(i), WIDTH)
        pilots.append(Pilot((x, x), SensorPair(left=sensor), (k, k)))
    real_sensor = sensor.model_copy(update={"full_well": FULL_WELL / NOISE_FACTOR**2,
                                            "read_noise": READ_NOISE * NOISE_FACTOR,
                                            "sharpen": SHARPEN})
    real = [apply_sensor(p.linear[0], real_sensor, k, np.random.default_rng([i, 9]))
            .astype(float) for i, p in enumerate(pilots)]
    target = {"gradient_median": float(np.median([gradient_statistics(x)[0] for x in real])),
              "noise_sigma": float(np.median([noise_sigma(x) for x in real]))}
    fit = fit_on_pilots(pilots, target, None)
    assert fit.setting.sharpen == pytest.approx(SHARPEN, rel=0.1)
    assert fit.setting.noise_factor == pytest.approx(NOISE_FACTOR, rel=0.1)
    assert fit.setting.metering_clip is None and fit.setting.rectification == 0.0
    assert fit.columns["gradient_median"] == pytest.approx(target["gradient_median"], rel=0.03)
    assert fit.columns["noise_sigma"] == pytest.approx(target["noise_sigma"], rel=0.03)
    # A softer lens is recovered too.
    soft = [apply_sensor(p.linear[0], real_sensor.model_copy(update={"sharpen": SOFTER}), k,
                         np.random.default_rng([i, 9])).astype(float)
            for i, p in enumerate(pilots)]
    target = {"gradient_median": float(np.median([gradient_statistics(x)[0] for x in soft])),
              "noise_sigma": float(np.median([noise_sigma(x) for x in soft]))}
    fit = fit_on_pilots(pilots, target, None)
    assert fit.setting.sharpen == pytest.approx(SOFTER, abs=0.1)
    assert fit.setting.noise_factor == pytest.approx(NOISE_FACTOR, rel=0.1)


def test_the_search_recovers_a_clipping_camera_and_a_rectification_error():
    """Targets made by the pilots themselves at a known metering clip and rectification
    error (the right view: the content shifted by a known disparity): the search finds that
    setting again, and leaves sharpness and noise as they are."""
    sensor = SensorSpec(metering="auto", metering_key=1.0, metering_clip=0.01,
                        full_well=FULL_WELL)
    k = np.eye(3)
    pilots = []
    for i, d in enumerate(DISPARITIES):
        wide = clean_content(np.random.default_rng(i), WIDTH + d)
        region = np.zeros((wide.shape[0], WIDTH), bool)
        region[:, d:] = True
        pilots.append(Pilot((wide[:, :WIDTH], wide[:, d:d + WIDTH]), SensorPair(left=sensor),
                            (k, k), np.full(region.shape, float(d)), region))
    known = Setting(metering_clip=0.08, rectification=1.2)
    real = pilot_columns(pilots, known)
    assert real["lr_residual"] > pilot_columns(pilots, Setting(metering_clip=0.08))["lr_residual"]
    fit = fit_on_pilots(pilots, real, Saturation(real["saturated"], CLIP_BOUNDS))
    assert fit.setting.metering_clip == pytest.approx(0.08, rel=0.15)
    assert fit.setting.rectification == pytest.approx(1.2, abs=0.15)
    assert fit.setting.sharpen == pytest.approx(0.0, abs=0.1)
    assert fit.setting.noise_factor == pytest.approx(1.0, rel=0.1)
    assert fit.setting.mismatch == 1.0


def test_a_residual_above_the_real_lowers_the_twin_gain_mismatch():
    """Twin pilots (right camera 30 % brighter, the content shifted by a known disparity)
    whose residual exceeds the target without any rectification error: the search lowers
    the gain mismatch to the known factor and leaves the rectification at 0; a camera that
    does not clip gets its metering clip searched inside its highlight allowance."""
    sensor = SensorSpec(metering="auto", metering_key=0.18, metering_clip=0.02,
                        full_well=FULL_WELL)
    k = np.eye(3)
    pilots = []
    for i, d in enumerate(DISPARITIES):
        rng = np.random.default_rng(i)
        wide = clean_content(rng, WIDTH + d)
        wide[rng.random(wide.shape[:2]) < 0.03] *= 20.0  # highlights, 3 % of the pixels
        region = np.zeros((wide.shape[0], WIDTH), bool)
        region[:, d:] = True
        pair = SensorPair(left=sensor, right=sensor.model_copy(update={"gain": 1.3}))
        pilots.append(Pilot((wide[:, :WIDTH], wide[:, d:d + WIDTH]), pair, (k, k),
                            np.full(region.shape, float(d)), region))
    known = Setting(metering_clip=0.004, mismatch=0.4)
    real = pilot_columns(pilots, known)
    assert 0 < real["saturated"] < pilot_columns(pilots, Setting())["saturated"]
    assert real["lr_residual"] < pilot_columns(pilots, Setting(metering_clip=0.004))["lr_residual"]
    fit = fit_on_pilots(pilots, real, Saturation(real["saturated"], (0.0, 0.02)))
    assert fit.setting.mismatch == pytest.approx(0.4, abs=0.05)
    assert fit.setting.rectification == 0.0
    assert fit.setting.metering_clip == pytest.approx(0.004, rel=0.15)


FAMILY = """\
family: flying
camera: camera.yaml
disparity: camera
flying: {objects: [3, 4]}
"""


@pytest.mark.slow
def test_fit_with_a_family_writes_a_camera_that_generate_uses(tmp_path):
    """End to end: real pairs, two pilot renders of a small flying config, the camera file
    with its sharpening and pilot record, and a corpus whose scene carries it."""
    write_pairs(tmp_path / "real", SensorSpec(full_well=FULL_WELL, read_noise=READ_NOISE))
    (tmp_path / "flying.yaml").write_text(FAMILY)
    res = cli("fit-camera", "--real", f"{tmp_path / 'real'}:middlebury", "--out",
              str(tmp_path / "camera.yaml"), "--family", str(tmp_path / "flying.yaml"),
              "--pilots", "2", "--spp", "2", "--limit", "2")
    assert res.returncode == 0, res.stderr
    assert "pilot 2/2 rendered (flying, 320x240, 2 spp)" in res.stdout
    camera = load_camera(tmp_path / "camera.yaml")
    s = camera.sensor.sharpen
    assert s is not None and s.low == s.high and -1 <= s.low <= FIT_SHARPEN
    assert camera.fit.family == str(tmp_path / "flying.yaml")
    assert 0 <= camera.sensor.camera_mismatch_gain <= camera.fit.mismatch_gain.high  # measured
    assert set(camera.fit.pilot) == {"noise_sigma", "saturated", "gradient_median",
                                     "lr_residual"}
    res = cli("generate", str(tmp_path / "flying.yaml"), "--out", str(tmp_path / "ds"), "-n", "1",
              "--spp", "1")
    assert res.returncode == 0, res.stderr
    scene = json.loads((tmp_path / "ds" / "samples" / "000000" / "scene.json").read_text())
    assert scene["sensor"]["left"]["sharpen"] == pytest.approx(s.low)


def test_a_bad_family_config_is_one_error_line_and_writes_nothing(tmp_path):
    """A missing file fails before any fitting; a bad key once the camera is known (the
    config's bounds depend on the camera's rig), before any pilot is rendered."""
    write_pairs(tmp_path / "real", SensorSpec(full_well=FULL_WELL))
    out = tmp_path / "camera.yaml"
    res = cli("fit-camera", "--real", str(tmp_path / "real"), "--out", str(out), "--family",
              str(tmp_path / "none.yaml"))
    assert_one_error(res, f"{tmp_path / 'none.yaml'}: file not found")
    (tmp_path / "bad.yaml").write_text("family: flying\nflying: {objects: [3, 4], wings: 2}\n")
    res = cli("fit-camera", "--real", str(tmp_path / "real"), "--out", str(out), "--family",
              str(tmp_path / "bad.yaml"))
    assert_one_error(res, "flying.wings: unknown key")
    assert not out.exists()
