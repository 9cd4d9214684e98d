"""The family configs' sensor switch (``sensor: {model: off}``): an ideal camera whose
sampled sensor block keeps only the exposure, the rest of the scene unchanged, images
with no noise; the default (``on``) leaves configs and their dumps as they were."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import REPO
from PIL import Image

from render.imaging.exposure import pair_exposure
from render.io import read_exr
from render.options import RenderOptions
from render.pipeline import render_sample
from scenes.colour import linear_to_srgb
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene, validate_family_config
from scenes.families.common import EXPOSURE_KEYS
from scenes.families.config import FamilyConfigBase
from scenes.spec import SensorSpec

CONFIGS = REPO / "configs" / "families"
#: A tiny flying config whose sensor draws everything it can (heavy noise, JPEG,
#: vignetting, a right camera of its own), so that "on" is far from ideal.
TINY = """\
family: flying
rig: {width: 48, height: 32}
spp: 4
disparity: [2, 12]
flying: {objects: [3, 5]}
weather: {fog: 0.0, rain: 0.0, snow: 0.0, night: 0.0, droplets: 0.0}
sensor: {model: %s, heavy_noise: 1.0, jpeg: 1.0, vignetting: [0.2, 0.3],
         left_right_asymmetry: 1.0}
"""


def switched(cfg: FamilyConfigBase, model: str) -> FamilyConfigBase:
    data = cfg.model_dump(mode="json")
    data["sensor"]["model"] = model
    return validate_family_config(data)


def test_the_switch_is_validated_and_left_out_of_the_dump_when_on(tmp_path):
    for text, want in (("off", "off"), ('"off"', "off"), ("on", "on"), ("true", "on")):
        path = tmp_path / "c.yaml"
        path.write_text(TINY % text)
        assert load_family_config(path).sensor.model == want
    path.write_text(TINY % "maybe")
    with pytest.raises(SpecError, match=r"c\.yaml: sensor\.model: .*'on' or 'off'"):
        load_family_config(path)
    default = load_family_config(CONFIGS / "flying.yaml")
    assert default.sensor.model == "on" and "model" not in default.model_dump()["sensor"]
    off = switched(default, "off")
    assert off.model_dump(mode="json")["sensor"]["model"] == "off"
    # the dump round-trips, and at_size keeps the switch
    assert validate_family_config(yaml.safe_load(yaml.safe_dump(
        off.model_dump(mode="json")))) == off
    assert off.at_size(64, 48).sensor.model == "off"


@pytest.mark.parametrize("family, night", [("flying", False), ("flying", True),
                                           ("street", False), ("indoor", False)])
def test_off_samples_an_ideal_sensor_and_the_same_scene(family, night):
    on = load_family_config(CONFIGS / f"{family}.yaml").at_size(64, 48)
    if night:
        data = on.model_dump(mode="json")
        data["weather"]["night"] = 1.0
        on = validate_family_config(data)
    off = switched(on, "off")
    for index in range(2):
        a, pa = sample_scene(on, seed=5, index=index)
        b, pb = sample_scene(off, seed=5, index=index)
        left = b.sensor.left
        assert b.sensor.right is None  # both views the same camera
        ideal = SensorSpec(**{k: getattr(left, k) for k in EXPOSURE_KEYS})
        assert left == ideal
        assert (left.full_well, left.read_noise, left.vignetting, left.gain,
                left.white_balance, left.jpeg_quality) == (0.0, 0.0, 0.0, 1.0, [1.0] * 3, None)
        # the exposure is the one drawn with the sensor model on
        assert {k: getattr(left, k) for k in EXPOSURE_KEYS} == {
            k: getattr(a.sensor.left, k) for k in EXPOSURE_KEYS}
        assert a.sensor.left.full_well > 0  # "on" draws noise (noise: 1.0 by default)
        # everything but the sensor block is unchanged (geometry, lights, render seed)
        assert a.updated(sensor=b.sensor).to_json() == b.to_json()
        assert "heavy_noise" not in pb
        assert {k: v for k, v in pa.items() if k != "heavy_noise"} == pb


def test_a_rendered_pair_with_the_sensor_off_has_no_noise(tmp_path):
    """With the switch off both images are exactly the noiseless development of the
    rendered radiance (the pair's metered exposure, sRGB, 8 bits); with it on (heavy
    noise, JPEG, vignetting) the same scene's images are not."""
    errors = {}
    for model in ("off", "on"):
        path = tmp_path / f"{model}.yaml"
        path.write_text(TINY % model)
        spec, _ = sample_scene(load_family_config(path), seed=3, index=0)
        out = tmp_path / model
        render_sample(spec, out, RenderOptions(linear_exr=True))
        linear = []
        for v in (0, 1):
            ch = read_exr(out / f"im{v}.exr")
            linear.append(np.stack([ch[c] for c in "RGB"], -1).astype(np.float64))
        scale = pair_exposure(linear[0], spec.sensor)
        errors[model] = []
        for v in (0, 1):
            ideal = np.round(linear_to_srgb(linear[v] * scale[v]) * 255.0).astype(np.int16)
            image = np.asarray(Image.open(out / f"im{v}.png").convert("RGB"), np.int16)
            errors[model].append(np.abs(image - ideal).mean())
        if model == "off":
            assert scale[0] == scale[1]
    assert errors["off"] == [0.0, 0.0]
    assert min(errors["on"]) > 1.0, errors


def test_off_is_the_word_off_in_config_files_and_set(tmp_path):
    # YAML 1.1 reads off / on / yes / no as booleans; configs read YAML 1.2 (true, false)
    path = tmp_path / "flying.yaml"
    path.write_text(TINY % "off" + "denoise: off\n")
    cfg = load_family_config(path)
    assert (cfg.sensor.model, cfg.denoise) == ("off", "off")
    path.write_text(TINY % "false" + "denoise: yes\n")
    with pytest.raises(SpecError, match=r"flying\.yaml: denoise"):
        load_family_config(path)  # 'yes' is a word, not a denoiser
    path.write_text(TINY % "false")
    assert load_family_config(path).sensor.model == "off"  # a YAML boolean still works
