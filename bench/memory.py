"""Benchmark: resident memory of the renderers against sample count during ``generate``.

Generates ``-n`` small samples (default 100 flying samples at 64x48, spp 2, seed 0)
through the real ``generate`` path, each case in a fresh Python process: with 1 and 2
workers, "before" with ``MOCHA_SYNTH_KEEP_CACHES=1`` (workers keep Dr.Jit's kernel and
allocation caches and glibc's free heap, as they did before
``render.corpus.engines.release_memory``) and "after", the default. With 2 workers and
released caches it runs once per pool recycling policy (``--recycle``): ``none`` (a
worker lives for the whole run), ``N`` (replaced after N samples), ``N,M`` (after N
samples or when its resident memory has grown by more than M MB since its first
sample), ``default`` (``render.corpus.engines``'s ``SAMPLES_PER_WORKER`` and
``WORKER_GROWTH_MB``).

After every finished sample it reads, from /proc, the memory of each process that
renders: the driver itself with 1 worker (it renders in-process), each pool worker with
2. VmRSS is the resident memory (the issue's measure); RssAnon is its private part (heap
and Dr.Jit memory, without the shared-library and model pages that come and go). A pool
worker is measured only while it is idle between two samples (it used no CPU over 50 ms
and has loaded Dr.Jit), so every point is taken after a sample and its release. The
pool's memory at a corpus count is the sum, over the live workers, of each one's last
idle value (a point is left out until every live worker, a fresh replacement included,
has one). Prints the pool's memory every 10 samples and the least-squares slope of the
pool's memory against the corpus count after a warm-up, in MB per sample; the cost of
each case as pairs per minute (wall) and CPU seconds per pair (driver and workers), both
also as ratios against the 2-worker ``none`` case of the same run; and, with 2 workers,
a fresh worker's start cost (spawn, imports, Mitsuba variant, first kernels: its first
rendering of sample 0 less its second). Checks that every case wrote the same sample
files (sha256). Writes JSON.

    python bench/memory.py --out bench/results/memory.json [--workers 2]
        [--caches released] [--recycle none default]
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
import resource
import subprocess
import tempfile
import time

import numpy as np

from render.corpus.engines import KEEP_CACHES_ENV, SAMPLES_PER_WORKER, WORKER_GROWTH_MB

REPO = Path(__file__).resolve().parents[1]
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def parse_policy(text: str) -> tuple[int | None, float | None]:
    """(samples per worker or None, growth MB or None) of a ``--recycle`` value."""
    if text == "none":
        return None, None
    if text == "default":
        return SAMPLES_PER_WORKER, WORKER_GROWTH_MB
    count, _, growth = text.partition(",")
    try:
        return int(count), float(growth) if growth else None
    except ValueError:
        raise argparse.ArgumentTypeError(f"--recycle: '{text}' is not none, default, N "
                                         "or N,M") from None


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


def has_renderer(pid: int) -> bool:
    """Whether the process has loaded Dr.Jit (it has started rendering)."""
    try:
        return b"drjit" in Path(f"/proc/{pid}/maps").read_bytes()
    except OSError:
        return False


def measure_point(workers: int) -> dict:
    """The renderers alive now and the memory of those between samples (pid -> rss, anon)."""
    if workers == 1:  # progress runs in the driver, which rendered (and released) the sample
        m = proc_memory(os.getpid())
        return {"live": [str(os.getpid())], "idle": {str(os.getpid()): m} if m else {}}
    pids = pool_workers(os.getpid())
    first = {p: proc_memory(p) for p in pids}
    time.sleep(0.05)
    idle = {}
    for p in pids:
        m = proc_memory(p)
        if m and first[p] and m["ticks"] == first[p]["ticks"] and has_renderer(p):
            idle[str(p)] = m
    return {"live": [str(p) for p in pids], "idle": idle}


def pool_points(series: list[dict]) -> list[tuple[int, dict[str, dict]]]:
    """(corpus count, {live pid: its last idle memory}) where every live renderer has one."""
    last: dict[str, dict] = {}
    out = []
    for s in series:
        last.update(s["idle"])
        if s["live"] and all(p in last for p in s["live"]):
            out.append((s["samples"], {p: last[p] for p in s["live"]}))
    return out


def slope(points: list[tuple[float, float]]) -> float | None:
    if len(points) < 3:
        return None
    x, y = np.array(points, dtype=float).T
    return float(np.polyfit(x, y, 1)[0])


def first_job(config: Path, size, spp: int):
    """Sample 0 of ``config`` at ``size`` and its options as ``generate`` would send them
    to a worker."""
    from render.corpus.engines import FamilyJob
    from render.options import RenderOptions
    from scenes.families import load_family_config

    cfg = load_family_config(config)
    rig = cfg.rig.model_copy(update={"width": size[0], "height": size[1]})
    options = RenderOptions(spp=spp, clean_pass=cfg.sensor.clean_pass)
    return FamilyJob(0, cfg.model_copy(update={"rig": rig}), 0), options


def start_cost(config: Path, size, spp: int) -> dict:
    """Wall and CPU seconds of one fresh pool worker rendering sample 0 twice; the first
    less the second is what a worker's start costs."""
    from multiprocessing import connection, get_context

    from render.corpus.engines import _Worker

    (job, options), out = first_job(config, size, spp), {}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        w = _Worker(get_context("spawn"), tmp, options)
        for name in ("first", "second"):
            w.send(job)
            connection.wait([w.conn, w.proc.sentinel])
            res = w.result()
            if res is None or res[1] is not None:
                raise SystemExit(f"start cost: {w.death() if res is None else res[1]}")
            t1 = time.perf_counter()
            out[name] = {"wall_s": t1 - t0, "cpu_s": proc_memory(w.proc.pid)["ticks"] * TICK_S}
            t0 = t1
        out["second"]["cpu_s"] -= out["first"]["cpu_s"]
        w.stop()
    out["start"] = {k: out["first"][k] - out["second"][k] for k in ("wall_s", "cpu_s")}
    return out


