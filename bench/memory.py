"""Benchmark: resident memory of the renderers against sample count during ``generate``.

Generates ``-n`` small samples (default 100 flying samples at 64x48, spp 2, seed 0)
through the real ``generate`` path with 1 and 2 workers, each twice: "before", with
``MOCHA_SYNTH_KEEP_CACHES=1`` (workers keep Dr.Jit's kernel and allocation caches and
glibc's free heap, as they did before ``render.corpus.release_memory``), and "after",
the default. Each case runs in a fresh Python process.

After every finished sample it reads, from /proc, the memory of each process that
renders: the driver itself with 1 worker (it renders in-process), each pool worker with
2. VmRSS is the resident memory (the issue's measure); RssAnon is its private part (heap
and Dr.Jit memory, without the shared-library and model pages that come and go). A pool
worker is measured only while it is idle, between two samples (it used no CPU over
50 ms), so every point is taken after a sample and its release. Prints VmRSS per worker
every 10 samples and the least-squares slopes after a warm-up, in MB per sample: for
every renderer together against the corpus count, and for each worker against the
samples it rendered (counted as corpus count / workers). Checks that every case wrote the
same sample files (sha256). Writes JSON.

    python bench/memory.py --out bench/results/memory.json [--workers 2]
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
import subprocess
import tempfile
import time

import numpy as np

from render.corpus import KEEP_CACHES_ENV, SAMPLES_PER_WORKER

REPO = Path(__file__).resolve().parents[1]
CASES = [(w, keep) for w in (1, 2) for keep in (True, False)]


def proc_memory(pid: int) -> dict[str, float] | None:
    """VmRSS and RssAnon (MB) and CPU ticks used so far, or None if the process is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        ticks = sum(map(int, Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1]
                        .split()[11:13]))
    except (OSError, ValueError):
        return None
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    return {"rss": int(fields["VmRSS"].split()[0]) / 1024.0,
            "anon": int(fields["RssAnon"].split()[0]) / 1024.0, "ticks": ticks}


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


def idle_memory(workers: int) -> dict[str, dict[str, float]]:
    """Memory of each renderer that is between samples now (pid -> rss, anon)."""
    if workers == 1:  # progress runs in the driver, which rendered (and released) the sample
        m = proc_memory(os.getpid())
        return {str(os.getpid()): m} if m else {}
    pids = pool_workers(os.getpid())
    first = {p: proc_memory(p) for p in pids}
    time.sleep(0.05)
    out = {}
    for p in pids:
        m = proc_memory(p)
        if m and first[p] and m["ticks"] == first[p]["ticks"]:
            out[str(p)] = m
    return out


def slope(points: list[tuple[float, float]]) -> float | None:
    if len(points) < 3:
        return None
    x, y = np.array(points, dtype=float).T
    return float(np.polyfit(x, y, 1)[0])


def slopes(series: list[dict], workers: int, warmup: int, key: str) -> tuple[float, list]:
    """(all renderers per corpus sample, [each worker per own sample]) for ``key``."""
    late = [s for s in series if s["samples"] > warmup]
    per_corpus = {}
    for pid in sorted({p for s in late for p in s["idle"]}):
        k = slope([(s["samples"], s["idle"][pid][key]) for s in late if pid in s["idle"]])
        if k is not None:
            per_corpus[pid] = k
    return sum(per_corpus.values()), [k * workers for k in per_corpus.values()]


def run_case(config: Path, n: int, workers: int, size, spp: int) -> dict:
    """One case in this process (the caller sets KEEP_CACHES_ENV)."""
    from render.api import generate
    from render.dataset import Dataset

    series: list[dict] = []

    def measure(done: int, total: int) -> None:
        series.append({"samples": done, "idle": idle_memory(workers)})

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        counts = generate(config, Path(tmp) / "ds", n, seed=0, spp=spp, workers=workers,
                          size=size, progress=measure)
        wall = time.perf_counter() - t0
        hashes = {e["index"]: e["files"] for e in Dataset(Path(tmp) / "ds").read_manifest()
                  if e["status"] == "ok"}
    if counts["failed"]:
        raise SystemExit(f"{workers} workers: {counts['failed']} samples failed")
    return {"wall_s": wall, "series": series, "hashes": hashes}


