"""Benchmark: seconds to generate the distinct textures of the first samples of each family.

For each family (its shipped config), samples 0 .. ``-n`` - 1 of dataset seed ``--seed``
are drawn through :func:`scenes.families.sample_scene`, and every distinct texture of
their objects (same base colour and texture spec, as JSON) is generated once through
:func:`scenes.textures.texture_image`, the call both backends make per textured object.
Each texture is timed ``--repeat`` times and its best time kept (the machine may be
shared). Prints a table by family and one by texture kind (the top-level ``type``: a
``mix`` with its two parts counts as ``mix``) and writes JSON with each family's
``digest``, the sha256 over its textures' float32 bytes in draw order, so that runs on
two checkouts compare both speed and images.

    python bench/textures.py -n 4 --out bench/results/textures.json
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import hashlib
import json
import os
import time

from scenes.families import FAMILIES, load_family_config, sample_scene
from scenes.spec import MaterialSpec
from scenes.textures import texture_image

REPO = Path(__file__).resolve().parents[1]


def distinct_textures(family: str, n: int, seed: int) -> list[MaterialSpec]:
    """The materials with a texture of samples 0 .. n-1 of ``family``, one per distinct
    (base colour, texture) pair, in the order the samples first show them."""
    cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
    seen: dict[str, MaterialSpec] = {}
    for index in range(n):
        spec, _ = sample_scene(cfg, seed, index)
        for obj in spec.objects:
            if obj.material.texture is not None:
                key = json.dumps([obj.material.base_color,
                                  obj.material.texture.model_dump(mode="json")])
                seen.setdefault(key, obj.material)
    return list(seen.values())


def time_family(family: str, n: int, seed: int, repeat: int) -> tuple[dict, dict]:
    """(family row, {kind: [textures, seconds]}) of one family's distinct textures."""
    digest, kinds, total = hashlib.sha256(), {}, 0.0
    materials = distinct_textures(family, n, seed)
    for mat in materials:
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            img = texture_image(mat, None, family)
            best = min(best, time.perf_counter() - t0)
        digest.update(img.tobytes())
        total += best
        kind = kinds.setdefault(mat.texture.type, [0, 0.0])
        kind[0] += 1
        kind[1] += best
    return ({"family": family, "samples": n, "textures": len(materials), "seconds": total,
             "seconds_per_sample": total / n, "digest": digest.hexdigest()}, kinds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=4, help="samples per family")
    ap.add_argument("--seed", type=int, default=0, help="dataset seed")
    ap.add_argument("--repeat", type=int, default=3, help="timings per texture (best kept)")
    ap.add_argument("--families", nargs="+", default=sorted(FAMILIES), choices=sorted(FAMILIES))
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "textures.json")
    args = ap.parse_args()
    if args.n < 1 or args.repeat < 1:
        ap.error(f"-n {args.n} --repeat {args.repeat}: both must be at least 1")
    rows, kinds = [], {}
    for family in args.families:
        row, by_kind = time_family(family, args.n, args.seed, args.repeat)
        rows.append(row)
        for kind, (count, seconds) in by_kind.items():
            entry = kinds.setdefault(kind, [0, 0.0])
            entry[0] += count
            entry[1] += seconds
    head = f"{'family':<8} {'samples':>7} {'textures':>8} {'seconds':>8} {'s/sample':>8}  digest"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['family']:<8} {r['samples']:>7} {r['textures']:>8} {r['seconds']:>8.2f} "
              f"{r['seconds_per_sample']:>8.2f}  {r['digest'][:16]}")
    print(f"\n{'kind':<12} {'textures':>8} {'seconds':>8} {'ms each':>8}")
    kind_rows = [{"kind": k, "textures": c, "seconds": s}
                 for k, (c, s) in sorted(kinds.items(), key=lambda kv: -kv[1][1])]
    for r in kind_rows:
        print(f"{r['kind']:<12} {r['textures']:>8} {r['seconds']:>8.2f} "
              f"{1000 * r['seconds'] / r['textures']:>8.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"seed": args.seed, "repeat": args.repeat, "cpus": os.cpu_count()}
    args.out.write_text(json.dumps({"meta": meta, "families": rows, "kinds": kind_rows},
                                   indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
