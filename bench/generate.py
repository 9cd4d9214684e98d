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

``--family-table`` instead measures each family beside the example scene
(docs/examples/two-objects.json): for every code tree (this checkout, and with
``--before DIR`` an older checkout, e.g. a ``git worktree``), size (``--sizes``) and
scene, a fresh process with an empty Dr.Jit kernel cache renders samples 0..n-1 of the
family (``--seed``, the config at that size, its default spp and denoiser) through
:func:`render.pipeline.render_sample`, after one small warm-up sample outside the
clock. The example scene renders ``-n`` times at the same size after one untimed
render of its own (a corpus of one scene compiles its kernels once; each family
sample is a new scene and compiles its own, which stays in the clock). Trees
alternate case by case, so a shared machine's load falls on both alike.
``Msamples/s`` is the two views' path samples over the seconds of ``images_s``
(render, denoise, develop) summed over the samples; ``min/simple`` the slowest single
sample against the example scene's Msamples/s of the same tree and size; ``pairs/min``
counts the whole ``render_sample`` (build, truth, images, writing). The OIDN row is
one view's denoising at that size (second call: the first loads the filter).

    python bench/generate.py --family-table --before /tmp/before -n 3 \
        --out bench/results/generate_families.json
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

from render.api import generate
from render.corpus.dataset import Dataset
from render.options import RenderOptions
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
            st = render_sample(spec, Path(tmp) / f"{i}", RenderOptions(backend=backend, spp=spp))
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


FAMILIES = ("flying", "indoor", "street")
EXAMPLE = REPO / "docs" / "examples" / "two-objects.json"

#: One case in a fresh process: argv = scene (family name or "example"), width, height,
#: n, seed; prints one JSON line of per-sample timings.
CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
t0 = time.perf_counter()
import numpy as np
from render.imaging.denoise import denoise
from render.pipeline import render_sample
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec
scene, repo = sys.argv[1], Path(sys.argv[6])
w, h, n, seed = (int(v) for v in sys.argv[2:6])
def example(width, height):
    spec = SceneSpec.from_dict(json.loads((repo / "docs/examples/two-objects.json").read_text()))
    s = width / spec.rig.width
    rig = spec.rig.model_copy(update={"width": width, "height": height, "fx": spec.rig.fx * s,
                                      "fy": spec.rig.fy * s, "cx": width / 2, "cy": height / 2})
    return spec.model_copy(update={"rig": rig})
if scene == "example":
    warm = [example(w, h)]
    specs = [example(w, h)] * n
else:
    cfg = load_family_config(repo / "configs" / "families" / f"{scene}.yaml")
    warm = [sample_scene(cfg.at_size(64, 48), seed + 1000, 0)[0].with_spp(2)]
    specs = [sample_scene(cfg.at_size(w, h), seed, i)[0] for i in range(n)]
out = {"start_s": time.perf_counter() - t0, "samples": []}
with tempfile.TemporaryDirectory() as tmp:
    for k, spec in enumerate(warm):
        render_sample(spec, Path(tmp) / f"warm{k}")
    for i, spec in enumerate(specs):
        t1 = time.perf_counter()
        st = render_sample(spec, Path(tmp) / str(i))
        total = time.perf_counter() - t1
        out["samples"].append({"spp": spec.render.spp, "denoise": spec.render.denoise,
                               "path_samples": 2 * w * h * spec.render.spp,
                               "images_s": st.images_s, "total_s": total,
                               "build_s": st.build_s, "truth_s": st.truth_s})
x = np.random.default_rng(0).random((h, w, 3), dtype=np.float32)
for key in ("first_denoise_s", "oidn_s"):  # the first call loads OIDN (and maybe torch)
    t1 = time.perf_counter()
    denoise(x, x, x)
    out[key] = time.perf_counter() - t1
