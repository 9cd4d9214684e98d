"""Bump maps (``MaterialSpec.bump``): a flat surface whose height rises along u shades as a
plane tilted by the height's slope, in both backends; shading only, never the geometry.

The relief is a linear ramp of luminance L(u) = 0.3 + 0.4 u (a photograph, written
here): the height is ``bump * L``, so on a rectangle spanning 2 s metres along u its slope
is ``bump * 0.4 / (2 s)`` and its normal turns by ``atan(slope)`` away from +u. Seen
from either face that is the plane z = z0 - slope x here (u runs along +x on the front
face, along -x on the back one, whose relief rises away from the camera). A rectangle
really tilted by that angle, with the same texture and no bump, is the same
surface to the BSDF (same shading normal, light and view directions), so it must render
the same; the flat rectangle without bump must not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import affine, rig_dict, rotation_xyz, scene_dict
from PIL import Image

from render.mitsuba.renderer import MitsubaRenderer
from render.pipeline import ground_truth
from render.sample_assets import SampleAssets
from scenes.colour import linear_to_srgb
from scenes.errors import SpecError
from scenes.spec import SceneSpec

HALF = 0.25  # the rectangle's half size (m): it spans 2 * HALF along u
BUMP = 0.25  # metres of relief per unit of luminance
SLOPE = BUMP * 0.4 / (2 * HALF)
TILT = math.atan(SLOPE)
SPP = 64


def _ramp(folder) -> str:
    """A 16 x 16 photograph whose linear luminance rises from 0.3 to 0.7 along u (six
    8-bit levels a texel: finer steps would turn the 8-bit rounding into facets), used at
    its own resolution, so that bilinear lookups make the height piecewise linear."""
    linear = np.tile(np.linspace(0.3, 0.7, 16), (16, 1))
    grey = np.round(linear_to_srgb(linear) * 255).astype(np.uint8)
    Image.fromarray(np.stack([grey] * 3, -1)).save(folder / "ramp.png")
    return "ramp.png"


def _scene(folder, turn: float, bump: float | None, back: bool = False) -> SceneSpec:
    """The textured rectangle 2 m in front of the camera, facing it (``back``: its back
    face does), turned by ``turn`` radians about the image's y axis, lit by a distant
    point light 45 degrees to the -x side. A positive ``turn`` tilts the normal that
    faces the camera towards -x."""
    flip = rotation_xyz(0.0, math.pi, 0.0) if back else np.eye(3)
    # Mitsuba's rectangle faces +z; turning it by pi about x makes it face the camera
    rotation = rotation_xyz(0.0, turn, 0.0) @ flip @ rotation_xyz(math.pi, 0.0, 0.0)
    material = {"base_color": [1.0, 1.0, 1.0], "roughness": 0.8,
                "texture": {"type": "image", "path": _ramp(folder), "resolution": 16}}
    if bump is not None:
        material["bump"] = bump
    obj = {"name": "relief", "shape": {"type": "rectangle"},
           "to_world": affine((HALF, HALF, 1.0), (0.0, 0.0, 2.0), rotation),
           "material": material}
    light = {"type": "point", "position": [-20.0, 0.0, 2.0 - 20.0], "intensity": 2000.0}
    data = scene_dict(rig_dict(width=64, height=48, f=150.0), [obj], lights=[light], spp=SPP)
    return SceneSpec.from_dict(data, base_dir=folder)


def _patch_mean(image: np.ndarray) -> float:
    """Mean radiance of the central 16 x 12 pixels (the rectangle spans about 37)."""
    return float(image[18:30, 24:40].mean())


@pytest.mark.parametrize("back", [False, True], ids=["front face", "back face"])
def test_bump_shades_as_the_plane_its_slope_describes(tmp_path, back):
    def render(turn, bump):
        spec = _scene(tmp_path, turn, bump, back)
        return _patch_mean(MitsubaRenderer(spec, SampleAssets(spec, tmp_path)).render_view(0, SPP))

    bumped = render(0.0, BUMP)
    tilted = render(TILT, None)
    flat = render(0.0, None)
    assert abs(bumped / tilted - 1.0) < 0.02, (bumped, tilted)
    # the relief turns the normal towards the light (from -x): brighter than flat
    assert bumped / flat > 1.08, (bumped, flat)


def test_bump_leaves_the_ground_truth_bit_identical(tmp_path):
    with_bump = ground_truth(_scene(tmp_path, 0.3, BUMP))
    without = ground_truth(_scene(tmp_path, 0.3, None))
    for view in (0, 1):
        a, b = with_bump.truth(view), without.truth(view)
        for name in ("depth", "disparity", "masks", "instance"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (view, name)


@pytest.mark.parametrize("material, message", [
    ({"bump": 0.01}, "bump needs a texture"),
    ({"bump": 0.01, "thin": True, "transmission": 1.0,
      "texture": {"type": "checker", "scale": 0.1}}, "bump on a thin pane"),
    ({"bump": -0.01, "texture": {"type": "checker", "scale": 0.1}}, "greater than 0"),
    ({"bump": 2.0, "texture": {"type": "checker", "scale": 0.1}}, "less than or equal to 1"),
])
def test_bad_bump_is_one_error_line(material, message):
    data = scene_dict(rig_dict(), [{"name": "a", "shape": {"type": "rectangle"},
                                    "material": material}])
    with pytest.raises(SpecError, match=rf"objects\[0\]\.material.*{message}") as err:
        SceneSpec.from_dict(data)
    assert "\n" not in str(err.value)


def test_an_opaque_thin_surface_takes_a_bump():
    material = {"bump": 0.01, "thin": True, "texture": {"type": "checker", "scale": 0.1}}
    data = scene_dict(rig_dict(), [{"name": "a", "shape": {"type": "rectangle"},
                                    "material": material}])
    assert SceneSpec.from_dict(data).objects[0].material.bump == 0.01


def test_scene_without_bump_dumps_as_before():
    data = scene_dict(rig_dict(), [{"name": "a", "shape": {"type": "rectangle"},
                                    "material": {"texture": {"type": "checker",
                                                             "scale": 0.1}}}])
    material = SceneSpec.from_dict(data).to_dict()["objects"][0]["material"]
    assert "bump" not in material
    data["objects"][0]["material"]["bump"] = 0.02
    assert SceneSpec.from_dict(data).to_dict()["objects"][0]["material"]["bump"] == 0.02


@pytest.mark.bpy
@pytest.mark.parametrize("back", [False, True], ids=["front face", "back face"])
def test_cycles_bump_matches_mitsuba(tmp_path, back):
    from render.cycles.renderer import CyclesRenderer

    def both(turn, bump):
        spec = _scene(tmp_path, turn, bump, back)
        return [_patch_mean(r(spec, SampleAssets(spec, tmp_path)).render_view(0, SPP))
                for r in (CyclesRenderer, MitsubaRenderer)]

    (cycles_bumped, mitsuba_bumped), (cycles_flat, mitsuba_flat) = both(0.0, BUMP), both(0.0, None)
    assert abs(cycles_bumped / mitsuba_bumped - 1.0) < 0.08, (cycles_bumped, mitsuba_bumped)
    # the relief brightens both by the same factor (about 1.19 here)
    gain_cycles, gain_mitsuba = cycles_bumped / cycles_flat, mitsuba_bumped / mitsuba_flat
    assert gain_mitsuba > 1.08 and abs(gain_cycles / gain_mitsuba - 1.0) < 0.03, (
        gain_cycles, gain_mitsuba)
