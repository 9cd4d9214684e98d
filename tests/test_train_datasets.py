"""Loaders: the real KITTI / Middlebury samples, and tiny fixtures in each published layout."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from conftest import real_data
from torch.utils.data import Dataset as TorchDataset

from render.corpus.dataset import Dataset
from render.corpus.export import export_dataset
from render.io import (
    read_pfm,
    read_png,
    write_kitti_disparity,
    write_pfm,
    write_png_rgb,
    write_png_u8,
    write_png_u16,
)
from render.masks import Mask, nocc_from_masks
from render.rig import StereoRig, read_calib_txt
from scenes.errors import SpecError
from train.datasets import (
    ETH3D,
    KITTI,
    MiddEval3,
    Middlebury2014,
    Mixture,
    OurCorpus,
    SceneFlow,
    StereoDataset,
    collate,
)
from train.datasets.kitti import DEFAULT_PROJECTIONS

H, W = 12, 16


def image(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (H, W, 3), dtype=np.uint8)


def ramp(offset: float = 0.0) -> np.ndarray:
    """A (H, W) float32 disparity 2 + x / 4 + offset."""
    return (2.0 + np.arange(W, dtype=np.float32)[None].repeat(H, 0) / 4 + offset)


def check_format(sample: dict, shape=(H, W)) -> None:
    """The common sample format (train/datasets/sample.py)."""
    h, w = shape
    for key in ("left", "right"):
        assert sample[key].shape == (3, h, w) and sample[key].dtype == torch.float32
        assert 0 <= sample[key].min() and sample[key].max() <= 255
    assert sample["disparity"].shape == (1, h, w) and sample["disparity"].dtype == torch.float32
    assert sample["valid"].shape == (1, h, w) and sample["valid"].dtype == torch.bool
    assert torch.isfinite(sample["disparity"]).all()
    assert (sample["disparity"][~sample["valid"]] == 0).all()
    assert {k: tuple(v.shape) for k, v in sample["calib"].items()} == {
        "K0": (3, 3), "K1": (3, 3), "R": (3, 3), "T": (3,)}
    assert all(v.dtype == torch.float32 for v in sample["calib"].values())
    if "masks" in sample:
        assert sample["masks"].shape == (1, h, w) and sample["masks"].dtype == torch.int32
        assert torch.equal((sample["masks"] & int(Mask.VALID)) != 0, sample["valid"])
    assert isinstance(sample["name"], str)


# ------------------------------------------------------------------ real benchmarks
@pytest.mark.parametrize("year, left, gt", [(2015, "image_2", "disp_occ_0"),
                                            (2012, "colored_0", "disp_occ")])
def test_real_kitti_scale_valid_fraction_and_default_calibration(year, left, gt):
    root = real_data("KITTI", str(year))
    ds = KITTI(root, year)
    assert len(ds) == 2
    for i, frame in enumerate(("000000_10", "000001_10")):
        s = ds[i]
        raw = read_png(root / "training" / gt / f"{frame}.png")
        check_format(s, raw.shape)
        assert s["name"] == f"kitti{year}/{frame}"
        assert 0.15 <= s["valid"].float().mean() <= 0.40
        np.testing.assert_array_equal(s["valid"][0].numpy(), raw > 0)
        np.testing.assert_array_equal(s["disparity"][0].numpy(), raw / np.float32(256))
        assert 0 < s["disparity"][s["valid"]].min() and s["disparity"].max() < 256
        np.testing.assert_array_equal(s["left"].permute(1, 2, 0).numpy(),
                                      read_png(root / "training" / left / f"{frame}.png"))
        # no calib folder in the samples: frame 000000's calibration of that year
        p2 = np.array(DEFAULT_PROJECTIONS[year][0])
        np.testing.assert_allclose(s["calib"]["K0"][0].numpy(), [p2[0, 0], 0, p2[0, 2] + 0.5])
        assert -0.545 < s["calib"]["T"][0] < -0.53 and abs(s["calib"]["T"][1]) < 0.005


def test_real_middeval3_inf_is_invalid_and_disparities_within_calib_range():
    root = real_data("MiddEval3")
    ds = MiddEval3(root, "Q")
    assert [s.rsplit("/", 1)[1] for s in (ds[i]["name"] for i in range(len(ds)))] == [
        "Adirondack", "ArtL", "Teddy"]
    for i in range(len(ds)):
        s = ds[i]
        folder = root / "trainingQ" / s["name"].rsplit("/", 1)[1]
        raw = read_pfm(folder / "disp0GT.pfm")
        rig, extras = read_calib_txt(folder / "calib.txt")
        check_format(s, raw.shape)
        assert np.isinf(raw).any()
        np.testing.assert_array_equal(s["valid"][0].numpy(), np.isfinite(raw))
        d = s["disparity"][s["valid"]]
        assert extras["vmin"] <= d.min() and d.max() <= extras["vmax"]
        nocc = read_png(folder / "mask0nocc.png")
        occluded = (s["masks"][0] & int(Mask.OCCLUDED)) != 0
        np.testing.assert_array_equal(occluded.numpy(), nocc == 128)
        np.testing.assert_allclose(s["calib"]["K0"].numpy(), rig.K0, rtol=1e-6)
        np.testing.assert_allclose(s["calib"]["K1"][0, 2] - s["calib"]["K0"][0, 2],
                                   extras["doffs"], atol=1e-4)
        np.testing.assert_allclose(s["calib"]["T"].numpy(),
                                   [-extras["baseline"] / 1000, 0, 0], rtol=1e-6)


# ----------------------------------------------------------------------- our layout
RIG = StereoRig(W, H, 20.0, 20.0, 8.0, 6.0, 0.1, doffs=1.0)


def write_ours(root, n: int = 2) -> None:
    """``n`` finished samples (a sky band in rows 0-1, an occluded column 3, a specular
    block) and one failed manifest line, in our native layout."""
    ds = Dataset(root)
    ds.create({"config": {"family": "fixture"}, "seed": 0})
    for i in range(n):
        folder = ds.sample_dir(i)
        folder.mkdir(parents=True)
        masks = np.full((H, W), int(Mask.VALID), np.uint16)
        masks[:2] = int(Mask.SKY)
        masks[2:, 3] |= int(Mask.OCCLUDED)
        masks[6:9, 10:13] |= int(Mask.SPECULAR)
        disp = np.where(masks & int(Mask.VALID), ramp(i), 0).astype(np.float32)
        write_png_rgb(folder / "im0.png", image(2 * i))
        write_png_rgb(folder / "im1.png", image(2 * i + 1))
        for view in (0, 1):
            write_pfm(folder / f"disp{view}.pfm", disp)
            write_png_u16(folder / f"masks{view}.png", masks)
        write_png_u8(folder / "mask0nocc.png", nocc_from_masks(masks))
        RIG.write_calib_json(folder / "calib.json")
        RIG.write_calib_txt(folder / "calib.txt", ndisp=8)
        ds.append(ds.entry_for(i, {"family": "fixture"}))
    ds.append({"index": n, "id": f"{n:06d}", "status": "failed", "error": "fixture"})


def test_our_corpus_reads_ok_samples_with_masks_and_calibration(tmp_path):
    write_ours(tmp_path / "corpus")
    ds = OurCorpus(tmp_path / "corpus")
    assert len(ds) == 2
    s = ds[1]
    check_format(s)
    assert s["name"] == "ours/corpus/000001"
    assert not s["valid"][0, :2].any() and s["valid"][0, 2:].all()
    np.testing.assert_allclose(s["disparity"][0, 2:].numpy(), ramp(1)[2:])
    np.testing.assert_array_equal(s["left"].permute(1, 2, 0).numpy(), image(2))
    assert ((s["masks"][0, 6:9, 10:13] & int(Mask.SPECULAR)) != 0).all()
    np.testing.assert_allclose(s["calib"]["K1"].numpy(), RIG.K1)
    np.testing.assert_allclose(s["calib"]["T"].numpy(), [-0.1, 0, 0])


def test_our_corpus_refuses_a_folder_without_dataset_json(tmp_path):
    with pytest.raises(SpecError, match=r"dataset\.json"):
        OurCorpus(tmp_path)


def test_exported_corpus_reads_back_through_every_benchmark_loader(tmp_path):
    """Our corpus exported to SceneFlow, MiddEval3 and KITTI layouts gives the same
    images and disparities through those loaders."""
    write_ours(tmp_path / "corpus", n=1)
    ours = OurCorpus(tmp_path / "corpus")[0]
    for layout in ("sceneflow", "middlebury", "kitti"):
        export_dataset(tmp_path / "corpus", layout, tmp_path / layout)
    loaded = {"sceneflow": SceneFlow(tmp_path / "sceneflow")[0],
              "middlebury": MiddEval3(tmp_path / "middlebury", "F")[0],
              "kitti": KITTI(tmp_path / "kitti", 2015)[0]}
    for name, s in loaded.items():
        check_format(s)
        assert torch.equal(s["left"], ours["left"]) and torch.equal(s["right"], ours["right"])
        assert torch.equal(s["valid"], ours["valid"]), name
        torch.testing.assert_close(s["disparity"], ours["disparity"], atol=1 / 512, rtol=0)
    torch.testing.assert_close(loaded["middlebury"]["calib"], ours["calib"])
    assert torch.equal(loaded["middlebury"]["masks"] & int(Mask.OCCLUDED),
                       ours["masks"] & int(Mask.OCCLUDED))


# ------------------------------------------------------------------------ SceneFlow
SCENEFLOW_FRAMES = {("FlyingThings3D", "TRAIN/A/0000", "0006"), ("FlyingThings3D",
                    "TEST/B/0001", "0007"), ("Monkaa", "eating_x2", "0000"),
                    ("Driving", "15mm_focallength/scene_forwards/fast", "0001")}


def write_sceneflow(root) -> None:
    for k, (subset, rel, frame) in enumerate(sorted(SCENEFLOW_FRAMES)):
        for p, side in itertools.product(("finalpass", "cleanpass"), ("left", "right")):
            folder = root / subset / f"frames_{p}" / rel / side
            folder.mkdir(parents=True, exist_ok=True)
            write_png_rgb(folder / f"{frame}.png", image(10 * k + (side == "right")))
        disp = ramp(k)
        disp[0, 0], disp[0, 1] = np.inf, -1.0
        for side in ("left", "right"):
            (root / subset / "disparity" / rel / side).mkdir(parents=True, exist_ok=True)
            write_pfm(root / subset / "disparity" / rel / side / f"{frame}.pfm", disp)


def test_sceneflow_splits_passes_and_documented_camera(tmp_path):
    write_sceneflow(tmp_path)
    train = SceneFlow(tmp_path)
    assert [train[i]["name"] for i in range(len(train))] == [
        "sceneflow/FlyingThings3D/finalpass/TRAIN/A/0000/0006",
        "sceneflow/Monkaa/finalpass/eating_x2/0000",
        "sceneflow/Driving/finalpass/15mm_focallength/scene_forwards/fast/0001"]
    assert len(SceneFlow(tmp_path, split="TEST")) == 1
    assert len(SceneFlow(tmp_path, passes=("finalpass", "cleanpass"), split=None)) == 8
    assert len(SceneFlow(tmp_path, subsets=("Monkaa",), passes=("cleanpass",))) == 1
    for s in (train[i] for i in range(3)):
        check_format(s)
        k = sorted(SCENEFLOW_FRAMES).index(next(f for f in SCENEFLOW_FRAMES
                                                 if f[0] in s["name"] and f[2] in s["name"]))
        np.testing.assert_array_equal(s["right"].permute(1, 2, 0).numpy(), image(10 * k + 1))
        assert not s["valid"][0, 0, :2].any() and s["valid"][0, 1:].all()
        np.testing.assert_allclose(s["disparity"][0, 1:].numpy(), ramp(k)[1:])
        f = 450.0 if "Driving" in s["name"] else 1050.0
        np.testing.assert_allclose(s["calib"]["K0"].numpy(),
                                   [[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])
        assert torch.equal(s["calib"]["K1"], s["calib"]["K0"])
        np.testing.assert_allclose(s["calib"]["T"].numpy(), [-1, 0, 0])


def test_sceneflow_errors_name_the_problem(tmp_path):
    with pytest.raises(SpecError, match="frames_finalpass"):
        SceneFlow(tmp_path)
    with pytest.raises(ValueError, match="passes"):
        SceneFlow(tmp_path, passes=("final",))


# ---------------------------------------------------------------------------- KITTI
P_LEFT = np.array([[700.0, 0, 600.0, 42.0], [0, 700.0, 180.0, 0.35], [0, 0, 1, 0.004]])
P_RIGHT = np.array([[700.0, 0, 600.0, -336.0], [0, 700.0, 180.0, 2.1], [0, 0, 1, 0.003]])


def write_kitti(root, year: int) -> None:
    names = {2015: ("image_2", "image_3", "disp_occ_0", "disp_noc_0", "calib_cam_to_cam"),
             2012: ("colored_0", "colored_1", "disp_occ", "disp_noc", "calib")}[year]
    keys = {2015: ("P_rect_02", "P_rect_03"), 2012: ("P2", "P3")}[year]
    folders = [root / "training" / n for n in names]
    for f in folders:
        f.mkdir(parents=True)
    occ = np.zeros((H, W), bool)
    occ[::2, ::3] = True
    noc = occ.copy()
    noc[:, :4] = False
    write_png_rgb(folders[0] / "000000_10.png", image(0))
    write_png_rgb(folders[1] / "000000_10.png", image(1))
    write_kitti_disparity(folders[2] / "000000_10.png", ramp(), occ)
    write_kitti_disparity(folders[3] / "000000_10.png", ramp(), noc)
    lines = ["calib_time: 09-Jan-2012 13:57:47", "S_rect_02: 1.242000e+03 3.750000e+02",
             *(f"{k}: " + " ".join(f"{v:e}" for v in p.ravel())
               for k, p in zip(keys, (P_LEFT, P_RIGHT), strict=True))]
    (folders[4] / "000000.txt").write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("year", [2015, 2012])
def test_kitti_calibration_from_rectified_projections_and_occlusion_masks(tmp_path, year):
    write_kitti(tmp_path, year)
    s = KITTI(tmp_path, year)[0]
    check_format(s)
    k = P_LEFT[:, :3] + np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])
    np.testing.assert_allclose(s["calib"]["K0"].numpy(), k, rtol=1e-6)
    np.testing.assert_allclose(s["calib"]["K1"].numpy(), k, rtol=1e-6)
    t = np.linalg.solve(P_RIGHT[:, :3], P_RIGHT[:, 3]) - np.linalg.solve(P_LEFT[:, :3],
                                                                        P_LEFT[:, 3])
    np.testing.assert_allclose(s["calib"]["T"].numpy(), t, rtol=1e-5)
    # by hand: t_x = (P[0, 3] - cx * P[2, 3]) / fx per view
    np.testing.assert_allclose(t[0], (-336 - 1.8) / 700 - (42 - 2.4) / 700, rtol=1e-12)
    valid = s["valid"][0].numpy()
    assert valid.sum() == 36
    np.testing.assert_allclose(s["disparity"][0].numpy()[valid], ramp()[valid], atol=1 / 512)
    occluded = (s["masks"][0] & int(Mask.OCCLUDED)).numpy() != 0
    np.testing.assert_array_equal(occluded, valid & (np.arange(W) < 4)[None])
    assert KITTI(tmp_path, year, occ=False)[0]["valid"].sum() == 24


# ----------------------------------------------------------- Middlebury 2014, ETH3D
CALIB_TXT = ("cam0=[20 0 7.5; 0 20 5.5; 0 0 1]\ncam1=[20 0 8.5; 0 20 5.5; 0 0 1]\n"
             "doffs=1\nbaseline=100\nwidth=16\nheight=12\nndisp=8\nvmin=2\nvmax=6\n")


def write_middlebury_scene(folder, gt_folder, disp_name: str, grey: bool = False) -> None:
    folder.mkdir(parents=True)
    gt_folder.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(("im0", "im1", "im1E", "im1L")):
        if grey:
            write_png_u8(folder / f"{name}.png", image(k)[..., 0])
        else:
            write_png_rgb(folder / f"{name}.png", image(k))
    disp = ramp()
    disp[:3] = np.inf
    write_pfm(gt_folder / disp_name, disp)
    (folder / "calib.txt").write_text(CALIB_TXT)
    return disp


def test_middlebury_2014_scene_folders_and_right_variants(tmp_path):
    disp = write_middlebury_scene(tmp_path / "Motorcycle-perfect", tmp_path / "Motorcycle-perfect",
                                  "disp0.pfm")
    ds = Middlebury2014(tmp_path)
    s = ds[0]
    check_format(s)
    assert s["name"] == "middlebury2014/Motorcycle-perfect" and "masks" not in s
    np.testing.assert_array_equal(s["valid"][0].numpy(), np.isfinite(disp))
    np.testing.assert_allclose(s["calib"]["K0"].numpy(), [[20, 0, 8], [0, 20, 6], [0, 0, 1]])
    np.testing.assert_allclose(s["calib"]["T"].numpy(), [-0.1, 0, 0])
    exposure = Middlebury2014(tmp_path, right="im1E")[0]
    np.testing.assert_array_equal(exposure["right"].permute(1, 2, 0).numpy(), image(2))
    with pytest.raises(ValueError, match="right"):
        Middlebury2014(tmp_path, right="im2")


@pytest.mark.parametrize("separate_gt", [True, False])
def test_eth3d_grey_images_gt_folders_and_nocc_masks(tmp_path, separate_gt):
    scene = tmp_path / "two_view_training" / "delivery_area_1l"
    gt = tmp_path / "two_view_training_gt" / "delivery_area_1l" if separate_gt else scene
    disp = write_middlebury_scene(scene, gt, "disp0GT.pfm", grey=True)
    nocc = np.where(np.isfinite(disp), 255, 0).astype(np.uint8)
    nocc[5:, :2] = 0  # occluded pixels with ground truth
    write_png_u8(gt / "mask0nocc.png", nocc)
    s = ETH3D(tmp_path)[0]
    check_format(s)
    assert s["name"] == "eth3d/delivery_area_1l"
    assert torch.equal(s["left"][0], s["left"][2])
    np.testing.assert_array_equal(s["left"][0].numpy(), image(0)[..., 0])
    occluded = (s["masks"][0] & int(Mask.OCCLUDED)).numpy() != 0
    np.testing.assert_array_equal(occluded, np.isfinite(disp) & (nocc == 0))


# ------------------------------------------------------------ base, mixture, collate
class Constant(TorchDataset):
    def __init__(self, source: int, n: int) -> None:
        self.source, self.n, self.epochs = source, n, []

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        return {"source": self.source, "index": i}

    def set_epoch(self, epoch: int) -> None:
        self.epochs.append(epoch)


def test_mixture_samples_by_weight_seeded_per_epoch():
    sources = [Constant(0, 3), Constant(1, 5), Constant(2, 2)]
    mix = Mixture(sources, [3.0, 1.0, 0.0], length=4000, seed=7)
    drawn = [mix[i] for i in range(len(mix))]
    counts = np.bincount([d["source"] for d in drawn], minlength=3)
    assert counts[2] == 0 and abs(counts[0] / 4000 - 0.75) < 0.03
    assert all(0 <= d["index"] < sources[d["source"]].n for d in drawn)
    assert len({d["index"] for d in drawn if d["source"] == 1}) == 5
    again = Mixture(sources, [3.0, 1.0, 0.0], length=4000, seed=7)
    assert [again[i] for i in range(50)] == drawn[:50]
    again.set_epoch(1)
    assert [again[i] for i in range(50)] != drawn[:50]
    assert sources[0].epochs[-1] == 1


@pytest.mark.parametrize("weights, match", [([1.0], "weights"), ([1.0, -1.0], "weights"),
                                            ([0.0, 0.0], "weights")])
def test_mixture_rejects_bad_weights(weights, match):
    with pytest.raises(ValueError, match=match):
        Mixture([Constant(0, 1), Constant(1, 1)], weights, length=4)


def test_transform_gets_a_generator_seeded_by_seed_epoch_and_index(tmp_path):
    write_ours(tmp_path / "c")

    def tag(sample, rng):
        return {**sample, "draw": rng.random()}

    ds = OurCorpus(tmp_path / "c", transform=tag, seed=3)
    first = [ds[i]["draw"] for i in (0, 1, 0)]
    assert first[0] == first[2] != first[1]
    torch.manual_seed(0)  # the global RNGs play no part
    assert ds[0]["draw"] == first[0]
    ds.set_epoch(1)
    assert ds[0]["draw"] != first[0]
    assert isinstance(ds, StereoDataset)


def test_collate_batches_the_keys_every_sample_has(tmp_path):
    write_ours(tmp_path / "c")
    with_masks = OurCorpus(tmp_path / "c")[0]
    without = {k: v for k, v in OurCorpus(tmp_path / "c")[1].items() if k != "masks"}
    batch = collate([with_masks, without])
    assert "masks" not in batch and batch["name"] == ["ours/c/000000", "ours/c/000001"]
    assert batch["left"].shape == (2, 3, H, W) and batch["calib"]["K0"].shape == (2, 3, 3)
    assert collate([with_masks, with_masks])["masks"].shape == (2, 1, H, W)