out["torch_imported"] = "torch" in sys.modules
print(json.dumps(out))
"""


def family_case(tree: Path, scene: str, size, n: int, seed: int) -> dict:
    """Run :data:`CHILD` for ``scene`` with the code of ``tree`` (its own kernel cache)."""
    with tempfile.TemporaryDirectory() as home:
        env = dict(os.environ, PYTHONPATH=str(tree), HOME=home)
        r = subprocess.run([sys.executable, "-c", CHILD, scene, str(size[0]), str(size[1]),
                            str(n), str(seed), str(tree)], cwd=tree, env=env,
                           capture_output=True, text=True)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"error: {scene} at {size[0]}x{size[1]} in {tree}: {tail}")
    data = json.loads(r.stdout.strip().splitlines()[-1])
    s = data["samples"]
    data.update(msamples_per_s=sum(x["path_samples"] for x in s) / sum(x["images_s"] for x in s)
                / 1e6,
                pairs_per_min=60.0 * len(s) / sum(x["total_s"] for x in s),
                min_msamples_per_s=min(x["path_samples"] / x["images_s"] for x in s) / 1e6,
                seconds_per_pair=sum(x["total_s"] for x in s) / len(s))
    return data


def family_table(args) -> None:
    trees = {"after": REPO}
    if args.before is not None:
        if not (args.before / "render" / "pipeline.py").is_file():
            raise SystemExit(f"error: --before {args.before}: not a mocha-synth checkout")
        trees = {"before": args.before.resolve(), "after": REPO}
    try:
        sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes]
        if any(len(z) != 2 or min(z) < 8 for z in sizes):
            raise ValueError
    except ValueError:
        raise SystemExit(f"error: --sizes {' '.join(args.sizes)}: want WxH, e.g. 320x240") from None
    unknown = sorted(set(args.families) - set(FAMILIES))
    if unknown:
        raise SystemExit(f"error: --families: unknown {', '.join(unknown)}")
    rows = []
    for size in sizes:
        for scene in ("example", *args.families):
            for label, tree in trees.items():
                row = {"tree": label, "scene": scene, "width": size[0], "height": size[1],
                       **family_case(tree, scene, size, args.n, args.seed)}
                rows.append(row)
                print(f"  done {label} {scene} {size[0]}x{size[1]}: "
                      f"{row['msamples_per_s']:.3f} Msamples/s", flush=True)
    head = (f"{'size':<8} {'scene':<8} {'tree':<6} {'spp':>4} {'denoise':>7} {'pairs/min':>9} "
            f"{'s/pair':>7} {'Msamples/s':>10} {'/simple':>7} {'min/simple':>10} "
            f"{'OIDN s':>7} {'torch':>5}")
    print(head)
    print("-" * len(head))
    for r in rows:
        simple = next(x for x in rows if x["scene"] == "example" and x["tree"] == r["tree"]
                      and x["width"] == r["width"])["msamples_per_s"]
        r["vs_simple"] = r["msamples_per_s"] / simple
        r["min_vs_simple"] = r["min_msamples_per_s"] / simple
        s0 = r["samples"][0]
        print(f"{r['width']}x{r['height']:<4} {r['scene']:<8} {r['tree']:<6} {s0['spp']:>4} "
              f"{s0['denoise']:>7} {r['pairs_per_min']:>9.2f} {r['seconds_per_pair']:>7.1f} "
              f"{r['msamples_per_s']:>10.3f} {r['vs_simple']:>7.2f} {r['min_vs_simple']:>10.2f} "
              f"{r['oidn_s']:>7.2f} {'yes' if r['torch_imported'] else 'no':>5}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"seed": args.seed, "n": args.n, "sizes": args.sizes, "cpus": os.cpu_count(),
            "trees": {k: str(v) for k, v in trees.items()}}
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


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
    ap.add_argument("--family-table", action="store_true",
                    help="per-family Msamples/s and pairs/min beside the example scene")
    ap.add_argument("--families", nargs="+", default=list(FAMILIES))
    ap.add_argument("--sizes", nargs="+", default=["320x240", "960x540"])
    ap.add_argument("--seed", type=int, default=11, help="dataset seed (--family-table)")
    ap.add_argument("--before", type=Path, default=None,
                    help="an older checkout measured alongside (--family-table)")
    args = ap.parse_args()
    if args.family_table:
        family_table(args)
        return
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
