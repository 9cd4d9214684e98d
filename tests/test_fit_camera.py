"""``mocha-synth fit-camera`` and the families' ``camera:`` key (issue 27).

The fit is checked against pairs made with a known sensor setting: clean linear content
(seeded, smoothed noise at several scales), the right view the same content shifted by a
known disparity, both views through ``render.imaging.sensor.apply_sensor`` with known
shot / read noise and vignetting, written in the MiddEval3 layout the loaders read.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

from render.imaging.sensor import apply_sensor
from render.io import write_pfm, write_png_rgb, write_png_u8
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene, validate_family_config
from scenes.families.camera import load_camera
from scenes.spec import SensorSpec
from train.fit_camera import fit_camera, noise_at, write_camera

WIDTH, HEIGHT, FX = 320, 240, 260.0
#: The known sensor: shot noise at this full well, read noise, vignetting.
FULL_WELL, READ_NOISE, VIGNETTING = 6000.0, 0.002, 0.35
DISPARITIES = (24, 36, 48)


def clean_content(rng: np.random.Generator, width: int) -> np.ndarray:
    """(HEIGHT, width, 3) linear radiance in about [0.03, 0.7]: smoothed noise at three
    scales, a colour tint per channel."""
    base = sum(ndimage.gaussian_filter(rng.normal(size=(HEIGHT, width)), s) * s
               for s in (2.0, 6.0, 18.0))
    base = (base - base.min()) / (base.max() - base.min())
    tint = np.array([1.0, 0.9, 0.8])
    return (0.03 + 0.67 * base)[..., None] * tint


def write_pairs(root, sensor: SensorSpec, right_gain: float = 1.0, right_dy: float = 0.0
                ) -> None:
    """MiddEval3-layout pairs ``root/trainingQ/P<d>/`` of :func:`clean_content` seen at
    constant disparity ``d`` (:data:`DISPARITIES`) through ``sensor``; the right camera's
    gain times ``right_gain``, its image ``right_dy`` px lower (bilinear)."""
    k = np.array([[FX, 0, WIDTH / 2], [0, FX, HEIGHT / 2], [0, 0, 1]])
    for i, d in enumerate(DISPARITIES):
        wide = clean_content(np.random.default_rng(i), WIDTH + d)
        left, right = wide[:, :WIDTH], wide[:, d:d + WIDTH]  # right(x - d) = left(x)
        right = ndimage.shift(right, (right_dy, 0, 0), order=1, mode="nearest")
        folder = root / "trainingQ" / f"P{d}"
        folder.mkdir(parents=True)
        for name, view, s, seed in (("im0.png", left, sensor, 0),
                                    ("im1.png", right, sensor.updated(gain=right_gain), 1)):
            write_png_rgb(folder / name, apply_sensor(view, s, k,
                                                      np.random.default_rng([i, seed])))
        write_pfm(folder / "disp0GT.pfm", np.full((HEIGHT, WIDTH), float(d), np.float32))
        nocc = np.full((HEIGHT, WIDTH), 255, np.uint8)
        nocc[:, :d] = 128  # out of the right view
        write_png_u8(folder / "mask0nocc.png", nocc)
        cam = f"[{FX} 0 {WIDTH / 2 - 0.5}; 0 {FX} {HEIGHT / 2 - 0.5}; 0 0 1]"
        (folder / "calib.txt").write_text(
            f"cam0={cam}\ncam1={cam}\ndoffs=0\nbaseline=120\nwidth={WIDTH}\n"
            f"height={HEIGHT}\nndisp=64\n")


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    root = tmp_path_factory.mktemp("real")
    write_pairs(root, SensorSpec(full_well=FULL_WELL, read_noise=READ_NOISE,
                                 vignetting=VIGNETTING))
    return fit_camera(root, "middlebury")


def test_fit_recovers_noise_level_and_vignetting(fitted):
    s = fitted.sensor
    truth = noise_at(FULL_WELL, READ_NOISE)
    got = noise_at(s.full_well.low, s.read_noise.low)
    assert abs(got / truth - 1) < 0.10, (got, truth)
    assert abs(s.vignetting.low / VIGNETTING - 1) < 0.10, s.vignetting
    # The noise is right across brightness too, not only at mid-grey (shot + read shape).
    for x in (0.05, 0.5):
        assert abs(noise_at(s.full_well.low, s.read_noise.low, x)
                   / noise_at(FULL_WELL, READ_NOISE, x) - 1) < 0.25


def test_fit_reads_geometry_and_leaves_what_the_pairs_do_not_show(fitted):
    rig = fitted.rig
    assert (rig.width, rig.height) == (WIDTH, HEIGHT)
    assert rig.fx.low == rig.fx.high == pytest.approx(FX)
    assert rig.baseline.low == pytest.approx(0.12) and rig.doffs == pytest.approx(0.0)
    assert fitted.disparity.low == pytest.approx(min(DISPARITIES), abs=0.5)
    assert fitted.disparity.high == pytest.approx(max(DISPARITIES), abs=0.5)
    # Same gain and colour in both views, no compression: none is fitted.
    assert fitted.fit.lr_gain == pytest.approx(1.0, abs=0.01)
    assert fitted.sensor.camera_mismatch_gain < 0.01
    assert fitted.sensor.jpeg == 0.0 and fitted.sensor.camera_mismatch_colour < 0.02
    assert fitted.sensor.metering_clip == 0.0  # nothing saturated
    # The search reproduces the noise column it scored.
    assert fitted.fit.simulated["noise_sigma"] == pytest.approx(
        fitted.fit.real["noise_sigma"], rel=0.05)


def test_a_twin_gain_range_draws_departures_inside_it(tmp_path):
    """``camera_mismatch_gain_min``: every twin's gain departs by 8-10 %, both signs
    drawn, and each sample's other draws are the ones without it; a least departure above
    the most is one error line."""
    plain = {"family": "flying", "rig": {"width": 64, "height": 48},
             "sensor": {"left_right_asymmetry": 0.0, "camera_mismatch_gain": 0.1}}
    ranged = {**plain, "sensor": {**plain["sensor"], "camera_mismatch_gain_min": 0.08}}
    gains = []
    for i in range(24):
        a = sample_scene(validate_family_config(plain), 3, i)[0].model_dump(mode="json")
        b = sample_scene(validate_family_config(ranged), 3, i)[0].model_dump(mode="json")
        gains.append(b["sensor"]["right"].pop("gain") - 1)
        a["sensor"]["right"].pop("gain")
        assert a == b
    assert all(0.08 - 1e-12 <= abs(g) <= 0.1 + 1e-12 for g in gains)
    assert min(gains) < 0 < max(gains)
    (tmp_path / "bad.yaml").write_text(
        "family: flying\nsensor: {camera_mismatch_gain: 0.1, camera_mismatch_gain_min: 0.2}\n")
    with pytest.raises(SpecError, match=r"sensor: camera_mismatch_gain_min 0\.2 is above "
                                        r"camera_mismatch_gain 0\.1"):
        load_family_config(tmp_path / "bad.yaml")


def test_fit_measures_gain_mismatch(tmp_path):
    """A right camera 10 % brighter: the twin's gain departure is drawn in the range the
    pairs show (10 % in each), and at its median draw the proxies' L/R residual is the
    real one."""
    write_pairs(tmp_path, SensorSpec(full_well=FULL_WELL), right_gain=1.1)
    cam = fit_camera(tmp_path, "middlebury", limit=2)
    assert cam.fit.lr_gain == pytest.approx(1.1, abs=0.01)
    assert cam.sensor.camera_mismatch_gain == pytest.approx(0.1, abs=0.01)
    assert cam.sensor.camera_mismatch_gain_min == pytest.approx(0.1, abs=0.01)
    assert (cam.fit.mismatch_gain.low, cam.fit.mismatch_gain.high) == (  # no pilots to lower it
        cam.sensor.camera_mismatch_gain_min, cam.sensor.camera_mismatch_gain)
    assert cam.fit.simulated["lr_residual"] == pytest.approx(cam.fit.real["lr_residual"],
                                                             rel=0.1)


def test_fit_searches_rectification_error(tmp_path):
    """A right image 1 px off vertically gets a larger rectification error, and a larger
    simulated L/R residual, than an exact one (the smooth proxies make less residual of a
    shift than textured pairs do, so the error is an upper bound: docs/realism.md)."""
    errors, residuals = [], []
    for dy in (0.0, 1.0):
        root = tmp_path / f"dy{dy}"
        write_pairs(root, SensorSpec(full_well=FULL_WELL), right_dy=dy)
        cam = fit_camera(root, "middlebury", limit=2)
        errors.append(cam.miscalibration.cy_offset.high)
        residuals.append(cam.fit.simulated["lr_residual"])
        assert cam.miscalibration.probability == 1.0
        assert cam.miscalibration.cy_offset.low == -cam.miscalibration.cy_offset.high
        assert cam.fit.simulated["lr_residual"] <= 1.1 * cam.fit.real["lr_residual"]
    assert errors[1] >= errors[0] + 0.5, errors
    assert residuals[1] > residuals[0], residuals


def test_fit_sees_jpeg_blocks(tmp_path):
    write_pairs(tmp_path, SensorSpec(full_well=FULL_WELL, jpeg_quality=60))
    assert fit_camera(tmp_path, "middlebury", limit=1).sensor.jpeg == 1.0


CAMERA = """\
rig: {width: 400, height: 200, fx: [350, 360], baseline: [0.2, 0.2], doffs: 0.0}
disparity: [3, 40]
sensor: {key: [0.1, 0.12], full_well: [9000, 9000], read_noise: [0.001, 0.001],
         vignetting: [0.1, 0.1], camera_mismatch_gain: 0.05, jpeg: 0.0}
