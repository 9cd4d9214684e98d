"""Bump maps in the families (a config's ``bump``): drawn on their own random stream onto
textured surfaces that are not thin panes or particles, at a relief measured in texels
of each surface's texture, and nothing else of a sample changes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.families.bumps import MAX_RELIEF, takes_bump, texel_size, uv_length
from scenes.families.config import BumpDraw
from scenes.spec import ObjectSpec

CONFIGS = REPO / "configs" / "families"


def _config(family: str, bump: BumpDraw | None):
    cfg = load_family_config(CONFIGS / f"{family}.yaml").at_size(64, 48)
    return cfg.model_copy(update={"bump": bump})


@pytest.mark.parametrize("family", ["flying", "indoor", "street"])
def test_bumps_change_only_the_relief_of_textured_surfaces(family):
    draw = BumpDraw(probability=0.8, strength=[2.0, 8.0])
    bumped_cfg, plain_cfg = _config(family, draw), _config(family, None)
    bumped_surfaces = 0
    for index in range(2):
        spec, params = sample_scene(bumped_cfg, seed=11, index=index)
        plain, _ = sample_scene(plain_cfg, seed=11, index=index)
        assert params["bumps"] == sum(o.material.bump is not None for o in spec.objects)
        bumped_surfaces += params["bumps"]
        # without its bump every object is the plain sample's, and so is the rest
        flattened = [o.updated(material=o.material.updated(bump=None)) for o in spec.objects]
        assert flattened == list(plain.objects)
        assert spec.updated(objects=flattened) == plain
        for obj in spec.objects:
            if obj.material.bump is None:
                continue
            assert takes_bump(obj)
            strength = obj.material.bump / texel_size(obj)
            assert (2.0 - 1e-9 <= strength <= 8.0 + 1e-9
                    or obj.material.bump == MAX_RELIEF), (obj.name, strength)
    assert bumped_surfaces > 0


def test_particles_and_panes_get_no_bump():
    draw = BumpDraw(probability=1.0)
    cfg = _config("street", draw)
    cfg = cfg.model_copy(update={"weather": cfg.weather.model_copy(update={"rain": 1.0})})
    spec, _ = sample_scene(cfg, seed=5, index=0)
    particles = [o for o in spec.objects if "particle" in o.tags]
    panes = [o for o in spec.objects if o.material.thin]
    assert particles or panes
    assert all(o.material.bump is None for o in particles + panes)
    assert all(o.material.bump is not None for o in spec.objects if takes_bump(o))


@pytest.mark.parametrize("shape, scale, expected", [
    ({"type": "rectangle"}, 3.0, 6.0),
    ({"type": "sphere"}, 0.5, np.pi),
    ({"type": "mesh", "vertices": [[0, 0, 0], [2, 0, 0], [0, 0.5, 0]],
      "faces": [[0, 1, 2]]}, 1.5, 3.0),
])
def test_uv_length_is_the_world_span_of_one_uv_unit(shape, scale, expected):
    obj = ObjectSpec(name="o", shape=shape, to_world=np.diag([scale] * 3 + [1]).tolist(),
                     material={"texture": {"type": "checker", "scale": 0.1,
                                           "resolution": 256},
                               "texture_repeat": [2.0, 6.0]})
    assert uv_length(obj) == pytest.approx(expected)
    assert texel_size(obj) == pytest.approx(expected / (256 * 4.0))


@pytest.mark.parametrize("strength", [[0.0, 2.0], [2.0, 1.0], [1.0, 200.0]])
def test_bad_strength_is_one_error_line(tmp_path, strength):
    config = tmp_path / "flying.yaml"
    config.write_text(f"family: flying\nbump: {{probability: 0.5, strength: {strength}}}\n")
    with pytest.raises(SpecError) as err:
        load_family_config(config)
    assert "bump.strength" in str(err.value) and "\n" not in str(err.value)
