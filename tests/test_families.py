"""Scene families: rendering, disparity targeting, determinism, weather-invariant truth,
sensor model, and config validation."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from render.io import read_exr, read_png
from render.masks import Mask, has
from render.pipeline import ground_truth, render_sample
from scenes import weather
from scenes.colour import srgb_to_linear
from scenes.families import FAMILIES, load_family_config, sample_scene
from scenes.spec import SceneSpec

CONFIGS = REPO / "configs" / "families"


def small(family: str, width: int = 64, height: int = 48, **weather_probs):
    cfg = load_family_config(CONFIGS / f"{family}.yaml")
    rig = cfg.rig.model_copy(update={"width": width, "height": height})
    wx = cfg.weather.model_copy(update=weather_probs)
    return cfg.model_copy(update={"rig": rig, "weather": wx, "spp": 4})


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_renders_and_fills_the_requested_disparity_range(family, tmp_path):
    cfg = small(family)
    spec, _ = sample_scene(cfg, seed=11, index=0)
    render_sample(spec, tmp_path / "s")
    assert read_png(tmp_path / "s" / "im0.png").shape == (48, 64, 3)
    inside = total = 0
    for index in range(3):  # a small batch, ground truth only
        spec, _ = sample_scene(cfg, seed=11, index=index)
        t = ground_truth(spec).truth(0)
        d = t.disparity[has(t.masks, Mask.VALID)]
        inside += int(np.count_nonzero((d >= cfg.disparity.low) & (d <= cfg.disparity.high)))
        total += d.size
    assert total > 0.5 * 3 * 64 * 48
    assert inside / total >= 0.95, f"{family}: only {inside / total:.3f} of valid pixels in range"


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_sampling_is_deterministic_and_uses_no_global_rng(family):
    cfg = small(family, fog=0.5, rain=0.5, snow=0.5, night=0.3, droplets=0.5)
    np_state, py_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    a, _ = sample_scene(cfg, seed=3, index=5)
    b, _ = sample_scene(cfg, seed=3, index=5)
    c, _ = sample_scene(cfg, seed=4, index=5)
    assert a.to_json() == b.to_json() and a.to_json() != c.to_json()
    assert sample_scene(cfg, seed=3, index=6)[0].to_json() != a.to_json()
    assert np.all(np.random.get_state()[1] == np_state[1])  # noqa: NPY002
    assert random.getstate() == py_state


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_typed_samples_equal_their_json_read_back(family):
    """The samplers build the typed scene (meshes as arrays); its JSON read back through the
    list path of validation is the same scene, and writes the same bytes."""
    cfg = small(family, fog=0.5, rain=0.5, snow=0.5, droplets=0.5)
    for index in (1, 2):
        spec, _ = sample_scene(cfg, seed=8, index=index)
        meshes = [o.shape for o in spec.objects if o.shape.type == "mesh"]
        assert all(isinstance(m.vertices, np.ndarray) and m.vertices.dtype == np.float64
                   and m.faces.dtype == np.int64 for m in meshes)
        text = spec.to_json()
        again = SceneSpec.from_dict(json.loads(text))
        assert again == spec and again.to_json() == text


def test_same_seed_gives_byte_identical_samples(tmp_path):
    cfg = small("flying")
    spec, _ = sample_scene(cfg, seed=1, index=2)
    for name in ("a", "b"):
        render_sample(spec, tmp_path / name)
    other, _ = sample_scene(cfg, seed=2, index=2)
    render_sample(other, tmp_path / "c")
    files = sorted(p.name for p in (tmp_path / "a").iterdir() if p.is_file())
    assert "im0.png" in files and "disp0.pfm" in files
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    assert (tmp_path / "a" / "im0.png").read_bytes() != (tmp_path / "c" / "im0.png").read_bytes()
    assert ((tmp_path / "a" / "disp0.pfm").read_bytes()
            != (tmp_path / "c" / "disp0.pfm").read_bytes())


@pytest.mark.parametrize("condition", ["fog", "rain", "snow", "droplets"])
def test_weather_leaves_ground_truth_untouched(condition, tmp_path):
    clear = dict.fromkeys(("fog", "rain", "snow", "night", "droplets"), 0.0)
    spec, _ = sample_scene(small("street", width=72, height=54, **clear), seed=5, index=0)
    base = spec.to_dict()
    rig = spec.rig
    wet = json.loads(json.dumps(base))
    rng = np.random.default_rng(0)
    if condition == "fog":
        wet["fog"] = weather.fog(0.15, radius=40.0)
    elif condition == "rain":
        wet["objects"] += weather.rain_streaks(rig, rng, 150, 2.0, 8.0, radius=0.01)
    elif condition == "snow":
        wet["objects"] += weather.snow_flakes(rig, rng, 150, 2.0, 8.0, size=(0.03, 0.05))
    else:
        wet["objects"] += weather.lens_droplets(rig, rng, 4)
    render_sample(spec, tmp_path / "clear")
    render_sample(SceneSpec.from_dict(wet), tmp_path / "wet")
    for f in ("disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr"):
        assert (tmp_path / "clear" / f).read_bytes() == (tmp_path / "wet" / f).read_bytes(), f
    im_clear = read_png(tmp_path / "clear" / "im0.png").astype(int)
    im_wet = read_png(tmp_path / "wet" / "im0.png").astype(int)
    assert np.abs(im_clear - im_wet).mean() > 1.0
    m0, m1 = read_png(tmp_path / "wet" / "masks0.png"), read_png(tmp_path / "wet" / "masks1.png")
    if condition == "fog":
        t = read_exr(tmp_path / "wet" / "transmittance0.exr")["T"]
        assert t.max() < 1.0 and t.min() < 0.25
        np.testing.assert_array_equal(has(m0, Mask.LOW_VISIBILITY), t < 0.25)
        # T = exp(-density * s), s = the centre ray's length to the surface, or to the
        # fog ball's surface (radius 40 m around the left camera) for sky and far hits.
        z = read_exr(tmp_path / "wet" / "depth0.exr")["Z"].astype(np.float64)
        v, u = np.mgrid[0:rig.height, 0:rig.width] + 0.5
        k = np.array([[rig.fx, 0, rig.cx], [0, rig.fy, rig.cy], [0, 0, 1]])
        rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(k).T
        length = np.minimum(z * np.linalg.norm(rays, axis=-1), 40.0)
        np.testing.assert_allclose(t, np.exp(-0.15 * length), rtol=1e-5)
    else:
        assert has(m0, Mask.PARTICLE).sum() > 0
        if condition == "droplets":  # one set per camera: left and right differ
            assert not np.array_equal(has(m0, Mask.PARTICLE), has(m1, Mask.PARTICLE))


def test_sensor_parameters_are_saved_and_applied(tmp_path):
    # a room lit by its constant ambient and lamps (no environment map drawn, no grain
    # or bump maps: the sensor is under test), bright into its corners
    cfg = small("indoor").model_copy(update={"environments": None, "grain": None,
                                             "bump": None})
    spec, _ = sample_scene(cfg, seed=2, index=1)
    clean, noisy = spec.to_dict(), spec.to_dict()
    # left: identity sensor, plain sRGB encoding of the render; right: 3 EV down, so
    # that bright rooms do not clip, against which the noisy right view is 1 EV lower
    clean["sensor"] = {"right": {"exposure_ev": -3.0}}
    noisy["sensor"] = {"left": {"full_well": 50.0, "read_noise": 0.02},
                       "right": {"exposure_ev": -4.0, "white_balance": [1.2, 1.0, 0.8],
                                 "vignetting": 0.8, "jpeg_quality": 30}}
    render_sample(SceneSpec.from_dict(clean), tmp_path / "clean")
    render_sample(SceneSpec.from_dict(noisy), tmp_path / "noisy")
    saved = json.loads((tmp_path / "noisy" / "scene.json").read_text())["sensor"]
    assert saved["left"]["full_well"] == 50.0 and saved["right"]["jpeg_quality"] == 30
    assert (read_png(tmp_path / "clean" / "im1.png") < 250).all(-1).mean() > 0.9
    a0, b0, a1, b1 = (read_png(tmp_path / d / f).astype(float)
                      for d, f in (("clean", "im0.png"), ("noisy", "im0.png"),
                                   ("clean", "im1.png"), ("noisy", "im1.png")))
    # Same path-traced radiance (same seed): the left difference is the sensor noise,
    # zero-mean in linear units (sRGB's curve biases the mean of so strong a noise).
    lin0 = srgb_to_linear(a0 / 255)
    assert np.abs(b0 - a0).std() > 3.0
    assert abs((srgb_to_linear(b0 / 255) - lin0).mean()) < 0.02 * lin0.mean()
    h, w = a1.shape[:2]
    centre = (slice(h // 3, 2 * h // 3), slice(w // 3, 2 * w // 3))
    corner = (slice(0, h // 6), slice(0, w // 6))
    def rel(sl):  # in linear units: an sRGB ratio would depend on the region's brightness
        return (srgb_to_linear(b1[sl] / 255).mean()
                / max(srgb_to_linear(a1[sl] / 255).mean(), 1e-6))
    assert rel(corner) < rel(centre) < 1.0  # -1 EV everywhere, vignetting at the corners
    assert (tmp_path / "clean" / "disp0.pfm").read_bytes() == (
        tmp_path / "noisy" / "disp0.pfm").read_bytes()


@pytest.mark.parametrize("family,edit,needle", [
    ("flying", "flying: {objects: [6, 12], wobble: 1}\n", "flying.wobble: unknown key"),
    ("flying", "weather: {fog: 1.5}\n", "weather.fog: "),
    ("flying", "disparity: [40, 4]\n", "disparity: "),
    ("indoor", "indoor: {height: [1.5, 2.0]}\n",
     "indoor.height low 1.5 must be above indoor.camera_height"),
    ("flying", "indoor: {height: [2.5, 3.0]}\n", "indoor: unknown key"),
    # a field named like a texture tag keeps its name in the path
    ("flying", "sensor: {noise: -1}\n", "sensor.noise: Input should be greater than"),
    ("flying", "sensor: {noise: true}\n", "sensor.noise: must be a number, not bool"),
])
def test_bad_family_yaml_is_one_line_naming_file_and_key(tmp_path, family, edit, needle):
    p = tmp_path / "bad.yaml"
    p.write_text(f"family: {family}\n" + edit)
    res = subprocess.run([sys.executable, "-m", "train.cli", "generate", str(p), "--out",
                          str(tmp_path / "out"), "-n", "1"], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml" in lines[0] and needle in lines[0], res.stderr
    assert not (tmp_path / "out").exists()