def cpu_s() -> float:
    """CPU seconds of this process and its reaped children (the pool workers)."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def run_case(config: Path, n: int, workers: int, policy: str, size, spp: int) -> dict:
    """One case in this process (the caller sets KEEP_CACHES_ENV)."""
    from render.api import generate
    from render.corpus import engines
    from render.corpus.dataset import Dataset

    count, growth = parse_policy(policy)
    engines.SAMPLES_PER_WORKER = count if count is not None else n + 1
    engines.WORKER_GROWTH_MB = growth
    series: list[dict] = []

    def measure(done: int, total: int) -> None:
        series.append({"samples": done, **measure_point(workers)})

    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), cpu_s()
        counts = generate(config, Path(tmp) / "ds", n, seed=0, spp=spp, workers=workers,
                          size=size, progress=measure)
        wall, cpu = time.perf_counter() - t0, cpu_s() - c0
        hashes = {e["index"]: e["files"] for e in Dataset(Path(tmp) / "ds").read_manifest()
                  if e["status"] == "ok"}
    if counts["failed"]:
        raise SystemExit(f"{workers} workers: {counts['failed']} samples failed")
    return {"wall_s": wall, "cpu_s": cpu, "series": series, "hashes": hashes}


def summarize(row: dict, warmup: int) -> None:
    """Add slopes (MB per corpus sample after ``warmup``), peak, workers started, cost."""
    points = pool_points(row["series"])
    late = [(k, m) for k, m in points if k > warmup]
    for key in ("rss", "anon"):
        row[f"{key}_mb_per_sample"] = slope([(k, sum(v[key] for v in m.values()))
                                             for k, m in late])
    row["peak_rss_mb"] = max(sum(v["rss"] for v in m.values()) for _, m in points)
    row["workers_started"] = len({p for s in row["series"] for p in s["live"]})
    row["pairs_per_min"] = row["samples"] / row["wall_s"] * 60.0
    row["cpu_s_per_pair"] = row["cpu_s"] / row["samples"]


def pool_at(row: dict, k: int) -> str:
    """VmRSS of each live renderer at the last complete point up to corpus count ``k``."""
    seen = [m for j, m in pool_points(row["series"]) if j <= k]
    return "/".join(f"{v['rss']:.0f}" for _, v in sorted(seen[-1].items())) if seen else "-"


def report(rows: list[dict], n: int, warmup: int, start: dict | None, same: bool) -> None:
    print("\nVmRSS MB of each renderer between samples (1 worker: the driver, which renders "
          "in-process) against samples finished")
    names = [f"{r['workers']}w {r['caches'].split()[0]} {r['recycle']}" for r in rows]
    print(f"{'samples':>7} " + " ".join(f"{x:>17}" for x in names))
    for k in [1, *range(10, n + 1, 10)]:
        print(f"{k:>7} " + " ".join(f"{pool_at(r, k):>17}" for r in rows))
    base = next((r for r in rows if r["workers"] == 2 and r["recycle"] == "none"
                 and r["caches"].startswith("released")), None)

    def ratio(r: dict, key: str) -> str:
        return f"{r[key] / base[key]:.3f}" if base else "-"

    head = (f"\n{'workers':>7} {'caches':<17} {'recycle':<9} {'started':>7} {'wall s':>6} "
            f"{'pairs/min':>9} {'ratio':>6} {'CPU s/pair':>10} {'ratio':>6} "
            f"{'VmRSS MB/sample':>15} {'RssAnon MB/sample':>17} {'peak MB':>7}")
    print(head)
    print("-" * len(head.strip()))
    for r in rows:
        print(f"{r['workers']:>7} {r['caches']:<17} {r['recycle']:<9} "
              f"{r['workers_started']:>7} {r['wall_s']:>6.0f} {r['pairs_per_min']:>9.2f} "
              f"{ratio(r, 'pairs_per_min'):>6} {r['cpu_s_per_pair']:>10.2f} "
              f"{ratio(r, 'cpu_s_per_pair'):>6} {r['rss_mb_per_sample']:>15.2f} "
              f"{r['anon_mb_per_sample']:>17.2f} {r['peak_rss_mb']:>7.0f}")
    print(f"slopes: least squares of the renderers' summed memory over samples {warmup + 1}.."
          f"{n} (MB per corpus sample); ratios against 2 workers, released, recycle none; "
          f"same sample files in every case: {'yes' if same else 'NO'}")
    if start is not None:
        print("fresh worker, sample 0 rendered twice: " + ", ".join(
            f"{k} {v['wall_s']:.1f} s wall / {v['cpu_s']:.1f} s CPU"
            for k, v in start.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="flying")
    ap.add_argument("-n", type=int, default=100, help="samples per case")
    ap.add_argument("--width", type=int, default=64)
    ap.add_argument("--height", type=int, default=48)
    ap.add_argument("--spp", type=int, default=2)
    ap.add_argument("--warmup", type=int, default=20, help="samples left out of the slope")
    ap.add_argument("--workers", type=int, nargs="+", choices=(1, 2), default=[1, 2],
                    help="worker counts to run")
    ap.add_argument("--caches", nargs="+", choices=("kept", "released"),
                    default=["kept", "released"], help="before (kept) and/or after (released)")
    ap.add_argument("--recycle", nargs="+", default=["none", "default"],
                    help="pool recycling policies for 2 workers, released: none, default, "
                         "N or N,M (samples per worker, growth MB)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "memory.json")
    ap.add_argument("--case", nargs=2, help=argparse.SUPPRESS)  # internal: workers policy
    ap.add_argument("--start-cost", action="store_true", help=argparse.SUPPRESS)  # internal
    args = ap.parse_args()
    for text in args.recycle:
        try:
            parse_policy(text)
        except argparse.ArgumentTypeError as e:
            ap.error(str(e))
    config = REPO / "configs" / "families" / f"{args.family}.yaml"
    size = (args.width, args.height)
    if args.case is not None:  # child process: run one case, write its JSON to --out
        args.out.write_text(json.dumps(run_case(config, args.n, int(args.case[0]),
                                                args.case[1], size, args.spp)))
        return
    if args.start_cost:  # child process
        args.out.write_text(json.dumps(start_cost(config, size, args.spp)))
        return

    meta = {"family": args.family, "width": args.width, "height": args.height,
            "spp": args.spp, "seed": 0, "warmup": args.warmup, "cpus": os.cpu_count(),
            "samples_per_worker": SAMPLES_PER_WORKER, "worker_growth_mb": WORKER_GROWTH_MB}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    common = ["-n", str(args.n), "--family", args.family, "--width", str(args.width),
              "--height", str(args.height), "--spp", str(args.spp)]

    def child(flags: list[str], keep: bool = False) -> dict:
        env = {k: v for k, v in os.environ.items() if k != KEEP_CACHES_ENV}
        if keep:
            env[KEEP_CACHES_ENV] = "1"  # read by every renderer, pool workers included
        with tempfile.NamedTemporaryFile(suffix=".json") as part:
            subprocess.run([sys.executable, __file__, *flags, "--out", part.name, *common],
                           env=env, check=True)
            return json.loads(Path(part.name).read_text())

    cases = [(w, keep, policy) for w in args.workers for keep in (True, False)
             if ("kept" if keep else "released") in args.caches
             for policy in (args.recycle if w == 2 and not keep else ["none"])]
    rows, hashes, start = [], [], None
    for workers, keep, policy in cases:
        res = child(["--case", str(workers), policy], keep)
        hashes.append(res.pop("hashes"))
        row = {"workers": workers, "caches": "kept (before)" if keep else "released (after)",
               "recycle": policy if workers == 2 else "-", "samples": args.n, **res}
        summarize(row, args.warmup)
        rows.append(row)
        print(f"  done {workers} workers, caches {row['caches']}, recycle {row['recycle']}: "
              f"VmRSS {row['rss_mb_per_sample']:.2f} MB/sample, {row['wall_s']:.0f} s",
              flush=True)
        args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    if 2 in args.workers:
        start = child(["--start-cost"])
    same = all(h == hashes[0] for h in hashes)
    report(rows, args.n, args.warmup, start, same)
    args.out.write_text(json.dumps({"meta": {**meta, "same_sample_files": same},
                                    "start_cost": start, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    if not same:
        raise SystemExit("the cache release or the recycling changed sample files")


if __name__ == "__main__":
    main()
