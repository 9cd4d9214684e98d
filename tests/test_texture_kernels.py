"""The fast texture kernels against direct formulations of what they compute: value noise
against its smoothstep-bilinear formula evaluated texel by texel, ``x - floor(x)``
against numpy's ``x % 1.0``, the HSV conversions against scikit-image, the dead-leaves
raster against a painter that tests every texel against every disc, and the Voronoi
cells against a tree query of every texel. Equality is exact (same float64 bits), which
is what keeps sampled textures byte-identical."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree
from skimage.color import hsv2rgb, rgb2hsv

from scenes.textures.cells import first_disc, voronoi_cells
from scenes.textures.hsv import hsv_to_rgb, rgb_to_hsv
from scenes.textures.noise import value_noise
from scenes.textures.planes import frac


def lattice_cell(i: int, cells: int, res: int) -> tuple[int, int, float]:
    """Texel i's lattice cell, the next one (periodic) and the smoothstep of its offset."""
    c = i * cells / res
    k = math.floor(c)
    f = c - k
    return k, (k + 1) % cells, f * f * (3 - 2 * f)


def noise_by_texel(res: int, period: float, octaves: int, seed: int) -> np.ndarray:
    """value_noise's definition, one texel at a time in Python floats."""
    rng = np.random.default_rng(seed)
    total = np.zeros((res, res))
    weight_sum = 0.0
    for octave in range(octaves):
        cells = max(1, round(1.0 / (period / 2**octave)))
        lattice = rng.random((cells, cells))
        w = 0.5**octave
        for y in range(res):
            j0, j1, fy = lattice_cell(y, cells, res)
            for x in range(res):
                k0, k1, fx = lattice_cell(x, cells, res)
                top = lattice[j0, k0] * (1 - fx) + lattice[j0, k1] * fx
                bottom = lattice[j1, k0] * (1 - fx) + lattice[j1, k1] * fx
                total[y, x] = total[y, x] + w * (top * (1 - fy) + bottom * fy)
        weight_sum += w
    return total / weight_sum


@pytest.mark.parametrize(("res", "period", "octaves"), [
    (16, 0.25, 3),   # fewer cells than texels
    (24, 0.3, 5),    # up to 53 cells: more cells than texels
    (9, 1.0, 2),     # one cell, then two
    (20, 0.07, 1),   # 14 cells, res not a multiple
])
def test_value_noise_is_its_formula_texel_by_texel(res, period, octaves):
    fast = value_noise(res, period, octaves, np.random.default_rng(5))
    assert np.array_equal(fast, noise_by_texel(res, period, octaves, 5))


def test_value_noise_blocks_do_not_change_the_sum(monkeypatch):
    import scenes.textures.noise as noise

    whole = value_noise(40, 0.1, 4, np.random.default_rng(2))
    monkeypatch.setattr(noise, "NOISE_BLOCK", 7 * 40)  # 7-row blocks, the last one short
    assert np.array_equal(noise.value_noise(40, 0.1, 4, np.random.default_rng(2)), whole)


def test_frac_is_numpys_remainder_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 1e3, 5000), rng.uniform(-2, 2, 5000),
                        np.arange(-50, 50) * 0.5, [-1e-20, 1e-300, -5e-324, -0.0, 0.0,
                                                   2.0**52 + 0.5, -(2.0**52) + 1, 1 - 2**-53,
                                                   -(2**-53), 7.0, -7.0]])
    assert frac(x).tobytes() == np.remainder(x, 1.0).tobytes()
    k = np.arange(-9.0, 10.0)
    assert np.array_equal(2 * frac(k / 2), k % 2)


def hsv_cases() -> np.ndarray:
    """(3, 40, 40) RGB planes in [0, 1] with ties between channels, greys, zeros and ones."""
    rng = np.random.default_rng(3)
    rgb = rng.random((3, 40, 40))
    rgb[:, :10] = np.round(rgb[:, :10] * 4) / 4  # ties between channels, greys, 0 and 1
    rgb[:, 10:14] = rgb[:1, 10:14]  # exact greys
    ties = [[1, .5, 1], [.5, 1, 1], [1, 1, .5], [.3, .7, .7], [.7, .3, .7], [.7, .7, .3]]
    rgb[:, 14, :6] = np.transpose(ties)  # two channels share the largest value
    rgb[0, rgb.max(0) == 0] = 0.5  # no black texel (that is the other path)
    return rgb


