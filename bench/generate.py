"""Benchmark: corpus generation throughput (pairs/min) with ground truth and writing.

For one family at 960x540 and 32 spp, renders the same ``-n`` samples (same seed, so
the same scenes, spp and size) with ``--workers 1`` and ``2``, for each image backend
(Mitsuba, Cycles), each case into a fresh dataset folder through the real ``generate``
path. Before them, the same samples go through :func:`render.pipeline.render_sample`
alone (scene sampled outside the clock): ``render_pair`` s/pair per backend, the cost of
a pair without the corpus around it. Prints a table and writes JSON; ``ratio`` is
against Mitsuba with one worker, ``vs render_pair`` is pairs/min against
60 / (render_pair s) of the same backend, all measured in the same run.

    python bench/generate.py --out bench/results/generate.json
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

from render.api import generate
from render.corpus.dataset import Dataset
from render.pipeline import render_sample
from scenes.families import load_family_config, sample_scene

REPO = Path(__file__).resolve().parents[1]


def run_case(config: Path, n: int, workers: int, backend: str, size, spp: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate(config, Path(tmp) / "ds", n, seed=0, spp=spp, workers=workers,
                 backend=backend, size=size)
        wall = time.perf_counter() - t0
        errors = [e["error"] for e in Dataset(Path(tmp) / "ds").read_manifest()
                  if e["status"] == "failed"]
    if errors:
        raise SystemExit(f"{backend} with {workers} workers: {len(errors)} samples failed: "
                         f"{errors[0]}")
    return {"backend": backend, "workers": workers, "samples": n, "wall_s": wall,
            "pairs_per_min": 60.0 * n / wall}


def render_pair_case(config: Path, n: int, backend: str, size, spp: int) -> dict:
    """Mean seconds per pair of ``render_sample`` over samples 0..n-1 of ``config`` (seed
    0, as ``generate`` draws them), their sampling outside the clock."""
    cfg = load_family_config(config)
    cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"width": size[0],
                                                                    "height": size[1]})})
    seconds, truth = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            spec = sample_scene(cfg, 0, i)[0]
            t0 = time.perf_counter()
            st = render_sample(spec, Path(tmp) / f"{i}", spp=spp, backend=backend)
            seconds.append(time.perf_counter() - t0)
            truth.append(st.truth_s)
    mean = sum(seconds) / n
    return {"backend": backend, "samples": n, "seconds_per_pair": mean,
            "truth_share": sum(truth) / sum(seconds)}


def warm_up(config: Path, backend: str) -> None:
    """One tiny sample first, so that no case pays for compiling kernels or imports."""
    with tempfile.TemporaryDirectory() as tmp:
        generate(config, Path(tmp) / "warm", 1, seed=99, spp=1, backend=backend,
                 size=(32, 24))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="flying")
    ap.add_argument("-n", type=int, default=4, help="samples per case")
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--backends", nargs="+", default=["mitsuba", "cycles"])
    ap.add_argument("--pair-backends", nargs="*", default=None,
                    help="backends whose render_pair s/pair is measured (default: all)")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "generate.json")
    args = ap.parse_args()
    config = REPO / "configs" / "families" / f"{args.family}.yaml"
    rows, pairs = [], {}
    for backend in args.backends:
        warm_up(config, backend)
        if args.pair_backends is None or backend in args.pair_backends:
            pairs[backend] = render_pair_case(config, args.n, backend,
                                              (args.width, args.height), args.spp)
            print(f"  done {backend} render_pair: "
                  f"{pairs[backend]['seconds_per_pair']:.2f} s/pair", flush=True)
        for workers in args.workers:
            rows.append(run_case(config, args.n, workers, backend, (args.width, args.height),
                                 args.spp))
            print(f"  done {backend} x{workers}: {rows[-1]['pairs_per_min']:.2f} pairs/min",
                  flush=True)
    base = rows[0]["pairs_per_min"]
    head = (f"{'backend':<8} {'workers':>7} {'samples':>7} {'wall s':>8} {'pairs/min':>10} "
            f"{'ratio':>6} {'vs render_pair':>15}")
    print(head)
    print("-" * len(head))
    for b, pair in pairs.items():
        print(f"{b:<8} {'pair':>7} {pair['samples']:>7} {'':>8} "
              f"{60.0 / pair['seconds_per_pair']:>10.2f} {'':>6} {1.0:>14.2f}x  "
              f"(truth {100 * pair['truth_share']:.1f} %)")
    for r in rows:
        r["ratio_vs_first"] = r["pairs_per_min"] / base
        pair = pairs.get(r["backend"])
        r["ratio_vs_render_pair"] = (None if pair is None else
                                     r["pairs_per_min"] * pair["seconds_per_pair"] / 60.0)
        vs = "" if pair is None else f"{r['ratio_vs_render_pair']:>14.2f}x"
        print(f"{r['backend']:<8} {r['workers']:>7} {r['samples']:>7} {r['wall_s']:>8.1f} "
              f"{r['pairs_per_min']:>10.2f} {r['ratio_vs_first']:>5.2f}x {vs}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"family": args.family, "width": args.width, "height": args.height,
            "spp": args.spp, "cpus": os.cpu_count(), "first_row_is_baseline": True}
    args.out.write_text(json.dumps({"meta": meta, "render_pair": pairs, "rows": rows},
                                   indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
