"""Camera-aware augmentation: the calibration stays true through crops, resizes, jitter."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import affine, real_data, rig_dict, rotation_xyz, scene_dict

from mocha.geometry import warp_right_to_left
from render.corpus.dataset import Dataset
from render.masks import Mask
from render.pipeline import render_sample
from scenes.spec import SceneSpec
from train.augment import (
    AugmentConfig,
    Augmentor,
    chromatic,
    crop,
    erase,
    resize,
    scale_calib,
    shift_calib,
)
from train.datasets import KITTI, OurCorpus
from train.datasets.sample import make_sample

#: Geometry only: photometric transforms and the eraser off.
GEOMETRIC = dict(brightness=0.0, contrast=0.0, saturation=(1.0, 1.0), hue=0.0,
                 gamma=(1.0, 1.0), eraser_prob=0.0)
SEEDS = range(6)


def warp_error(sample: dict, min_coverage: float = 0.0) -> float:
    """Mean |left - right warped into the left view| (0-255 units) over valid,
    non-occluded, non-edge pixels whose warp lands inside the right image (at least
    ``min_coverage`` of the image)."""
    calib = {k: v[None] for k, v in sample["calib"].items()}
    warped, inside = warp_right_to_left(sample["right"][None], sample["disparity"][None], calib)
    keep = inside[0] & sample["valid"]
    if "masks" in sample:
        keep &= (sample["masks"] & int(Mask.OCCLUDED | Mask.OUT_OF_VIEW | Mask.EDGE)) == 0
    assert keep.float().mean() >= min_coverage
    return (warped[0] - sample["left"]).abs().mean(0, keepdim=True)[keep].mean().item()


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> dict:
    """A textured Lambertian wall rendered by the Mitsuba pipeline into our layout
    (96x72, doffs 3 px, disparities about 7-14 px), read back by OurCorpus."""
    root = tmp_path_factory.mktemp("corpus")
    ds = Dataset(root)
    ds.create({"config": {"family": "wall"}, "seed": 0})
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((3, 3, 1), (0, 0, 2.0), rotation_xyz(0.15, -0.4, 0)),
            "material": {"base_color": [0.7, 0.6, 0.5], "roughness": 1.0, "specular": 0.0,
                         "metallic": 0.0, "texture": {"type": "noise", "scale": 0.1, "seed": 1,
                                                      "octaves": 1, "amplitude": 0.8}}}
    rig = rig_dict(width=96, height=72, f=90.0, baseline=0.3, doffs=3.0)
    render_sample(SceneSpec.from_dict(scene_dict(rig, [wall], spp=64)), ds.sample_dir(0))
    ds.append(ds.entry_for(0, {"family": "wall"}))
    return OurCorpus(root)[0]


def test_augmented_rendered_sample_still_warps_onto_its_left_image(rendered):
    """Must show (issue 5): after random scales, stretches, crops and vertical jitter the
    right image warped with the updated K0, K1, R, T and disparity reproduces the left
    one as well as before; stale calibration or unscaled disparity do not."""
    before = warp_error(rendered, 0.5)
    augment = Augmentor(AugmentConfig(crop=(48, 64), min_scale=-0.3, max_scale=0.5,
                                      stretch_prob=1.0, max_jitter=2, **GEOMETRIC))
    after, stale, unscaled, jitters = [], [], [], []
    for seed in SEEDS:
        s = augment(rendered, np.random.default_rng(seed))
        sx = (s["calib"]["K0"][0, 0] / rendered["calib"]["K0"][0, 0]).item()
        jitters.append((s["calib"]["K0"][1, 2] - s["calib"]["K1"][1, 2]).item())
        after.append(warp_error(s, 0.5))
        stale.append(warp_error({**s, "calib": rendered["calib"]}))
        unscaled.append(warp_error({**s, "disparity": s["disparity"] / sx}))
    assert any(abs(j) > 0.5 for j in jitters)
    assert max(after) < 1.1 * before  # measured: before 2.06, after 1.26 - 1.59
    assert np.mean(stale) > 2 * np.mean(after)  # 2.8 vs 1.4 (the jitter's cy1)
    assert np.mean(unscaled) > 2 * np.mean(after)  # 3.5 vs 1.4


def analytic_pair(h: int = 72, w: int = 96) -> dict:
    """An exact stereo pair of a textured plane seen by a non-rectified rig (rotation,
    different K0, K1, T with y and z parts): every pixel centre is ray-cast analytically
    and the texture is a smooth function of the 3D point."""
    k0 = np.array([[80.0, 0, 45.0], [0, 80.0, 38.0], [0, 0, 1]])
    k1 = np.array([[84.0, 0, 47.0], [0, 83.0, 36.0], [0, 0, 1]])
    r, t = rotation_xyz(0.02, -0.04, 0.02), np.array([-0.4, 0.01, 0.005])
    normal = np.array([0.25, -0.15, -1.0]) / np.linalg.norm([0.25, -0.15, -1.0])
    offset = normal @ np.array([0.0, 0.0, 2.5])  # plane: normal . X = offset (left frame)
    waves = np.array([[1.6, 0.6, 0.2], [-0.6, 1.5, 0.4], [1.0, -1.2, 0.2]])  # cycles / m

    def view(k: np.ndarray, rot: np.ndarray, centre: np.ndarray):
        v, u = np.mgrid[0:h, 0:w] + 0.5
        rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(k).T @ rot
        points = centre + ((offset - normal @ centre) / (rays @ normal))[..., None] * rays
        rgb = 128 + 50 * np.sin(2 * np.pi * points @ waves.T) + 40 * np.sin(
            2 * np.pi * points @ (1.3 * waves[:, ::-1]).T)
        return rgb, points

    left, points = view(k0, np.eye(3), np.zeros(3))
    right, _ = view(k1, r, -r.T @ t)  # right rays in the left frame: R^T K1^-1 p
    disparity = k0[0, 0] * np.linalg.norm(t) / points[..., 2] - (k1[0, 2] - k0[0, 2])
    return make_sample("analytic", left, right, disparity, np.ones((h, w), bool),
                       {"K0": k0, "K1": k1, "R": r, "T": t})


def test_resize_and_crop_keep_a_rotated_rig_exact():
    """With R != I the absolute principal points matter: skipping the crop's shift or the
    resize's scaling of K breaks the warp, the full update keeps it."""
    pair = analytic_pair()
    before = warp_error(pair, 0.5)
    rng = np.random.default_rng(0)
    after, stale, no_shift, no_scale = [], [], [], []
    for _ in SEEDS:
        sx, sy = 2.0 ** rng.uniform(-0.3, 0.5, size=2)
        scaled = resize(pair, sx, sy)
        h, w = scaled["left"].shape[-2:]
        top, left, dy = int(rng.integers(2, h - 50)), int(rng.integers(0, w - 64)), -2
        s = crop(scaled, top, left, 48, 64, dy)
        esx, esy = w / 96, h / 72
        after.append(warp_error(s, 0.5))
        stale.append(warp_error({**s, "calib": pair["calib"]}))
        no_shift.append(warp_error({**s, "calib": scale_calib(pair["calib"], esx, esy)}))
        no_scale.append(warp_error({**s, "calib": shift_calib(pair["calib"], top, left,
                                                              top + dy)}))
    assert max(after) < 1.1 * before  # measured: before 0.40, after 0.17 - 0.41
    for wrong in (stale, no_shift, no_scale):
        assert np.mean(wrong) > 5 * np.mean(after)  # measured: means 10 - 24 vs 0.3


