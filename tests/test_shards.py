"""Tar shards: export and generate --shards (atomic, resumable after SIGKILL), the streaming
loader (same arrays as the folder loader, DDP split, exact resume), check, format: shards."""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
import yaml
from torch.utils.data import DataLoader

from render.corpus.shards import INDEX, folder_path
from scenes.errors import SpecError
from train.augment import AugmentConfig, Augmentor
from train.config import load_train_config
from train.datasets import OurCorpus, ShardStream, collate

SMALL = """family: flying
rig: {width: 32, height: 24, fx: [26, 30], baseline: [0.1, 0.15]}
disparity: [2, 12]
spp: 2
flying: {objects: [2, 3]}
"""
N, SIZE = 10, 2  # five shards, the split over 2 ranks x 2 workers is uneven


def cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=900, **kw)


def generate_args(out: Path) -> list[str]:
    """``generate --shards`` of the small corpus into ``out/ds`` and ``out/shards``."""
    (out / "small.yaml").write_text(SMALL)
    return ["generate", str(out / "small.yaml"), "--out", str(out / "ds"), "-n", str(N),
            "--seed", "5", "--workers", "2", "--shards", str(out / "shards"),
            "--shard-size", str(SIZE)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted ``generate --shards`` run: ``ds/`` and ``shards/``."""
    out = tmp_path_factory.mktemp("ref")
    res = cli(*generate_args(out))
    assert res.returncode == 0, res.stderr
    assert f"{N // SIZE} shards, {N} samples" in res.stdout
    return out


def shard_bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def assert_same_sample(a: dict, b: dict) -> None:
    assert set(a) == set(b) and a["name"] == b["name"]
    for key, value in a.items():
        if isinstance(value, torch.Tensor):
            assert value.dtype == b[key].dtype and torch.equal(value, b[key]), key
        elif key == "calib":
            assert all(torch.equal(value[k], b[key][k]) for k in value)
        else:
            assert value == b[key], key


def test_folder_to_shards_to_loader_gives_the_folder_loaders_arrays(reference, tmp_path):
    res = cli("export", reference / "ds", "--layout", "webdataset", "--out", tmp_path / "w3",
              "--shard-size", 3)
    assert res.returncode == 0, res.stderr
    index = json.loads((tmp_path / "w3" / INDEX).read_text())
    assert [s["count"] for s in index["shards"]] == [3, 3, 3, 1] and index["complete"]
    aug = Augmentor(AugmentConfig(crop=(16, 24)))
    for transform in (None, aug):
        folder = OurCorpus(reference / "ds", transform=transform, seed=4)
        stream = ShardStream(tmp_path / "w3", transform=transform, seed=4)
        for epoch in (0, 1):
            folder.set_epoch(epoch)
            stream.set_epoch(epoch)
            got = {s["name"]: s for s in stream}
            assert len(got) == len(folder) == N
            for i in range(N):
                want = folder[i]
                assert_same_sample(got[want["name"]], want)  # augmentation included
    # the same shard size gives generate --shards' files, byte for byte
    res = cli("export", reference / "ds", "--layout", "webdataset", "--out", tmp_path / "w2",
              "--shard-size", SIZE)
    assert res.returncode == 0, res.stderr
    assert shard_bytes(tmp_path / "w2") == shard_bytes(reference / "shards")
    again = cli("export", reference / "ds", "--layout", "webdataset", "--out", tmp_path / "w2")
    assert again.returncode == 2 and "exists" in again.stderr


def test_fields_are_the_sample_folders_files_unchanged(reference):
    import tarfile

    with tarfile.open(reference / "shards" / "shard-000001.tar") as tar:
        members = {m.name: tar.extractfile(m).read() for m in tar}
    folder = reference / "ds" / "samples" / "000002"
    files = {p.relative_to(folder).as_posix(): p.read_bytes()
             for p in folder.rglob("*") if p.is_file()}
    fields = {folder_path(name.partition(".")[2]): data
              for name, data in members.items() if name.startswith("000002.")}
    assert fields == files and "scene.json" in fields and "calib.json" in fields


def test_sigkilled_generate_shards_resumes_to_the_same_shards(reference, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "train.cli", *generate_args(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    first = tmp_path / "shards" / "shard-000000.tar"
    deadline = time.time() + 600
    while not first.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool workers, mid-corpus
    proc.wait()
    written = sorted(p.name for p in (tmp_path / "shards").glob("shard-*.tar"))
    assert 1 <= len(written) < N // SIZE, "the kill must land part way"
    res = cli(*generate_args(tmp_path))
    assert res.returncode == 0, res.stderr
    assert "already done" in res.stdout and f"{N // SIZE} shards, {N} samples" in res.stdout
    lines = (tmp_path / "ds" / "manifest.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["index"] for x in lines) == list(range(N))  # no duplicates
    assert shard_bytes(tmp_path / "shards") == shard_bytes(reference / "shards")
    # killed between a shard's rename and the index: the shard is packed again, the same
    (tmp_path / "shards" / INDEX).unlink()
    (tmp_path / "shards" / ".shard-000003.tar.tmp-1").write_bytes(b"torn")
    res = cli(*generate_args(tmp_path))
    assert res.returncode == 0 and f"0 rendered, {N} already done" in res.stdout, res.stderr
    assert shard_bytes(tmp_path / "shards") == shard_bytes(reference / "shards")


def test_two_ranks_with_two_workers_see_disjoint_samples_covering_the_corpus(reference):
    index = json.loads((reference / "shards" / INDEX).read_text())
    shard_of = {k: i for i, s in enumerate(index["shards"]) for k in s["keys"]}
    seen = {}
    for rank in (0, 1):
        stream = ShardStream(reference / "shards", seed=1)
        stream.configure(rank, 2, 2, batch_size=1)
        stream.set_epoch(3)
        names = [s["name"] for s in DataLoader(stream, batch_size=None, num_workers=2)]
        assert len(names) == len(set(names))
        seen[rank] = set(names)
        # the split rule: shard k goes to global worker k mod 4, rank r has workers 2r, 2r+1
        assert {shard_of[n[-6:]] % 4 // 2 for n in names} == {rank}
    assert not seen[0] & seen[1]
    assert seen[0] | seen[1] == {f"ours/ds/{i:06d}" for i in range(N)}
    stream.configure(1, 2, 2, batch_size=1)
    assert stream.worker_batches(0) == [4, 2] and stream.worker_batches(1) == [2, 2]
    assert stream.batches_per_epoch() == 4  # every rank takes as many batches


def test_resume_mid_epoch_gives_the_rest_of_the_same_epoch(reference):
    stream = ShardStream(reference / "shards", seed=2, buffer=3)
    stream.configure(0, 1, 2, batch_size=1)  # workers hold 6 and 4 samples
    def names(epoch: int, skip: int) -> list[str]:
        return [b["name"][0] for b in stream.epoch_loader(epoch, skip, collate)]

    full = names(0, 0)
    assert sorted(full) == [f"ours/ds/{i:06d}" for i in range(N)]
    for skip in (1, 4, 9):  # 9: past the point where the second worker ran out
        assert names(0, skip) == full[skip:]
    other = names(1, 0)
    assert other != full and sorted(other) == sorted(full)  # a new order each epoch


def test_a_url_that_webdataset_opens(reference):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler,
                                directory=str(reference / "shards"))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/"
        names = sorted(s["name"] for s in ShardStream(url))
    finally:
        server.shutdown()
    local = sorted(s["name"] for s in ShardStream(f"file://{reference / 'shards'}"))
    assert names == local == [f"ours/ds/{i:06d}" for i in range(N)]


def test_check_verifies_hashes_counts_and_one_sample_per_shard(reference, tmp_path):
    res = cli("check", reference / "shards")
    assert res.returncode == 0, res.stdout
    assert f"{N // SIZE} shards checked ({N} samples, complete), 0 bad" in res.stdout
    copy = tmp_path / "copy"
    shutil.copytree(reference / "shards", copy)
    raw = bytearray((copy / "shard-000001.tar").read_bytes())
    raw[600] ^= 0xFF  # inside the first member's data
    (copy / "shard-000001.tar").write_bytes(bytes(raw))
    (copy / "shard-000003.tar").unlink()
    res = cli("check", copy)
    assert res.returncode == 1
    assert "sha256 mismatch" in res.stdout and "missing" in res.stdout


TINY_MODEL = {"backbone": "test_efficientnet", "train_iters": 2, "valid_iters": 2,
              "max_disp": 32, "feature_dims": [32, 16, 16, 16], "context_dims": [16, 16, 16],
              "hidden_dims": [16, 16, 16], "volume_dims": [4, 4, 8, 8], "motion_dim": 16,
              "remp_dim": 8}


def test_format_shards_trains_and_resumes_exactly(reference, tmp_path):
    cfg = {"model": TINY_MODEL, "seed": 3, "log_every": 1, "ckpt_every": 1, "workers": 0,
           "data": {"train": [{"format": "shards", "path": str(reference / "shards")}],
                    "crop": [32, 64]},
           "optim": {"steps": 3, "batch_size": 4, "lr": 1e-3}}  # 2 batches per epoch
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(cfg))

    def train(out: str, *extra: str) -> subprocess.CompletedProcess:
        res = cli("train", path, "--out", tmp_path / out, *extra,
                  env={**os.environ, "OMP_NUM_THREADS": "1"})  # deterministic CPU sums
        assert res.returncode == 0, res.stderr
        return res

    def digest(out: str) -> str:
        return json.loads((tmp_path / out / "ranks" / "rank0.json").read_text())[
            "parameters_sha256"]

    train("full")
    train("parts", "--stop-at", "1")
    train("parts")  # resumes at batch 1 of epoch 0, then goes on into epoch 1
    assert digest("parts") == digest("full")
    losses = [[json.loads(x)["loss"] for x in (tmp_path / d / "metrics.jsonl").read_text()
               .splitlines()] for d in ("full", "parts")]
    assert losses[0] == losses[1] and len(losses[0]) == 3


def test_a_stream_is_the_only_source_of_a_config(reference, tmp_path):
    shards = {"format": "shards", "path": str(reference / "shards")}
    for data in ({"train": [shards, {"format": "ours", "path": str(reference / "ds")}]},
                 {"train": [shards], "samples_per_epoch": 4}):
        (tmp_path / "t.yaml").write_text(yaml.safe_dump({"data": data}))
        with pytest.raises(SpecError, match="must be the only train source"):
            load_train_config(tmp_path / "t.yaml")
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(
        {"data": {"train": [{"format": "shards", "path": "https://example.org/corpus/"}]}}))
    assert load_train_config(tmp_path / "t.yaml").data.train[0].path == \
        "https://example.org/corpus/"  # a URL is not made a local path
