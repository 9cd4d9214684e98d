"""The built-in texture pool ``builtin:scikit-image``: scikit-image's photographs written
once as PNG files into the cache folder, a pool folder like any other for configs,
samples and ``dataset.json``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import skimage
import skimage.data
from PIL import Image
from test_image_textures import write_photos
from test_texture_pool import CONFIG

from render.api import generate
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.photos import BUILTIN_POOLS, builtin_pool, file_sha256, pool_images

POOL = "builtin:scikit-image"


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "mocha-synth" / "textures" / f"scikit-image-{skimage.__version__}"


def test_the_pool_is_scikit_images_photographs_written_once(cache):
    folder = builtin_pool("scikit-image")
    assert folder == cache
    names = BUILTIN_POOLS["scikit-image"]
    assert [p.name for p in pool_images(str(folder))] == sorted(f"{n}.png" for n in names)
    assert len(names) >= 10 and "stereo_motorcycle" not in names  # the real test pair
    for name in names:
        shipped = getattr(skimage.data, name)()
        with Image.open(folder / f"{name}.png") as im:
            assert im.format == "PNG"
            pixels = np.asarray(im)
        assert pixels.shape == shipped.shape and pixels.shape[0] >= 100  # real sizes
        np.testing.assert_array_equal(pixels, shipped)  # the photograph, bytes aside
        assert pixels.std() > 10 and len(np.unique(pixels)) > 100  # not a drawing
    stamps = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    assert builtin_pool("scikit-image") == folder
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == stamps  # not rewritten
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]  # no temporary left
    with pytest.raises(SpecError, match="unknown built-in texture pool 'nope'"):
        builtin_pool("nope")


def test_a_config_with_the_builtin_pool_validates_and_samples_its_photos(tmp_path, cache):
    path = tmp_path / "flying.yaml"
    path.write_text(CONFIG + f"textures: {{pool: {POOL}, probability: 1.0}}\n")
    cfg = load_family_config(path)
    assert cfg.textures.pool == POOL  # stored as written: portable
    assert cfg.textures.folder == str(cache)
    assert cfg.at_size(64, 48).textures == cfg.textures
    _, params = sample_scene(cfg, seed=0, index=0)
    assert params["textures"]
    for r in params["textures"]:
        assert r["source"].startswith(str(cache)) and r["sha256"] == file_sha256(r["source"])
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG + "textures: {pool: 'builtin:nope'}\n")
    with pytest.raises(SpecError, match=r"bad\.yaml: textures\.pool: unknown built-in texture "
                                        r"pool 'nope' \(known: builtin:scikit-image\)"):
        load_family_config(bad)
    # a folder whose name starts like a built-in pool is reached as ./builtin:...
    write_photos(tmp_path / "builtin:mine")
    folder = tmp_path / "folder.yaml"
    folder.write_text(CONFIG + "textures: {pool: './builtin:mine'}\n")
    assert load_family_config(folder).textures.pool == str((tmp_path / "builtin:mine").resolve())


def test_a_tiny_corpus_copies_the_builtin_photos_into_its_sample(tmp_path, cache):
    path = tmp_path / "flying.yaml"
    path.write_text(CONFIG + f"textures: {{pool: {POOL}, probability: 1.0}}\n")
    out = tmp_path / "corpus"
    generate(path, out, 1, seed=0, spp=1, size=(32, 24))
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["config"]["textures"]["pool"] == POOL
    assert meta["texture_pool"]["images"] == len(BUILTIN_POOLS["scikit-image"])
    assert str(tmp_path) not in (out / "dataset.json").read_text()  # no machine's path
    line = json.loads((out / "manifest.jsonl").read_text().splitlines()[-1])
    records = line["params"]["textures"]
    assert records
    sample = out / "samples" / "000000"
    for r in records:
        assert file_sha256(sample / r["file"]) == r["sha256"]


def test_a_corpus_resumes_on_a_machine_whose_cache_is_elsewhere(tmp_path, cache, monkeypatch):
    path = tmp_path / "flying.yaml"
    path.write_text(CONFIG + f"textures: {{pool: {POOL}, probability: 1.0}}\n")
    out = tmp_path / "corpus"
    assert generate(path, out, 1, seed=0, spp=1, size=(32, 24))["done"] == 1
    other = tmp_path / "other-cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(other))
    pool_images.cache_clear()
    result = generate(path, out, 2, seed=0, spp=1, size=(32, 24))
    assert (result["skipped"], result["done"]) == (1, 1)
    assert pool_images(str(builtin_pool("scikit-image")))[0].is_relative_to(other)