def test_resize_scales_intrinsics_and_disparity_by_the_effective_factors():
    pair = analytic_pair(12, 16)
    s = resize(pair, 1.3, 0.8)
    assert s["left"].shape == (3, 10, 21)  # round(16 * 1.3), round(12 * 0.8)
    sx, sy = 21 / 16, 10 / 12
    expected = np.diag([sx, sy, 1.0]) @ pair["calib"]["K0"].double().numpy()
    np.testing.assert_allclose(s["calib"]["K0"].numpy(), expected, rtol=1e-6)
    assert torch.equal(s["calib"]["R"], pair["calib"]["R"])
    assert torch.equal(s["calib"]["T"], pair["calib"]["T"])
    flat = {**pair, "disparity": torch.full_like(pair["disparity"], 4.0)}
    torch.testing.assert_close(resize(flat, 1.3, 0.8)["disparity"],
                               torch.full((1, 10, 21), 4.0 * sx))


def test_crop_shifts_both_principal_points_and_jitters_the_right_rows():
    pair = analytic_pair(12, 16)
    s = crop(pair, 3, 5, 6, 8, dy=-2)
    k0, k1 = pair["calib"]["K0"], pair["calib"]["K1"]
    torch.testing.assert_close(s["calib"]["K0"][:2, 2], k0[:2, 2] - torch.tensor([5.0, 3.0]))
    torch.testing.assert_close(s["calib"]["K1"][:2, 2], k1[:2, 2] - torch.tensor([5.0, 1.0]))
    assert torch.equal(s["right"], pair["right"][:, 1:7, 5:13])
    assert torch.equal(s["left"], pair["left"][:, 3:9, 5:13])
    assert torch.equal(s["disparity"], pair["disparity"][:, 3:9, 5:13])
    with pytest.raises(ValueError, match="outside"):
        crop(pair, 1, 0, 6, 8, dy=-2)


