"""The adaptive EDGE test against its exhaustive reference (issue 24): per scene and
view, EDGE pixels of the reference, candidates of the adaptive test, reference pixels
that are no candidate (``missed``, must be 0), pixels where the two masks differ
(``differ``, must be 0), and reference pixels that the pixel-centre rules alone would
miss (``centre_missed``: what the outlines are for). Over the adversarial scenes of
:mod:`scenes.edge_cases`, samples of the families at their shipped resolution and the
stress suites. Prints a Markdown table and writes JSON (``--out``).

    OMP_NUM_THREADS=1 python bench/edge_masks.py --samples 4 --out /tmp/edge_masks.json
    OMP_NUM_THREADS=1 python bench/edge_masks.py --groups family --family-size 960x540
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from render.pipeline import ground_truth
from render.truth.edges import compare_with_reference
from scenes.edge_cases import EDGE_CASES
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec
from scenes.stress import SUITES, default_rig, suite_cases

KEYS = ("edge", "candidates", "missed", "differ", "centre_missed")


def compare(spec: SceneSpec) -> dict:
    """Both views of ``spec`` summed (:func:`compare_with_reference`), and seconds."""
    t0 = time.perf_counter()
    g = ground_truth(spec)
    views = [compare_with_reference(g.caster, g.rig.nominal(), v, g.risky) for v in (0, 1)]
    out = {k: sum(v[k] for v in views) for k in ("pixels", *KEYS)}
    return {**out, "seconds": round(time.perf_counter() - t0, 2)}


def scenes(groups: set[str], samples: int, stress_size: tuple[int, int],
           family_size: tuple[int, int] | None):
    """(group, name, spec) of every scene compared: the ``groups`` among adversarial,
    family (at ``family_size``, :meth:`~scenes.families.config.FamilyConfigBase.at_size`,
    or their own) and stress."""
    for name, build in EDGE_CASES.items() if "adversarial" in groups else ():
        yield "adversarial", name, SceneSpec.from_dict(build())
    for family in ("flying", "street", "indoor") if "family" in groups else ():
        cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
        if family_size is not None:
            cfg = cfg.at_size(*family_size)
        size = f"{cfg.rig.width}x{cfg.rig.height}"
        for index in range(samples):
            yield "family", f"{family}/{index} seed 0 {size}", sample_scene(cfg, 0, index)[0]
    for suite in SUITES if "stress" in groups else ():
        for k, (_, c) in enumerate(suite_cases(suite, default_rig(*stress_size), 0)):
            yield "stress", f"{suite}/{k} {c.name} {stress_size[0]}x{stress_size[1]}", \
                SceneSpec.from_dict(c.scene)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=4, help="samples per family (seed 0)")
    p.add_argument("--stress-size", default="160x120", help="stress suites' rig WxH")
    p.add_argument("--family-size", default=None, help="families at WxH (default: their own)")
    p.add_argument("--groups", default="adversarial,family,stress",
                   help="comma-separated: adversarial, family, stress")
    p.add_argument("--out", type=Path, default=None, help="JSON results")
    args = p.parse_args()
    size = tuple(int(x) for x in args.stress_size.split("x"))
    fsize = None if args.family_size is None else tuple(
        int(x) for x in args.family_size.split("x"))
    rows = []
    print("| group | scene | EDGE px | candidates | missed | differ | centre rules miss |")
    print("|---|---|---|---|---|---|---|")
    for group, name, spec in scenes(set(args.groups.split(",")), args.samples, size, fsize):
        r = {"group": group, "scene": name, **compare(spec)}
        rows.append(r)
        print(f"| {group} | {name} | {r['edge']} | {r['candidates']} | {r['missed']} | "
              f"{r['differ']} | {r['centre_missed']} |", flush=True)
    total = {k: sum(r[k] for r in rows) for k in ("pixels", *KEYS)}
    print(f"| all | {len(rows)} scenes, both views | {total['edge']} | {total['candidates']} "
          f"| {total['missed']} | {total['differ']} | {total['centre_missed']} |")
    if args.out is not None:
        args.out.write_text(json.dumps({"rows": rows, "total": total}, indent=2) + "\n")
    return 1 if total["missed"] or total["differ"] else 0


if __name__ == "__main__":
    sys.exit(main())
