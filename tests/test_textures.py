"""Rich procedural textures (dead leaves, coloured noise, Voronoi, warped stripes and
grids, text, halftone print, mixtures, colour-space jitter): seeded and deterministic,
natural-image-like spectrum for dead leaves, no effect on the exact ground truth, and
families that draw the full set without two objects of a sample sharing a texture."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO

from render.pipeline import render_sample
from scenes.families import FAMILIES, load_family_config, sample_scene
from scenes.spec import MaterialSpec, SceneSpec
from scenes.strict import type_tags
from scenes.texture_spec import (
    PROCEDURAL_MODELS,
    PROCEDURAL_TYPES,
    TEXTURE_MODELS,
    TEXTURE_TYPES,
    MixTexture,
)
from scenes.textures import texture_image
from scenes.textures.paint import PAINTERS

RICH = {"dead_leaves": {"max_radius": 0.15},
        "color_noise": {"scale": 0.1},
        "voronoi": {"scale": 0.05, "edge": 0.004},
        "warped": {"scale": 0.05, "pattern": "grid", "warp": 0.05},
        "text": {"size": 0.06, "columns": 2},
        "halftone": {"scale": 0.04},
        "mix": {"a": {"type": "checker", "scale": 0.1},
                "b": {"type": "noise", "scale": 0.1, "seed": 4}, "scale": 0.3}}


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


def test_text_is_ink_in_lines_and_halftone_dots_follow_the_tone():
    text = texture_image(MaterialSpec(base_color=[0.9, 0.9, 0.9], texture={
        "type": "text", "size": 0.05, "line_spacing": 2.0, "seed": 3, "resolution": 200,
        "color2": [0.0, 0.0, 0.0]}))[..., 0]
    ink = text < 0.45
    assert 0.03 < ink.mean() < 0.5
    rows = ink.mean(axis=1)  # ink lies in lines with empty leading between them
    assert (rows == 0).mean() > 0.3 and rows.max() > 0.15
    tone = {"type": "halftone", "scale": 0.05, "seed": 5, "resolution": 256}
    dots = texture_image(MaterialSpec(base_color=[1, 1, 1], texture={
        **tone, "color2": [0, 0, 0]}))[..., 0]
    assert 0.1 < (dots < 0.5).mean() < 0.9
    assert not np.array_equal(dots, texture_image(MaterialSpec(base_color=[1, 1, 1], texture={
        **tone, "seed": 6, "color2": [0, 0, 0]}))[..., 0])


def test_mix_blends_its_two_textures_and_hsv_jitter_turns_the_hue():
    a = {"type": "checker", "scale": 0.1, "color2": [0.1, 0.1, 0.1]}
    b = {"type": "stripes", "scale": 0.05, "color2": [0.9, 0.9, 0.9]}

    def img(tex, base=(0.8, 0.2, 0.2)):
        return texture_image(MaterialSpec(base_color=list(base), texture={**tex,
                                                                          "resolution": 64}))
    mix = img({"type": "mix", "a": a, "b": b, "color2": [0.2, 0.2, 0.8], "softness": 0.0})
    only_a, only_b = img(a), img(b, (0.2, 0.2, 0.8))
    from_a = np.all(mix == only_a, axis=-1)
    from_b = np.all(mix == only_b, axis=-1)
    assert np.all(from_a | from_b) and 0.1 < from_a.mean() < 0.9
    identity = {"hue": 0.0, "saturation": 1.0, "value": 1.0}
    np.testing.assert_allclose(img({**a, "hsv": identity}), only_a, atol=1e-6)
    turned = img({**a, "hsv": {**identity, "hue": 120.0}})  # red -> green
    assert turned[..., 1].mean() > 2 * turned[..., 0].mean()
    varied = img({**a, "hsv": {**identity, "hue_variation": 90.0, "seed": 1}})
    assert not np.allclose(varied, only_a) and not np.allclose(varied, img(
        {**a, "hsv": {**identity, "hue_variation": 90.0, "seed": 2}}))


def test_families_draw_the_full_set_and_no_two_objects_share_a_texture():
    kinds = set()
    for family in sorted(FAMILIES):
        cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
        for index in range(4):
            spec, _ = sample_scene(cfg, seed=11, index=index)
            textured = [o for o in spec.objects if o.material.texture is not None]
            # The parts of one piece (``chair2_0``, ``chair2_1``: legs and seat; a wall's
            # segments around its openings) share its look, and a window's reveal
            # (``window0_k``) is part of its wall; any two pieces differ.
            owner: dict[str, str] = {}
            for o in sorted(textured, key=lambda o: o.name.startswith("window")):
                look = json.dumps([o.material.base_color,
                                   o.material.texture.model_dump(mode="json")])
                piece = o.name.rsplit("_", 1)[0]
                if owner.setdefault(look, piece) != piece:
                    assert piece.startswith("window") and owner[look].startswith("wall"), (
                        family, index, piece, owner[look])
            for m in (o.material for o in textured):
                kinds.add(m.texture.type)
                kinds |= {"hsv"} if m.texture.hsv is not None else set()
    assert kinds >= {*PROCEDURAL_TYPES, "mix", "hsv"}, sorted(kinds)


def _checker_plane(scale: float, resolution: int, repeat: float) -> SceneSpec:
    """A textured plane filling a 48x36 view (texture_repeat test)."""
    return SceneSpec.from_dict({
        "rig": {"width": 48, "height": 36, "fx": 40, "fy": 40, "cx": 24, "cy": 18,
                "baseline": 0.1},
        "objects": [{"name": "plane", "shape": {"type": "rectangle"},
                     "to_world": [[1.5, 0, 0, 0], [0, 1.5, 0, 0], [0, 0, 1, 2.0], [0, 0, 0, 1]],
                     "material": {"base_color": [0.8, 0.8, 0.8], "texture_repeat": repeat,
                                  "texture": {"type": "checker", "scale": scale,
                                              "resolution": resolution,
                                              "color2": [0.1, 0.2, 0.3]}}}],
        "lights": [{"type": "constant", "radiance": 1.0}], "render": {"spp": 4}})


def test_texture_repeat_tiles_the_bitmap_in_mitsuba():
    """A 2x2 checker repeated twice per UV unit (64 texels per copy) is the 4x4 checker at
    128 texels: the same texel per UV, so the same image; unrepeated it is coarser."""
    from render.mitsuba.renderer import MitsubaRenderer

    def render(scale, resolution, repeat):
        return MitsubaRenderer(_checker_plane(scale, resolution, repeat)).render_view(0)

    tiled, fine = render(0.5, 64, 2.0), render(0.25, 128, 1.0)
    assert np.abs(tiled - fine).max() < 1e-3
    assert np.abs(render(0.5, 64, 1.0) - fine).mean() > 0.05


def test_texture_repeat_scales_the_cycles_uvs_and_shares_one_bitmap():
    """Cycles' UVs are the mesh's box-projected ones times the repeat; Mitsuba keeps one
    bitmap for materials that differ only in their repeat and scales its lookup."""
    from render.cycles.scene import _object_geometry
    from render.mitsuba.scene import bsdf_dict
    from render.sample_assets import SampleAssets

    box = {"type": "mesh", "vertices": [[0, 0, 0], [4, 0, 0], [4, 1, 0], [0, 1, 0]],
           "faces": [[0, 1, 2], [0, 2, 3]]}

    def obj(repeat):
        return {"name": f"r{repeat}", "shape": box, "to_world": np.eye(4).tolist(),
                "material": {"texture_repeat": repeat,
                             "texture": {"type": "noise", "scale": 0.1, "resolution": 16}}}
    spec = SceneSpec.from_dict({"rig": {"width": 8, "height": 6, "fx": 8, "fy": 8, "cx": 4,
                                        "cy": 3, "baseline": 0.1},
                                "objects": [obj(1.0), obj(2.5)], "render": {"spp": 1}})
    assets = SampleAssets(spec)
    uv1 = _object_geometry(spec.objects[0], assets, "objects[0]")[2]
    uv25 = _object_geometry(spec.objects[1], assets, "objects[1]")[2]
    assert np.allclose(uv25, 2.5 * uv1) and uv1.max() == pytest.approx(1.0)
    bitmaps: dict = {}
    plain, tiled = (bsdf_dict(o.material, assets, bitmaps)["bsdf"]["base_color"]
                    for o in spec.objects)
    assert len(bitmaps) == 1 and plain["bitmap"] is tiled["bitmap"]
    assert "to_uv" not in plain
    assert np.allclose(np.array(tiled["to_uv"].matrix)[:3, :3], np.diag([2.5, 2.5, 1.0]))


@pytest.mark.parametrize("role", ["asphalt", "concrete", "kerb", "plaster", "brick"])
def test_tiled_role_textures_join_without_a_seam_and_repeat_by_size(role):
    """The ground and facade roles' textures are periodic over UV (a repeat joins its
    neighbour as smoothly as two inner texel columns or rows), and ``sized`` repeats them
    once per ``TILE_M`` metres of the part's largest extent."""
    import trimesh

    from scenes.families.roles import TILE_M, role_material, sized

    mat = role_material(role, np.random.default_rng(3))
    img = texture_image(mat).astype(np.float64)
    for axis in (0, 1):
        inner = np.abs(np.diff(img, axis=axis)).mean()
        seam = np.abs(np.take(img, 0, axis) - np.take(img, -1, axis)).mean()
        assert seam < 3 * inner + 1e-6, (role, axis, seam, inner)
    part = trimesh.creation.box(extents=(12.0, 3.0, 0.2))
    assert sized(mat, role, part).texture_repeat == pytest.approx(12.0 / TILE_M[role])
    assert sized(role_material("metal", np.random.default_rng(3)), "metal", part
                 ).texture_repeat == 1.0


def test_every_random_texture_draw_is_a_valid_material():
    """The random draws stay inside the texture models' bounds (a family sample never
    fails validation on its own texture), at both ends of the scale range."""
    from scenes.material_library import random_texture

    rng = np.random.default_rng(0)
    for _ in range(3000):
        MaterialSpec(texture=random_texture(rng))


def test_every_texture_model_has_one_painter_and_one_kind():
    """The table of painters covers the procedural models and the mixture (photographs
    are painted by scenes.photos), and every model's kind is listed once."""
    assert set(PAINTERS) == {*PROCEDURAL_MODELS, MixTexture}
    assert len(set(TEXTURE_TYPES)) == len(TEXTURE_TYPES) == len(TEXTURE_MODELS)
    # the families draw kinds by their place in this list: its order is part of every sample
    assert PROCEDURAL_TYPES == ("noise", "checker", "stripes", "wood", "marble", "tiles",
                                "dead_leaves", "color_noise", "voronoi", "warped", "text",
                                "halftone")
    assert PROCEDURAL_TYPES == tuple(type_tags(m)[0] for m in PROCEDURAL_MODELS)
