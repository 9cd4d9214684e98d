"""Layer 2 through the data path: the reflective suite's surroundings, the sample files,
check, export, the loaders, augmentation, the training target and evaluate."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from render.api import render_stress
from render.corpus.check import SampleCheck, check_contents, check_dataset, layer_problems
from render.corpus.export import export_dataset
from render.io import read_kitti_disparity, read_pfm, read_png, write_exr
from render.masks import Mask, has
from render.pipeline import ground_truth
from render.sample_assets import SampleAssets
from render.truth.layers import LAYER_FILES, read_second_layer, reflect
from render.truth.views import pixel_rays
from scenes.errors import SpecError
from scenes.spec import SceneSpec
from scenes.stress import default_rig, reflective
from train.augment import crop, resize
from train.config import load_train_config
from train.datasets import OurCorpus, ShardStream, make_sample
from train.datasets.sample import LAYER2_KEYS, add_layer2
from train.evaluate import evaluate, markdown_table
from train.loop import training_set
from train.loss import layered_target

W, H = 48, 36
LAYERED = Mask.SPECULAR | Mask.TRANSPARENT


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("layers") / "reflective"
    counts = render_stress("reflective", root, width=W, height=H, spp=2)
    assert counts["failed"] == 0
    return root


def samples(root):
    return sorted((root / "samples").iterdir())


def reflected_index(renderer, mirror: np.ndarray) -> np.ndarray:
    """(N,) index of the object each left-view pixel of ``mirror`` ((H, W) bool) sees in
    the mirror: the camera ray reflected about the first hit's normal and cast again
    (-1 where it leaves the scene)."""
    origin, dirs, _ = pixel_rays(renderer.rig, 0)
    sel = mirror.ravel()
    first = renderer.caster.cast(origin, dirs[sel])
    out = reflect(dirs[sel], first.normal)
    return renderer.caster.cast(origin + dirs[sel] * first.t[:, None] + 1e-4 * out, out).index


@pytest.mark.parametrize("case", reflective(default_rig(64, 48), 0), ids=lambda c: c.name)
def test_reflective_suite_mirrors_reflect_textured_surroundings(case):
    """Every mirror pixel's reflection ends on a textured surface, most of them on the
    walls around the camera (before, they saw the empty environment: a white panel)."""
    spec = SceneSpec.from_dict(case.scene)
    renderer = ground_truth(spec)
    truth = renderer.truth(0)
    names = [o.name for o in spec.objects]
    mirror = truth.instance == names.index("mirror") + 1
    assert mirror.sum() > 50 and truth.layer2.valid[mirror].all()
    seen = reflected_index(renderer, mirror)
    assert np.all(seen >= 0)
    assert all(spec.objects[i].material.texture is not None for i in np.unique(seen))
    assert np.mean([names[i].startswith("surround_") for i in seen]) > 0.5


def test_sample_folders_hold_layer2_files_equal_to_the_truth(corpus):
    for folder in samples(corpus):
        assert all((folder / name).is_file() for name in LAYER_FILES)
        spec = SceneSpec.load(folder / "scene.json")
        renderer = ground_truth(spec, SampleAssets(spec, folder))
        for view in (0, 1):
            layer, truth = read_second_layer(folder, view), renderer.truth(view).layer2
            np.testing.assert_array_equal(layer.disparity, truth.disparity)
            np.testing.assert_array_equal(layer.weight, truth.weight)
            np.testing.assert_array_equal(layer.valid, truth.valid)
            layered = has(read_png(folder / f"masks{view}.png"), LAYERED)
            assert layer.valid.sum() > 0.9 * layered.sum() > 0


def test_check_accepts_layers_and_names_broken_ones(corpus, tmp_path):
    checks, failed = check_dataset(corpus)
    # (at 2 spp the photometric warp QA may flag noise; no layer-2 problem may appear)
    assert not failed and not [p for c in checks for p in c.problems if "layer" in p]
    bad = tmp_path / "bad"
    shutil.copytree(samples(corpus)[0], bad)
    masks = read_png(bad / "masks0.png")
    layer = read_second_layer(bad, 0)
    weight = layer.weight.copy()
    weight[~has(masks, LAYERED)] = 0.5
    write_exr(bad / "layer2_weight0.exr", {"W": weight, "valid": layer.valid.astype(np.uint32)})
    res = check_contents(bad, SampleCheck("bad", []))
    assert res.problems == ["layer2_weight0.exr: weight or valid pixels that are neither "
                            "SPECULAR nor TRANSPARENT"]
    (bad / "disp1_layer2.pfm").unlink()
    assert layer_problems(bad, (H, W)) == ["layer-2 files incomplete: missing disp1_layer2.pfm"]
    for name in LAYER_FILES:  # a sample from before layered ground truth
        (bad / name).unlink(missing_ok=True)
    assert layer_problems(bad, (H, W)) == []


def test_loaders_return_layer2_only_when_asked(corpus, tmp_path):
    plain, layered = OurCorpus(corpus), OurCorpus(corpus, layers=True)
    assert not set(LAYER2_KEYS) & set(plain[0])
    export_dataset(corpus, "webdataset", tmp_path / "shards", shard_size=2)
    streamed = {s["name"]: s for s in ShardStream(tmp_path / "shards", layers=True)}
    for i, folder in enumerate(samples(corpus)):
        s = layered[i]
        layer = read_second_layer(folder, 0)
        assert s["disparity_layer2"].shape == (1, H, W) and s["valid_layer2"].dtype == torch.bool
        np.testing.assert_array_equal(s["disparity_layer2"][0].numpy(), layer.disparity)
        np.testing.assert_array_equal(s["weight_layer2"][0].numpy(), layer.weight)
        np.testing.assert_array_equal(s["valid_layer2"][0].numpy(), layer.valid)
        for key in LAYER2_KEYS:
            assert torch.equal(streamed[s["name"]][key], s[key])


def test_exports_carry_layer2_in_each_layout(corpus, tmp_path):
    first = samples(corpus)[0]
    layer = read_second_layer(first, 1)
    name = first.name
    export_dataset(corpus, "sceneflow", tmp_path / "sf", test_fraction=0.0)
    d = read_pfm(tmp_path / "sf" / "disparity_layer2" / "TRAIN" / "A" / name / "right" / "0000.pfm")
    np.testing.assert_array_equal(d, np.where(layer.valid, layer.disparity, np.inf))
    export_dataset(corpus, "middlebury", tmp_path / "mb")
    left = read_second_layer(first, 0)
    d = read_pfm(tmp_path / "mb" / "trainingF" / name / "disp0GT_layer2.pfm")
    np.testing.assert_array_equal(d, np.where(left.valid, left.disparity, np.inf))
    export_dataset(corpus, "kitti", tmp_path / "kitti")
    d, valid = read_kitti_disparity(tmp_path / "kitti" / "training" / "disp_layer2_1"
                                    / f"{name}_10.png")
    np.testing.assert_array_equal(valid, layer.valid & (layer.disparity > 0))
    assert np.abs(d[valid] - layer.disparity[valid]).max() <= 1 / 512


def synthetic(weight: float = 0.9) -> dict:
    """A 4x6 sample: layer 1 = 10, layer 2 = 4; columns 0-2 SPECULAR, weight ``weight``
    in columns 0-1 and 0.1 in column 2; layer 2 invalid in column 1."""
    masks = np.full((4, 6), int(Mask.VALID), np.int32)
    masks[:, :3] |= int(Mask.SPECULAR)
    weights = np.zeros((4, 6), np.float32)
    weights[:, :2], weights[:, 2] = weight, 0.1
    valid2 = np.zeros((4, 6), bool)
    valid2[:, [0, 2]] = True
    img = np.zeros((4, 6, 3), np.float32)
    calib = {"K0": np.eye(3), "K1": np.eye(3), "R": np.eye(3), "T": np.array([-0.1, 0, 0])}
    s = make_sample("synthetic", img, img, np.full((4, 6), 10.0, np.float32),
                    np.ones((4, 6), bool), calib, masks)
    add_layer2(s, np.where(valid2, 4.0, 0.0).astype(np.float32), valid2, weights)
    return s


def test_layered_target_modes():
    s = synthetic()
    for mode in ("layer1", "exclude", "layer2"):
        assert not set(LAYER2_KEYS) & set(layered_target(s, mode, 0.5))
    same = layered_target(s, "layer1", 0.5)
    assert torch.equal(same["disparity"], s["disparity"]) and same["valid"].all()
    excl = layered_target(s, "exclude", 0.5)
    assert not excl["valid"][0, :, :2].any() and excl["valid"][0, :, 2:].all()
    second = layered_target(s, "layer2", 0.5)
    assert (second["disparity"][0, :, 0] == 4).all() and (second["disparity"][0, :, 2:] == 10).all()
    assert not second["valid"][0, :, 1].any() and second["valid"][0, :, [0, 2, 3]].all()
    assert layered_target(s, "layer2", 0.05)["disparity"][0, :, 2].eq(4).all()
    with pytest.raises(SpecError, match="needs layer-2 ground truth"):
        layered_target({k: v for k, v in s.items() if k not in LAYER2_KEYS}, "exclude", 0.5)


def test_augmentation_keeps_layer2_aligned():
    s = synthetic()
    big = resize(s, 2.0, 1.5)
    assert big["disparity_layer2"].shape == big["disparity"].shape == (1, 6, 12)
    v2 = big["valid_layer2"][0]
    assert v2.any() and torch.allclose(big["disparity_layer2"][0][v2], torch.tensor(8.0))
    assert torch.equal(big["weight_layer2"][0, :, :4], torch.full((6, 4), 0.9))
    cut = crop(big, 1, 2, 4, 5)
    for key in ("disparity", "valid", "masks", *LAYER2_KEYS):
        assert torch.equal(cut[key], big[key][:, 1:5, 2:7]), key


def test_training_set_supervises_layer2_where_asked(corpus, tmp_path):
    cfg_file = tmp_path / "train.yaml"
    cfg_file.write_text(f"data:\n  train: [{{format: ours, path: {corpus}}}]\n"
                        f"  crop: [{H}, {W}]\n  augment: false\n")
    files = {f"ours/{corpus.name}/{f.name}": f for f in samples(corpus)}
    for mode in ("layer2", "exclude"):
        cfg = load_train_config(cfg_file, [f"loss.layered={mode}"])
        data = training_set(cfg)
        for i in range(len(data)):
            s = data[i]
            folder = files[s["name"]]
            layer = read_second_layer(folder, 0)
            layered = has(read_png(folder / "masks0.png"), LAYERED) & (layer.weight >= 0.5)
            assert layered.sum() > 20 and not set(LAYER2_KEYS) & set(s)
            if mode == "exclude":
                assert not s["valid"][0].numpy()[layered].any()
            else:
                both = layered & layer.valid
                np.testing.assert_array_equal(s["disparity"][0].numpy()[both],
                                              layer.disparity[both])
    with pytest.raises(SpecError, match=r"loss\.layered"):
        load_train_config(cfg_file, ["loss.layered=mirror"])


def test_evaluate_tells_which_layer_a_method_follows(corpus):
    def follows_second(s):
        return torch.where(s["valid_layer2"][0], s["disparity_layer2"][0], s["disparity"][0])

    first = evaluate(lambda s: s["disparity"][0], corpus, "ours")["layers"]["specular"]
    second = evaluate(follows_second, corpus, "ours")
    spec = second["layers"]["specular"]
    assert spec["n"] == first["n"] > 100 and spec["separated"] > 0
    assert first["layer1"]["epe"] == 0 and first["follows_layer2"] == 0
    assert spec["layer2"]["epe"] == 0 and spec["follows_layer2"] == 1
    assert spec["layer1"]["bad_0.5"] > 0.5  # the virtual surface lies well behind the mirror
    assert "follows L2" in markdown_table({"oracle": second})
