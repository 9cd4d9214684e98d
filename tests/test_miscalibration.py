"""Controlled mis-rectification: a rig whose true right camera is off its calibration.

The images come from the true cameras, ``calib.json`` keeps the nominal calibration in
its usual keys and the true one under ``true``, and ``flow0.pfm`` is the exact
left-to-right correspondence under the true geometry (docs/mis-rectification.md).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import affine, rig_dict, scene_dict
from scipy import ndimage
from test_photometric import coverage_centroid, textured

from render.corpus.check import SampleCheck, check_contents
from render.io import read_pfm, read_png
from render.masks import Mask, has
from render.mitsuba.renderer import MitsubaRenderer
from render.pipeline import ground_truth, render_sample
from render.rig import StereoRig
from render.truth.views import view_truth
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene, validate_family_config
from scenes.spec import SceneSpec

WALL_Z = 3.0


def wall(z: float = WALL_Z, material: dict | None = None) -> dict:
    return {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((20, 20, 1), (0, 0, z)),
            "material": material or {"base_color": [0.5, 0.5, 0.5]}}


def miscalibrated(rig: dict, **m: float) -> dict:
    return {**rig, "miscalibration": m}


def rx(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def test_zero_miscalibration_writes_exactly_the_files_of_a_perfect_rig(tmp_path):
    """An all-zero miscalibration is no miscalibration: every file, scene.json included,
    is byte-identical to the perfect rig's, and no flow0.pfm is written."""
    rig = rig_dict(width=48, height=36, f=40.0, baseline=0.1, doffs=1.5)
    objects = [wall(material=textured([0.6, 0.5, 0.4], 3)),
               {"name": "ball", "shape": {"type": "sphere"},
                "to_world": affine((0.4,) * 3, (0.1, 0.0, 1.8)),
                "material": textured([0.3, 0.6, 0.4], 4)}]
    zero = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0, "focal_scale": 0.0, "cy_offset": 0.0}
    folders = {}
    for name, r in (("perfect", rig), ("zero", {**rig, "miscalibration": zero})):
        data = scene_dict(r, objects, spp=2)
        data["fog"] = {"density": 0.05, "radius": 30.0}  # exercises the imaged transmittance
        folders[name] = tmp_path / name
        render_sample(SceneSpec.from_dict(data), folders[name])
    names = sorted(p.name for p in folders["perfect"].iterdir())
    assert names == sorted(p.name for p in folders["zero"].iterdir())
    assert "flow0.pfm" not in names and "transmittance1.exr" in names
    for name in names:
        perfect, zero = (folders[k] / name for k in ("perfect", "zero"))
        assert perfect.read_bytes() == zero.read_bytes(), name
    assert "true" not in json.loads((folders["zero"] / "calib.json").read_text())


def test_pitch_flow_dy_equals_the_hand_computed_value():
    """Fronto-parallel wall at Z, right camera pitched by p about its x axis: the left
    pixel centre (x0, y0) sees X = Z * ((x0 - cx) / f, (y0 - cy) / f, 1); in the true
    right frame X1 = Rx(p)^T (X - (B, 0, 0)) = (X - B, c Y + s Z, -s Y + c Z), so
    y1 = f (c Y + s Z) / (-s Y + c Z) + cy and dy = y1 - y0."""
    f, b, pitch = 60.0, 0.12, 1.5
    w, h = 64, 48
    cx, cy = w / 2, h / 2
    spec = SceneSpec.from_dict(scene_dict(
        miscalibrated(rig_dict(width=w, height=h, f=f, baseline=b), pitch=pitch), [wall()]))
    r = ground_truth(spec)
    flow = r.flow()
    assert flow.shape == (h, w, 3) and flow.dtype == np.float32
    c, s = np.cos(np.radians(pitch)), np.sin(np.radians(pitch))
    checked = 0
    for u, v in ((32, 24), (5, 7), (60, 40), (20, 45), (50, 2)):
        x0, y0 = u + 0.5, v + 0.5
        X, Y, Z = WALL_Z * (x0 - cx) / f, WALL_Z * (y0 - cy) / f, WALL_Z
        x1 = f * (X - b) / (-s * Y + c * Z) + cx
        y1 = f * (c * Y + s * Z) / (-s * Y + c * Z) + cy
        if flow[v, u, 2]:
            assert abs(flow[v, u, 1] - (y1 - y0)) < 1e-3, (u, v, flow[v, u], y1 - y0)
            assert abs(flow[v, u, 0] - (x1 - x0)) < 1e-3, (u, v, flow[v, u], x1 - x0)
            checked += 1
        else:  # invalid only where the point leaves the right image
            assert not (0 <= x1 < w and 0 <= y1 < h), (u, v)
    assert checked >= 4
    # the nominal disparity is what a perfect rig gives: f B / Z, unaffected by the pitch
    np.testing.assert_allclose(r.truth(0).disparity, f * b / WALL_Z, rtol=1e-5)
    # calib.json: nominal keys stay rectified, ``true`` holds R = Rx(p)^T
    calib = r.rig.to_calib_dict()
    assert np.allclose(calib["R"], np.eye(3)) and np.allclose(calib["T"], [-b, 0, 0])
    np.testing.assert_allclose(calib["true"]["R"], rx(pitch).T, atol=1e-12)
    np.testing.assert_allclose(np.asarray(calib["true"]["R"]).T @ calib["true"]["T"],
                               [-b, 0, 0], atol=1e-12)  # the optical centre stays put


