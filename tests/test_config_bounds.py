"""Family config ranges are bounded like the scene format: a config that validates
samples whatever its ranges draw (a seeded fuzzer over the ends of every bounded range),
and a range that reaches past the scene format is one error naming the key. Sampling
only, no rendering."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from scenes.families import sample_scene, street, validate_family_config
from scenes.families.config import MAX_EXTENT

#: key -> the values its ends are drawn from in the fuzzer: each bound of the scene
#: format (or a hair inside an open one), and values far inside it.
ENDS = {
    "rig.fx": [1e-3, 1.0, 300.0, 1e4, 1e6],
    "rig.baseline": [1e-3, 0.1, 10.0, 1e3],
    "rig.doffs": [-0.4, 0.0, 10.0],
    "disparity": [0.5, 4.0, 64.0, 1e3, 1e5],
    "weather.fog_density": [1e-9, 0.05, 10.0],
    "sensor.key": [1e-9, 0.18, 1.0],
    "sensor.night_key": [1e-9, 0.05, 1.0],
    "sensor.exposure_ev": [-10.0, 0.0, 10.0],
    "sensor.deliberate_ev": [-10.0, 0.0, 10.0],
    "sensor.full_well": [0.0, 1e4, 1e12],
    "sensor.heavy_full_well": [0.0, 1e3, 1e12],
    "sensor.read_noise": [0.0, 0.001, 1.0],
    "sensor.heavy_read_noise": [0.0, 0.005, 1.0],
    "sensor.vignetting": [0.0, 0.3, 1.0],
}
#: Every draw that puts a range's value into the scene happens in every sample.
ALWAYS = {"weather": {"fog": 1.0, "night": 0.5},
          "sensor": {"deliberate_exposure": 1.0, "heavy_noise": 0.5, "noise": 1.0,
                     "white_balance_jitter": 0.5, "camera_mismatch_gain": 0.5,
                     "camera_mismatch_colour": 0.5, "left_right_asymmetry": 0.5}}
LIGHT = {"street": {"cars": [1, 1], "poles": [2, 2], "trees": [0, 1], "fence": 0.0,
                    "signs": [1, 1], "bushes": [0, 1], "parked": [1, 1], "storeys": [1, 2]},
         "flying": {"objects": [1, 3]},
         "indoor": {"furniture": [1, 2], "objects": [1, 2]}}


@pytest.fixture(autouse=True)
def _no_building_meshes(monkeypatch):
    """Street buildings take seconds to mesh; their size does not follow these ranges."""
    monkeypatch.setattr(street, "building", lambda **kw: [])


def _put(data: dict, key: str, value) -> None:
    *parents, last = key.split(".")
    for k in parents:
        data = data.setdefault(k, {})
    data[last] = value


def _fuzzed(family: str, rng: np.random.Generator) -> dict:
    data = {"family": family, "rig": {"width": 48, "height": 32}, "spp": 2,
            family: LIGHT[family], **{k: dict(v) for k, v in ALWAYS.items()}}
    rig_too = rng.random() < 0.5  # else the rig and disparity stay at their defaults
    for key, ends in ENDS.items():
        if key in ("rig.fx", "rig.baseline", "rig.doffs", "disparity") and not rig_too:
            continue
        if key == "rig.doffs":
            _put(data, key, float(rng.choice(ends)))
        else:
            _put(data, key, sorted(float(x) for x in rng.choice(ends, 2)))
    return data


@pytest.mark.slow
@pytest.mark.parametrize("family", ["flying", "street", "indoor"])
def test_every_config_that_validates_samples_at_the_ends_of_its_ranges(family):
    """200 seeded configs whose ranges end at the scene format's bounds or far inside
    (half of them with the rig and disparity at their defaults): those that validate
    (at least half of them) sample 3 scenes each."""
    rng = np.random.default_rng(24)
    accepted = 0
    for trial in range(200):
        data = _fuzzed(family, rng)
        try:
            cfg = validate_family_config(data)
        except ValidationError:
            continue
        accepted += 1
        for index in range(3):
            try:
                sample_scene(cfg, trial, index)
            except Exception as exc:  # the claim: no validating config fails to sample
                pytest.fail(f"trial {trial} sample {index}: {exc}\nconfig: {data}")
    assert accepted >= 100, accepted


@pytest.mark.parametrize("family", ["flying", "street", "indoor"])
@pytest.mark.parametrize(("rig", "disparity"), [
    ({"fx": [1e6, 1e6], "baseline": [1e-3, 1e-3]}, {"flying": [1.0, 1.2]}),  # largest fx
    ({"fx": [1.0, 1.0], "baseline": [1e3, 1e3]}, {}),  # the longest baseline
])
def test_the_largest_focal_length_and_baseline_sample(family, rig, disparity):
    """The bounds of ``rig.fx`` and ``rig.baseline`` themselves (fx B = 1000 m px), with
    a disparity range that the config accepts (the far depth and view within
    MAX_EXTENT, flying objects >= 2 mm), sample (fuzzed sensor and weather)."""
    data = _fuzzed(family, np.random.default_rng(1))
    data["rig"] = {"width": 48, "height": 32, **rig}
    data["disparity"] = disparity.get(family, [5.0, 1000.0])
    cfg = validate_family_config(data)
    for index in range(3):
        sample_scene(cfg, 0, index)


@pytest.mark.parametrize(("key", "value", "bound"), [
    ("rig.fx", [50, 2e6], "RigSpec.fx"),
    ("rig.baseline", [0.08, 5000], "RigSpec.baseline"),
    ("weather.fog_density", [0.0, 0.1], "FogSpec.density"),
    ("weather.fog_density", [0.01, 50], "FogSpec.density"),
    ("sensor.key", [0.1, 5], "SensorSpec.metering_key"),
    ("sensor.exposure_ev", [-30, 0], "SensorSpec.exposure_ev"),
    ("sensor.deliberate_ev", [1, 12], "SensorSpec.exposure_bias_ev"),
    ("sensor.full_well", [-5, 5], "SensorSpec.full_well"),
    ("sensor.read_noise", [0, 9], "SensorSpec.read_noise"),
    ("sensor.vignetting", [0, 3], "SensorSpec.vignetting"),
])
def test_a_range_past_the_scene_format_is_refused_naming_its_key(key, value, bound):
    data = {"family": "flying"}
    _put(data, key, value)
    with pytest.raises(ValidationError) as info:
        validate_family_config(data)
    assert info.value.error_count() == 1
    err = info.value.errors()[0]
    # (the location's first part is the family's tag)
    assert ".".join(map(str, err["loc"][1:])) == key and bound in err["msg"]


def test_a_far_depth_past_the_largest_extent_is_refused():
    """fx 1e6 and a 1 km baseline would put the backdrop 2.5e8 m away (the scene format
    refuses transforms above 1e6): refused at validation, naming the keys."""
    with pytest.raises(ValidationError, match=r"rig\.fx high") as info:
        validate_family_config({"family": "flying",
                                "rig": {"fx": [1e6, 1e6], "baseline": [1e3, 1e3]}})
    assert f"{MAX_EXTENT:g} m" in str(info.value)