miscalibration: {probability: 1.0, cy_offset: [-0.4, 0.4]}
"""


def test_family_camera_overrides_rig_and_sensor_only(tmp_path):
    (tmp_path / "cams").mkdir()
    (tmp_path / "cams" / "cam.yaml").write_text(CAMERA)
    cfg_file = tmp_path / "street.yaml"
    cfg_file.write_text("family: street\ncamera: cams/cam.yaml\n"
                        "rig: {width: 64, height: 48}\ndisparity: [2, 30]\n"
                        "sensor: {full_well: [100, 200]}\nweather: {fog: 0.5}\n"
                        "street: {cars: [2, 3]}\n")
    cfg = load_family_config(cfg_file)
    assert (cfg.rig.width, cfg.rig.height, cfg.rig.fx.low) == (400, 200, 350.0)
    assert cfg.sensor.full_well.low == 9000.0 and cfg.sensor.camera_mismatch_gain == 0.05
    assert cfg.sensor.heavy_noise == 0.05  # the camera file's default, not the family's
    assert (cfg.disparity.low, cfg.disparity.high) == (2.0, 30.0)  # the family's own
    assert cfg.weather.fog == 0.5 and cfg.street.cars.low == 2.0
    assert cfg.miscalibration.probability == 1.0 and cfg.miscalibration.cy_offset.high == 0.4
    data = (tmp_path / "cams" / "cam.yaml").read_bytes()
    resolved = cfg.model_dump(mode="json")["camera"]
    assert resolved == {"file": str((tmp_path / "cams" / "cam.yaml").resolve()),
                        "sha256": hashlib.sha256(data).hexdigest()}
    # `disparity: camera` takes the camera's range; the resolved config validates again.
    # A camera without a miscalibration block keeps the family's.
    (tmp_path / "cams" / "cam.yaml").write_text(CAMERA.split("miscalibration")[0])
    cfg_file.write_text("family: flying\ncamera: cams/cam.yaml\ndisparity: camera\n"
                        "miscalibration: {probability: 0.3}\n")
    cfg = load_family_config(cfg_file)
    assert (cfg.disparity.low, cfg.disparity.high) == (3.0, 40.0)
    assert cfg.miscalibration.probability == 0.3 and cfg.miscalibration.cy_offset.high == 1.0
    assert type(cfg).model_validate(cfg.model_dump(mode="json")) == cfg


def test_written_camera_file_round_trips(fitted, tmp_path):
    write_camera(fitted, tmp_path / "camera.yaml")
    assert load_camera(tmp_path / "camera.yaml") == fitted


@pytest.mark.parametrize(("text", "field"), [
    (CAMERA.replace("full_well: [9000, 9000]", "full_well: [-1, 9000]"), "sensor.full_well"),
    (CAMERA.replace("doffs: 0.0", "doffs: 0.0, lens: 3"), "rig.lens: unknown key"),
    (CAMERA.replace("disparity: [3, 40]\n", ""), "disparity: required key missing"),
    (CAMERA.replace("jpeg: 0.0", "jpeg: yes"), "sensor.jpeg"),
])
def test_bad_camera_file_names_the_field(tmp_path, text, field):
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match=f"^{path}: {field}"):
        load_camera(path)


def test_family_camera_errors(tmp_path):
    cfg_file = tmp_path / "flying.yaml"
    cfg_file.write_text("family: flying\ncamera: nowhere.yaml\n")
    with pytest.raises(SpecError, match=r"nowhere\.yaml: file not found$"):
        load_family_config(cfg_file)
    cfg_file.write_text("family: flying\ncamera: 3\n")
    with pytest.raises(SpecError, match="camera: a path to a camera file"):
        load_family_config(cfg_file)
    cfg_file.write_text("family: flying\ndisparity: camera\n")
    with pytest.raises(SpecError, match="disparity: 'camera' needs a camera file"):
        load_family_config(cfg_file)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_error_lines(tmp_path):
    res = cli("fit-camera", "--real", str(tmp_path / "none"), "--out", str(tmp_path / "c.yaml"))
    assert res.returncode == 2
    assert res.stderr == f"error: --real {tmp_path / 'none'}: folder not found\n"
    (tmp_path / "empty").mkdir()
    res = cli("fit-camera", "--real", str(tmp_path / "empty"), "--out", str(tmp_path / "c.yaml"))
    assert res.returncode == 2 and res.stderr.startswith("error: --real ")
    assert "cannot tell the layout" in res.stderr and res.stderr.count("\n") == 1
    (tmp_path / "bad.yaml").write_text(CAMERA.replace("vignetting: [0.1, 0.1]",
                                                      "vignetting: [0.1, 2]"))
    (tmp_path / "flying.yaml").write_text("family: flying\ncamera: bad.yaml\n")
    res = cli("generate", str(tmp_path / "flying.yaml"), "--out", str(tmp_path / "ds"), "-n", "1")
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert res.stderr.startswith(f"error: {tmp_path / 'bad.yaml'}: sensor.vignetting: ")
    assert not (tmp_path / "ds").exists() and not (tmp_path / "c.yaml").exists()
