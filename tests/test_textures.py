"""Rich procedural textures (dead leaves, coloured noise, Voronoi, warped stripes and
grids): seeded and deterministic, natural-image-like spectrum for dead leaves, and no
effect on the exact ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from render.api import render_sample
from scenes.spec import MaterialSpec, SceneSpec
from scenes.textures import texture_image

RICH = {"dead_leaves": {"max_radius": 0.15},
        "color_noise": {"scale": 0.1},
        "voronoi": {"scale": 0.05, "edge": 0.004},
        "warped": {"scale": 0.05, "pattern": "grid", "warp": 0.05}}


def image(kind: str, seed: int, res: int = 128) -> np.ndarray:
    tex = {"type": kind, "seed": seed, "resolution": res, **RICH[kind]}
    return texture_image(MaterialSpec(base_color=[0.6, 0.5, 0.4], texture=tex))


@pytest.mark.parametrize("kind", sorted(RICH))
def test_each_kind_is_deterministic_and_differs_across_seeds(kind):
    a, b, c = image(kind, 1), image(kind, 1), image(kind, 2)
    assert a.shape == (128, 128, 3) and a.dtype == np.float32
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.std() > 0.02 and np.all((a >= 0) & (a <= 1))


def test_dead_leaves_spectrum_slope_is_natural():
    img = image("dead_leaves", 7, res=256).mean(-1)
    g = img - img.mean()
    power = np.abs(np.fft.fftshift(np.fft.fft2(g))) ** 2
    n = g.shape[0]
    y, x = np.indices(power.shape) - n // 2
    r = np.hypot(x, y).astype(int)
    profile = np.bincount(r.ravel(), power.ravel()) / np.bincount(r.ravel())
    f = np.arange(len(profile))
    sel = (f >= 4) & (f <= n // 4)
    slope = np.polyfit(np.log(f[sel]), np.log(profile[sel]), 1)[0]
    assert -3.0 <= slope <= -1.5, slope


def test_rich_textures_leave_ground_truth_unchanged(tmp_path):
    def scene(textured: bool) -> SceneSpec:
        objects = []
        for k, kind in enumerate(sorted(RICH)):
            tex = {"type": kind, "seed": k, "resolution": 64, **RICH[kind]}
            objects.append({"name": f"box{k}", "shape": {"type": "cube"},
                            "to_world": [[0.3, 0, 0, -0.9 + 0.6 * k], [0, 0.3, 0, 0],
                                         [0, 0, 0.3, 4.0 + k], [0, 0, 0, 1]],
                            "material": {"base_color": [0.6, 0.5, 0.4],
                                         "texture": tex if textured else None}})
        objects.append({"name": "wall", "shape": {"type": "rectangle"},
                        "to_world": [[6, 0, 0, 0], [0, 6, 0, 0], [0, 0, 1, 9], [0, 0, 0, 1]],
                        "material": {"texture": {"type": "dead_leaves", "seed": 9,
                                                 "resolution": 64} if textured else None}})
        return SceneSpec.from_dict({
            "rig": {"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 32, "cy": 24,
                    "baseline": 0.1},
            "objects": objects, "lights": [{"type": "constant", "radiance": 1.0}],
            "render": {"spp": 2}})

    render_sample(scene(True), tmp_path / "t")
    render_sample(scene(False), tmp_path / "f")
    for name in ("disp0.pfm", "disp1.pfm"):
        assert (tmp_path / "t" / name).read_bytes() == (tmp_path / "f" / name).read_bytes()


@pytest.mark.parametrize("kind", ["noise", "checker", "stripes", "wood", "marble", "tiles"])
def test_existing_kinds_still_render(kind):
    from scenes.material_library import random_texture
    tex = {**random_texture(np.random.default_rng(0), kind), "resolution": 32}
    assert texture_image(MaterialSpec(texture=tex)).shape == (32, 32, 3)
