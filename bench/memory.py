"""Benchmark: resident memory of the renderers against sample count during ``generate``.

Generates ``-n`` small samples (default 100 flying samples at 64x48, spp 2, seed 0)
through the real ``generate`` path with 1 and 2 workers, each twice: "before", with
``MOCHA_SYNTH_KEEP_CACHES=1`` (workers keep Dr.Jit's kernel and allocation caches and
glibc's free heap, as they did before ``render.corpus.release_memory``), and "after",
the default. After every finished sample it reads VmRSS from /proc for each process
that renders: the driver itself with 1 worker (it renders in-process), each pool worker
with 2. Prints resident MB per worker every 10 samples, and the least-squares slope in
MB per sample after a warm-up: for all renderers together against the corpus count, and
for each worker against the samples it rendered (counted as corpus count / workers).
Also checks that "before" and "after" wrote the same sample files (sha256). Writes JSON.

    python bench/memory.py --out bench/results/memory.json
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package, also in pool workers).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import os
import tempfile
import time

import numpy as np

from render.api import generate
from render.corpus import KEEP_CACHES_ENV, SAMPLES_PER_WORKER
from render.dataset import Dataset

REPO = Path(__file__).resolve().parents[1]


def rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def pool_workers(parent: int) -> list[int]:
    """Children of ``parent`` that are multiprocessing spawn workers (not the tracker)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmd = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and b"spawn_main" in cmd:
            out.append(int(stat.parent.name))
    return sorted(out)


def slope(points: list[tuple[float, float]]) -> float | None:
    if len(points) < 3:
        return None
    x, y = np.array(points, dtype=float).T
    return float(np.polyfit(x, y, 1)[0])


def run_case(config: Path, n: int, workers: int, keep_caches: bool, size, spp: int,
             warmup: int) -> dict:
    if keep_caches:
        os.environ[KEEP_CACHES_ENV] = "1"  # read by every renderer, pool workers included
    else:
        os.environ.pop(KEEP_CACHES_ENV, None)
    series: list[dict] = []  # one per finished sample: {"samples", "rss": {pid: MB}}

    def measure(done: int, total: int) -> None:
        pids = [os.getpid()] if workers == 1 else pool_workers(os.getpid())
        rss = {str(p): m for p in pids if (m := rss_mb(p)) is not None}
        series.append({"samples": done, "rss": rss, "driver": rss_mb(os.getpid())})

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        counts = generate(config, Path(tmp) / "ds", n, seed=0, spp=spp, workers=workers,
                          size=size, progress=measure)
        wall = time.perf_counter() - t0
        hashes = {e["index"]: e["files"] for e in Dataset(Path(tmp) / "ds").read_manifest()
                  if e["status"] == "ok"}
    os.environ.pop(KEEP_CACHES_ENV, None)
    if counts["failed"]:
        raise SystemExit(f"{workers} workers: {counts['failed']} samples failed")
    late = [s for s in series if s["samples"] > warmup]
    total = slope([(s["samples"], sum(s["rss"].values())) for s in late])
    per_worker = {}
    for pid in sorted({p for s in late for p in s["rss"]}):
        pts = [(s["samples"] / workers, s["rss"][pid]) for s in late if pid in s["rss"]]
        if (k := slope(pts)) is not None:
            per_worker[pid] = k
    return {"workers": workers, "caches": "kept (before)" if keep_caches else "released (after)",
            "samples": n, "wall_s": wall, "slope_mb_per_sample_all": total,
            "slope_mb_per_sample_per_worker": per_worker, "series": series,
            "hashes": hashes}


def write(path: Path, meta: dict, rows: list[dict]) -> None:
    rows = [{k: v for k, v in r.items() if k != "hashes"} for r in rows]
    path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")


def at(series: list[dict], k: int) -> str:
    for s in series:
        if s["samples"] == k:
            return "/".join(f"{v:.0f}" for _, v in sorted(s["rss"].items()))
    return "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="flying")
    ap.add_argument("-n", type=int, default=100, help="samples per case")
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=48)
    ap.add_argument("--spp", type=int, default=2)
    ap.add_argument("--warmup", type=int, default=20, help="samples left out of the slope")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "memory.json")
    args = ap.parse_args()
    config = REPO / "configs" / "families" / f"{args.family}.yaml"
    meta = {"family": args.family, "width": args.width, "height": args.height,
            "spp": args.spp, "seed": 0, "warmup": args.warmup, "cpus": os.cpu_count(),
            "samples_per_worker": SAMPLES_PER_WORKER}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for workers in args.workers:
        for keep in (True, False):
            rows.append(run_case(config, args.n, workers, keep, (args.width, args.height),
                                 args.spp, args.warmup))
            r = rows[-1]
            print(f"  done {workers} workers, caches {r['caches']}: "
                  f"{r['slope_mb_per_sample_all']:.2f} MB/sample, {r['wall_s']:.0f} s",
                  flush=True)
            write(args.out, meta, rows)  # after every case: a long run keeps what it has
    same = all(r["hashes"] == rows[0]["hashes"] for r in rows)

    print("\nresident MB per worker (1 worker: the driver renders in-process) against "
          "samples finished")
    names = [f"{r['workers']}w {r['caches'].split()[0]}" for r in rows]
    print(f"{'samples':>7} " + " ".join(f"{n:>17}" for n in names))
    for k in sorted({min(args.n, 1)} | set(range(10, args.n + 1, 10))):
        print(f"{k:>7} " + " ".join(f"{at(r['series'], k):>17}" for r in rows))

    head = (f"\n{'workers':>7} {'caches':<17} {'samples':>7} {'wall s':>7} "
            f"{'MB/sample all':>13} {'MB/sample per worker':>21}")
    print(head)
    print("-" * len(head.strip()))
    for r in rows:
        per = ", ".join(f"{v:.2f}" for v in r["slope_mb_per_sample_per_worker"].values())
        print(f"{r['workers']:>7} {r['caches']:<17} {r['samples']:>7} {r['wall_s']:>7.0f} "
              f"{r['slope_mb_per_sample_all']:>13.2f} {per:>21}")
    print(f"slopes: least squares over samples {args.warmup + 1}..{args.n}; "
          f"same sample files in every case: {'yes' if same else 'NO'}")

    write(args.out, {**meta, "same_sample_files": same}, rows)
    print(f"wrote {args.out}")
    if not same:
        raise SystemExit("the cache release changed sample files")


if __name__ == "__main__":
    main()
