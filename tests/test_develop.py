"""Fog compositing (Koschmieder) and metered exposure: the image pipeline after the
renderer (render/imaging/fog.py, render/imaging/exposure.py, render/imaging/develop.py)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import affine, rig_dict, scene_dict

from render.imaging.develop import fogged
from render.imaging.exposure import LUMA, metered_scale, pair_exposure
from render.imaging.fog import airlight, composite_fog
from render.mitsuba.renderer import MitsubaRenderer
from render.pipeline import ground_truth
from scenes.spec import FogSpec, SceneSpec, SensorPair, SensorSpec


def test_transmittance_one_gives_the_clear_image_exactly():
    rng = np.random.default_rng(0)
    clear = rng.uniform(0, 3, (6, 7, 3)).astype(np.float32)
    out = composite_fog(clear, np.ones((6, 7), np.float32), np.array([0.4, 0.5, 0.6]))
    np.testing.assert_array_equal(out, clear)


def test_transmittance_zero_gives_the_airlight_exactly():
    clear = np.random.default_rng(1).uniform(0, 3, (6, 7, 3)).astype(np.float32)
    a = np.array([0.25, 0.5, 0.75])
    out = composite_fog(clear, np.zeros((6, 7), np.float32), a)
    np.testing.assert_array_equal(out, np.broadcast_to(a.astype(np.float32), out.shape))


def test_partial_transmittance_is_the_koschmieder_blend():
    clear = np.full((2, 2, 3), 2.0, np.float32)
    t = np.array([[0.25, 0.5], [0.75, 0.1]], np.float32)
    out = composite_fog(clear, t, np.array([1.0, 1.0, 1.0]))
    np.testing.assert_allclose(out[..., 0], 2.0 * t + (1 - t), rtol=1e-6)


def test_airlight_is_albedo_times_mean_sky_radiance_or_given():
    clear = np.zeros((10, 10, 3))
    clear[:5] = [1.0, 2.0, 4.0]  # the sky half
    sky = np.zeros((10, 10), bool)
    sky[:5] = True
    fog = FogSpec(density=0.1, albedo=[0.5, 0.5, 0.5])
    np.testing.assert_allclose(airlight(clear, sky, fog), [0.5, 1.0, 2.0])
    # no sky seen: the mean of the whole image
    np.testing.assert_allclose(airlight(clear, np.zeros_like(sky), fog), [0.25, 0.5, 1.0])
    given = fog.model_copy(update={"airlight": [0.1, 0.2, 0.3]})
    np.testing.assert_allclose(airlight(clear, sky, given), [0.1, 0.2, 0.3])


def wall_scene(fog: dict | None) -> SceneSpec:
    """A textured wall 5 m ahead under a constant white sky, half the view open sky."""
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((2.0, 40.0, 1.0), (2.0, 0.0, 5.0), np.diag([1.0, -1.0, -1.0])),
            "material": {"base_color": [0.5, 0.3, 0.2],
                         "texture": {"type": "checker", "scale": 0.05}}}
    data = scene_dict(rig_dict(48, 32, f=40.0), [wall], spp=2)
    if fog is not None:
        data["fog"] = fog
    return SceneSpec.from_dict(data)


def test_composited_fog_uses_each_views_exact_transmittance():
    """On a real render: the fogged pair equals J t + A (1 - t) with the ground truth's
    transmittance per view, and the images are as noise-free as the clear render."""
    spec = wall_scene({"density": 0.2, "albedo": [0.9, 0.9, 0.9]})
    r = MitsubaRenderer(spec)
    clear = (r.render_view(0), r.render_view(1))
    truth = ground_truth(spec, images=r)
    truths = (truth.truth(0), truth.truth(1))
    out = fogged(spec, clear, truths)
    sky = (truths[0].masks & (1 << 6)) != 0
    assert 0.1 < sky.mean() < 0.9
    a = 0.9 * clear[0][sky].mean(axis=0)
    for v in (0, 1):
        t = truths[v].transmittance[..., None]
        np.testing.assert_allclose(out[v], clear[v] * t + a * (1 - t), rtol=1e-5, atol=1e-6)
    assert truths[0].transmittance.min() < 0.5


def test_volumetric_mode_traces_the_medium_instead():
    spec = wall_scene({"density": 0.2, "mode": "volumetric"})
    r = MitsubaRenderer(spec)
    clear = (r.render_view(0), r.render_view(1))
    truth = ground_truth(spec, images=r)
    truths = (truth.truth(0), truth.truth(1))
    assert fogged(spec, clear, truths) is clear  # nothing composited
    plain = MitsubaRenderer(wall_scene(None)).render_view(0)
    assert np.abs(clear[0] - plain).mean() > 0.01  # the medium changed the render


def test_metering_maps_the_geometric_mean_to_the_key():
    x = np.full((20, 30, 3), 0.05)
    s = SensorSpec(metering="auto", metering_key=0.18)
    assert metered_scale(x, s) == pytest.approx(0.18 / 0.05)
    s2 = s.model_copy(update={"exposure_ev": 1.0})  # jitter moves the key
    assert metered_scale(x, s2) == pytest.approx(2 * 0.18 / 0.05)


def test_metering_caps_highlights_to_the_clip_share():
    rng = np.random.default_rng(3)
    x = rng.uniform(0.01, 0.05, (100, 100, 3))
    x[:3] = 50.0  # 3 % very bright pixels (a lamp, the sun)
    for clip in (0.01, 0.05):
        s = SensorSpec(metering="auto", metering_clip=clip)
        k = metered_scale(x, s)
        clipped = ((x * k).max(axis=-1) > 1.0).mean()
        assert clipped <= clip + 1e-9


def test_bias_applies_after_the_cap_and_views_share_the_exposure():
    x = np.full((10, 10, 3), 0.1)
    x[0, 0] = 10.0
    base = SensorSpec(metering="auto", metering_clip=0.0)
    k = metered_scale(x, base)
    assert k == pytest.approx(0.1)  # capped by the brightest pixel
    over = base.model_copy(update={"exposure_bias_ev": 2.0})
    assert metered_scale(x, over) == pytest.approx(0.4)  # deliberate: may clip
    left, right = pair_exposure(x, SensorPair(left=base))
    assert left == right == pytest.approx(k)
    asym = SensorPair(left=base, right=base.model_copy(update={"exposure_ev": -1.0}))
    left, right = pair_exposure(x, asym)
    assert right == pytest.approx(left / 2)


def test_metering_off_is_the_fixed_exposure():
    x = np.full((4, 4, 3), 0.3)
    s = SensorPair(left=SensorSpec(exposure_ev=-1.0, exposure_bias_ev=0.5))
    assert pair_exposure(x, s) == (2.0**-0.5, 2.0**-0.5)
    assert LUMA.sum() == pytest.approx(1.0)


def test_families_right_camera_is_a_twin_with_a_small_gain_and_colour_mismatch():
    """Without a drawn left/right asymmetry the right camera is the left one with its gain
    and white balance off by at most the configured fractions (drawn, not all zero); with
    both fractions 0 it equals the left one."""
    from scenes.families.common import sensor
    from scenes.families.config import SensorRanges

    cfg = SensorRanges(left_right_asymmetry=0.0, camera_mismatch_gain=0.04,
                       camera_mismatch_colour=0.02)
    gains = []
    for seed in range(20):
        pair, _ = sensor(cfg, np.random.default_rng(seed))
        left, right = pair["left"], pair["right"]
        same = {k: v for k, v in left.items() if k != "white_balance"}
        assert {k: v for k, v in right.items() if k not in ("gain", "white_balance")} == same
        gains.append(right["gain"])
        ratio = np.array(right["white_balance"]) / np.array(left["white_balance"])
        assert np.all(np.abs(ratio - 1.0) <= 0.02 + 1e-12)
    assert max(abs(g - 1.0) for g in gains) <= 0.04 and np.std(gains) > 0.005
    exact = SensorRanges(left_right_asymmetry=0.0, camera_mismatch_gain=0.0,
                         camera_mismatch_colour=0.0)
    pair, _ = sensor(exact, np.random.default_rng(0))
    assert pair["right"]["gain"] == 1.0
    assert SensorSpec(**pair["right"]) == SensorSpec(**pair["left"])


def test_non_finite_radiance_develops_as_black():
    """A path tracer's rare NaN or infinite pixel (Mitsuba gives a few on street scenes)
    is taken as 0 radiance before exposure and noise, as the denoiser takes it: with shot
    noise it would otherwise stop the sample (Poisson of NaN), or meter on NaN."""
    from render.imaging.develop import develop
    from render.rig import StereoRig

    spec = wall_scene(None)
    spec = spec.model_copy(update={"sensor": SensorPair(left=SensorSpec(
        metering="auto", full_well=2000.0, read_noise=0.001))})
    h, w = spec.rig.height, spec.rig.width
    clean = np.random.default_rng(0).uniform(0.05, 0.5, (h, w, 3))
    broken = clean.copy()
    broken[3, 4] = np.nan
    broken[5, 6, 1] = np.inf
    zeroed = clean.copy()
    zeroed[3, 4] = 0.0
    zeroed[5, 6, 1] = 0.0
    rig = StereoRig.from_spec(spec.rig)
    images, linear, _ = develop(spec, rig, (broken, broken), (None, None))
    expected, _, _ = develop(spec, rig, (zeroed, zeroed), (None, None))
    assert all(np.isfinite(x).all() for x in linear)
    for v in (0, 1):
        np.testing.assert_array_equal(images[v], expected[v])
