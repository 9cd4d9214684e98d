"""Training: loss goes down, exact resume after an interruption, DDP ranks agree."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from mocha import MoChaConfig
from scenes.errors import SpecError
from scenes.strict import load_yaml
from train.config import load_train_config

SMALL = Path(__file__).resolve().parents[1] / "configs/train/small.yaml"

CORPUS = """family: flying
rig: {width: 64, height: 48, fx: [52, 56], baseline: [0.1, 0.15]}
disparity: [2, 16]
spp: 4
flying: {objects: [3, 5]}
"""


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    (root / "flying.yaml").write_text(CORPUS)
    res = subprocess.run([sys.executable, "-m", "train.cli", "generate", str(root / "flying.yaml"),
                          "--out", str(root / "ds"), "-n", "4"], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    return root / "ds"


def write_config(folder: Path, corpus: Path, steps: int, **extra) -> Path:
    cfg = {"model": {"backbone": "test_efficientnet", "train_iters": 2, "valid_iters": 2,
                     "max_disp": 32, "feature_dims": [32, 16, 16, 16],
                     "context_dims": [16, 16, 16], "hidden_dims": [16, 16, 16],
                     "volume_dims": [4, 4, 8, 8], "motion_dim": 16, "remp_dim": 8},
           "data": {"train": [{"format": "ours", "path": str(corpus)}], "crop": [32, 64]},
           "optim": {"steps": steps, "batch_size": 1, "lr": 1e-3},
           "log_every": 1, "ckpt_every": 2, "seed": 3, **extra}
    path = folder / "train.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def run(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", "train", *args],
                          capture_output=True, text=True, timeout=900, env=env)


def digest(run_dir: Path, rank: int = 0) -> str:
    return json.loads((run_dir / "ranks" / f"rank{rank}.json").read_text())["parameters_sha256"]


def test_interrupted_and_resumed_run_equals_an_uninterrupted_one(corpus, tmp_path):
    cfg = write_config(tmp_path, corpus, steps=6)
    full, parts = tmp_path / "full", tmp_path / "parts"
    assert run(str(cfg), "--out", str(full)).returncode == 0
    first = run(str(cfg), "--out", str(parts), "--stop-at", "3")
    assert first.returncode == 0 and "step 3" in first.stdout
    assert digest(parts) != digest(full)
    second = run(str(cfg), "--out", str(parts))
    assert second.returncode == 0 and "step 6" in second.stdout, second.stderr
    assert digest(parts) == digest(full)
    rows = [json.loads(x) for x in (full / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(1, 7))
    resumed = [json.loads(x) for x in (parts / "metrics.jsonl").read_text().splitlines()]
    assert [r["loss"] for r in resumed] == [r["loss"] for r in rows]  # same batches, same loss
    assert (full / "config.yaml").exists() and any((full / "tensorboard").iterdir())


def test_torchrun_two_ranks_hold_identical_parameters(corpus, tmp_path):
    cfg = write_config(tmp_path, corpus, steps=2)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node",
                          "2", "--master_port", "29533", "-m", "train.cli", "train", str(cfg),
                          "--out", str(tmp_path / "ddp")], capture_output=True, text=True,
                         timeout=900, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    a, b = digest(tmp_path / "ddp", 0), digest(tmp_path / "ddp", 1)
    assert a == b
    single = tmp_path / "single"
    assert run(str(cfg), "--out", str(single)).returncode == 0
    assert digest(single) != a  # two ranks saw twice the data: they trained differently


def test_bad_training_config_names_file_and_key(corpus, tmp_path):
    cfg = write_config(tmp_path, corpus, steps=2)
    with pytest.raises(SpecError, match=r"train.yaml: optim.stepz: unknown key"):
        load_train_config(cfg, ["optim.stepz=3"])
    with pytest.raises(SpecError, match=r"train.yaml: model.depth: unknown key"):
        load_train_config(cfg, ["model.depth=3"])

    res = run(str(cfg), "--out", str(tmp_path / "r"), "--set", "optim.lr=-1")
    assert res.returncode == 2 and "optim.lr" in res.stderr and "Traceback" not in res.stderr


def test_exponent_floats_read_as_numbers_in_files_and_set(corpus, tmp_path):
    # YAML 1.1 (PyYAML's default) reads 1e-3 as a string; configs read YAML 1.2 floats
    cfg = write_config(tmp_path, corpus, steps=2)
    text = cfg.read_text()
    assert "lr: 0.001" in text
    cfg.write_text(text.replace("lr: 0.001", "lr: 5e-4"))
    assert load_train_config(cfg).optim.lr == 5e-4
    assert load_train_config(cfg, ["optim.lr=2E-3"]).optim.lr == 2e-3
    assert load_train_config(cfg, ["optim.lr=+1.5e-4"]).optim.lr == 1.5e-4
    with pytest.raises(SpecError, match=r"optim\.lr"):
        load_train_config(cfg, ["optim.lr=1e"])  # not a number: still a clear error


def test_shipped_training_config_is_valid():
    cfg = load_train_config(SMALL)
    assert cfg.model.backbone == "mobilenetv2_100"
    assert Path(cfg.data.train[0].path).is_absolute() and cfg.data.train[0].format == "ours"


@pytest.mark.parametrize("assignment, why", [
    ("model.max_disp=100", r"model.max_disp: Input should be a multiple of 32 \(got 100\)"),
    ("model.train_iters=true", r"model.train_iters: Input should be a valid integer \(got True\)"),
    ("model.image_max='1'", r"model.image_max: Input should be a valid number \(got '1'\)"),
    ("model.groups=5", r"model.groups: feature_dims\[0\] = 96 must be a multiple of groups = 5"),
    ("model.feature_dims=[96,128]", r"model.feature_dims: Tuple should have at least 4 items"),
    ("model.motif=wavelet", r"model.motif: Input should be 'mcg' or 'none'"),
])
def test_bad_model_field_is_one_line_naming_it(assignment, why):
    with pytest.raises(SpecError, match=rf"^{re.escape(str(SMALL))}: {why}"):
        load_train_config(SMALL, [assignment])


def test_dump_keeps_the_model_block_as_written(tmp_path):
    """A run's config.yaml and a checkpoint's config hold the model fields the config
    sets, not every default; the dump reads back to the same model."""
    cfg = load_train_config(SMALL, ["model.max_disp=64", "model.image_max=1"])
    written = cfg.model_dump(mode="json")["model"]
    assert written == {**load_yaml(SMALL.read_text())["model"], "max_disp": 64,
                       "image_max": 1.0}
    assert MoChaConfig.model_validate(written) == cfg.model


def test_init_starts_from_a_checkpoints_weights(corpus, tmp_path):
    """``init``: the model starts from a checkpoint's weights (optimiser and schedule
    fresh); a missing or ill-fitting checkpoint is one error line naming ``init``."""
    import torch

    from mocha import MoChaV2
    from train import checkpoint
    from train.loop import init_weights

    first = tmp_path / "first"
    assert run(str(write_config(tmp_path, corpus, steps=2)), "--out", str(first)).returncode == 0
    ckpt = first / "checkpoints" / "last.pt"
    cfg = load_train_config(write_config(tmp_path, corpus, steps=1, init=str(ckpt)))
    model = MoChaV2(cfg.model)
    init_weights(model, Path(cfg.init), torch.device("cpu"))
    saved = checkpoint.load(ckpt)["model"]
    assert all(torch.equal(v, saved[k]) for k, v in model.state_dict().items())
    tuned, fresh = tmp_path / "tuned", tmp_path / "fresh"
    assert run(str(write_config(tmp_path, corpus, steps=1, init=str(ckpt))), "--out",
               str(tuned)).returncode == 0
    assert run(str(write_config(tmp_path, corpus, steps=1)), "--out", str(fresh)).returncode == 0
    assert digest(tuned) != digest(fresh)
    res = run(str(write_config(tmp_path, corpus, steps=1, init="none.pt")), "--out",
              str(tmp_path / "bad"))
    assert res.returncode == 2 and "init: checkpoint not found" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
