"""Layer 2 (render/truth/layers.py) against closed forms: a planar mirror's virtual image, a thin
pane, a refracting slab, total internal reflection and the Fresnel weights."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import affine, rig_dict, rotation_xyz, scene_dict

from render.masks import Mask, has
from render.rig import StereoRig
from render.truth.layers import fresnel_dielectric, opaque_eta, schlick
from scenes import material_library as lib
from scenes.placement import facing_camera

TOL_PX = 1e-3
WALL = {"base_color": [0.5, 0.4, 0.3], "texture": {"type": "checker", "scale": 0.1}}


def rays(rig: StereoRig, view: int) -> np.ndarray:
    """(H, W, 3) camera rays K^-1 [u + 0.5, v + 0.5, 1] of a view (z = 1)."""
    v, u = np.mgrid[0:rig.height, 0:rig.width] + 0.5
    return np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(rig.K(view)).T


def plane_depth(rig: StereoRig, view: int, normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Camera-z depth where each pixel ray of ``view`` meets the plane (left frame)."""
    centre = np.array([rig.baseline, 0.0, 0.0]) if view == 1 else np.zeros(3)
    return (normal @ (point - centre)) / (rays(rig, view) @ normal)


def mirrored(x: np.ndarray, normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Point ``x`` reflected about the plane through ``point`` with unit ``normal``."""
    return x - 2.0 * (normal @ (x - point)) * normal


def disparity(rig: StereoRig, z: np.ndarray) -> np.ndarray:
    return rig.fx * rig.baseline / z - rig.doffs


def incidence_cos(rig: StereoRig, view: int, normal: np.ndarray) -> np.ndarray:
    r = rays(rig, view)
    return np.abs(r @ normal) / np.linalg.norm(r, axis=-1)


def test_planar_mirror_layer2_is_the_virtual_image_of_the_wall(truth_of):
    """The mirror image of the wall plane about the mirror plane, met by the primary ray,
    is the virtual point: its disparity is layer 2 in both views (doffs != 0)."""
    a = 0.5
    n_m, c_m = np.array([np.sin(a), 0.0, -np.cos(a)]), np.array([0.0, 0.0, 3.0])
    n_w, c_w = np.array([-1.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    objects = [{"name": "mirror", "shape": {"type": "rectangle"}, "material": lib.mirror()
                .model_dump(mode="json"), "to_world": affine((4, 4, 1), c_m, facing_camera(n_m))},
               {"name": "wall", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((20, 20, 1), c_w, facing_camera(n_w))}]
    rig_d = rig_dict(f=120.0, doffs=1.5)
    renderer, *views = truth_of(scene_dict(rig_d, objects))
    rig = renderer.rig
    virtual_n = n_w - 2.0 * (n_m @ n_w) * n_m
    virtual_c = mirrored(c_w, n_m, c_m)
    for view, truth in enumerate(views):
        layer = truth.layer2
        assert has(truth.masks, Mask.SPECULAR).all() and layer.valid.all()
        expected = disparity(rig, plane_depth(rig, view, virtual_n, virtual_c))
        assert np.abs(layer.disparity - expected).max() < TOL_PX
        # the virtual wall lies behind the mirror: smaller disparity than layer 1
        assert (layer.disparity < truth.disparity - 0.1).all()
        # a mirror (metallic 1, base colour 0.95): Schlick at that incidence
        np.testing.assert_allclose(layer.weight, schlick(incidence_cos(rig, view, n_m), 0.95),
                                   atol=1e-6)


def test_thin_pane_layer2_is_the_background_disparity(truth_of):
    n_p = np.array([0.3, 0.1, -1.0]) / np.linalg.norm([0.3, 0.1, -1.0])
    objects = [{"name": "pane", "shape": {"type": "rectangle"},
                "material": lib.glass_pane().model_dump(mode="json"),
                "to_world": affine((0.5, 0.4, 1), (0.1, 0.0, 2.0), facing_camera(n_p))},
               {"name": "wall", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((10, 10, 1), (0, 0, 5.0), facing_camera([0, 0, -1]))}]
    renderer, *views = truth_of(scene_dict(rig_dict(), objects))
    rig = renderer.rig
    for view, truth in enumerate(views):
        pane = truth.instance == 1
        assert pane.sum() > 200 and np.all(has(truth.masks[pane], Mask.TRANSPARENT))
        layer = truth.layer2
        assert layer.valid[pane].all() and not layer.valid[~pane].any()
        assert np.abs(layer.disparity[pane] - disparity(rig, 5.0)).max() < TOL_PX
        assert np.all(layer.weight[~pane] == 0) and np.all(layer.disparity[~pane] == 0)
        r = fresnel_dielectric(incidence_cos(rig, view, n_p)[pane], 1.5)
        np.testing.assert_allclose(layer.weight[pane], (1 - r) / (1 + r), atol=1e-6)


def test_solid_slab_refracts_in_and_out_as_snell_says(truth_of):
    """A glass slab (faces z0, z0 + h) before a wall at zw: the unfolded path has depth
    z0 + h cos_i / cos_t + (zw - z0 - h); the weight is (1 - F) at both faces."""
    z0, h, zw, n = 2.0, 0.4, 6.0, 1.5
    objects = [{"name": "slab", "shape": {"type": "cube"},
                "material": lib.glass().model_dump(mode="json"),
                # turned about z, so that no pixel ray runs along a face's triangle diagonal
                "to_world": affine((5, 5, h / 2), (0, 0, z0 + h / 2), rotation_xyz(0, 0, 0.3))},
               {"name": "wall", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((20, 20, 1), (0, 0, zw), facing_camera([0, 0, -1]))}]
    renderer, *views = truth_of(scene_dict(rig_dict(), objects))
    rig = renderer.rig
    for view, truth in enumerate(views):
        cos_i = incidence_cos(rig, view, np.array([0.0, 0.0, 1.0]))
        cos_t = np.sqrt(1 - (1 - cos_i**2) / n**2)
        expected = disparity(rig, z0 + h * cos_i / cos_t + (zw - z0 - h))
        layer = truth.layer2
        np.testing.assert_allclose(truth.depth, z0, rtol=1e-6)
        assert has(truth.masks, Mask.TRANSPARENT).all() and layer.valid.all()
        assert np.abs(layer.disparity - expected).max() < TOL_PX
        weight = (1 - fresnel_dielectric(cos_i, n)) * (1 - fresnel_dielectric(cos_t, 1 / n))
        np.testing.assert_allclose(layer.weight, weight, atol=1e-6)


def test_total_internal_reflection_leaves_layer2_invalid(truth_of):
    """Looking out of glass (a one-sided solid dielectric whose normal points away from
    the camera): beyond the critical angle, no light leaves; layer 2 is invalid there."""
    b = 0.75
    n_g = np.array([np.sin(b), 0.0, np.cos(b)])
    objects = [{"name": "glass", "shape": {"type": "rectangle"},
                "material": lib.glass().model_dump(mode="json"),
                "to_world": affine((6, 6, 1), (0, 0, 2.0), facing_camera(n_g))},
               {"name": "wall", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((60, 60, 1), (0, 0, 8.0), facing_camera([0, 0, -1]))}]
    renderer, left, _ = truth_of(scene_dict(rig_dict(), objects))
    sin_i = np.sqrt(1 - incidence_cos(renderer.rig, 0, n_g) ** 2)
    layer = left.layer2
    clear = np.abs(sin_i - 1 / 1.5) > 1e-3
    assert (sin_i > 1 / 1.5).sum() > 500 and (sin_i < 1 / 1.5).sum() > 500
    np.testing.assert_array_equal(layer.valid[clear], (sin_i < 1 / 1.5)[clear])
    assert np.all(layer.weight[~layer.valid] == 0) and np.all(layer.disparity[~layer.valid] == 0)


@pytest.mark.parametrize("n", [1.1, 1.33, 1.5, 2.4])
def test_fresnel_at_normal_incidence(n):
    r0 = ((n - 1) / (n + 1)) ** 2
    assert fresnel_dielectric(np.array([1.0]), n)[0] == pytest.approx(r0, rel=1e-12)
    # reciprocity: the same interface seen from the other side
    assert fresnel_dielectric(np.array([1.0]), 1 / n)[0] == pytest.approx(r0, rel=1e-12)
    assert fresnel_dielectric(np.array([0.0]), n)[0] == pytest.approx(1.0)
    assert fresnel_dielectric(np.array([0.5]), 1 / n)[0] <= 1.0


def test_dielectric_reflection_weight_at_normal_incidence(truth_of):
    """A smooth opaque dielectric (SPECULAR) facing the camera: on the optical axis the
    weight is ((n - 1) / (n + 1))^2 for the IOR its ``specular`` gives."""
    specular = 0.7
    n = opaque_eta(specular)
    assert ((n - 1) / (n + 1)) ** 2 == pytest.approx(0.08 * specular)
    paint = {"base_color": [0.6, 0.1, 0.1], "roughness": 0.02, "specular": specular}
    objects = [{"name": "paint", "shape": {"type": "rectangle"}, "material": paint,
                "to_world": affine((5, 5, 1), (0, 0, 3.0), facing_camera([0, 0, -1]))},
               {"name": "behind", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((20, 20, 1), (0, 0, -2.0), facing_camera([0, 0, 1]))}]
    rig = rig_dict(width=96, height=72, cx=48.5, cy=36.5)  # pixel (48, 36) on the axis
    renderer, left, _ = truth_of(scene_dict(rig, objects))
    layer = left.layer2
    assert left.masks[36, 48] & Mask.SPECULAR
    assert layer.weight[36, 48] == pytest.approx(((n - 1) / (n + 1)) ** 2, abs=1e-7)
    # the camera's own wall, seen in the paint: virtual depth 3 + 5
    assert layer.disparity[36, 48] == pytest.approx(disparity(renderer.rig, 8.0), abs=TOL_PX)


def test_only_specular_and_transparent_pixels_get_a_second_layer(truth_of):
    objects = [{"name": "ball", "shape": {"type": "sphere"},
                "material": lib.polished_metal(np.random.default_rng(0)).model_dump(mode="json"),
                "to_world": affine((0.6,) * 3, (0, 0, 3.0))},
               {"name": "wall", "shape": {"type": "rectangle"}, "material": WALL,
                "to_world": affine((3, 3, 1), (0, 0, 5.0), facing_camera([0, 0, -1]))}]
    _, left, _ = truth_of(scene_dict(rig_dict(), objects))
    layered = has(left.masks, Mask.SPECULAR) | has(left.masks, Mask.TRANSPARENT)
    layer = left.layer2
    assert layered.sum() > 300 and (layered == (left.instance == 1)).all()
    assert not layer.valid[~layered].any() and np.all(layer.weight[~layered] == 0)
    assert np.all(layer.weight[layered] > 0.5)
    # the ball reflects the wall only near its silhouette; its centre sees the sky
    assert layer.valid[layered].any() and not layer.valid[layered].all()
