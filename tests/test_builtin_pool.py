"""The built-in texture pools: ``builtin:scikit-image`` (scikit-image's photographs),
``builtin:environments`` (crops of bpy's HDR environment maps) and ``builtin:photos``
(both), written once as PNG files into the cache folder, pool folders like any other for
configs, samples and ``dataset.json``."""

from __future__ import annotations

import json
from importlib.metadata import version

import numpy as np
import pytest
import skimage
import skimage.data
from PIL import Image
from test_image_textures import write_photos
from test_texture_pool import CONFIG

from render.api import generate
from scenes import builtin_pools
from scenes.builtin_pools import (
    BUILTIN_POOLS,
    CROP_SIZE,
    ENVIRONMENT_CROPS,
    SKIMAGE_PHOTOS,
    builtin_pool,
    environment_crop,
    read_exr_rgb,
)
from scenes.colour import LUMA, srgb_to_linear
from scenes.environments import builtin_environments
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.photos import file_sha256, pool_images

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


def test_the_environment_crops_are_exposed_photographs_of_the_horizon_band(tmp_path, cache):
    folder = builtin_pool("environments")
    assert folder.name.endswith(f"-bpy{version('bpy')}-{builtin_pools.CROP_RECIPE}")
    files = pool_images(str(folder))
    assert [p.stem for p in files] == sorted(ENVIRONMENT_CROPS) and len(files) == 24
    digests = set()
    for path in files:
        with Image.open(path) as im:
            assert (im.format, im.mode, im.size) == ("PNG", "RGB", (CROP_SIZE, CROP_SIZE))
            pixels = np.asarray(im)
        lum = srgb_to_linear(pixels / 255.0) @ LUMA
        assert 0.5 < np.percentile(lum, 99) < 0.91  # its own exposure (clipping lowers it)
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 2000  # a photograph
        digests.add(file_sha256(path))
    assert len(digests) == 24  # no crop twice
    # crop k is the k-th quarter of the map's rows 176-431, exposed and sRGB-encoded
    hdr = read_exr_rgb(builtin_environments()["forest"])
    crop = hdr[176:432, 256:512].astype(np.float64)
    scale = 0.9 / np.percentile(crop @ LUMA, 99)
    with Image.open(folder / "env_forest_1.png") as im:
        saved = np.asarray(im)
    assert np.abs(srgb_to_linear(saved / 255.0) - np.clip(crop * scale, 0, 1)).max() < 0.01
    assert np.array_equal(environment_crop(hdr, 1), saved)
    photos = builtin_pool("photos")
    assert [p.stem for p in pool_images(str(photos))] == sorted(SKIMAGE_PHOTOS + ENVIRONMENT_CROPS)


def test_an_environment_pool_without_its_maps_is_one_error(tmp_path, cache, monkeypatch):
    monkeypatch.setattr(builtin_pools, "builtin_environments", lambda: {})
    with pytest.raises(SpecError, match="built-in texture pool 'environments' needs the "
                                        "environment map 'city' of the installed bpy "
                                        r"\(found: none: bpy is not installed or ships no "
                                        r"studiolights\)"):
        builtin_pool("environments")
    assert not any(cache.parent.iterdir())  # nothing half written, no temporary left
    import importlib.metadata

    def no_bpy(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", no_bpy)
    with pytest.raises(SpecError, match="built-in texture pool 'photos' needs the "
                                        "environment maps of bpy"):
        builtin_pool("photos")
    path = tmp_path / "pool.yaml"
    path.write_text(CONFIG + "textures: {pool: 'builtin:environments'}\n")
    with pytest.raises(SpecError, match=r"pool\.yaml: textures\.pool: built-in texture "
                                        "pool 'environments' needs"):
        load_family_config(path)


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
                                        r"pool 'nope' \(known: builtin:scikit-image, "
                                        r"builtin:environments, builtin:photos\)"):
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
