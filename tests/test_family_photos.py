"""Texture at the pixel (issue 25, item 2): the family defaults put photographs on most of
their textured surfaces (on the pool's own random stream, so geometry, lights and sensor
are as without it): flying and indoor scikit-image's, street the crops of the
environment maps; and photos are sampled as the bilinear, wrapped mapping they promise."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from scipy import ndimage

from scenes.builtin_pools import pool_folder
from scenes.families import load_family_config, sample_scene
from scenes.families.texture_pool import takes_photo
from scenes.photos import photo_image, pool_images, read_photo
from scenes.texture_spec import ImageTexture

CONFIGS = REPO / "configs" / "families"


@pytest.mark.parametrize("family, pool", [("flying", "builtin:scikit-image"),
                                          ("indoor", "builtin:scikit-image"),
                                          ("street", "builtin:environments")])
def test_the_defaults_cover_most_textured_surfaces_with_photos(family, pool):
    cfg = load_family_config(CONFIGS / f"{family}.yaml").at_size(64, 48)
    assert cfg.textures.pool == pool
    plain = cfg.model_copy(update={"textures": None})
    placed = eligible = 0
    for index in range(3):
        spec, params = sample_scene(cfg, seed=11, index=index)
        base, _ = sample_scene(plain, seed=11, index=index)
        assert [(o.shape, o.to_world) for o in spec.objects] == [
            (o.shape, o.to_world) for o in base.objects]
        assert spec.lights == base.lights and spec.sensor == base.sensor
        placed += len(params["textures"])
        eligible += min(len(pool_images(cfg.textures.folder)),
                        sum(takes_photo(o) for o in base.objects))
    assert placed >= 0.7 * eligible > 0


@pytest.mark.parametrize("scale, rotation", [(1.4, 95.0), (2.0, -30.0), (0.01, 10.0)])
def test_a_photo_is_its_bilinear_wrapped_resampling(scale, rotation):
    """Against SciPy's ``map_coordinates`` (order 1, ``grid-wrap``) on the same photo at
    the texel positions the docstring defines; remap's 1/32-pixel weights and float32
    allow a small difference. Scales 1.4 and 2.0 need no reduction of the 512-pixel
    photo (512 texels); 0.01 repeats it 100 times across the texture, its reduced photo
    being OpenCV's area average (the documented rule)."""
    import cv2

    path = pool_images(pool_folder("builtin:scikit-image"))[1]  # brick, 512 x 512
    tex = ImageTexture(type="image", path=str(path), scale=scale, rotation=rotation)
    base = np.array([0.9, 0.8, 0.7])
    img = photo_image(tex, base, None, "t")
    photo = read_photo(path, "t")
    h, w = photo.shape[:2]
    if scale * tex.resolution < w:
        n = round(scale * tex.resolution)
        photo = cv2.resize(photo, (n, n), interpolation=cv2.INTER_AREA)
        h, w = photo.shape[:2]
    c = (np.arange(tex.resolution) + 0.5) / tex.resolution - 0.5
    du, dv = np.meshgrid(c, c)
    a = np.radians(rotation)
    cols = ((np.cos(a) * du + np.sin(a) * dv) / scale + 0.5) * w - 0.5
    rows = (np.cos(a) * dv - np.sin(a) * du) / scale * w + h / 2 - 0.5
    want = np.stack([ndimage.map_coordinates(photo[..., k], [rows, cols], order=1,
                                             mode="grid-wrap") for k in range(3)])
    want *= base[:, None, None]
    assert img.shape == want.shape == (3, tex.resolution, tex.resolution)
    err = np.abs(img - want)
    assert err.mean() < 2e-3 and err.max() < 0.03, (err.mean(), err.max())
