"""Surface detail: fine grain on textures (``Grain``) and, in the families, grain and bump
maps (a config's ``grain`` and ``bump``), each drawn on its own random stream onto
textured surfaces that are not thin panes or particles (grain on procedural textures
only, bumps at a relief measured in texels of each surface's texture); nothing else of a
sample changes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.families.config import BumpDraw, GrainDraw
from scenes.families.surface_detail import (
    takes_bump,
    takes_grain,
    texel_size,
    uv_lengths,
)
from scenes.spec import MAX_BUMP, MaterialSpec, ObjectSpec
from scenes.texture_spec import Grain, grain_octaves
from scenes.textures import texture_image

CONFIGS = REPO / "configs" / "families"


def _config(family: str, bump: BumpDraw | None, grain: GrainDraw | None = None):
    cfg = load_family_config(CONFIGS / f"{family}.yaml").at_size(64, 48)
    return cfg.model_copy(update={"bump": bump, "grain": grain})


def _without_detail(obj: ObjectSpec) -> ObjectSpec:
    m = obj.material
    texture = None if m.texture is None else m.texture.updated(grain=None)
    return obj.updated(material=m.updated(bump=None, texture=texture))


@pytest.mark.parametrize("family", ["flying", "indoor", "street"])
def test_detail_changes_only_the_grain_and_relief_of_textured_surfaces(family):
    bumps, grain = BumpDraw(probability=0.8, strength=[2.0, 8.0]), GrainDraw(probability=0.8)
    detailed_cfg, plain_cfg = _config(family, bumps, grain), _config(family, None)
    bumped_only_cfg = _config(family, bumps)
    bumped_surfaces = grained = 0
    for index in range(2):
        spec, params = sample_scene(detailed_cfg, seed=11, index=index)
        plain, _ = sample_scene(plain_cfg, seed=11, index=index)
        bumped_only, _ = sample_scene(bumped_only_cfg, seed=11, index=index)
        assert params["bump"] == sum(o.material.bump is not None for o in spec.objects)
        assert params["grain"] == sum(o.material.texture is not None
                                      and o.material.texture.grain is not None
                                      for o in spec.objects)
        bumped_surfaces += params["bump"]
        grained += params["grain"]
        # the grain's draws leave the bumps' as they are (a stream each)
        assert [o.material.bump for o in spec.objects] == [
            o.material.bump for o in bumped_only.objects]
        # without its detail every object is the plain sample's, and so is the rest
        flattened = [_without_detail(o) for o in spec.objects]
        assert flattened == list(plain.objects)
        assert spec.updated(objects=flattened) == plain
        for obj in spec.objects:
            if obj.material.texture is not None and obj.material.texture.grain is not None:
                assert takes_grain(obj) and obj.material.texture.type != "image"
                g = obj.material.texture.grain
                assert 0.1 <= g.amplitude <= 0.3 and 0.03 <= g.period <= 0.12
            if obj.material.bump is None:
                continue
            assert takes_bump(obj)
            strength = obj.material.bump / texel_size(obj)
            assert (2.0 - 1e-9 <= strength <= 8.0 + 1e-9
                    or obj.material.bump == MAX_BUMP), (obj.name, strength)
    assert bumped_surfaces > 0 and grained > 0


def test_particles_panes_and_thin_structures_get_no_detail():
    cfg = _config("street", BumpDraw(probability=1.0), GrainDraw(probability=1.0))
    cfg = cfg.model_copy(update={"weather": cfg.weather.model_copy(update={"rain": 1.0})})
    spec, _ = sample_scene(cfg, seed=5, index=0)
    particles = [o for o in spec.objects if "particle" in o.tags]
    panes = [o for o in spec.objects if o.material.thin and o.material.transmission > 0]
    wires = [o for o in spec.objects if "thin" in o.tags]
    assert particles and wires
    panes += wires
    assert all(o.material.bump is None for o in particles + panes)
    assert all(o.material.texture is None or o.material.texture.grain is None
               for o in particles + panes)
    assert all(o.material.bump is not None for o in spec.objects if takes_bump(o))
    assert all(o.material.texture.grain is not None for o in spec.objects if takes_grain(o))


@pytest.mark.parametrize("shape, axes, expected", [
    ({"type": "rectangle"}, (3.0, 0.5, 1.0), (6.0, 1.0)),
    ({"type": "cube"}, (1.0, 2.0, 3.0), (4.0, 4.0)),
    ({"type": "sphere"}, (0.5, 0.5, 0.5), (np.pi**2 / 4, np.pi / 2)),
    ({"type": "cylinder"}, (0.02, 0.02, 1.8), (2 * np.pi * 0.02, 1.8)),
    ({"type": "disk"}, (0.3, 0.3, 1.0), (0.3, 0.4 * np.pi)),
    ({"type": "mesh", "vertices": [[0, 0, 0], [2, 0, 0], [0, 0.5, 0]],
      "faces": [[0, 1, 2]]}, (1.5, 1.5, 1.5), (3.0, 3.0)),
])
def test_uv_lengths_are_the_world_spans_of_u_and_v(shape, axes, expected):
    """Per axis, from the axes that carry u and v (a rectangle's or disk's normal axis,
    scaled 1 by the families, does not count), and the texel size from them."""
    obj = ObjectSpec(name="o", shape=shape, to_world=np.diag([*axes, 1]).tolist(),
                     material={"texture": {"type": "checker", "scale": 0.1,
                                           "resolution": 256},
                               "texture_repeat": [2.0, 4.0]})
    assert uv_lengths(obj) == pytest.approx(expected)
    assert texel_size(obj) == pytest.approx((expected[0] / 2 + expected[1] / 4) / 512)


@pytest.mark.parametrize("config, key", [
    ("bump: {probability: 0.5, strength: [0.0, 2.0]}", "bump.strength"),
    ("bump: {probability: 0.5, strength: [2.0, 1.0]}", "bump.strength"),
    ("bump: {probability: 0.5, strength: [1.0, 200.0]}", "bump.strength"),
    ("grain: {probability: 0.5, amplitude: [0.1, 1.5]}", "grain.amplitude"),
    ("grain: {probability: 0.5, period: [0.0, 0.1]}", "grain.period"),
])
def test_bad_detail_config_is_one_error_line(tmp_path, config, key):
    path = tmp_path / "flying.yaml"
    path.write_text(f"family: flying\n{config}\n")
    with pytest.raises(SpecError) as err:
        load_family_config(path)
    assert key in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("period, resolution", [(0.0625, 512), (0.12, 512), (0.03, 256),
                                                (0.5, 64), (0.001, 512)])
def test_grain_octaves_reach_two_texels(period, resolution):
    octaves = grain_octaves(Grain(period=period), resolution)
    finest = period * resolution / 2 ** (octaves - 1)  # texels
    assert octaves >= 1 and (finest < 4.0 or octaves == 1) and (finest >= 2.0 or octaves == 1)


def _fine_detail(img: np.ndarray) -> float:
    """Median absolute difference of horizontally neighbouring texels (grey, wrapping):
    the texel-scale variation of smooth areas, which a pattern's edges do not sway."""
    lum = img.mean(axis=-1)
    return float(np.median(np.abs(lum - np.roll(lum, 1, 1))))


