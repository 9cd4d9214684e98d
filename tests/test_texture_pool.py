"""Texture pools (a family config's ``textures: {pool, probability}``): validation, seeded
draws recorded per sample that change only the textures, and corpora whose samples are
byte-identical across runs, pass ``check``, resume, and re-render from their own folder.

The pool holds scikit-image's sample photographs, written by the test."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_bad_input import files_of
from test_image_textures import write_photos

from render.api import generate, render_file
from render.corpus.check import check_dataset
from render.corpus.dataset import Dataset
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.families.texture_pool import takes_photo
from scenes.photos import file_sha256, pool_images

#: A small flying config (few objects, tiny images, 8 samples per pixel).
CONFIG = """\
family: flying
rig: {width: 40, height: 30}
spp: 8
disparity: [4, 20]
flying: {objects: [3, 5]}
weather: {fog: 0.0, rain: 0.0, snow: 0.0, night: 0.0, droplets: 0.0}
"""


def pool_config(folder: Path, pool: str = "photos", probability: float = 1.0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "flying.yaml"
    path.write_text(CONFIG + f"textures: {{pool: {pool}, probability: {probability}}}\n")
    return path


@pytest.fixture()
def config(tmp_path) -> Path:
    write_photos(tmp_path / "cfg" / "photos")
    return pool_config(tmp_path / "cfg")


def test_pool_folder_is_validated_and_resolved_from_the_config_folder(tmp_path, config,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = load_family_config(config)
    assert cfg.textures.pool == str((tmp_path / "cfg" / "photos").resolve())
    with pytest.raises(SpecError, match=r"flying\.yaml: textures\.pool: texture pool folder "
                                        r"not found: nowhere"):
        load_family_config(pool_config(tmp_path / "a", pool="nowhere"))
    (tmp_path / "b" / "empty").mkdir(parents=True)
    (tmp_path / "b" / "empty" / "notes.txt").write_text("no photos here")
    with pytest.raises(SpecError, match=r"textures\.pool: .*holds no PNG or JPEG"):
        load_family_config(pool_config(tmp_path / "b", pool="empty"))
    with pytest.raises(SpecError, match=r"textures\.probability"):
        load_family_config(pool_config(tmp_path / "c", pool=str(tmp_path / "cfg" / "photos"),
                                       probability=1.5))


def test_pool_draws_are_seeded_recorded_and_change_only_textures(config):
    cfg = load_family_config(config)
    plain = cfg.model_copy(update={"textures": None})
    pool = Path(cfg.textures.pool)
    chosen = set()
    for index in range(4):
        spec, params = sample_scene(cfg, seed=7, index=index)
        again, params_again = sample_scene(cfg, seed=7, index=index)
        assert spec.to_json() == again.to_json() and params == params_again
        records = params["textures"]
        photos = {o.name: o.material.texture for o in spec.objects
                  if o.material.texture is not None and o.material.texture.type == "image"}
        assert [r["object"] for r in records] == list(photos)
        for r in records:
            tex = photos[r["object"]]
            assert Path(r["source"]).parent == pool and tex.path == r["source"]
            assert r["sha256"] == tex.sha256 == file_sha256(Path(r["source"]))
            assert r["file"] == f"textures/{r['sha256'][:16]}{Path(r['source']).suffix}"
        assert len({r["source"] for r in records}) == len(records)  # none twice in a sample
        base, _ = sample_scene(plain, seed=7, index=index)
        eligible = [o for o in base.objects if takes_photo(o)]
        assert len(records) == min(3, len(eligible))  # probability 1, three photos
        for a, b in zip(spec.objects, base.objects, strict=True):  # the rest is unchanged
            assert (a.name, a.shape, a.to_world, a.tags) == (b.name, b.shape, b.to_world, b.tags)
            if a.name not in photos:
                assert a.material == b.material
        assert spec.lights == base.lights and spec.sensor == base.sensor
        chosen.add(tuple(r["source"] for r in records))
    assert len(chosen) > 1  # the draw depends on the sample


def test_photo_scales_are_drawn_in_the_pools_scale_range(config):
    cfg = load_family_config(config)
    narrow = type(cfg).model_validate(
        {**cfg.model_dump(), "textures": {**cfg.textures.model_dump(), "scale": [0.15, 0.2]}})
    scales = [o.material.texture.scale for index in range(3)
              for o in sample_scene(narrow, seed=7, index=index)[0].objects
              if o.material.texture is not None and o.material.texture.type == "image"]
    assert scales and all(0.15 <= s <= 0.2 for s in scales)
    # with scale_width the span follows the image width: half at twice the width
    relative = type(cfg).model_validate(
        {**narrow.model_dump(), "textures": {**narrow.textures.model_dump(),
                                             "scale_width": 40}})
    wide = relative.at_size(80, 60)

    def spans(c):
        return [o.material.texture.scale for o in sample_scene(c, seed=7, index=0)[0].objects
                if o.material.texture is not None and o.material.texture.type == "image"]
    assert relative.rig.width == 40 and spans(relative) == spans(narrow)
    assert spans(wide) == pytest.approx([x / 2 for x in spans(narrow)])
    bad = config.with_name("bad.yaml")  # beside it: its pool folder resolves
    bad.write_text(config.read_text().replace("probability: 1.0}",
                                              "probability: 1.0, scale: [0.5, 20]}"))
    with pytest.raises(SpecError, match=r"textures\.scale: .*must lie inside \(0, 16\]"):
        load_family_config(bad)


def test_pool_corpus_is_byte_identical_checked_resumed_and_rerenders(tmp_path, config):
    a, b = tmp_path / "a", tmp_path / "b"
    assert generate(config, a, 2, seed=5)["done"] == 2
    assert generate(config, b, 2, seed=5)["done"] == 2
    assert files_of(a / "samples") == files_of(b / "samples")
    entries = Dataset(a).finished()
    for index, entry in entries.items():
        folder = a / "samples" / f"{index:06d}"
        records = entry["params"]["textures"]
        assert records and all(r["file"] in entry["files"] for r in records)
        for r in records:
            assert file_sha256(folder / r["file"]) == r["sha256"]
    info = json.loads((a / "dataset.json").read_text())
    assert info["texture_pool"]["images"] == 3
    results, _ = check_dataset(a)
    assert results and all(r.ok for r in results), [r.problems for r in results]

    # the sample folder alone re-renders the sample (pool gone), byte for byte
    (tmp_path / "cfg" / "photos").rename(tmp_path / "moved")
    render_file(a / "samples" / "000001" / "scene.json", tmp_path / "again")
    assert files_of(tmp_path / "again") == files_of(a / "samples" / "000001")

    # resume: same pool -> nothing to do; a pool whose listing changed is refused
    (tmp_path / "moved").rename(tmp_path / "cfg" / "photos")
    assert generate(config, a, 2, seed=5)["skipped"] == 2
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "cfg" / "photos" / "zz.png")
    pool_images.cache_clear()  # a new run lists the pool afresh
    with pytest.raises(SpecError, match="texture pool"):
        generate(config, a, 3, seed=5)