def dense_with_hole(h: int = 12, w: int = 16) -> dict:
    pair = analytic_pair(h, w)
    valid = torch.ones(1, h, w, dtype=torch.bool)
    valid[:, 4:8, 6:10] = False
    masks = torch.where(valid, int(Mask.VALID), 0).int() | int(Mask.THIN)
    return {**pair, "valid": valid, "masks": masks,
            "disparity": torch.where(valid, pair["disparity"], 0.0)}


def test_dense_resize_never_blends_across_invalid_pixels():
    s = dense_with_hole()
    out = resize(s, 1.7, 1.4)
    sx = out["left"].shape[-1] / 16
    d, v = out["disparity"], out["valid"]
    lo, hi = s["disparity"][s["valid"]].min() * sx, s["disparity"][s["valid"]].max() * sx
    assert lo - 1e-4 <= d[v].min() and d[v].max() <= hi + 1e-4
    assert (d[~v] == 0).all()
    # the hole grows by the bilinear footprint, never shrinks: its centre stays invalid
    assert not v[0, 7:10, 12:15].any() and v[0, 0].all()
    assert ((out["masks"] & int(Mask.VALID)) != 0).eq(v).all()
    assert ((out["masks"] & int(Mask.THIN)) != 0).all()


def test_sparse_resize_scatters_points_and_keeps_the_nearest_surface():
    h, w = 12, 16
    disp = torch.zeros(1, h, w)
    valid = torch.zeros(1, h, w, dtype=torch.bool)
    ys, xs = torch.tensor([1, 5, 5, 9, 10]), torch.tensor([2, 6, 7, 13, 3])
    disp[0, ys, xs] = torch.tensor([10.0, 20.0, 30.0, 40.0, 50.0])
    valid[0, ys, xs] = True
    sample = {**analytic_pair(h, w), "disparity": disp, "valid": valid,
              "masks": torch.where(valid, int(Mask.VALID | Mask.OCCLUDED), 0).int()}
    up = resize(sample, 2.0, 2.0, sparse=True)
    assert up["valid"].sum() == 5  # no new points, none lost
    torch.testing.assert_close(up["disparity"][0, 2 * ys + 1, 2 * xs + 1],
                               2 * disp[0, ys, xs])  # centre (x+0.5)*2 is in pixel 2x+1
    down = resize(sample, 0.5, 0.5, sparse=True)
    assert down["valid"].sum() == 4  # (5, 6) and (5, 7) land on pixel (2, 3)
    assert down["disparity"][0, 2, 3] == 0.5 * 30.0  # the larger disparity wins
    assert set(down["disparity"][down["valid"]].tolist()) == {5.0, 15.0, 20.0, 25.0}
    assert (down["masks"][down["valid"]] == int(Mask.VALID | Mask.OCCLUDED)).all()
    assert (down["masks"][~down["valid"]] == 0).all()