@pytest.mark.parametrize("black", [False, True])  # black texels: scikit-image's own path
def test_rgb_to_hsv_is_scikit_images(black):
    rgb = hsv_cases()
    rgb[:, 0, 0] = 1e-300  # tiny but positive
    if black:
        rgb[:, 20:22] = 0.0
    want = rgb2hsv(np.ascontiguousarray(np.moveaxis(rgb, 0, -1)))
    got = np.stack(rgb_to_hsv(rgb), -1)
    assert got.tobytes() == want.tobytes()
    assert (want[..., 1] == 0).any() and (want[..., 2] == 1).any()  # greys and full values


def test_hsv_to_rgb_is_scikit_images():
    hsv = np.moveaxis(hsv_cases(), 0, -1).copy()
    hsv[:5, :, 0] = 1.0  # hue 1 is sector 6, which wraps to 0
    hsv[5:8, :, 1] = 0.0
    want = hsv2rgb(hsv)
    got = np.moveaxis(hsv_to_rgb(hsv[..., 0], hsv[..., 1], hsv[..., 2]), 0, -1)
    assert np.ascontiguousarray(got).tobytes() == want.tobytes()


def first_disc_by_texel(cx, cy, radii, res: int) -> np.ndarray:
    """Each texel tested against each disc's bounding box and circle, painted back to
    front so that the first disc holding a texel is the one left."""
    front = np.full(res * res, len(cx))
    y, x = np.divmod(np.arange(res * res), res)
    for k in reversed(range(len(cx))):
        x0, x1 = max(0, int(cx[k] - radii[k])), min(res, int(cx[k] + radii[k]) + 1)
        y0, y1 = max(0, int(cy[k] - radii[k])), min(res, int(cy[k] + radii[k]) + 1)
        box = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
        circle = (y + 0.5 - cy[k]) ** 2 + (x + 0.5 - cx[k]) ** 2 <= radii[k] * radii[k]
        front[box & circle] = k
    return front


@pytest.mark.parametrize(("res", "n", "lo", "hi"), [
    (48, 300, 0.5, 3.0),    # small discs: some texels stay bare
    (40, 400, 2.0, 30.0),   # large ones: covered early, the rest skipped
    (31, 50, 0.5, 0.8),     # discs of about a texel, centres near texel edges
    (24, 2000, 0.5, 12.0),  # many runs
])
def test_first_disc_is_a_texel_by_texel_painter(res, n, lo, hi):
    rng = np.random.default_rng(n)
    radii = rng.uniform(lo, hi, n)
    cx, cy = rng.uniform(0, res, n), rng.uniform(0, res, n)
    cx[:10] = np.floor(cx[:10]) + 0.5  # centres on texel centres and texel edges
    cy[10:20] = np.floor(cy[10:20])
    radii[20:30] = np.hypot(0.5, 1.5)  # radii that pass exactly through texel centres
    assert np.array_equal(first_disc(cx, cy, radii, res), first_disc_by_texel(cx, cy, radii, res))


@pytest.mark.parametrize(("res", "sites", "edge"), [
    (96, 12, 0.01),   # large cells: most blocks filled without a query
    (64, 300, 0.0),   # small cells, no borders
    (50, 40, 0.05),   # wide borders, res not a power of two
    (7, 2, 0.2),      # tinier than a block
])
def test_voronoi_cells_are_the_trees_answer_for_every_texel(res, sites, edge):
    tree = cKDTree(np.random.default_rng(sites).random((sites, 2)))
    c = (np.arange(res) + 0.5) / res
    u, v = np.meshgrid(c, c)
    dist, idx = tree.query(np.stack([u.ravel(), v.ravel()], 1), k=2)
    nearest, border = voronoi_cells(tree, res, edge)
    assert np.array_equal(nearest.ravel(), idx[:, 0])
    assert np.array_equal(border.ravel(), (dist[:, 1] - dist[:, 0]) < edge)
