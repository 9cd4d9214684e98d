"""Benchmark: seconds per stereo pair at 960x540 (scene build, images, exact ground truth,
writing), and the ground truth's share.

For each variant (llvm_ad_rgb, scalar_rgb) and spp (16, 64) a fresh process renders
the README example scene scaled to 960x540 (or, with ``--family``, sample 0 of that
family at that size, seed 0) ``--repeats`` times into a temporary folder through
:func:`render.pipeline.render_sample` and reports the median. Prints a table and writes
JSON (``--out``).

    python bench/render_pair.py --out bench/results/render_pair.json
    python bench/render_pair.py --family flying --spp 32 --variants llvm_ad_rgb --repeats 1
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "docs" / "examples" / "two-objects.json"

CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
from render.pipeline import render_sample
from render.options import RenderOptions
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec
w, h, spp, repeats = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
if sys.argv[1].endswith(".yaml"):  # a family config: its sample 0 at this size
    cfg = load_family_config(Path(sys.argv[1]))
    cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"width": w, "height": h})})
    spec = sample_scene(cfg, 0, 0)[0]
else:
    data = json.loads(Path(sys.argv[1]).read_text())
    s = w / data["rig"]["width"]
    data["rig"].update(width=w, height=h, fx=data["rig"]["fx"] * s, fy=data["rig"]["fy"] * s,
                       cx=w / 2, cy=h / 2)
    spec = SceneSpec.from_dict(data)
runs = []
warm = 0 if sys.argv[6] == "scalar" else 1  # JIT variants: a first run compiles kernels
for k in range(repeats + warm):
    with tempfile.TemporaryDirectory() as tmp:
        st = render_sample(spec, Path(tmp) / "s", RenderOptions(spp=spp))
    runs.append({k: v for k, v in st.__dict__.items() if k != "files"})
print(json.dumps(runs[warm:]))
"""


def run_case(scene: Path, variant: str, width: int, height: int, spp: int,
             repeats: int) -> dict:
    env = {**os.environ, "MOCHA_SYNTH_VARIANT": variant, "PYTHONPATH": str(REPO)}
    t0 = time.perf_counter()
    kind = "scalar" if variant.startswith("scalar") else "jit"
    res = subprocess.run([sys.executable, "-c", CHILD, str(scene), str(width), str(height),
                          str(spp), str(repeats), kind], capture_output=True, text=True,
                         env=env, cwd=REPO, check=False)
    if res.returncode != 0:
        raise SystemExit(f"bench case {variant} spp={spp} failed: {res.stderr[-2000:]}")
    runs = json.loads(res.stdout.strip().splitlines()[-1])
    med = {k: statistics.median(r[k] for r in runs)
           for k in ("build_s", "images_s", "truth_s", "write_s")}
    total = sum(med.values())
    return {"variant": variant, "width": width, "height": height, "spp": spp,
            "repeats": len(runs), "seconds_per_pair": total, **med,
            "truth_share": med["truth_s"] / total,
            "samples_per_s": 2 * width * height * spp / med["images_s"],
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--variants", nargs="+", default=["llvm_ad_rgb", "scalar_rgb"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scalar-repeats", type=int, default=1,
                    help="repeats for scalar_rgb (its Python-loop ground truth is slow)")
    ap.add_argument("--family", help="render sample 0 of configs/families/FAMILY.yaml "
                    "instead of the README example scene")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "render_pair.json")
    args = ap.parse_args()
    scene = (EXAMPLE if args.family is None else
             REPO / "configs" / "families" / f"{args.family}.yaml")

    rows = []
    for variant in args.variants:
        for spp in args.spp:
            reps = args.scalar_repeats if variant.startswith("scalar") else args.repeats
            rows.append(run_case(scene, variant, args.width, args.height, spp, reps))
            r = rows[-1]
            print(f"  done {variant} spp={spp}: {r['seconds_per_pair']:.2f} s/pair", flush=True)

    base = {r["spp"]: r for r in rows if r["variant"] == args.variants[0]}
    header = (f"{'variant':<12} {'spp':>4} {'s/pair':>8} {'build s':>8} {'images s':>9} "
              f"{'truth s':>8} {'truth %':>8} {'Msamples/s':>11} {'vs ' + args.variants[0]:>16}")
    print(header)
    print("-" * len(header))
    for r in rows:
        ratio = r["seconds_per_pair"] / base[r["spp"]]["seconds_per_pair"]
        r["time_ratio_vs_" + args.variants[0]] = ratio
        print(f"{r['variant']:<12} {r['spp']:>4} {r['seconds_per_pair']:>8.2f} "
              f"{r['build_s']:>8.2f} {r['images_s']:>9.2f} {r['truth_s']:>8.2f} "
              f"{100 * r['truth_share']:>7.1f}% "
              f"{r['samples_per_s'] / 1e6:>11.2f} {ratio:>15.2f}x")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": os.uname().machine, "cpus": os.cpu_count(),
            "scene": str(scene.relative_to(REPO)), "width": args.width, "height": args.height}
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
