"""``mocha-synth export``: what the peer loaders expect of each layout (RAFT-Stereo,
IGEV-Stereo, torchvision; their folder and file rules restated here, not their code),
and our own loaders reading the exports back. Fixture corpora, no rendering."""

from __future__ import annotations

import os
import subprocess
import sys
from glob import glob
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from render.corpus.dataset import Dataset
from render.corpus.export import export_dataset, held_out
from render.io import read_pfm, write_pfm, write_png_rgb, write_png_u8, write_png_u16
from render.masks import Mask, has, nocc_from_masks
from render.rig import StereoRig
from scenes.errors import SpecError
from train.datasets import KITTI, MiddEval3, SceneFlow

H, W = 12, 16
RIG = StereoRig(W, H, 20.0, 20.0, 8.0, 6.0, 0.1, doffs=1.5)
VALID, OCC, OUT, SKY = (int(b) for b in (Mask.VALID, Mask.OCCLUDED, Mask.OUT_OF_VIEW, Mask.SKY))


def views(i: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(disparity, masks) of both views of fixture sample ``i``: the two views differ
    (sky rows, occluded / out-of-view columns, values); one left pixel is above 256 px."""
    x = np.arange(W, dtype=np.float32)[None].repeat(H, 0)
    m0 = np.full((H, W), VALID, np.uint16)
    m0[:2] = SKY
    m0[2:, 3] |= OCC
    d0 = np.where(m0 & VALID, 2.0 + x / 4 + i, 0).astype(np.float32)
    d0[5, 5] = 300.25
    m1 = np.full((H, W), VALID, np.uint16)
    m1[-2:] = SKY
    m1[:, 12] |= OUT
    m1[4, 7] = 0  # no ground truth, not sky
    d1 = np.where(m1 & VALID, 3.0 + x / 8 + 0.3 * i, 0).astype(np.float32)
    return [(d0, m0), (d1, m1)]


def write_corpus(root: Path, n: int) -> Path:
    """``n`` finished samples and one failed manifest line, in our native layout."""
    ds = Dataset(root)
    ds.create({"config": {"family": "fixture"}, "seed": 0})
    rng = np.random.default_rng(0)
    for i in range(n):
        folder = ds.sample_dir(i)
        folder.mkdir(parents=True)
        for k, (disp, masks) in enumerate(views(i)):
            write_png_rgb(folder / f"im{k}.png", rng.integers(0, 256, (H, W, 3), np.uint8))
            write_pfm(folder / f"disp{k}.pfm", disp)
            write_png_u16(folder / f"masks{k}.png", masks)
        write_png_u8(folder / "mask0nocc.png", nocc_from_masks(views(i)[0][1]))
        RIG.write_calib_json(folder / "calib.json")
        RIG.write_calib_txt(folder / "calib.txt", ndisp=16)
        ds.append(ds.entry_for(i, {"family": "fixture"}))
    ds.append({"index": n, "id": f"{n:06d}", "status": "failed", "error": "fixture"})
    return root


def ids(n: int) -> list[str]:
    return [f"{i:06d}" for i in range(n)]


def read_pfm_raw(path: Path) -> np.ndarray:
    """A PFM as peer code reads it (header, scale sign = byte order, rows bottom-up)."""
    with open(path, "rb") as f:
        assert f.readline().rstrip() == b"Pf"
        w, h = map(int, f.readline().split())
        scale = float(f.readline().rstrip())
        data = np.fromfile(f, "<f4" if scale < 0 else ">f4")
    return np.flipud(data.reshape(h, w))


# --------------------------------------------------------------------------- Middlebury
def test_middlebury_has_official_train_and_h_q_folders_with_every_scene(tmp_path):
    out = tmp_path / "MiddEval3"
    assert export_dataset(write_corpus(tmp_path / "corpus", 3), "middlebury", out) == 3
    names = (out / "official_train.txt").read_text().splitlines()
    assert names == ids(3)
    # RAFT-Stereo: scenes of trainingF/* whose name is a line of official_train.txt, then
    # training<F|H|Q>/<name>/{im0.png, im1.png, disp0GT.pfm} (+ mask0nocc.png beside it)
    listed = [os.path.basename(p) for p in glob(str(out / "trainingF" / "*"))]
    assert sorted(p for p in listed if any(s in p.split("/") for s in names)) == names
    # IGEV-Stereo: the scene names are those of trainingH/*
    assert sorted(os.path.basename(p) for p in glob(str(out / "trainingH" / "*"))) == names
    for res in "FHQ":
        for name in names:
            for f in ("im0.png", "im1.png", "disp0GT.pfm", "mask0nocc.png", "calib.txt"):
                assert (out / f"training{res}" / name / f).is_file(), (res, name, f)
            nocc = np.asarray(Image.open(out / f"training{res}" / name / "mask0nocc.png"))
            assert (nocc == 255).any()
    for alias in ("trainingH", "trainingQ"):  # relative links to the full resolution
        assert (out / alias).is_symlink() and os.readlink(out / alias) == "trainingF"
    for i, name in enumerate(names):
        gt = read_pfm_raw(out / "trainingF" / name / "disp0GT.pfm")
        disp, masks = views(i)[0]
        valid = has(masks, Mask.VALID)
        assert np.isposinf(gt[~valid]).all() and np.array_equal(gt[valid], disp[valid])
    for res in "FHQ":  # our own loader, any resolution
        ds = MiddEval3(out, res)
        assert len(ds) == 3 and torch.equal(ds[1]["valid"][0],
                                            torch.from_numpy(has(views(1)[0][1], Mask.VALID)))


def test_middlebury_aliases_are_copies_where_symlinks_fail(tmp_path, monkeypatch):
    def no_symlinks(*args, **kwargs):
        raise OSError("symlinks not supported")

    monkeypatch.setattr(os, "symlink", no_symlinks)
    out = tmp_path / "mb"
    export_dataset(write_corpus(tmp_path / "corpus", 2), "middlebury", out)
    for alias in ("trainingH", "trainingQ"):
        assert (out / alias).is_dir() and not (out / alias).is_symlink()
        for name in ids(2):
            for f in ("im0.png", "disp0GT.pfm", "mask0nocc.png", "calib.txt"):
                assert (out / alias / name / f).read_bytes() == (
                    out / "trainingF" / name / f).read_bytes()


# -------------------------------------------------------------------------------- KITTI
def test_kitti_writes_both_views_occ_and_noc_and_torchvision_pairs_them(tmp_path):
    out = tmp_path / "Kitti2015"
    export_dataset(write_corpus(tmp_path / "corpus", 2), "kitti", out)
    root = out / "training"
    # torchvision Kitti2015Stereo: sorted image_2/*.png, image_3/*.png, disp_occ_0/*.png and
    # disp_occ_1/*.png, paired by position
    stems = {f: sorted(Path(p).name for p in glob(str(root / f / "*.png")))
             for f in ("image_2", "image_3", "disp_occ_0", "disp_occ_1", "disp_noc_0",
                       "disp_noc_1")}
    assert all(v == [f"{n}_10.png" for n in ids(2)] for v in stems.values()), stems
    for i, name in enumerate(ids(2)):
        for k, (disp, masks) in enumerate(views(i)):
            occ = np.asarray(Image.open(root / f"disp_occ_{k}" / f"{name}_10.png"))
            noc = np.asarray(Image.open(root / f"disp_noc_{k}" / f"{name}_10.png"))
            assert occ.dtype == np.uint16 and noc.dtype == np.uint16
            valid = has(masks, Mask.VALID) & (disp < 256) & (disp > 0)
            hidden = has(masks, Mask.OCCLUDED) | has(masks, Mask.OUT_OF_VIEW)
            assert np.array_equal(occ > 0, valid) and np.array_equal(noc > 0, valid & ~hidden)
            assert np.abs(occ[valid] / 256.0 - disp[valid]).max() <= 0.5 / 256 + 1e-6
            assert np.array_equal(noc[noc > 0], occ[noc > 0])
        assert occ.shape == (H, W) and not (np.asarray(Image.open(
            root / "disp_occ_0" / f"{name}_10.png"))[5, 5])  # 300.25 px: not encodable
    ds = KITTI(out, 2015)  # our own loader
    assert len(ds) == 2 and torch.equal(
        ds[0]["valid"][0], torch.from_numpy(has(views(0)[0][1], Mask.VALID)
                                            & (views(0)[0][0] < 256)))


# ---------------------------------------------------------------------------- SceneFlow
def sceneflow_split(out: Path, split: str) -> list[str]:
    """RAFT-Stereo / IGEV-Stereo FlyingThings3D listing of ``split``: sample ids."""
    lefts = sorted(glob(str(out / "frames_finalpass" / split / "*" / "*" / "left" / "*.png")))
    for left in lefts:  # the peers' path rules to the right image and the disparity
        assert Path(left.replace("left", "right")).is_file()
        assert Path(left.replace("frames_finalpass", "disparity")
                    .replace(".png", ".pfm")).is_file()
    return [Path(p).parent.parent.name for p in lefts]


@pytest.mark.parametrize("n, fraction, n_test", [
    (5, 0.1, 1), (10, 0.1, 1), (30, 0.1, 3), (10, 0.25, 3), (3, 0.9, 2), (2, 0.1, 1),
    (1, 0.1, 0), (4, 0.0, 0)])
def test_sceneflow_test_split_holds_the_last_samples(tmp_path, n, fraction, n_test):
    out = tmp_path / "FlyingThings3D"
    export_dataset(write_corpus(tmp_path / "corpus", n), "sceneflow", out, fraction)
    train, test = sceneflow_split(out, "TRAIN"), sceneflow_split(out, "TEST")
    assert test == ids(n)[n - n_test:] and train == ids(n)[:n - n_test]
    assert not set(train) & set(test) and sorted(train + test) == ids(n)
    assert held_out(list(range(n)), fraction) == set(range(n - n_test, n))
    assert len(SceneFlow(out, split="TRAIN")) == n - n_test  # our own loader
    assert len(SceneFlow(out, split=None)) == n


def test_sceneflow_default_fraction_and_bad_fractions(tmp_path):
    corpus = write_corpus(tmp_path / "corpus", 4)
    export_dataset(corpus, "sceneflow", tmp_path / "sf")
    assert sceneflow_split(tmp_path / "sf", "TEST") == ["000003"]
    for bad in (-0.1, 1.0, 1.5):
        with pytest.raises(SpecError, match="--test-fraction"):
            export_dataset(corpus, "sceneflow", tmp_path / f"bad{bad}", bad)
        assert not (tmp_path / f"bad{bad}").exists()


def test_sceneflow_invalid_pixels_are_inf_and_valid_ones_bit_exact(tmp_path):
    out = tmp_path / "sf"
    corpus = write_corpus(tmp_path / "corpus", 3)
    export_dataset(corpus, "sceneflow", out, 0.3)
    for i, name in enumerate(ids(3)):
        split = "TEST" if i == 2 else "TRAIN"
        for k, side in enumerate(("left", "right")):
            _, masks = views(i)[k]
            valid = has(masks, Mask.VALID)
            got = read_pfm_raw(out / "disparity" / split / "A" / name / side / "0000.pfm")
            ours = read_pfm(corpus / "samples" / name / f"disp{k}.pfm")
            assert np.isposinf(got[~valid]).all() and np.isfinite(got[valid]).all()
            assert np.array_equal(got[valid].view(np.uint32), ours[valid].view(np.uint32))
            assert (got < 512).sum() == valid.sum()  # RAFT-Stereo / IGEV: valid = |d| < 512
    s = SceneFlow(out)[0]  # our own loader: inf is invalid, disparity 0 there
    assert torch.equal(s["valid"][0], torch.from_numpy(has(views(0)[0][1], Mask.VALID)))
    assert torch.isfinite(s["disparity"]).all()


def test_cli_passes_test_fraction(tmp_path):
    corpus = write_corpus(tmp_path / "corpus", 4)
    res = subprocess.run([sys.executable, "-m", "train.cli", "export", str(corpus), "--layout",
                          "sceneflow", "--out", str(tmp_path / "sf"), "--test-fraction", "0.5"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert sceneflow_split(tmp_path / "sf", "TEST") == ["000002", "000003"]
