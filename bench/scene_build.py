"""Benchmark: seconds to build one family sample's validated ``SceneSpec``.

For each family config (``configs/families/<family>.yaml`` at its own size), times
``scenes.families.sample_scene(cfg, seed, index)`` (sampling, mesh building and
validation into the typed model; no rendering, nothing written) for indices
``1 .. --samples``, in one process after one untimed warm-up sample (index 0: imports,
caches). Reports the median and the largest per-sample wall time, the median CPU time
of the process (steadier than wall time on a shared machine), and the mesh size of the
samples (vertices, triangles) and of their ``scene.json`` text (MB).

    python bench/scene_build.py --out bench/results/scene_build.json
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import os
import statistics
import time

from scenes.families import load_family_config, sample_scene

REPO = Path(__file__).resolve().parents[1]


def measure(family: str, seed: int, samples: int) -> dict:
    """Timings (s) and sizes of samples ``1 .. samples`` of ``family``, warmed by sample 0."""
    cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
    sample_scene(cfg, seed, 0)
    times, cpu, vertices, faces, json_mb = [], [], [], [], []
    for index in range(1, samples + 1):
        t0, c0 = time.perf_counter(), time.process_time()
        spec, _ = sample_scene(cfg, seed, index)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        shapes = [o.shape for o in spec.objects if o.shape.vertices is not None]
        vertices.append(sum(len(s.vertices) for s in shapes))
        faces.append(sum(len(s.faces) for s in shapes))
        json_mb.append(len(spec.to_json()) / 1e6)
    return {"family": family, "size": [cfg.rig.width, cfg.rig.height], "samples": samples,
            "median_s": statistics.median(times), "max_s": max(times), "times_s": times,
            "median_cpu_s": statistics.median(cpu),
            "median_vertices": statistics.median(vertices),
            "median_faces": statistics.median(faces),
            "median_json_mb": statistics.median(json_mb)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["flying", "street", "indoor"])
    ap.add_argument("--samples", type=int, default=5, help="timed samples per family")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "scene_build.json")
    args = ap.parse_args()
    rows = []
    for family in args.families:
        rows.append(measure(family, args.seed, args.samples))
        print(f"  done {family}", flush=True)
    head = (f"{'family':<8} {'size':>9} {'median s':>9} {'max s':>7} {'CPU s':>7} "
            f"{'vertices':>9} {'faces':>9} {'JSON MB':>8}")
    print(head)
    print("-" * len(head))
    for r in rows:
        size = f"{r['size'][0]}x{r['size'][1]}"
        print(f"{r['family']:<8} {size:>9} {r['median_s']:>9.3f} {r['max_s']:>7.3f} "
              f"{r['median_cpu_s']:>7.3f} {r['median_vertices']:>9.0f} {r['median_faces']:>9.0f} "
              f"{r['median_json_mb']:>8.2f}")
    meta = {"seed": args.seed, "indices": [1, args.samples], "warm": "after sample 0",
            "cpus": os.cpu_count()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
