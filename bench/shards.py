"""Benchmark: samples/s read and decoded from tar shards against the folder loader.

On one corpus (``--corpus DS``, or one generated here from a family config), in one
process (no loader workers): the folder loader (``OurCorpus``, one file per field) and the
shard stream (``ShardStream`` over ``export --layout webdataset``, shuffle buffer on),
each read only (the bytes the decoder needs) and read + decoded into the sample dict
(no augmentation). Every case runs ``--repeats`` passes over the whole corpus and keeps
the fastest, after one untimed pass that warms the page cache: these are local-disk,
warm-cache rates, the decoding cost and the per-file overhead, not network rates.

    python bench/shards.py --out bench/results/shards.json
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import os
import tempfile
import time

from render.api import generate
from render.corpus.dataset import Dataset
from render.corpus.export import export_dataset
from train.datasets import OurCorpus, ShardStream
from train.datasets.ours import DECODED_FILES

REPO = Path(__file__).resolve().parents[1]


def folder_read(ds: OurCorpus) -> int:
    for folder, _ in ds.items:
        for f in DECODED_FILES:
            (folder / f).read_bytes()
    return len(ds)


def folder_decode(ds: OurCorpus) -> int:
    for i in range(len(ds)):
        ds[i]
    return len(ds)


def shard_read(stream: ShardStream) -> int:
    return sum(1 for _ in stream._raw(list(range(len(stream.urls)))))


def shard_decode(stream: ShardStream) -> int:
    return sum(1 for _ in stream)


def best_rate(run, repeats: int) -> tuple[float, int]:
    """(samples/s of the fastest of ``repeats`` timed passes, samples per pass)."""
    run()  # warm the page cache
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        n = run()
        best = min(best, time.perf_counter() - t0)
    return n / best, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, help="an existing dataset folder (else generated)")
    ap.add_argument("--family", default="flying")
    ap.add_argument("-n", type=int, default=32, help="samples to generate")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2, help="renderers when generating")
    ap.add_argument("--shard-size", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "shards.json")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        corpus = args.corpus
        if corpus is None:
            corpus = Path(tmp) / "ds"
            t0 = time.perf_counter()
            generate(REPO / "configs" / "families" / f"{args.family}.yaml", corpus, args.n,
                     spp=args.spp, workers=args.workers, size=(args.width, args.height))
            print(f"  generated {args.n} samples in {time.perf_counter() - t0:.0f} s",
                  flush=True)
        shards = Path(tmp) / "shards"
        export_dataset(corpus, "webdataset", shards, shard_size=args.shard_size)
        folder, stream = OurCorpus(corpus), ShardStream(shards)
        files = sum(len(e["files"]) for e in Dataset(corpus).finished().values())
        rows = []
        for loader, what, run in (("folder", "read", lambda: folder_read(folder)),
                                  ("shards", "read", lambda: shard_read(stream)),
                                  ("folder", "read + decode", lambda: folder_decode(folder)),
                                  ("shards", "read + decode", lambda: shard_decode(stream))):
            rate, n = best_rate(run, args.repeats)
            rows.append({"loader": loader, "what": what, "samples": n, "samples_per_s": rate})
            print(f"  done {loader} {what}: {rate:.1f} samples/s", flush=True)
        sample = folder[0]
        size = tuple(sample["left"].shape[-2:])
        shard_bytes = sum(p.stat().st_size for p in shards.glob("shard-*.tar"))
    head = f"{'loader':<7} {'what':<14} {'samples':>7} {'samples/s':>10} {'vs folder':>9}"
    print(head)
    print("-" * len(head))
    base = {r["what"]: r["samples_per_s"] for r in rows if r["loader"] == "folder"}
    for r in rows:
        r["ratio_vs_folder"] = r["samples_per_s"] / base[r["what"]]
        print(f"{r['loader']:<7} {r['what']:<14} {r['samples']:>7} {r['samples_per_s']:>10.1f} "
              f"{r['ratio_vs_folder']:>8.2f}x")
    meta = {"corpus": str(args.corpus) if args.corpus else f"generated {args.family}",
            "image_hw": size, "spp": args.spp, "shard_size": args.shard_size,
            "files": files, "shard_bytes": shard_bytes, "repeats": args.repeats,
            "cpus": os.cpu_count(), "process": "one (no loader workers), warm page cache"}
    print(f"{meta['image_hw'][1]}x{meta['image_hw'][0]}, {files} files in "
          f"{rows[0]['samples']} folders vs {shard_bytes / 1e6:.1f} MB in shards of "
          f"{args.shard_size}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