def last_idle(series: list[dict], k: int) -> str:
    """VmRSS of each worker at its last idle point up to sample ``k``."""
    seen: dict[str, float] = {}
    for s in series:
        if s["samples"] > k:
            break
        seen.update({p: m["rss"] for p, m in s["idle"].items()})
    return "/".join(f"{v:.0f}" for _, v in sorted(seen.items())) or "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="flying")
    ap.add_argument("-n", type=int, default=100, help="samples per case")
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=48)
    ap.add_argument("--spp", type=int, default=2)
    ap.add_argument("--warmup", type=int, default=20, help="samples left out of the slope")
    ap.add_argument("--workers", type=int, nargs="+", choices=(1, 2), default=[1, 2],
                    help="worker counts to run (each before and after)")
    ap.add_argument("--caches", nargs="+", choices=("kept", "released"),
                    default=["kept", "released"], help="before (kept) and/or after (released)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "memory.json")
    ap.add_argument("--case", type=int, help=argparse.SUPPRESS)  # internal: one case
    args = ap.parse_args()
    config = REPO / "configs" / "families" / f"{args.family}.yaml"
    size = (args.width, args.height)
    if args.case is not None:  # child process: run CASES[case], write its JSON to --out
        args.out.write_text(json.dumps(run_case(config, args.n, CASES[args.case][0], size,
                                                args.spp)))
        return

    meta = {"family": args.family, "width": args.width, "height": args.height,
            "spp": args.spp, "seed": 0, "warmup": args.warmup, "cpus": os.cpu_count(),
            "samples_per_worker": SAMPLES_PER_WORKER}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows, hashes = [], []
    for i, (workers, keep) in enumerate(CASES):
        if workers not in args.workers or ("kept" if keep else "released") not in args.caches:
            continue
        env = {k: v for k, v in os.environ.items() if k != KEEP_CACHES_ENV}
        if keep:
            env[KEEP_CACHES_ENV] = "1"  # read by every renderer, pool workers included
        with tempfile.NamedTemporaryFile(suffix=".json") as part:
            subprocess.run([sys.executable, __file__, "--case", str(i), "--out", part.name,
                            "-n", str(args.n), "--family", args.family, "--width",
                            str(args.width), "--height", str(args.height), "--spp",
                            str(args.spp)], env=env, check=True)
            res = json.loads(Path(part.name).read_text())
        hashes.append(res.pop("hashes"))
        row = {"workers": workers, "caches": "kept (before)" if keep else "released (after)",
               "samples": args.n, **res}
        for key in ("rss", "anon"):
            row[f"{key}_mb_per_sample_all"], row[f"{key}_mb_per_sample_per_worker"] = \
                slopes(res["series"], workers, args.warmup, key)
        rows.append(row)
        print(f"  done {workers} workers, caches {row['caches']}: VmRSS "
              f"{row['rss_mb_per_sample_all']:.2f} MB/sample, {row['wall_s']:.0f} s",
              flush=True)
        args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    same = all(h == hashes[0] for h in hashes)

    print("\nVmRSS MB per worker between samples (1 worker: the driver, which renders "
          "in-process) against samples finished")
    names = [f"{r['workers']}w {r['caches'].split()[0]}" for r in rows]
    print(f"{'samples':>7} " + " ".join(f"{n:>13}" for n in names))
    for k in [1, *range(10, args.n + 1, 10)]:
        print(f"{k:>7} " + " ".join(f"{last_idle(r['series'], k):>13}" for r in rows))

    def per(r: dict, key: str) -> str:
        return ", ".join(f"{v:.2f}" for v in r[f"{key}_mb_per_sample_per_worker"])

    head = (f"\n{'workers':>7} {'caches':<17} {'wall s':>6} {'VmRSS MB/sample':>15} "
            f"{'per worker':>12} {'RssAnon MB/sample':>17} {'per worker':>12}")
    print(head)
    print("-" * len(head.strip()))
    for r in rows:
        print(f"{r['workers']:>7} {r['caches']:<17} {r['wall_s']:>6.0f} "
              f"{r['rss_mb_per_sample_all']:>15.2f} {per(r, 'rss'):>12} "
              f"{r['anon_mb_per_sample_all']:>17.2f} {per(r, 'anon'):>12}")
    print(f"slopes: least squares over samples {args.warmup + 1}..{args.n} (MB/sample: all "
          f"renderers per corpus sample; per worker: per sample it rendered); same sample "
          f"files in every case: {'yes' if same else 'NO'}")
    args.out.write_text(json.dumps({"meta": {**meta, "same_sample_files": same},
                                    "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    if not same:
        raise SystemExit("the cache release changed sample files")


if __name__ == "__main__":
    main()
