"""Family configs as a discriminated union on ``family`` (scenes/families/__init__.py):
each family's class holds only its own block, another family's block is an unknown key,
and a ``dataset.json`` written while every config carried every block still resumes."""

from __future__ import annotations

import json
import pickle

import pytest
from conftest import REPO

from render.api import generate
from scenes.errors import SpecError
from scenes.families import (
    FAMILIES,
    REGISTERED,
    load_family_config,
    stored_config,
    validate_family_config,
)
from scenes.photos import pool_fingerprint

FLYING = REPO / "configs" / "families" / "flying.yaml"

#: ``dataset.json`` of ``generate(FLYING, out, n=1, seed=0, spp=1, size=(32, 24))`` as
#: written before the union (every family's block in its config), without ``versions``,
#: ``conventions`` and ``counts``.
OLD_DATASET = json.loads("""
    {"backend": "mitsuba", "config": {"bump": {"probability": 0.8, "strength": {"high": 16.0,
    "low": 4.0}}, "denoise": "oidn", "disparity": {"high": 9.600000000000001, "low": 0.4},
    "environments": {"intensity": {"high": 2.0, "low": 0.5}, "maps": ["city", "courtyard",
    "forest", "interior", "night", "studio", "sunrise", "sunset"], "probability": 0.5},
    "family": "flying", "flying": {"depth": "log", "objects": {"high": 30.0, "low": 12.0},
    "outside": 0.15, "size": {"high": 1.0, "low": 0.06}, "thin_fraction": 0.1}, "grain":
    {"amplitude": {"high": 0.4, "low": 0.15}, "period": {"high": 0.08, "low": 0.02},
    "probability": 0.8}, "indoor": {"camera_height": {"high": 1.7, "low": 1.0},
    "corridor_width": {"high": 2.2, "low": 1.2}, "depth": {"high": 1.0, "low": 0.6},
    "furniture": {"high": 6.0, "low": 2.0}, "furniture_kinds": {"cabinet": 1.0, "chair": 0.6,
    "lamp": 0.5, "shelf": 1.0, "sofa": 0.7, "table": 1.0}, "furniture_scale": {"high": 1.15,
    "low": 0.85}, "glass": {"high": 2.0, "low": 0.0}, "height": {"high": 3.2, "low": 2.4},
    "layout": {"box": 0.35, "corridor": 0.2, "l_shape": 0.2, "open_plan": 0.25}, "mirrors":
    {"high": 2.0, "low": 0.0}, "objects": {"high": 8.0, "low": 3.0}, "open_width": {"high":
    12.0, "low": 6.0}, "partitions": {"high": 3.0, "low": 1.0}, "textureless_walls": 0.5,
    "width": {"high": 7.0, "low": 3.0}, "window_backdrop": 0.5, "window_glass": 0.7, "windows":
    {"high": 2.0, "low": 0.0}, "yaw": {"high": 0.35, "low": -0.35}}, "materials": {"specular":
    0.15, "textured": 0.85, "transparent": 0.1}, "max_depth": 8, "miscalibration": {"cy_offset":
    {"high": 0.1, "low": -0.1}, "focal_scale": {"high": 0.003, "low": -0.003}, "pitch": {"high":
    0.15, "low": -0.15}, "probability": 0.2, "roll": {"high": 0.1, "low": -0.1}, "yaw": {"high":
    0.1, "low": -0.1}}, "rig": {"baseline": {"high": 0.2, "low": 0.08}, "doffs": 0.0, "fx":
    {"high": 32.0, "low": 25.0}, "height": 24, "width": 32}, "sensor":
    {"camera_mismatch_colour": 0.03, "camera_mismatch_gain": 0.08, "deliberate_ev": {"high":
    2.5, "low": 1.0}, "deliberate_exposure": 0.04, "exposure_ev": {"high": 0.3, "low": -0.3},
    "full_well": {"high": 40000.0, "low": 10000.0}, "heavy_full_well": {"high": 5000.0, "low":
    500.0}, "heavy_noise": 0.05, "heavy_read_noise": {"high": 0.01, "low": 0.002}, "jpeg": 0.1,
    "key": {"high": 0.22, "low": 0.12}, "left_right_asymmetry": 0.3, "metering": "auto",
    "metering_clip": 0.005, "night_key": {"high": 0.08, "low": 0.04}, "noise": 1.0,
    "read_noise": {"high": 0.0016, "low": 0.0004}, "vignetting": {"high": 0.3, "low": 0.0},
    "white_balance_jitter": 0.05}, "spp": 16, "street": {"balconies": 0.35, "bay_width":
    {"high": 4.0, "low": 2.2}, "bushes": {"high": 6.0, "low": 0.0}, "car_height": {"high": 1.9,
    "low": 1.35}, "car_length": {"high": 5.0, "low": 3.6}, "car_width": {"high": 1.95, "low":
    1.65}, "cars": {"high": 4.0, "low": 1.0}, "facade": {"brick": 1.0, "concrete": 1.0, "glass":
    0.3, "plaster": 1.0}, "fence": 0.3, "lane_width": {"high": 3.6, "low": 3.0}, "lanes":
    {"high": 2.0, "low": 1.0}, "parked": {"high": 8.0, "low": 2.0}, "parking": {"angled": 0.25,
    "none": 0.3, "parallel": 0.45}, "parking_angle_deg": {"high": 90.0, "low": 30.0}, "poles":
    {"high": 5.0, "low": 2.0}, "setbacks": 0.3, "shopfronts": 0.4, "sidewalk": {"high": 4.0,
    "low": 2.0}, "signs": {"high": 4.0, "low": 1.0}, "storey_height": {"high": 3.8, "low": 2.8},
    "storeys": {"high": 7.0, "low": 2.0}, "tree_levels": {"high": 4.0, "low": 3.0}, "trees":
    {"high": 3.0, "low": 0.0}, "wires": 0.7}, "textures": {"pool": "builtin:scikit-image",
    "probability": 0.9, "scale": {"high": 1.0, "low": 0.2}}, "weather": {"droplets": 0.05,
    "fog": 0.05, "fog_density": {"high": 0.05, "low": 0.01}, "night": 0.05, "rain": 0.05,
    "snow": 0.05}}, "format_version": 1, "generator": "mocha-synth", "kind": "corpus", "seed":
    0, "spp_override": 1, "texture_pool": {"images": 14, "listing_sha256":
    "cd8ef22ab6c446144082fff50b423f7de5555094dfb184d51048ca52389e0fd9"}}
""")


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_a_config_is_its_familys_class_and_holds_only_its_block(family):
    cfg = validate_family_config({"family": family})
    assert type(cfg) is {f.name: f.config for f in REGISTERED}[family]
    blocks = set(FAMILIES) & set(cfg.model_dump(mode="json"))
    assert blocks == {family}


