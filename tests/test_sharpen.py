"""The sensor model's sharpening (``SensorSpec.sharpen``, render/imaging/sensor.py) and its
draw in the families (``sensor.sharpen``)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import ndimage

from render.imaging.sensor import apply_sensor, unsharp
from scenes.families import sample_scene, validate_family_config
from scenes.spec import SHARPEN_SIGMA_PX, SensorSpec
from train.stats import gradient_statistics

H, W = 96, 128
K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])


def step_scene() -> np.ndarray:
    """(H, W, 3) linear radiance: a dark left half, a bright right half."""
    x = np.full((H, W, 3), 0.05)
    x[:, W // 2:] = 0.4
    return x


def develop(linear: np.ndarray, **sensor) -> np.ndarray:
    return apply_sensor(linear, SensorSpec(**sensor), K, np.random.default_rng(3)).astype(float)


def test_zero_is_the_identity_and_unset_is_left_out_of_the_scene():
    x = step_scene() + np.random.default_rng(0).uniform(0, 0.1, (H, W, 3))
    noisy = {"full_well": 4000.0, "read_noise": 0.002}
    assert np.array_equal(develop(x, **noisy), develop(x, sharpen=0.0, **noisy))
    assert "sharpen" not in SensorSpec().model_dump()
    assert SensorSpec(sharpen=0.5).model_dump()["sharpen"] == 0.5


def test_sharpening_overshoots_edges_and_keeps_the_mean():
    """Unsharp masking puts a halo on each side of a step (darker than the dark side,
    brighter than the bright side), grows the median gradient with its amount, and leaves
    flat regions and the mean level where they were."""
    x = step_scene()
    plain, sharp = develop(x), develop(x, sharpen=1.5)
    row = sharp[H // 2, :, 1]
    dark, bright = plain[H // 2, 5, 1], plain[H // 2, -5, 1]
    assert row[W // 2 - 2] < dark - 5 and row[W // 2 + 1] > bright + 5, row[W // 2 - 4:W // 2 + 4]
    assert np.array_equal(sharp[:, :20], plain[:, :20])  # flat, far from the edge
    assert abs(sharp.mean() - plain.mean()) < 0.5
    textured = x * (1 + 0.5 * ndimage.gaussian_filter(
        np.random.default_rng(1).normal(size=(H, W, 1)), 2.0))
    gradients = [gradient_statistics(develop(textured, sharpen=s))[0] for s in (-0.5, 0, 1, 2)]
    assert all(a < b for a, b in itertools.pairwise(gradients)), gradients


def test_sharpening_halos_stay_inside_the_headroom():
    """Next to white, a halo brightens without reaching it: sharpening saturates no pixel
    (level 254, ``mocha-synth stats``' threshold) where a hard clip would saturate a
    band along the edge, and small halos in mid-tones are as the unsharp mask gives
    them."""
    x = step_scene()
    x[:, W // 2:] = 0.85  # sRGB ~0.93: a halo of 1.5 x the step would pass white
    plain, sharp = develop(x), develop(x, sharpen=1.5)
    hard = np.clip(unsharp(plain / 255.0, 1.5), 0.0, 1.0)
    assert (np.round(hard * 255) >= 254).mean() > 0.01  # what a hard clip saturates
    assert plain.max() < 254 and sharp.max() < 254
    assert sharp[H // 2, W // 2 + 1, 1] > plain[H // 2, -5, 1] + 5  # still a halo
    mid = step_scene() * 0.6
    small = develop(mid, sharpen=0.3) / 255.0
    plain_mid = develop(mid) / 255.0
    assert np.abs(small - unsharp(plain_mid, 0.3)).max() < 1.5 / 255


def test_sharpening_comes_after_the_noise_and_softness_before_it():
    """The image processor sharpens the noise with the picture: the flat-field noise grows
    by nearly the factor (1 + s). A softer lens (s < 0) blurs the radiance before the
    noise: the noise stays as it was, and -1 is exactly the image of the blurred radiance."""
    flat = np.full((H, W, 3), 0.2)
    noisy = {"full_well": 2000.0}
    base = develop(flat, **noisy).std()
    assert 1 + 0.8 * 1.5 < develop(flat, sharpen=1.5, **noisy).std() / base < 1 + 1.5
    assert abs(develop(flat, sharpen=-1.0, **noisy).std() / base - 1) < 0.05
    x = step_scene()
    blurred = ndimage.gaussian_filter(x, (SHARPEN_SIGMA_PX, SHARPEN_SIGMA_PX, 0), mode="nearest")
    assert np.array_equal(develop(x, sharpen=-1.0, **noisy), develop(blurred, **noisy))
    half = develop(x, sharpen=-0.5)[H // 2, :, 1]
    assert np.all(np.diff(half) >= 0)  # no overshoot: a blend of the step and its blur
    edge = (H // 2, W // 2 - 1, 1)
    assert develop(x)[edge] < half[edge[1]] < develop(blurred)[edge]


@pytest.mark.parametrize("value", [-1.5, 4.5])
def test_out_of_range_sharpening_is_refused(value):
    with pytest.raises(ValidationError, match="sharpen"):
        SensorSpec(sharpen=value)
    with pytest.raises(ValidationError, match=r"SensorSpec\.sharpen"):
        validate_family_config({"family": "flying",
                                     "sensor": {"sharpen": sorted([0, value])}})


def test_families_draw_sharpening_only_where_configured():
    cfg = validate_family_config({"family": "flying", "rig": {"width": 64, "height": 48},
                                       "sensor": {"sharpen": [0.6, 0.9],
                                                  "left_right_asymmetry": 0.0}})
    for i in range(3):
        spec, _ = sample_scene(cfg, 5, i)
        left, right = spec.sensor.view(0), spec.sensor.view(1)
        assert 0.6 <= left.sharpen <= 0.9 and right.sharpen == left.sharpen  # the twin's
    plain = validate_family_config({"family": "flying", "rig": {"width": 64, "height": 48}})
    assert "sharpen" not in plain.model_dump(mode="json")["sensor"]
    assert "sharpen" not in sample_scene(plain, 5, 0)[0].model_dump(mode="json")["sensor"]["left"]
    # Drawn after every other sensor setting: the rest of the scene is the unsharpened one's.
    base = sample_scene(plain, 5, 0)[0].model_dump(mode="json")
    other = validate_family_config({**plain.model_dump(mode="json"),
                                         "sensor": {"sharpen": [0.6, 0.9]}})
    drawn = sample_scene(other, 5, 0)[0].model_dump(mode="json")
    assert drawn["objects"] == base["objects"] and drawn["lights"] == base["lights"]
    for view in ("left", "right"):  # the cameras too, their twin gain and colour included
        assert 0.6 <= drawn["sensor"][view].pop("sharpen") <= 0.9
        assert drawn["sensor"][view] == base["sensor"][view]
    ideal = validate_family_config({"family": "flying", "rig": {"width": 64, "height": 48},
                                         "sensor": {"sharpen": [0.6, 0.9], "model": "off"}})
    assert sample_scene(ideal, 5, 0)[0].sensor.view(0).sharpen is None
