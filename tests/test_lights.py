"""Every light type renders, and each lights what it should (spot aim, sky zenith)."""

from __future__ import annotations

from typing import get_args

import numpy as np
import pytest
from conftest import affine, rig_dict, scene_dict

from render.mitsuba.renderer import MitsubaRenderer
from scenes.placement import facing_camera
from scenes.spec import LIGHT_MODELS, Light, SceneSpec

FLOOR = {"name": "floor", "shape": {"type": "rectangle"},  # 1 m below the camera, facing up
         "to_world": affine((6, 6, 1), (0, 1.0, 5.0), facing_camera([0, -1, 0])),
         "material": {"roughness": 1.0, "specular": 0.0}}
WALL = {"name": "wall", "shape": {"type": "rectangle"},
        "to_world": affine((6, 6, 1), (0, 0, 8.0)), "material": {"roughness": 1.0}}


def render(lights, objects=(FLOOR, WALL)) -> np.ndarray:
    spec = SceneSpec.from_dict(scene_dict(rig_dict(width=48, height=36), list(objects), lights,
                                          spp=32))
    return MitsubaRenderer(spec).render_view(0)


@pytest.mark.parametrize("light", [
    {"type": "constant", "radiance": 1.0},
    {"type": "sunsky", "sun_direction": [0.2, -1.0, 0.3]},
    {"type": "point", "position": [0, -1, 4], "intensity": 20.0},
    {"type": "spot", "position": [0, -1, 2], "target": [0, 1, 5], "intensity": 20.0},
    {"type": "area", "to_world": affine((1, 1, 1), (0, -1.5, 5), facing_camera([0, 1, 0])),
     "radiance": 10.0},
], ids=lambda x: x["type"])
def test_each_light_type_illuminates_the_floor(light):
    img = render([light])
    floor_rows = img[-8:].mean()
    assert np.isfinite(img).all() and floor_rows > 0.01


def test_spot_lights_its_target_not_elsewhere():
    img = render([{"type": "spot", "position": [0, -0.5, 5], "target": [2.0, 1, 5],
                   "intensity": 50.0, "cutoff_angle": 15.0, "beam_width": 10.0}], [FLOOR])
    floor = img[-10:, :, 1]
    left, right = floor[:, :16].mean(), floor[:, -16:].mean()
    assert right > 5 * left  # the target lies to the right (x = +2 m)


def test_sky_zenith_is_world_up():
    """The sun above the scene (world up = -y) lights a floor facing up, not a ceiling."""
    sun = [{"type": "sunsky", "sun_direction": [0.0, -1.0, 0.2]}]
    ceiling = dict(FLOOR, name="ceiling",
                   to_world=affine((6, 6, 1), (0, -1.0, 5.0), facing_camera([0, 1, 0])))
    floor_img = render(sun, [FLOOR])[-8:].mean()
    ceiling_img = render(sun, [ceiling])[:8].mean()
    assert floor_img > 3 * ceiling_img


def test_every_light_model_has_a_mitsuba_emitter_and_every_backend_a_renderer():
    """The dispatch tables cover their unions: an emitter for each light model of the
    scene format, a renderer for each backend name the CLI offers."""
    from render.backends import _RENDERERS
    from render.cycles.scene import _LIGHT_OBJECTS, _WORLD_LIGHTS
    from render.mitsuba.scene import _emitter
    from render.names import BACKENDS

    models = set(get_args(get_args(Light)[0]))
    assert models == set(LIGHT_MODELS) and all(m in _emitter.registry for m in models)
    assert set(_LIGHT_OBJECTS) | set(_WORLD_LIGHTS) == models
    assert not set(_LIGHT_OBJECTS) & set(_WORLD_LIGHTS)
    assert tuple(_RENDERERS) == BACKENDS
