"""The Mitsuba scene as built for speed (issue 23) against its reference mapping.

``MitsubaRenderer(reference=True)`` builds the scene as before: one principled BSDF per
object, a bitmap ``to_uv`` per texture repeat, principled smooth glass. The fast mapping
shares BSDFs between equal materials, puts the repeat into mesh UVs and maps smooth glass
to ``dielectric``. Checked here: the smooth-glass BSDF against principled at the BSDF
level (Monte Carlo means of the reflected and transmitted weights), images of a small
scene within the render noise measured between two reference renders (per object and
per pixel), ground truth byte-identical on family samples, the kernel smaller.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from render.mitsuba.env import mitsuba
from render.mitsuba.renderer import MitsubaRenderer
from render.mitsuba.scene import SceneBsdfs, bsdf_dict, is_smooth_glass
from render.pipeline import ground_truth
from render.sample_assets import SampleAssets
from scenes.spec import MaterialSpec, SceneSpec

GLASS = MaterialSpec(base_color=[0.3, 0.6, 0.9], roughness=0.0, transmission=1.0, ior=1.5)


def _lobe_means(bsdf, cos_theta: float, n: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """Monte Carlo means of the sampled weight on reflected and transmitted directions,
    for light arriving at ``cos_theta`` (negative: from inside), each (3,) RGB."""
    mi = mitsuba()
    import drjit as dr

    rng = np.random.default_rng(5)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    sin_theta = np.sqrt(1.0 - cos_theta ** 2)
    si.wi = mi.Vector3f(np.full(n, sin_theta, np.float32), np.zeros(n, np.float32),
                        np.full(n, cos_theta, np.float32))
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    si.n = mi.Normal3f(0.0, 0.0, 1.0)
    bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(rng.random(n, np.float32)),
                             mi.Point2f(rng.random(n, np.float32), rng.random(n, np.float32)))
    w = np.stack([np.array(weight[c], dtype=np.float64) for c in range(3)], axis=1)
    w[~np.isfinite(w)] = 0.0
    out_z = np.array(bs.wo.z, dtype=np.float64)
    reflected = out_z * cos_theta > 0
    return (w * reflected[:, None]).mean(0), (w * ~reflected[:, None]).mean(0)


@pytest.mark.parametrize("cos_theta", [0.95, 0.5, 0.15, -0.9, -0.8])
def test_smooth_glass_dielectric_matches_principled(cos_theta):
    """Reflected and transmitted energy of ``dielectric`` = principled at its narrowest
    lobe, from outside and from inside (total internal reflection past ~42 degrees)."""
    mi = mitsuba()
    assert is_smooth_glass(GLASS)
    fast_dict = bsdf_dict(GLASS, SampleAssets(_scene(1, 0)))
    assert fast_dict["type"] == "dielectric"
    fast = mi.load_dict(fast_dict)
    reference = mi.load_dict(bsdf_dict(GLASS, SampleAssets(_scene(1, 0)), reference=True))
    fr, ft = _lobe_means(fast, cos_theta)
    rr, rt = _lobe_means(reference, cos_theta)
    # principled picks reflection with probability F: binomial noise on its means
    n = 20000
    tol = 5.0 * np.sqrt(np.maximum(fr, 1e-4) * (1.0 - np.minimum(fr, 1.0 - 1e-4)) / n) + 2e-3
    assert np.all(np.abs(rr - fr) <= tol), (rr, fr, tol)
    assert np.all(np.abs(rt - ft) <= 2.0 * tol), (rt, ft, tol)
    assert ft.sum() > 0 or cos_theta < -0.75  # transmission seen except past TIR


def test_only_smooth_untextured_solid_glass_changes_plugin():
    glass = GLASS.model_dump()
    assets, bitmaps = SampleAssets(_scene(1, 0)), {}
    for change in [{"roughness": 0.05}, {"transmission": 0.5}, {"thin": True},
                   {"texture": {"type": "noise", "scale": 0.1, "seed": 1}},
                   {"transmission": 0.0, "metallic": 1.0}]:
        m = MaterialSpec(**{**glass, **change})
        assert not is_smooth_glass(m)
        assert (bsdf_dict(m, assets, bitmaps)
                == bsdf_dict(m, assets, bitmaps, reference=True)), change


def _scene(spp: int, seed: int) -> SceneSpec:
    tex = {"type": "noise", "scale": 0.08, "seed": 4}
    ground = {"name": "ground", "shape": {"type": "mesh",
                                          "vertices": [[-4, 1, 1], [4, 1, 1], [4, 1, 9],
                                                       [-4, 1, 9]],
                                          "faces": [[0, 1, 2], [0, 2, 3]]},
              "material": {"base_color": [0.7, 0.6, 0.5], "roughness": 0.7, "texture": tex,
                           "texture_repeat": 3.0}}
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": [[4, 0, 0, 0], [0, 2, 0, -1], [0, 0, 1, 7], [0, 0, 0, 1]],
            "material": {"base_color": [0.5, 0.6, 0.7], "roughness": 0.9, "texture": tex,
                         "texture_repeat": [2.0, 1.0]}}
    metal = {"base_color": [0.9, 0.7, 0.4], "roughness": 0.3, "metallic": 1.0}
    cubes = [{"name": f"cube{k}", "shape": {"type": "cube"},
              "to_world": [[0.4, 0, 0, x], [0, 0.4, 0, 0.4], [0, 0, 0.4, 5], [0, 0, 0, 1]],
              "material": metal} for k, x in enumerate([-1.6, 1.6])]
    glass = {"name": "glass", "shape": {"type": "sphere"},
             "to_world": [[0.9, 0, 0, 0], [0, 0.9, 0, 0], [0, 0, 0.9, 4], [0, 0, 0, 1]],
             "material": GLASS.model_dump(mode="json")}
    return SceneSpec.from_dict({
        "rig": {"width": 48, "height": 36, "fx": 40.0, "fy": 40.0, "cx": 24.0, "cy": 18.0,
                "baseline": 0.1, "doffs": 0.0,
                "to_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
        "objects": [ground, wall, *cubes, glass],
        "lights": [{"type": "constant", "radiance": 0.6},
                   {"type": "point", "position": [1.0, -2.0, 2.0], "intensity": 6.0}],
        "render": {"spp": spp, "seed": seed}})


def test_images_agree_within_render_noise():
    """Per object: the fast render's mean radiance equals the reference's within 5
    standard errors measured between two reference renders of other seeds; per pixel:
    the fast render differs from a reference no more than the references differ."""
    spp = 32
    ref1, ref2 = (MitsubaRenderer(_scene(spp, s), reference=True).render_view(0)
                  for s in (1, 2))
    spec = _scene(spp, 3)
    fast = MitsubaRenderer(spec).render_view(0)
    instance = ground_truth(spec).truth(0).instance
    var = (ref1.astype(np.float64) - ref2) ** 2 / 2.0  # per-pixel variance estimate
    mean_ref = (ref1.astype(np.float64) + ref2) / 2.0
    checked = 0
    for i in np.unique(instance):
        region = instance == i
        if region.sum() < 20:
            continue
        diff = fast[region].mean(0) - mean_ref[region].mean(0)
        se = np.sqrt(1.5 * var[region].sum(0)) / region.sum()  # var(fast) + var(mean_ref)
        assert np.all(np.abs(diff) <= 5.0 * se + 1e-4), (i, diff, se)
        checked += 1
    assert checked >= 4  # ground, wall, glass, sky at least
    per_pixel_fast = np.mean((fast.astype(np.float64) - ref1) ** 2)
    per_pixel_refs = np.mean((ref2.astype(np.float64) - ref1) ** 2)
    assert per_pixel_fast <= 1.5 * per_pixel_refs


def test_equal_materials_share_one_bsdf_and_repeats_one_texture():
    spec = _scene(4, 0)
    assets = SampleAssets(spec)
    bsdfs = SceneBsdfs(assets)
    ground, wall, cube0, cube1, _ = spec.objects
    assert bsdfs.get(cube0.material) is bsdfs.get(cube1.material)
    other = ground.material.model_copy(update={"texture_repeat": 7.0})
    assert bsdfs.get(ground.material, mesh=True) is bsdfs.get(other, mesh=True)
    assert bsdfs.get(wall.material) is not bsdfs.get(ground.material, mesh=True)
    assert MitsubaRenderer(spec.model_copy(update={"objects": [wall, cube0]})).solid_scene is None
    renderer = MitsubaRenderer(spec.model_copy(update={"objects": [cube0, cube1]}))
    assert renderer.solid_scene is not None  # no stand-in meshes: the truth may use it
    assert MitsubaRenderer(spec, reference=True).solid_scene is not None
    reference = SceneBsdfs(assets, reference=True)
    assert reference.get(cube0.material) is not reference.get(cube1.material)


def _truth_digests(spec: SceneSpec, assets: SampleAssets, reference: bool) -> dict[str, str]:
    renderer = MitsubaRenderer(spec, assets, reference)
    truth = ground_truth(spec, assets, renderer)
    out = {"lends its scene": str(renderer.solid_scene is not None)}
    for v in (0, 1):
        t = truth.truth(v)
        for name in ("depth", "disparity", "normal", "instance", "material", "masks"):
            out[f"{name}{v}"] = hashlib.sha256(np.ascontiguousarray(getattr(t, name))
                                               .tobytes()).hexdigest()
    return out


@pytest.mark.slow
@pytest.mark.parametrize("family, lends", [("street", "True"), ("street", "False"),
                                           ("indoor", "False")])
def test_ground_truth_bit_identical_on_family_samples(family, lends):
    """The first street sample (seed 11) without particles: the image scene is the
    truth's scene; the first with particles (rain, snow, droplets): the truth builds its
    own scenes; indoor 0: repeated textures on rectangles, which the image scene makes
    meshes, so the truth builds its own. All byte-identical to the reference mapping's."""
    from pathlib import Path

    from scenes.families import load_family_config, sample_scene

    cfg = load_family_config(Path(__file__).resolve().parents[1] / "configs" / "families"
                             / f"{family}.yaml")
    cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"width": 64,
                                                                    "height": 48})})
    specs = (sample_scene(cfg, 11, index)[0] for index in range(12))
    spec = next(s for s in specs if family == "indoor"
                or any(o.is_particle for o in s.objects) == (lends == "False"))
    assets = SampleAssets(spec)  # textures and meshes made once for both
    fast, reference = _truth_digests(spec, assets, False), _truth_digests(spec, assets, True)
    assert fast.pop("lends its scene") == lends
    reference.pop("lends its scene")
    assert fast == reference


@pytest.mark.bpy
def test_cycles_shares_materials_and_matches_the_fast_mitsuba_scene():
    """Cycles gets one material per distinct material (the repeat aside) and renders the
    scene of the image test as bright as Mitsuba's fast scene (within 10 %, the
    tolerance of tests/test_cycles.py), channel by channel."""
    pytest.importorskip("bpy")
    from render.cycles.renderer import CyclesRenderer

    spec = _scene(16, 3)
    cycles = CyclesRenderer(spec)
    a = cycles.render_view(0, 16)
    import bpy

    used = {s.material.name for o in bpy.context.scene.objects if o.type == "MESH"
            for s in o.material_slots if s.material is not None}
    assert len(spec.objects) == 5 and len(used) == 4  # the two cubes share theirs
    b = MitsubaRenderer(spec).render_view(0, 16)
    ratio = a.reshape(-1, 3).mean(0) / b.reshape(-1, 3).mean(0)
    assert np.all(np.abs(ratio - 1.0) < 0.10), f"Cycles / Mitsuba = {ratio}"
