"""The clean pass (issue 25, item 3): ``im0_clean.png`` / ``im1_clean.png`` are the same
render and the same exposure as ``im0.png`` / ``im1.png`` before the sensor's noise,
vignetting and JPEG; ``sensor: {clean_pass: true}`` keeps them in a corpus (manifest,
``check``, resume), and the SceneFlow export writes them as ``frames_cleanpass``, which
torchvision's ``SceneFlowStereo`` reads with its default pass."""

from __future__ import annotations

import json
from glob import glob
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from test_sensor_switch import TINY
from torchvision.datasets import SceneFlowStereo

from render.api import generate
from render.corpus.check import check_dataset
from render.corpus.dataset import Dataset
from render.corpus.export import export_dataset
from render.imaging.exposure import pair_exposure
from render.imaging.sensor import apply_sensor, clean_sensor
from render.io import read_exr, read_pfm, read_png
from render.masks import Mask, has
from render.options import RenderOptions
from render.pipeline import render_sample
from render.rig import StereoRig
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene


def config(tmp_path: Path, model: str = "on", clean=True, fog: float = 1.0) -> Path:
    """test_sensor_switch's tiny flying config (heavy noise, JPEG, vignetting, a right
    camera of its own: a large sensor step) with ``clean_pass`` and fog in every scene
    (``fog``: its probability), so the clean pass is seen to keep the weather that is in
    the render."""
    data = yaml.safe_load(TINY % model)
    data["sensor"]["clean_pass"] = clean
    data["weather"]["fog"] = fog
    path = tmp_path / f"tiny-{model}-{clean}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def rgb(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def test_clean_is_the_final_image_before_the_sensor_step(tmp_path):
    """Both files are reproduced bit for bit from the written linear radiance (after
    fog): the final image through the scene's sensor (its noise generator), the clean one
    through the same sensor without noise, vignetting and JPEG, at the same exposure."""
    spec, _ = sample_scene(load_family_config(config(tmp_path)), seed=3, index=0)
    assert spec.fog is not None and spec.sensor.right is not None
    out = tmp_path / "s"
    render_sample(spec, out, RenderOptions(linear_exr=True, clean_pass=True))
    rig = StereoRig.read_calib_json(out / "calib.json")
    linear = [np.stack([read_exr(out / f"im{v}.exr")[c] for c in "RGB"], -1) for v in (0, 1)]
    scale = pair_exposure(linear[0], spec.sensor)
    for v in (0, 1):
        sensor = spec.sensor.view(v)
        assert sensor.full_well > 0 and sensor.vignetting > 0 and sensor.jpeg_quality
        final = apply_sensor(linear[v], sensor, rig.K(v),
                             np.random.default_rng([spec.render.seed, v, 0x5E]), scale[v])
        clean = apply_sensor(linear[v], clean_sensor(sensor), rig.K(v),
                             np.random.default_rng(99), scale[v])
        assert np.array_equal(rgb(out / f"im{v}.png"), final)
        assert np.array_equal(rgb(out / f"im{v}_clean.png"), clean)
        assert np.abs(final.astype(int) - clean).mean() > 1.0  # the sensor step is there


def test_with_the_sensor_model_off_clean_equals_final(tmp_path):
    spec, _ = sample_scene(load_family_config(config(tmp_path, model="off")), seed=3, index=0)
    render_sample(spec, tmp_path / "s", RenderOptions(clean_pass=True))
    for v in (0, 1):
        assert np.array_equal(rgb(tmp_path / "s" / f"im{v}.png"),
                              rgb(tmp_path / "s" / f"im{v}_clean.png"))


def test_the_switch_is_off_by_default_and_validated(tmp_path):
    default = load_family_config(config(tmp_path, clean=False))
    assert not default.sensor.clean_pass
    assert "clean_pass" not in default.model_dump(mode="json")["sensor"]  # dumps unchanged
    on = load_family_config(config(tmp_path))
    assert on.sensor.clean_pass and on.model_dump(mode="json")["sensor"]["clean_pass"]
    for bad in ("maybe", 1, [True]):
        with pytest.raises(SpecError) as err:
            load_family_config(config(tmp_path, clean=bad))
        assert "\n" not in str(err.value)
        assert "sensor.clean_pass" in str(err.value) and "boolean" in str(err.value)


def test_a_corpus_keeps_checks_exports_and_torchvision_reads_the_clean_pass(tmp_path):
    cfg = config(tmp_path, fog=0.0)
    root = tmp_path / "ds"
    assert generate(cfg, root, n=2, seed=11)["done"] == 2
    info = json.loads((root / "dataset.json").read_text())
    assert info["config"]["sensor"]["clean_pass"] is True
    ds = Dataset(root)
    for entry in ds.finished().values():
        for name in ("im0_clean.png", "im1_clean.png"):
            assert entry["files"][name]  # recorded with its sha256, as the other files
    checks, failed = check_dataset(root)
    assert [c.problems for c in checks] == [[], []] and not failed
    # resuming with the same config skips; with the switch flipped, refuses the folder
    assert generate(cfg, root, n=2, seed=11) == {"done": 0, "skipped": 2, "failed": 0}
    with pytest.raises(SpecError, match="another config"):
        generate(config(tmp_path, clean=False, fog=0.0), root, n=2, seed=11)

    out = tmp_path / "SceneFlow" / "FlyingThings3D"
    export_dataset(root, "sceneflow", out, test_fraction=0.5)
    final = sorted(glob(str(out / "frames_finalpass" / "*" / "*" / "*" / "*" / "*.png")))
    clean = sorted(glob(str(out / "frames_cleanpass" / "*" / "*" / "*" / "*" / "*.png")))
    assert len(final) == 4
    assert [Path(p).relative_to(out / "frames_finalpass") for p in final] == [
        Path(p).relative_to(out / "frames_cleanpass") for p in clean]
    sf = SceneFlowStereo(tmp_path)  # default pass: "clean"
    assert len(sf) == 2
    for i, (left, right, disp) in zip((1, 0), (sf[k] for k in range(len(sf))), strict=True):
        src = ds.sample_dir(i)  # torchvision's sorted glob: TEST/A/000001, TRAIN/A/000000
        assert np.array_equal(np.asarray(left), read_png(src / "im0_clean.png"))
        assert np.array_equal(np.asarray(right), read_png(src / "im1_clean.png"))
        valid = has(read_png(src / "masks0.png"), Mask.VALID)
        assert np.array_equal(disp[0], np.where(valid, read_pfm(src / "disp0.pfm"), np.inf))

    # a sample that lost its clean pass: check names it, export refuses the mix
    (ds.sample_dir(1) / "im1_clean.png").unlink()
    checks, _ = check_dataset(root)
    assert checks[0].ok and checks[1].problems == ["missing im1_clean.png"]
    with pytest.raises(SpecError, match=r"000001: no clean pass .* 1 of 2 samples"):
        export_dataset(root, "sceneflow", tmp_path / "mixed")
    assert not (tmp_path / "mixed").exists()