def test_flow_is_the_projection_through_the_true_calibration():
    """Every perturbation at once, a tilted wall and a ball: flow0 equals the projection
    of the left depth through calib.json's ``true`` K1, R, T (X1 = R X0 + T)."""
    rig = miscalibrated(rig_dict(width=64, height=48, f=55.0, cx=30.2, cy=25.7, baseline=0.2,
                                 doffs=2.0), roll=0.8, pitch=-0.6, yaw=0.4, focal_scale=0.02,
                        cy_offset=1.3)
    objects = [{"name": "wall", "shape": {"type": "rectangle"},
                "to_world": affine((6, 6, 1), (0, 0, 4.0), rx(25.0)),
                "material": {"base_color": [0.5] * 3}},
               {"name": "ball", "shape": {"type": "sphere"},
                "to_world": affine((0.4,) * 3, (0.2, -0.1, 1.5)),
                "material": {"base_color": [0.5] * 3}}]
    r = ground_truth(SceneSpec.from_dict(scene_dict(rig, objects)))
    flow, t0 = r.flow(), r.truth(0)
    true = {k: np.asarray(v) for k, v in r.rig.to_calib_dict()["true"].items()
            if k != "miscalibration"}
    v, u = np.mgrid[0:48, 0:64] + 0.5
    hit = has(t0.masks, Mask.VALID)
    x0 = np.stack([u, v, np.ones_like(u)], -1)[hit] @ np.linalg.inv(true["K0"]).T
    x0 *= t0.depth[hit, None].astype(np.float64)
    p = (x0 @ true["R"].T + true["T"]) @ true["K1"].T
    np.testing.assert_allclose(flow[hit, 0], p[:, 0] / p[:, 2] - u[hit], atol=2e-3)
    np.testing.assert_allclose(flow[hit, 1], p[:, 1] / p[:, 2] - v[hit], atol=2e-3)
    assert np.all(flow[~hit] == 0)
    # the ball occludes part of the wall from the right camera: those are not valid
    assert flow[..., 2][hit].mean() < 1.0 and flow[..., 2][hit].mean() > 0.5


