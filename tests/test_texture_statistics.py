"""The families' textures cover the statistics of real photographs: the power-spectrum
slope and the colour spread (``train.stats``) of the texture bitmaps that one sample of
each family draws span the range of the real references, scikit-image's photographs
and the built-in Middlebury Motorcycle pair (plus ../shared/data/real when present),
with a share of textures inside that range, not only beyond both ends."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data
from conftest import REAL_DATA, REPO
from PIL import Image

from scenes.colour import linear_to_srgb
from scenes.families import FAMILIES, load_family_config, sample_scene
from scenes.textures import texture_image
from train.stats import colour_spread, spectrum_slope

#: scikit-image photographs of everyday scenes (not micrographs, sky maps or charts).
PHOTOS = ("astronaut", "coffee", "chelsea", "rocket")
#: Texels of the bitmaps measured (the families draw 512; a quarter of it keeps the
#: test quick and measures the same patterns at a quarter of the texel density).
RESOLUTION = 128


def real_images() -> list[np.ndarray]:
    """(H, W, 3) sRGB levels of the real references."""
    images = [getattr(skimage.data, name)().astype(np.float64) for name in PHOTOS]
    images.append(skimage.data.stereo_motorcycle()[0].astype(np.float64))
    for pattern in ("MiddEval3/trainingQ/*/im0.png", "KITTI/*/training/image_2/*.png",
                    "KITTI/2012/training/colored_0/*.png"):
        images += [np.asarray(Image.open(p).convert("RGB"), np.float64)
                   for p in sorted(REAL_DATA.glob(pattern))]
    return images


def family_textures() -> list[np.ndarray]:
    """(res, res, 3) sRGB levels of every texture of sample 0 (seed 11) of each family."""
    out = []
    for family in sorted(FAMILIES):
        cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
        spec, _ = sample_scene(cfg, seed=11, index=0)
        for obj in spec.objects:
            m = obj.material
            if m.texture is not None:
                tex = m.texture.model_copy(update={"resolution": RESOLUTION})
                out.append(255.0 * linear_to_srgb(texture_image(m.model_copy(
                    update={"texture": tex}))))
    return out


@pytest.mark.slow
def test_family_textures_cover_the_real_references():
    real = real_images()
    ours = family_textures()
    assert len(ours) >= 30
    for statistic, inside_share in ((spectrum_slope, 0.05), (colour_spread, 0.2)):
        ref = np.asarray([statistic(x) for x in real])
        values = np.asarray([v for v in map(statistic, ours) if v is not None])
        lo, hi = ref.min(), ref.max()
        assert values.min() <= lo and values.max() >= hi, (statistic.__name__, lo, hi,
                                                            values.min(), values.max())
        inside = np.mean((values >= lo) & (values <= hi))
        assert inside >= inside_share, (statistic.__name__, lo, hi, inside)


def test_statistics_on_known_images():
    """Slope: -2 for a 1/f amplitude spectrum, near 0 for white noise; spread: 0 for
    grey, larger for more colourful images."""
    rng = np.random.default_rng(0)
    n = 512
    fy, fx = np.meshgrid(np.fft.fftfreq(n), np.fft.fftfreq(n), indexing="ij")
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    pink = np.real(np.fft.ifft2(np.fft.fft2(rng.normal(size=(n, n))) / f))
    assert spectrum_slope(pink) == pytest.approx(-2.0, abs=0.1)
    assert spectrum_slope(rng.normal(size=(n, n))) == pytest.approx(0.0, abs=0.1)
    assert spectrum_slope(np.ones((n, n))) is None
    grey = np.repeat(rng.uniform(0, 255, (64, 64, 1)), 3, -1)
    assert colour_spread(grey) < 0.01  # rgb2lab rounding
    colours = rng.uniform(0, 255, (64, 64, 3))
    assert colour_spread(colours) > colour_spread(0.3 * colours + 0.7 * grey) > 5.0
