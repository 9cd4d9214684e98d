"""Family configs: every config that validates samples (the depth interval of the
disparity range leaves each sampler's draws room), and one that cannot is one error
naming the keys. Sampling only, no rendering."""

from __future__ import annotations

import itertools

import pytest
from pydantic import ValidationError

from scenes.errors import SpecError
from scenes.families import (
    FAMILIES,
    REGISTERED,
    load_family_config,
    sample_scene,
    street,
    validate_family_config,
)
from scenes.families.config import FAR_FRACTION, FamilyConfigBase

CONFIGS = {f.name: f.config for f in REGISTERED}

KEYS = ("disparity", "rig.doffs", "rig.fx", "rig.baseline")
# every draw with config-derived bounds happens: cars (traffic, parallel and angled
# parking), poles + wires, signs, trees, bushes, fence, puddles (rain), rods and shapes,
# room layouts of every kind, partitions, windows, furniture, boxes, mirrors, glass,
# weather particles
EVERYTHING = {"street": {"cars": [1, 2], "poles": [2, 3], "trees": [1, 2], "fence": 1.0,
                         "wires": 1.0, "signs": [1, 2], "bushes": [1, 2], "parked": [1, 3],
                         "parking": {"none": 0.0, "parallel": 1.0, "angled": 1.0}},
              "flying": {"objects": [2, 3], "thin_fraction": 0.5},
              "indoor": {"furniture": [2, 4], "objects": [1, 2], "mirrors": [1, 2],
                         "glass": [1, 2], "windows": [1, 2], "partitions": [1, 2],
                         "layout": {"box": 1.0, "l_shape": 1.0, "corridor": 1.0,
                                    "open_plan": 1.0}}}
WEATHER = {"rain": 1.0, "snow": 1.0, "fog": 0.5}
# the grid's lighter version (slow meshes and hundreds of particles off; the boundary
# test below, the worst case of every draw, has them all)
LIGHT = {"street": {"cars": [1, 1], "poles": [2, 2], "trees": [1, 1], "fence": 0.0,
                    "signs": [1, 1], "bushes": [0, 1], "parked": [1, 1]},
         "flying": {"objects": [1, 2], "thin_fraction": 0.5},
         "indoor": {"furniture": [1, 2], "objects": [1, 2], "mirrors": [1, 1],
                    "glass": [1, 1], "windows": [1, 1]}}


@pytest.fixture(autouse=True)
def _no_building_meshes(monkeypatch):
    """Street buildings take seconds to mesh and their arguments do not depend on the
    config's ranges (width, height fixed; depth in [6, 14] clipped to > 4 m left)."""
    monkeypatch.setattr(street, "building", lambda **kw: [])


def config(family: str, fx, baseline, disparity, doffs, light: bool = False) -> dict:
    return {"family": family, "rig": {"width": 48, "height": 32, "fx": list(fx),
                                      "baseline": list(baseline), "doffs": doffs},
            "disparity": list(disparity), "weather": {} if light else WEATHER,
            family: (LIGHT if light else EVERYTHING)[family], "spp": 2}


def validate(data: dict) -> FamilyConfigBase | str:
    try:
        return validate_family_config(data)
    except ValidationError as exc:
        assert exc.error_count() == 1
        return str(exc.errors()[0]["msg"])


GRID = list(itertools.product([(40.0, 44.0), (250.0, 320.0)], [(0.05, 0.06), (0.1, 0.3)],
                              [(0.5, 8.0), (2.0, 64.0), (10.0, 10.0), (10.0, 10.06)],
                              [-0.4, 0.0, 6.0]))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_config_that_validates_samples_and_the_rest_name_the_keys(family):
    accepted = rejected = 0
    for fx, baseline, disparity, doffs in GRID:
        cfg = validate(config(family, fx, baseline, disparity, doffs, light=True))
        if isinstance(cfg, str):
            assert all(key in cfg for key in KEYS), cfg
            rejected += 1
            continue
        spec, _ = sample_scene(cfg, seed=5, index=accepted % 3)
        assert spec.rig.width == 48
        accepted += 1
    assert accepted >= 10 and rejected >= 8  # both sides of the rule are exercised


def boundary(family: str, delta: float) -> dict:
    """Degenerate fx and baseline ranges (every sample has the worst-case fx B) with
    ``disparity.high`` set so that FAR_FRACTION * far - near = the need + ``delta``."""
    fb, doffs, d_min = 100.0, 6.0, 2.0
    far = FAR_FRACTION * fb / (d_min + doffs)
    d_max = fb / (far - CONFIGS[family].min_depth_span - delta) - doffs
    return config(family, (fb, fb), (1.0, 1.0), (d_min, d_max), doffs)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_a_config_just_inside_the_rule_samples_and_just_outside_is_rejected(family):
    cfg = validate(boundary(family, 1e-6))
    assert isinstance(cfg, FamilyConfigBase), cfg
    for index in range(2):
        sample_scene(cfg, seed=1, index=index)
    message = validate(boundary(family, -1e-6))
    assert isinstance(message, str) and all(key in message for key in KEYS)


def test_street_with_doffs_6_is_one_error_naming_file_and_keys(tmp_path):
    """The issue's config: the default street ranges with rig.doffs 6 leave near 0.29 m to
    far 2.5 m, where cars (3 m inside both ends) cannot stand: rejected, not a crash."""
    path = tmp_path / "street.yaml"
    path.write_text("family: street\nrig: {doffs: 6.0}\n")
    with pytest.raises(SpecError) as info:
        load_family_config(path)
    message = str(info.value)
    assert len(message.splitlines()) == 1 and message.startswith(str(path))
    assert all(key in message for key in KEYS) and "street needs" in message
    # the same doffs with a far depth that leaves room samples
    wide = validate_family_config({"family": "street", "rig": {
        "width": 48, "height": 32, "doffs": 6.0}, "disparity": [-5.0, 64.0]})
    sample_scene(wide, seed=0, index=0)


@pytest.mark.parametrize("data, key", [
    ({"rig": {"fx": [0, 10]}}, "rig.fx"), ({"rig": {"baseline": [-0.1, 0.2]}}, "rig.baseline"),
    ({"street": {"poles": [-1, 3]}}, "street.poles"), ({"flying": {"size": [0, 1]}}, "flying.size"),
])
def test_ranges_that_samplers_cannot_use_are_rejected_by_key(tmp_path, data, key):
    path = tmp_path / "bad.yaml"
    family = next((f for f in data if f in FAMILIES), "street")  # (a block is its family's)
    path.write_text(f"family: {family}\n" + "".join(
        f"{section}: {{{', '.join(f'{k}: {v}' for k, v in values.items())}}}\n"
        for section, values in data.items()))
    with pytest.raises(SpecError, match=rf"bad\.yaml: {key}: low "):
        load_family_config(path)