def test_warp_through_flow0_beats_the_nominal_disparity_and_passes_check(tmp_path):
    """The rendered right image agrees with flow0: warping it through flow0 reproduces
    the left image far better than warping it through the nominal disparity (which a
    matcher that trusts the calibration would use), and ``check`` passes the sample."""
    objects = [{"name": "wall", "shape": {"type": "rectangle"},
                "to_world": affine((4, 4, 1), (0, 0, 4.0)),
                "material": textured([0.7, 0.6, 0.5], 1)},
               {"name": "ball", "shape": {"type": "sphere"},
                "to_world": affine((0.5,) * 3, (-0.2, 0.1, 2.2)),
                "material": textured([0.4, 0.7, 0.5], 2)}]
    rig = miscalibrated(rig_dict(width=96, height=72, f=84.0, baseline=0.15), pitch=1.2,
                        roll=0.6, focal_scale=0.01, cy_offset=0.8)
    out = tmp_path / "sample"
    render_sample(SceneSpec.from_dict(scene_dict(rig, objects, spp=32)), out)
    im0 = read_png(out / "im0.png").astype(np.float64)
    im1 = read_png(out / "im1.png").astype(np.float64)
    flow, disp = read_pfm(out / "flow0.pfm"), read_pfm(out / "disp0.pfm")
    masks = read_png(out / "masks0.png")
    h, w = disp.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)

    def warp(rows, cols):
        return np.stack([ndimage.map_coordinates(im1[..., c], [rows, cols], order=1,
                                                 mode="nearest") for c in range(3)], -1)

    rows, cols = v + flow[..., 1], u + flow[..., 0]
    good = ((flow[..., 2] > 0) & ~has(masks, Mask.EDGE) & (cols >= 1) & (cols <= w - 2)
            & (rows >= 1) & (rows <= h - 2) & (u - disp >= 1))
    assert good.mean() > 0.5
    mae_flow = np.abs(warp(rows, cols) - im0)[good].mean()
    mae_disp = np.abs(warp(v, u - disp) - im0)[good].mean()
    assert mae_disp > 2 * mae_flow, (mae_disp, mae_flow)
    assert np.abs(flow[..., 1][good]).max() > 1.0  # the pitch is visible as vertical flow
    res = check_contents(out, SampleCheck("sample", []))
    assert res.ok, res.problems
    assert res.warp_error < mae_flow + 1.0  # check warped through flow0 as well
    calib = json.loads((out / "calib.json").read_text())
    assert calib["true"]["miscalibration"]["pitch"] == 1.2
    back = StereoRig.read_calib_json(out / "calib.json")
    assert back.miscalibration.pitch == 1.2 and np.allclose(back.nominal().K1, calib["K1"])
    np.testing.assert_allclose(back.K1, calib["true"]["K1"])


def test_true_right_image_sits_where_the_true_camera_puts_it():
    """A black ball on the uniform sky: the rendered right coverage has the centroid of
    the ray-cast silhouette of the true right camera (focal scale, cy offset, rotation
    reach the renderer), not of the nominal one."""
    ball = {"name": "ball", "shape": {"type": "sphere"},
            "to_world": affine((0.35,) * 3, (0.3, -0.2, 3.0)),
            "material": {"base_color": [0, 0, 0], "roughness": 1.0, "specular": 0.0}}
    rig = miscalibrated(rig_dict(width=96, height=72, f=80.0, baseline=0.2), pitch=2.0,
                        roll=3.0, yaw=-1.5, focal_scale=0.05, cy_offset=2.5)
    r = MitsubaRenderer(SceneSpec.from_dict(scene_dict(rig, [ball], spp=64)))
    coverage = 1.0 - r.render_view(1)[..., 1]
    g = ground_truth(r.spec, images=r)
    seen = has(view_truth(g.caster, g.rig, 1, g.table).masks, Mask.VALID).astype(float)
    nominal = has(g.truth(1).masks, Mask.VALID).astype(float)
    np.testing.assert_allclose(coverage_centroid(coverage), coverage_centroid(seen), atol=0.1)
    assert np.hypot(*np.subtract(coverage_centroid(coverage), coverage_centroid(nominal))) > 2


@pytest.mark.bpy
def test_cycles_renders_the_true_right_camera():
    """Cycles' Z pass of the right view is the camera-z depth of the true right camera."""
    from render.cycles.renderer import CyclesRenderer

    rig = miscalibrated(rig_dict(width=64, height=48, f=55.0, baseline=0.2), pitch=2.0,
                        roll=-1.0, yaw=1.0, focal_scale=0.04, cy_offset=-2.0)
    objects = [{"name": "wall", "shape": {"type": "rectangle"},
                "to_world": affine((5, 5, 1), (0, 0, 4.0), rx(30.0)),
                "material": {"base_color": [0.5] * 3}}]
    spec = SceneSpec.from_dict(scene_dict(rig, objects, spp=4))
    m = ground_truth(spec)
    truth = view_truth(m.caster, m.rig, 1, m.table)
    z = CyclesRenderer(spec).depth_pass(1)
    valid = has(truth.masks, Mask.VALID) & ~has(truth.masks, Mask.EDGE)
    assert valid.mean() > 0.5
    rel = np.abs(z[valid] - truth.depth[valid]) / truth.depth[valid]
    assert rel.max() < 1e-3, rel.max()