@pytest.mark.parametrize("texture", [
    {"type": "noise", "scale": 0.5, "octaves": 2, "seed": 3},
    {"type": "tiles", "scale": 0.25},
])
def test_grain_adds_texel_scale_detail_and_keeps_the_mean_and_the_tiling(texture):
    plain = texture_image(MaterialSpec(texture=texture))
    grain = {"amplitude": 0.3, "period": 0.0625, "seed": 9}
    grained = texture_image(MaterialSpec(texture={**texture, "grain": grain}))
    assert _fine_detail(grained) > 3.0 * _fine_detail(plain) + 1e-4
    assert abs(grained.mean() / plain.mean() - 1.0) < 0.05
    # tileable: the texels across the wrap differ like neighbours inside
    lum = grained.mean(axis=-1) - plain.mean(axis=-1)
    inside = np.abs(np.diff(lum, axis=1)).mean()
    assert np.abs(lum[:, 0] - lum[:, -1]).mean() < 2.0 * inside


def test_texture_without_grain_dumps_as_before():
    texture = {"type": "checker", "scale": 0.1}
    assert "grain" not in MaterialSpec(texture=texture).model_dump()["texture"]
    dumped = MaterialSpec(texture={**texture, "grain": {"seed": 2}}).model_dump()["texture"]
    assert dumped["grain"] == {"amplitude": 0.2, "period": 0.0625, "persistence": 0.7,
                               "seed": 2}