def test_chromatic_is_seeded_and_asymmetric_only_when_asked():
    pair = analytic_pair(12, 16)
    same = {**pair, "right": pair["left"].clone()}
    cfg = AugmentConfig(asymmetric_prob=0.0)
    a = chromatic(same, np.random.default_rng(5), cfg)
    b = chromatic(same, np.random.default_rng(5), cfg)
    assert torch.equal(a["left"], b["left"]) and torch.equal(a["left"], a["right"])
    assert not torch.allclose(a["left"], same["left"])
    asym = chromatic(same, np.random.default_rng(5), AugmentConfig(asymmetric_prob=1.0))
    assert not torch.allclose(asym["left"], asym["right"])
    assert 0 <= asym["right"].min() and asym["right"].max() <= 255
    assert asym["disparity"] is same["disparity"] and asym["calib"] is same["calib"]


def test_eraser_paints_mean_colour_boxes_into_the_right_image_only():
    pair = analytic_pair()
    cfg = AugmentConfig(eraser_prob=1.0, eraser_size=(10, 20))
    out = erase(pair, np.random.default_rng(1), cfg)
    assert torch.equal(out["left"], pair["left"])
    changed = (out["right"] != pair["right"]).any(0)
    assert 100 <= changed.sum() <= 2 * 20 * 20
    mean = pair["right"].mean(dim=(1, 2))
    painted = out["right"][:, changed]
    torch.testing.assert_close(painted, mean[:, None].expand_as(painted))
    assert erase(pair, np.random.default_rng(1), AugmentConfig(eraser_prob=0.0)) is pair


def test_augmentor_output_size_determinism_and_no_global_rng(rendered):
    augment = Augmentor(AugmentConfig(crop=(40, 56)))
    a = augment(rendered, np.random.default_rng(3))
    torch.manual_seed(123)
    b = augment(rendered, np.random.default_rng(3))
    for key in ("left", "right", "disparity", "valid", "masks"):
        assert a[key].shape[-2:] == (40, 56)
        assert torch.equal(a[key], b[key])
    torch.testing.assert_close(a["calib"], b["calib"])
    assert not torch.equal(a["left"], augment(rendered, np.random.default_rng(4))["left"])


@pytest.mark.parametrize("field, value", [("stretch_prob", 1.5), ("crop", (0, 10)),
                                          ("min_scale", 1.0), ("max_jitter", -1)])
def test_augment_config_names_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        AugmentConfig(**{field: value})


def test_sparse_augmentation_of_real_kitti_never_interpolates_lidar_points():
    kitti = KITTI(real_data("KITTI", "2015"), 2015)[0]
    augment = Augmentor(AugmentConfig(crop=(256, 512), sparse=True))
    for seed in range(2):
        s = augment(kitti, np.random.default_rng(seed))
        sx = (s["calib"]["K0"][0, 0] / kitti["calib"]["K0"][0, 0]).item()
        d = s["disparity"][s["valid"]].double() / sx * 256  # back to KITTI's raw units
        assert s["valid"].float().mean() > 0.05
        torch.testing.assert_close(d, d.round(), atol=1e-3, rtol=0)
        assert (s["disparity"][~s["valid"]] == 0).all()
