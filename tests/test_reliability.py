"""Reliability gaps of issue 24: a sample that fails during ``generate`` says so on
stderr with its id; a resume drops the temporaries of every atomic writer that a
killed run left; a texture or mesh file of the wrong kind is one error naming the
field and the file. (Config ranges bounded like the scene format: test_config_bounds.)"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import affine, rig_dict, scene_dict

import scenes.families
from render.corpus.dataset import Dataset
from render.corpus.shards import INDEX
from render.paths import drop_stale_temporaries, temporary
from train import checkpoint
from train.cli import main

CONFIG = """family: flying
rig: {width: 24, height: 18, fx: [20, 22], baseline: [0.1, 0.15]}
disparity: [2, 8]
spp: 1
flying: {objects: [1, 2]}
weather: {fog: 0, rain: 0, snow: 0, night: 0, droplets: 0}
"""


@pytest.fixture
def config(tmp_path) -> Path:
    path = tmp_path / "small.yaml"
    path.write_text(CONFIG)
    return path


def test_a_sample_that_fails_during_generate_is_one_error_line_with_its_id(
        config, tmp_path, monkeypatch, capsys):
    """Sample 1's scene raises (both attempts): stderr holds exactly one line for it,
    ``error: sample 000001 failed: <why>``, the manifest the same error; sample 0 and 2
    render and the exit status is 1."""
    real = scenes.families.sample_scene

    def failing(cfg, seed, index):
        if index == 1:
            raise ValueError("the sampler broke\nsecond line")
        return real(cfg, seed, index)

    monkeypatch.setattr(scenes.families, "sample_scene", failing)
    out = tmp_path / "ds"
    assert main(["generate", str(config), "--out", str(out), "-n", "3"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: sample 000001 failed: ValueError: the sampler broke"], err
    status = {e["index"]: e for e in Dataset(out).read_manifest()}
    assert status[1]["status"] == "failed" and "the sampler broke" in status[1]["error"]
    assert status[0]["status"] == status[2]["status"] == "ok"


def test_a_resume_drops_the_temporaries_every_atomic_writer_left(config, tmp_path):
    """What a SIGKILL during ``generate --shards`` leaves, made by hand with a dead pid:
    ``dataset.json``'s and the shard index's temporary files, a shard's, a sample
    folder's and a replaced sample folder's. The rerun removes all and finishes."""
    out, shards = tmp_path / "ds", tmp_path / "shards"
    args = ["generate", str(config), "--out", str(out), "-n", "2", "--shards", str(shards),
            "--shard-size", "1"]
    assert main(args) == 0
    dead = 2**22 + 7  # above Linux's pid_max default: no live writer has it
    stale = [out / f".dataset.json.tmp-{dead}", shards / f".{INDEX}.tmp-{dead}",
             shards / f".shard-000001.tar.tmp-{dead}"]
    for p in stale:
        p.write_text("torn")
    folders = [out / "samples" / f".000001.tmp-{dead}", out / "samples" / f".000000.old-{dead}"]
    for p in folders:
        p.mkdir()
        (p / "im0.png").write_bytes(b"torn")
    keep = out / "samples" / ".hidden-note"  # not a temporary: left alone
    keep.write_text("mine")
    assert main(args) == 0
    assert not any(p.exists() for p in stale + folders)
    assert keep.exists()
    assert json.loads((shards / INDEX).read_text())["complete"]


def test_a_training_resume_drops_a_torn_checkpoint_temporary(tmp_path):
    """The checkpoint writer's temporary has the shared name pattern, and the function
    a resume calls (train.loop, before loading) removes it, files and folders alike."""
    last = tmp_path / "checkpoints" / "last.pt"
    last.parent.mkdir()
    torn = temporary(last)
    assert torn.name == f".last.pt.tmp-{os.getpid()}"
    torn.write_bytes(b"torn")
    model = torch.nn.Linear(2, 2)
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    sched = torch.optim.lr_scheduler.StepLR(opt, 1)
    scaler = torch.amp.GradScaler("cpu", enabled=False)
    checkpoint.save(last, 3, model, opt, sched, scaler, {})  # its own temporary renamed
    assert drop_stale_temporaries(last.parent) == []  # save left none
    torn.write_bytes(b"torn")
    assert drop_stale_temporaries(last.parent) == [torn] and last.is_file()


def _scene(tmp_path: Path, **obj) -> Path:
    wall = {"name": "wall", "shape": {"type": "rectangle"}, "to_world": affine((5, 5, 1),
                                                                              (0, 0, 3))}
    data = scene_dict(rig_dict(width=24, height=18, f=20.0), [wall, {"name": "thing",
                      "to_world": affine((0.5, 0.5, 0.5), (0, 0, 2)), **obj}], spp=1)
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(data))
    return path


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_an_image_texture_that_is_not_an_image_names_the_field_and_the_file(tmp_path, capsys):
    (tmp_path / "notes.png").write_text("not a picture\n")
    path = _scene(tmp_path, shape={"type": "sphere"},
                  material={"texture": {"type": "image", "path": "notes.png"}})
    assert main(["render", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_error(capsys)
    assert line.startswith("error: objects[1].material.texture.path: ") and "notes.png" in line
    assert "BytesIO" not in line and "not an image file" in line
    assert not (tmp_path / "out").exists()


def test_a_mesh_path_to_an_image_names_the_field_and_the_file(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "photo.png")
    path = _scene(tmp_path, shape={"type": "mesh", "path": "photo.png"})
    assert main(["render", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_error(capsys)
    assert line.startswith("error: objects[1].shape.path: photo.png: cannot read mesh"), line
    assert not (tmp_path / "out").exists()
