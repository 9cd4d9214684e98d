"""Families drawing HDR environment maps (``environments`` in a family config): the draw
(map, rotation, intensity) within the config, nothing drawn without the section, config
validation as one error line, and a rendered street sample that keeps its map and the
light-free truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_bad_input import assert_one_error
from test_cli import cli

from render.api import render_sample
from render.io import read_pfm, read_png
from scenes.environments import builtin_environments
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene, validate_family_config
from scenes.families.common import environment_light
from scenes.photos import file_sha256
from scenes.spec import ConstantLight

ENV = {"probability": 1.0, "maps": ["city", "forest"], "intensity": [0.8, 1.25]}


def test_without_the_section_nothing_is_drawn():
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    assert environment_light(validate_family_config({"family": "street"}), rng) is None
    assert rng.bit_generator.state == before  # configs without it sample as before
    assert "environments" not in validate_family_config({"family": "street"}).model_dump()


@pytest.mark.parametrize("family", ["street", "indoor", "flying"])
def test_families_draw_environments_within_the_config(family):
    cfg = validate_family_config({"family": family, "environments": ENV})
    drawn = []
    for index in range(6):
        spec, params = sample_scene(cfg, 3, index)
        envs = [lt for lt in spec.lights if lt.type == "envmap"]
        if params.get("night"):
            assert envs == [] and "environment" not in params
            continue
        assert len(envs) == 1, spec.lights  # the one environment emitter of the scene
        env = envs[0]
        assert env.builtin in ENV["maps"] and params["environment"] == env.builtin
        assert 0.8 <= env.intensity <= 1.25 and 0.0 <= env.rotation < 360.0
        assert not any(lt.type in ("constant", "sunsky") for lt in spec.lights)
        drawn.append((env.builtin, env.rotation))
    assert len(set(drawn)) == len(drawn) >= 4  # every sample its own draw
    again, _ = sample_scene(cfg, 3, 0)
    assert again == sample_scene(cfg, 3, 0)[0]  # a pure function of (config, seed, index)


def test_probability_zero_keeps_the_family_sky():
    cfg = validate_family_config({"family": "street", "environments": {**ENV, "probability": 0.0}})
    for index in range(3):
        spec, params = sample_scene(cfg, 3, index)
        assert not any(lt.type == "envmap" for lt in spec.lights)
        assert "environment" not in params


@pytest.mark.parametrize("section, needles", [
    ("{maps: [city, moon]}", ("environments.maps", "'moon'", "forest")),
    ("{maps: []}", ("environments.maps",)),
    ("{probability: 1.5}", ("environments.probability",)),
    ("{intensity: [0, 2]}", ("environments.intensity",)),
    ("{intensity: [1, 1e9]}", ("environments.intensity", "EnvmapLight.intensity")),
    ("{share: 0.5}", ("environments.share", "unknown key")),
])
def test_bad_environments_section_is_one_error_line(tmp_path, section, needles):
    path = tmp_path / "cfg.yaml"
    path.write_text(f"family: street\nenvironments: {section}\n")
    with pytest.raises(SpecError) as err:
        load_family_config(path)
    assert all(n in str(err.value) for n in needles), str(err.value)
    if section.startswith("{maps: [city"):  # and through the CLI: one line, nothing written
        res = cli("generate", str(path), "--out", str(tmp_path / "out"), "-n", "1")
        assert_one_error(res, "environments.maps", "moon")
        assert not (tmp_path / "out").exists()


def test_a_street_sample_renders_with_its_map_and_the_light_free_truth(tmp_path):
    """The street is closed by buildings (no sky pixel): the map lights it and shows in
    its glass. The sample folder keeps the map; the truth is that of any other light."""
    from render.pipeline import ground_truth

    cfg = validate_family_config({"family": "street", "environments": ENV,
                                  "weather": {"night": 0.0, "fog": 0.0}}).at_size(64, 48)
    spec, params = sample_scene(cfg, 7, 0)
    assert params["environment"] in ENV["maps"]
    render_sample(spec.with_spp(2), tmp_path / "s")
    light = json.loads((tmp_path / "s" / "scene.json").read_text())["lights"][0]
    assert light["type"] == "envmap" and light["path"].startswith("textures/")
    assert file_sha256(tmp_path / "s" / light["path"]) == light["sha256"] == file_sha256(
        builtin_environments()[params["environment"]])
    other = spec.model_copy(update={"lights": [ConstantLight(type="constant", radiance=1.0)]})
    truth = ground_truth(other).truth(0)
    np.testing.assert_array_equal(read_pfm(tmp_path / "s" / "disp0.pfm"), truth.disparity)
    np.testing.assert_array_equal(read_png(tmp_path / "s" / "masks0.png"), truth.masks)
