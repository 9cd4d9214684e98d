"""File formats: PFM (read by OpenCV, real Middlebury files), EXR, KITTI PNG, masks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import real_data

from render.io import (
    read_exr,
    read_kitti_disparity,
    read_pfm,
    read_png,
    write_exr,
    write_kitti_disparity,
    write_pfm,
    write_png_srgb,
    write_png_u16,
)
from render.masks import Mask, nocc_from_masks
from scenes.colour import linear_to_srgb, srgb_to_linear
from scenes.errors import SpecError


@pytest.mark.parametrize("shape", [(7, 11), (5, 4, 3)])
def test_pfm_we_write_is_read_by_opencv(tmp_path, shape):
    rng = np.random.default_rng(0)
    data = rng.normal(size=shape).astype(np.float32) * 50
    data.flat[3] = np.inf
    path = tmp_path / "x.pfm"
    write_pfm(path, data)
    cv = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if len(shape) == 3:
        cv = cv[..., ::-1]  # OpenCV returns BGR
    np.testing.assert_array_equal(cv, data)
    np.testing.assert_array_equal(read_pfm(path), data)
    raw = path.read_bytes()
    assert raw.startswith(b"Pf\n" if len(shape) == 2 else b"PF\n")
    # Rows are stored bottom-up: the first float of the body is the last row's first.
    body = np.frombuffer(raw[-data.size * 4:], "<f4")
    assert body[0] == data.reshape(shape[0], -1)[-1, 0]


def test_pfm_big_endian_is_read(tmp_path):
    data = np.arange(12, dtype=np.float32).reshape(3, 4)
    path = tmp_path / "be.pfm"
    path.write_bytes(b"Pf\n4 3\n1.0\n" + data[::-1].astype(">f4").tobytes())
    np.testing.assert_array_equal(read_pfm(path), data)


def test_corrupt_pfm_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.pfm"
    path.write_bytes(b"Pf\n4 3\n-1.0\n" + b"\0" * 10)
    with pytest.raises(SpecError, match="truncated"):
        read_pfm(path)
    path.write_bytes(b"P6\n1 1\n255\n\0\0\0")
    with pytest.raises(SpecError, match="bad header"):
        read_pfm(path)


@pytest.mark.parametrize("scene", ["Adirondack", "ArtL", "Teddy"])
def test_real_middlebury_disparity(scene):
    folder = real_data("MiddEval3", "trainingQ", scene)
    disp = read_pfm(folder / "disp0GT.pfm")
    # Middlebury writes scale -1/255; like Middlebury's and SceneFlow's own readers we
    # take the sign (byte order) only, while OpenCV also divides by the magnitude.
    scale = float((folder / "disp0GT.pfm").read_bytes().split(b"\n")[2])
    cv = cv2.imread(str(folder / "disp0GT.pfm"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_allclose(disp, cv * abs(scale), rtol=1e-6)
    im = read_png(folder / "im0.png")
    assert disp.shape == im.shape[:2]
    known = np.isfinite(disp)
    assert 0.5 < known.mean() < 1.0 and np.isinf(disp[~known]).all()  # inf = unknown
    from render.rig import read_calib_txt

    _, extras = read_calib_txt(folder / "calib.txt")
    # The values lie in the file's own declared disparity range [vmin, vmax].
    assert extras["vmin"] - 1 <= disp[known].min() < disp[known].max() <= extras["vmax"] + 1
    # Unknown pixels are exactly the ones the nocc mask calls invalid.
    nocc = read_png(folder / "mask0nocc.png")
    assert np.all(nocc[~known] == 0)


def test_exr_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    z = rng.uniform(1, 9, (6, 5)).astype(np.float32)
    z[0, 0] = np.inf
    ids = rng.integers(0, 2**31, (6, 5)).astype(np.uint32)
    write_exr(tmp_path / "d.exr", {"Z": z, "N.X": -z, "instance": ids})
    back = read_exr(tmp_path / "d.exr")
    assert set(back) == {"Z", "N.X", "instance"}
    np.testing.assert_array_equal(back["Z"], z)
    np.testing.assert_array_equal(back["N.X"], -z)
    assert back["instance"].dtype == np.uint32
    np.testing.assert_array_equal(back["instance"], ids)


def test_kitti_png_round_trip(tmp_path):
    d = np.array([[0.0, 1.5, 100.25], [255.9, 3.0039, 7.0]], np.float32)
    valid = np.array([[True, True, True], [True, True, False]])
    write_kitti_disparity(tmp_path / "k.png", d, valid)
    back, back_valid = read_kitti_disparity(tmp_path / "k.png")
    np.testing.assert_array_equal(back_valid, valid & (d > 0))
    assert np.abs(back - d)[back_valid].max() <= 0.5 / 256 + 1e-7
    assert np.all(back[~back_valid] == 0)
    assert cv2.imread(str(tmp_path / "k.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint16


@pytest.mark.parametrize("year,folder,left", [("2015", "disp_occ_0", "image_2"),
                                              ("2012", "disp_occ", "colored_0")])
def test_real_kitti_disparity(year, folder, left):
    root = real_data("KITTI", year, "training")
    for name in ("000000_10.png", "000001_10.png"):
        d, valid = read_kitti_disparity(root / folder / name)
        raw = cv2.imread(str(root / folder / name), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(d, raw.astype(np.float32) / 256.0)
        assert d.shape == read_png(root / left / name).shape[:2]
        assert 0.15 < valid.mean() < 0.4  # sparse LiDAR
        assert 0 < d[valid].min() and d[valid].max() < 256


def test_srgb_transfer_round_trip_and_png(tmp_path):
    x = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(x)), x, atol=1e-12)
    img = np.zeros((2, 3, 3), np.float32)
    img[0, 0] = [0.0031308, 0.5, 1.0]
    img[1, 2] = [2.0, -1.0, 0.2158605]  # -> 128 exactly
    write_png_srgb(tmp_path / "a.png", img)
    got = read_png(tmp_path / "a.png")
    assert got.dtype == np.uint8 and got.shape == (2, 3, 3)
    assert list(got[0, 0]) == [10, 188, 255] and list(got[1, 2]) == [255, 0, 128]


def test_mask_png_and_nocc():
    masks = np.array([[0, Mask.VALID, Mask.VALID | Mask.OCCLUDED,
                       Mask.VALID | Mask.OUT_OF_VIEW | Mask.EDGE, Mask.SKY]], np.uint16)
    np.testing.assert_array_equal(nocc_from_masks(masks), [[0, 255, 128, 128, 0]])


def test_uint16_mask_png_round_trip(tmp_path):
    m = np.array([[0, 1, 1 << 10, 65535]], np.uint16)
    write_png_u16(tmp_path / "m.png", m)
    np.testing.assert_array_equal(read_png(tmp_path / "m.png"), m)


def test_multipart_exr_channels_are_merged(tmp_path):
    import OpenEXR

    z = np.full((3, 4), 2.5, np.float32)
    n = np.full((3, 4), -1.0, np.float32)
    def header():
        return {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    parts = [OpenEXR.Part(header(), {"Z": z}, name="depth"),
             OpenEXR.Part(header(), {"N.X": n}, name="normal")]
    with OpenEXR.File(parts) as f:
        f.write(str(tmp_path / "multi.exr"))
    back = read_exr(tmp_path / "multi.exr")
    np.testing.assert_array_equal(back["Z"], z)
    np.testing.assert_array_equal(back["N.X"], n)