def test_the_registry_is_the_registrations():
    assert FAMILIES == {f.name: f.sample for f in REGISTERED}
    assert list(FAMILIES) == ["flying", "street", "indoor"]


#: (config file text, the start of its error after the file's name)
BAD = [
    ("family: flying\nstreet: {}\n", "street: unknown key"),
    ("family: flying\nflying: {size: [0, 1]}\n", "flying.size: low 0.0 must be > 0"),
    ("family: flying\nflying: {wings: 2}\n", "flying.wings: unknown key"),
    ("family: indoor\nrig: {fx: [0, 1]}\n", "rig.fx: low 0.0 must be > 0"),
    ("family: plane\n", "family: must be one of 'flying', 'street', 'indoor' (got 'plane')"),
    ("spp: 4\n", "family: required key missing"),
]


def test_an_error_is_one_line_naming_the_key(tmp_path):
    for k, (text, message) in enumerate(BAD):
        path = tmp_path / f"{k}.yaml"
        path.write_text(text)
        with pytest.raises(SpecError) as info:
            load_family_config(path)
        got = str(info.value)
        assert got.startswith(f"{path}: {message}") and "\n" not in got, got


def test_the_flying_object_size_check_is_flying_s_own():
    """A rig 8 pixels wide makes flying's smallest object 0.6 mm (below 2 mm); the
    indoor family has no such check, the same rig and disparity suit it."""
    rig = {"width": 8, "height": 8}
    with pytest.raises(ValueError, match="flying objects can be"):
        validate_family_config({"family": "flying", "rig": rig})
    validate_family_config({"family": "indoor", "rig": rig})


def test_a_dataset_written_with_every_familys_block_resumes(tmp_path):
    cfg = load_family_config(FLYING).at_size(32, 24)
    old = {**OLD_DATASET, "texture_pool": pool_fingerprint(cfg.textures.folder)}
    assert {"flying", "street", "indoor"} <= set(old["config"])
    assert stored_config(old["config"]) == cfg.model_dump(mode="json")
    assert stored_config({"suite": "basic"}) == {"suite": "basic"}
    (tmp_path / "dataset.json").write_text(json.dumps(old))
    generate(FLYING, tmp_path, n=0, seed=0, spp=1, size=(32, 24))
    # kept as stored (shard sets made from it hash it)
    assert json.loads((tmp_path / "dataset.json").read_text())["config"] == old["config"]
    # an old block that is not at its defaults was a different config
    changed = json.loads(json.dumps(old))
    changed["config"]["street"]["cars"]["high"] = 9.0
    (tmp_path / "dataset.json").write_text(json.dumps(changed))
    with pytest.raises(SpecError, match="another config"):
        generate(FLYING, tmp_path, n=0, seed=0, spp=1, size=(32, 24))
    # a new dataset records the flying block only
    generate(FLYING, tmp_path / "new", n=0, seed=0, spp=1, size=(32, 24))
    config = json.loads((tmp_path / "new" / "dataset.json").read_text())["config"]
    assert config == cfg.model_dump(mode="json") and "street" not in config


@pytest.mark.parametrize("family", [f.name for f in REGISTERED])
def test_every_shipped_config_survives_pickling(family):
    """Pool and Ray workers receive each job's config by pickle, so every class a config
    holds (the weight tables built by ``weights_model`` too) must be found by its module
    and name."""
    cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
    back = pickle.loads(pickle.dumps(cfg))
    assert type(back) is type(cfg) and back == cfg