def test_families_sample_miscalibration_from_their_own_stream():
    """Probability 1: every sample is miscalibrated within the ranges, and its scene is
    otherwise the very scene of the config without the block (same geometry, seeds)."""
    data = load_family_config("configs/families/flying.yaml").model_dump(mode="json")
    data.pop("miscalibration", None)
    base = validate_family_config(data)
    data["miscalibration"] = {"probability": 1.0, "pitch": [0.5, 1.0], "roll": [-0.2, 0.2],
                              "yaw": [0.0, 0.0], "focal_scale": [-0.01, 0.0],
                              "cy_offset": [-2.0, 2.0]}
    cfg = validate_family_config(data)
    none = validate_family_config({**data, "miscalibration": {"probability": 0.0}})
    for index in range(3):
        plain, _ = sample_scene(base, 7, index)
        off, params = sample_scene(cfg, 7, index)
        zero, zero_params = sample_scene(none, 7, index)
        m = off.rig.miscalibration
        assert 0.5 <= m.pitch <= 1.0 and m.yaw == 0.0 and -2 <= m.cy_offset <= 2
        assert params["miscalibration"] == m.model_dump()
        a, b = plain.to_dict(), off.to_dict()
        b["rig"].pop("miscalibration")
        assert a == b
        assert zero.to_dict() == plain.to_dict() and "miscalibration" not in zero_params
    assert sample_scene(cfg, 7, 0)[0].to_dict() == sample_scene(cfg, 7, 0)[0].to_dict()
    assert "miscalibration" not in base.model_dump(mode="json")  # resolved config unchanged


@pytest.mark.parametrize("block, key", [
    ({"pitch": [-20.0, 1.0]}, "miscalibration.pitch"),
    ({"probability": 1.5}, "miscalibration.probability"),
    ({"focal_scale": [0.1, 0.3]}, "miscalibration.focal_scale"),
    ({"shear": 1.0}, "miscalibration.shear"),
])
def test_bad_miscalibration_block_names_the_key(tmp_path, block, key):
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps({"family": "flying", "miscalibration": block}))
    with pytest.raises(SpecError, match=key.replace(".", r"\.")):
        load_family_config(path)


def test_bad_scene_miscalibration_is_a_spec_error():
    rig = miscalibrated(rig_dict(), pitch=45.0)
    with pytest.raises(SpecError, match=r"rig\.miscalibration\.pitch"):
        SceneSpec.from_dict(scene_dict(rig, [wall()]))


def test_generate_check_and_evaluate_report_robustness_by_misalignment(tmp_path):
    """A tiny corpus, half miscalibrated: ``check`` passes it, and ``evaluate`` bins its
    samples by their largest vertical flow, perfect rigs in the first bin."""
    from render.api import generate
    from render.corpus.check import check_dataset
    from train.evaluate import SGBMMethod, evaluate
    from train.robustness import vertical_misalignment

    config = tmp_path / "tiny.yaml"
    config.write_text(json.dumps({
        "family": "flying", "rig": {"width": 64, "height": 48}, "spp": 8, "denoise": "off",
        "flying": {"objects": [2, 4]},
        "miscalibration": {"probability": 0.5, "pitch": [0.5, 1.5], "roll": [0.0, 0.0],
                           "yaw": [0.0, 0.0], "focal_scale": [0.0, 0.0],
                           "cy_offset": [0.0, 0.0]}}))
    ds = tmp_path / "ds"
    assert generate(config, ds, 4, seed=5)["failed"] == 0
    folders = sorted((ds / "samples").iterdir())
    sizes = [vertical_misalignment(f) for f in folders]
    flows = [(f / "flow0.pfm").is_file() for f in folders]
    assert any(flows) and not all(flows)
    assert all((s > 0.5) == has_flow for s, has_flow in zip(sizes, flows, strict=True))
    checks, failed = check_dataset(ds)
    assert not failed and all(c.ok for c in checks), [c.problems for c in checks]
    res = evaluate(SGBMMethod(), ds, "ours")
    bins = res["robustness"]["bins"]
    assert sum(b["samples"] for b in bins) == 4
    assert bins[0]["range_px"] == [0.0, 0.25] and bins[0]["samples"] == flows.count(False)
    assert all(b["regions"]["all"]["n"] > 0 for b in bins)
