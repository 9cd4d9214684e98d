"""Benchmark: where a family scene's path-tracing time goes (reduced variants of fixed samples).

For each fixed family sample (``--samples``, e.g. ``street:0``, drawn at ``--seed`` and
``--width`` x ``--height``) and the example scene, renders view 0 with Mitsuba twice per
variant in this process: the first render compiles its kernel (or loads it from Dr.Jit's
disk cache), the second is timed. Variants change one thing of the scene as built
(``as built``): ``reference mapping`` is the material mapping before issue 23 (one BSDF per
object, a bitmap ``to_uv`` per texture repeat, ``principled`` smooth glass); ``no
textures``, ``no metal or glass`` (metallic and transmission 0), ``no particles`` (rain,
snow, droplets dropped), ``max_depth N``, ``constant light`` (the lights replaced by one
constant environment). Variants of a sample alternate within each of ``--repeats``
rounds, so a shared machine's load falls on all of them alike; ``x as built`` is each
round's seconds as built over the variant's (above 1: the variant is faster), then the
median. Kernel size is Dr.Jit's operation count of
the render kernel, compile seconds the backend time Dr.Jit reports on a cache miss.
Prints a table and writes JSON.

    python bench/render_cost.py --samples street:0 street:1 --out bench/results/render_cost.json
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import os
import statistics
import time

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "docs" / "examples" / "two-objects.json"


def example_spec(width: int, height: int):
    from scenes.spec import SceneSpec

    spec = SceneSpec.from_dict(json.loads(EXAMPLE.read_text()))
    s = width / spec.rig.width
    rig = spec.rig.model_copy(update={"width": width, "height": height, "fx": spec.rig.fx * s,
                                      "fy": spec.rig.fy * s, "cx": width / 2, "cy": height / 2})
    return spec.model_copy(update={"rig": rig})


def family_spec(name: str, index: int, seed: int, width: int, height: int):
    from scenes.families import load_family_config, sample_scene

    cfg = load_family_config(REPO / "configs" / "families" / f"{name}.yaml")
    return sample_scene(cfg.at_size(width, height), seed, index)[0]


def _materials(spec, **update):
    return spec.model_copy(update={"objects": [
        o.model_copy(update={"material": o.material.model_copy(update=update)})
        for o in spec.objects]})


def variants(spec) -> dict:
    """name -> (spec, reference mapping?)."""
    from scenes.spec import ConstantLight

    depth = lambda d: spec.model_copy(update={"render": spec.render.model_copy(  # noqa: E731
        update={"max_depth": d})})
    return {
        "as built": (spec, False),
        "reference mapping": (spec, True),
        "no textures": (_materials(spec, texture=None), False),
        "no metal or glass": (_materials(spec, metallic=0.0, transmission=0.0), False),
        "no particles": (spec.model_copy(update={"objects": [
            o for o in spec.objects if not o.is_particle]}), False),
        "max_depth 2": (depth(2), False),
        "max_depth 4": (depth(4), False),
        "constant light": (spec.model_copy(update={"lights": [
            ConstantLight(type="constant", radiance=1.0)]}), False),
    }


def measure(spec, reference: bool, spp: int) -> dict:
    """Build, render view 0 twice at ``spp``: the second render's seconds, the kernel."""
    import drjit as dr
    import numpy as np

    from render.mitsuba.renderer import MitsubaRenderer
    from render.sample_assets import SampleAssets

    t0 = time.perf_counter()
    r = MitsubaRenderer(spec, SampleAssets(spec), reference=reference)
    build = time.perf_counter() - t0
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # clear
    np.asarray(r.render_view(0, spp=spp))
    first = [k for k in dr.kernel_history() if k.get("operation_count", 0) > 1000]
    t0 = time.perf_counter()
    np.asarray(r.render_view(0, spp=spp))
    seconds = time.perf_counter() - t0
    dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    samples = spec.rig.width * spec.rig.height * spp
    return {"build_s": build, "render_s": seconds, "msamples_per_s": samples / seconds / 1e6,
            "kernel_ops": sum(k["operation_count"] for k in first),
            "compile_s": sum(k.get("backend_time", 0.0) for k in first) / 1000.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", nargs="+", default=["street:0", "street:1", "street:2"],
                    help="family:index of the samples to take apart")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "render_cost.json")
    args = ap.parse_args()
    from render.mitsuba.env import mitsuba

    mitsuba()
    cases = {"example": {"as built": (example_spec(args.width, args.height), False)}}
    for item in args.samples:
        name, _, index = item.partition(":")
        try:
            cases[item] = variants(family_spec(name, int(index or 0), args.seed, args.width,
                                               args.height))
        except (ValueError, OSError) as exc:
            raise SystemExit(f"error: --samples {item}: {exc}") from None
    runs: dict[str, dict[str, list[dict]]] = {c: {v: [] for v in vs} for c, vs in cases.items()}
    for _ in range(args.repeats):
        for case, vs in cases.items():
            for name, (spec, reference) in vs.items():
                runs[case][name].append(measure(spec, reference, args.spp))
            print(f"  done {case}", flush=True)
    head = (f"{'scene':<10} {'variant':<18} {'Msamples/s':>10} {'x as built':>10} "
            f"{'kernel ops':>10} {'compile s':>9} {'build s':>7}")
    print(head)
    print("-" * len(head))
    rows = []
    for case, vs in runs.items():
        for name, rs in vs.items():
            ratio = statistics.median(b["render_s"] / r["render_s"]
                                      for b, r in zip(vs["as built"], rs, strict=True))
            row = {"scene": case, "variant": name, "ratio_vs_as_built": ratio,
                   "msamples_per_s": statistics.median(r["msamples_per_s"] for r in rs),
                   "kernel_ops": rs[0]["kernel_ops"],
                   "compile_s": max(r["compile_s"] for r in rs),
                   "build_s": statistics.median(r["build_s"] for r in rs), "runs": rs}
            rows.append(row)
            print(f"{case:<10} {name:<18} {row['msamples_per_s']:>10.3f} {ratio:>9.2f}x "
                  f"{row['kernel_ops']:>10} {row['compile_s']:>9.2f} {row['build_s']:>7.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"seed": args.seed, "width": args.width, "height": args.height, "spp": args.spp,
            "repeats": args.repeats, "cpus": os.cpu_count()}
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
