"""Images and ground truth agree: photometric warp and projection of the rendered views."""

from __future__ import annotations

import numpy as np
from conftest import affine, rig_dict, rotation_xyz, scene_dict
from scipy import ndimage

from render.masks import Mask, has
from render.mitsuba.renderer import MitsubaRenderer
from render.pipeline import ground_truth
from scenes.spec import SceneSpec

LAMBERT = {"roughness": 1.0, "specular": 0.0, "metallic": 0.0}


def textured(color, seed):
    return {"base_color": color, **LAMBERT,
            "texture": {"type": "noise", "scale": 0.04, "seed": seed, "octaves": 2,
                        "amplitude": 0.8}}


def test_warping_right_image_by_disparity_reproduces_left():
    objects = [
        {"name": "wall", "shape": {"type": "rectangle"},
         "to_world": affine((3, 3, 1), (0, 0, 4.0), rotation_xyz(0.2, -0.5, 0)),
         "material": textured([0.7, 0.6, 0.5], 1)},
        {"name": "ball", "shape": {"type": "sphere"},
         "to_world": affine((0.5,) * 3, (-0.2, 0.1, 2.2)),
         "material": textured([0.4, 0.7, 0.5], 2)},
    ]
    spec = SceneSpec.from_dict(scene_dict(rig_dict(width=160, height=120, f=140.0,
                                                   baseline=0.15, doffs=2.0), objects, spp=256))
    r = MitsubaRenderer(spec)
    im0, im1 = r.render_view(0), r.render_view(1)
    t0 = ground_truth(spec, images=r).truth(0)
    h, w = t0.disparity.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    x1 = u - t0.disparity  # x1 = x0 - d, in pixel-index units (centres cancel)
    warped = np.stack([ndimage.map_coordinates(im1[..., c], [v, x1], order=1, mode="nearest")
                       for c in range(3)], -1)
    good = (has(t0.masks, Mask.VALID) & ~has(t0.masks, Mask.OCCLUDED)
            & ~has(t0.masks, Mask.OUT_OF_VIEW) & ~has(t0.masks, Mask.EDGE)
            & (x1 >= 1) & (x1 <= w - 2))
    assert good.mean() > 0.5
    mae_warp = np.abs(warped - im0)[good].mean()
    mae_none = np.abs(im1 - im0)[good].mean()
    assert mae_none > 5 * mae_warp, (mae_none, mae_warp)
    # A disparity off by one pixel is clearly worse: the check is sensitive.
    off = np.stack([ndimage.map_coordinates(im1[..., c], [v, x1 + 1], order=1, mode="nearest")
                    for c in range(3)], -1)
    assert np.abs(off - im0)[good].mean() > 2 * mae_warp


def coverage_centroid(weights: np.ndarray) -> tuple[float, float]:
    v, u = np.mgrid[0:weights.shape[0], 0:weights.shape[1]] + 0.5
    return (weights * u).sum() / weights.sum(), (weights * v).sum() / weights.sum()


def test_rendered_silhouette_sits_where_ground_truth_puts_it():
    """A black ball against a uniform sky: the rendered coverage and the ray-cast
    silhouette share their centroid in both views (principal points, doffs, fov)."""
    ball = {"name": "ball", "shape": {"type": "sphere"},
            "to_world": affine((0.35,) * 3, (0.3, -0.2, 3.0)),
            "material": {"base_color": [0, 0, 0], **LAMBERT}}
    rig = rig_dict(width=128, height=96, f=110.0, cx=58.7, cy=51.2, doffs=6.3, baseline=0.2)
    r = MitsubaRenderer(SceneSpec.from_dict(scene_dict(rig, [ball], spp=256)))
    truth = ground_truth(r.spec, images=r)
    for view in (0, 1):
        coverage = 1.0 - r.render_view(view)[..., 1]  # sky radiance is exactly 1
        valid = has(truth.truth(view).masks, Mask.VALID).astype(float)
        got, want = coverage_centroid(coverage), coverage_centroid(valid)
        assert abs(coverage.sum() - valid.sum()) < 0.01 * valid.sum()
        np.testing.assert_allclose(got, want, atol=0.05)
