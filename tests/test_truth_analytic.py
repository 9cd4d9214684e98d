"""Ground-truth disparity against closed forms: planes, tilted planes, spheres, moved rigs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import affine, rig_dict, rotation_xyz, scene_dict

from render.masks import Mask, has
from render.pipeline import ground_truth
from render.rig import StereoRig
from render.sample_assets import SampleAssets
from scenes.spec import RigSpec, SceneSpec

TOL_PX = 1e-3


def pixel_dirs(rig: StereoRig, view: int) -> np.ndarray:
    """(H, W, 3) camera-frame rays K^-1 [u + 0.5, v + 0.5, 1] (z = 1)."""
    v, u = np.mgrid[0:rig.height, 0:rig.width] + 0.5
    pix = np.stack([u, v, np.ones_like(u)], -1)
    return pix @ np.linalg.inv(rig.K(view)).T


def rectangle_depth(rig: StereoRig, view: int, rot: np.ndarray, centre: np.ndarray,
                    half: float) -> np.ndarray:
    """Camera-z depth of the square {centre + rot @ (x, y, 0), |x|, |y| <= half} given in
    the left frame, seen from a view; +inf where the pixel ray misses it."""
    n = rot[:, 2]
    if view == 1:  # X1 = X0 + T
        centre = centre + rig.T
    r = pixel_dirs(rig, view)
    with np.errstate(divide="ignore"):
        z = (n @ centre) / (r @ n)  # n . (Z r) = n . centre
    local = (r * z[..., None] - centre) @ rot
    inside = (z > 0) & (np.abs(local[..., 0]) <= half) & (np.abs(local[..., 1]) <= half)
    return np.where(inside, z, np.inf)


def sphere_depth(rig: StereoRig, view: int, centre: np.ndarray, radius: float) -> np.ndarray:
    """Camera-z depth of a sphere (centre in the left frame), +inf where the ray misses."""
    if view == 1:
        centre = centre + rig.T
    r = pixel_dirs(rig, view)
    rn = np.linalg.norm(r, axis=-1)
    unit = r / rn[..., None]
    b = unit @ centre
    disc = b * b - (centre @ centre - radius * radius)
    s = b - np.sqrt(np.where(disc > 0, disc, np.nan))
    return np.where(disc > 0, s / rn, np.inf)


def world_pose(seed: int) -> np.ndarray:
    """A rigid transform far from the origin (rig not at the origin)."""
    rng = np.random.default_rng(seed)
    m = np.eye(4)
    m[:3, :3] = rotation_xyz(*rng.uniform(-0.6, 0.6, 3))
    m[:3, 3] = rng.uniform(-20, 20, 3)
    return m


def placed(pose: np.ndarray, local: list[list[float]]) -> list[list[float]]:
    return (pose @ np.asarray(local)).tolist()


def check(rig: StereoRig, truth, expected_depth: np.ndarray) -> None:
    """Every VALID pixel is an expected hit with disparity within TOL_PX; no hit is missed."""
    valid = has(truth.masks, Mask.VALID)
    expected_hit = np.isfinite(expected_depth)
    mismatch = valid != expected_hit
    assert mismatch.sum() <= 2, f"{mismatch.sum()} pixels disagree on hit / no hit"
    both = valid & expected_hit
    assert both.sum() > 0.1 * valid.size
    d_exp = rig.fx * rig.baseline / expected_depth[both] - rig.doffs
    err = np.abs(truth.disparity[both] - d_exp)
    assert err.max() < TOL_PX, f"max disparity error {err.max():.2e} px"
    # float32 tracing with the rig up to 35 m from the origin
    np.testing.assert_allclose(truth.depth[both], expected_depth[both], rtol=2e-5)
    assert np.all(truth.disparity[~valid] == 0) and np.all(np.isinf(truth.depth[~valid]))
    assert np.all(has(truth.masks, Mask.SKY) == ~valid)


@pytest.mark.parametrize("doffs", [0.0, 7.5])
@pytest.mark.parametrize("moved", [False, True])
def test_fronto_parallel_rectangle(truth_of, doffs, moved):
    pose = world_pose(1) if moved else np.eye(4)
    rig_d = rig_dict(doffs=doffs, cx=50.3, to_world=pose)
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": placed(pose, affine((6, 6, 1), (0, 0, 4.0)))}
    renderer, t0, t1 = truth_of(scene_dict(rig_d, [wall]))
    for view, t in ((0, t0), (1, t1)):
        check(renderer.rig, t, rectangle_depth(renderer.rig, view, np.eye(3),
                                               np.array([0, 0, 4.0]), 6.0))
        assert np.all(has(t.masks, Mask.VALID))
    # d = f B / Z - doffs exactly, the same on every pixel (a ray-distance bug would make
    # it fall off towards the corners by up to 1 - cos(half diagonal angle) ~ 30 %).
    assert np.ptp(t0.disparity) < TOL_PX
    assert abs(float(t0.disparity[0, 0]) - (80.0 * 0.1 / 4.0 - doffs)) < TOL_PX


def test_depth_is_camera_z_not_ray_distance(truth_of):
    """Off-axis pixels of a fronto-parallel wall: Z = 4 while the ray length is larger."""
    wall = {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": affine((8, 6, 1), (0, 0, 4.0))}
    renderer, t0, _ = truth_of(scene_dict(rig_dict(), [wall]))
    rays = pixel_dirs(renderer.rig, 0)
    ray_length = 4.0 * np.linalg.norm(rays, axis=-1)
    corner = (0, 0)
    assert ray_length[corner] - 4.0 > 0.5  # the two readings differ by far more than TOL
    assert abs(float(t0.depth[corner]) - 4.0) < 1e-5
    d_if_ray_length = 80.0 * 0.1 / ray_length[corner]
    assert abs(float(t0.disparity[corner]) - d_if_ray_length) > 0.1


@pytest.mark.parametrize("doffs", [0.0, -4.0])
@pytest.mark.parametrize("moved", [False, True])
def test_tilted_rectangle(truth_of, doffs, moved):
    pose = world_pose(2) if moved else np.eye(4)
    rot = rotation_xyz(0.5, -0.6, 0.2)
    centre = np.array([0.2, -0.1, 5.0])
    wall = {"name": "tilted", "shape": {"type": "rectangle"},
            "to_world": placed(pose, affine((6, 6, 1), centre, rot))}
    renderer, t0, t1 = truth_of(scene_dict(rig_dict(doffs=doffs, cy=33.0, to_world=pose),
                                           [wall]))
    for view, t in ((0, t0), (1, t1)):
        check(renderer.rig, t, rectangle_depth(renderer.rig, view, rot, centre, 6.0))
    assert np.ptp(t0.disparity[has(t0.masks, Mask.VALID)]) > 1.0  # really tilted


@pytest.mark.parametrize("doffs", [0.0, 3.0])
@pytest.mark.parametrize("moved", [False, True])
def test_sphere(truth_of, doffs, moved):
    pose = world_pose(3) if moved else np.eye(4)
    centre, radius = np.array([0.15, 0.05, 2.5]), 0.6
    ball = {"name": "ball", "shape": {"type": "sphere"},
            "to_world": placed(pose, affine((radius,) * 3, centre, rotation_xyz(0.3, 0.2, 0.1)))}
    renderer, t0, t1 = truth_of(scene_dict(rig_dict(doffs=doffs, to_world=pose), [ball]))
    for view, t in ((0, t0), (1, t1)):
        check(renderer.rig, t, sphere_depth(renderer.rig, view, centre, radius))


def test_rig_matrices_follow_design():
    rig = StereoRig.from_spec(RigSpec(**rig_dict(baseline=0.25, doffs=2.0)))
    np.testing.assert_array_equal(rig.R, np.eye(3))
    np.testing.assert_array_equal(rig.T, [-0.25, 0, 0])
    assert rig.K1[0, 2] - rig.K0[0, 2] == 2.0
    # X1 = R X0 + T: the right optical centre (origin of frame 1) is X0 = (B, 0, 0).
    c1 = rig.camera_to_world(1)[:3, 3]
    np.testing.assert_allclose(rig.R @ c1 + rig.T, 0.0, atol=1e-15)
    np.testing.assert_allclose(c1, [0.25, 0, 0])
    # A point at depth Z projects with x1 = x0 - d, d = f B / Z - doffs.
    x0_cam = np.array([0.3, -0.2, 3.0])
    p0 = rig.K0 @ x0_cam
    p1 = rig.K1 @ (rig.R @ x0_cam + rig.T)
    d = p0[0] / p0[2] - p1[0] / p1[2]
    assert d == pytest.approx(float(rig.disparity_from_depth(3.0)), abs=1e-12)
    assert rig.depth_from_disparity(d) == pytest.approx(3.0, rel=1e-12)


def test_mesh_file_matches_the_canonical_primitive(truth_of, tmp_path):
    """A [-1, 1]^3 box saved as OBJ, PLY and GLB casts the same truth as ``cube``."""
    pose = affine((0.5, 0.4, 0.3), (0.1, -0.1, 3.0), rotation_xyz(0.4, 0.5, 0.1))
    rig = rig_dict()
    _, ref0, ref1 = truth_of(scene_dict(rig, [{"name": "c", "shape": {"type": "cube"},
                                               "to_world": pose}]))
    box = trimesh.creation.box(extents=(2, 2, 2))
    for ext in ("obj", "ply", "glb"):
        box.export(tmp_path / f"box.{ext}")
        data = scene_dict(rig, [{"name": "c", "shape": {"type": "mesh", "path": f"box.{ext}"},
                                 "to_world": pose}])
        spec = SceneSpec.from_dict(data, base_dir=tmp_path)
        r = ground_truth(spec, SampleAssets(spec, tmp_path))
        for ref, view in ((ref0, 0), (ref1, 1)):
            got = r.truth(view)
            np.testing.assert_array_equal(got.masks, ref.masks)
            both = np.isfinite(ref.depth)
            np.testing.assert_allclose(got.disparity[both], ref.disparity[both], atol=1e-4)
