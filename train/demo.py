"""``mocha-synth demo``: the whole pipeline on built-in defaults, on a CPU.

1. Generates a small corpus over the three families and a held-out synthetic split
   (another seed), plus the ``thin`` and ``reflective`` stress suites.
2. Trains a narrow MoCha-V2 from random weights (the CPU recipe of :data:`FULL`;
   ``--quick``: a tinier one for a few steps) in chunks, evaluating the held-out split
   at step 0 and after each chunk (:mod:`train.learning_curve`).
3. Evaluates it and OpenCV SGBM (each sample's own disparity range, colour input) by
   the same code on the held-out split, the stress suites, the real Middlebury 2014
   Motorcycle pair that scikit-image ships (always there) and every real benchmark
   folder given with ``--real DIR[:FORMAT]``.
4. Writes ``report.md``: the learning curve and the held-out errors before and after
   training beside SGBM's, metric tables and example disparities.
5. Optionally (``--focus-round``), a second round: generate data focused on the classes
   with the highest held-out error, train on, and report per-class errors before and
   after (:mod:`train.focus_round`).

Everything lands in ``OUT``; re-running resumes (corpora and training are resumable).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from render.api import generate, render_stress
from render.io import write_png_rgb
from train.config import load_train_config
from train.evaluate import (
    ModelMethod,
    SGBMMethod,
    colourise,
    evaluate,
    load_model,
    markdown_table,
    open_dataset,
)
from train.focus_round import focus_round
from train.learning_curve import plot_curve, train_with_curve
from train.recipe import FULL, QUICK, Plan, train_config

REPO = Path(__file__).resolve().parents[1]
#: Name of the held-out synthetic split's report section.
HELD_OUT = "held-out synthetic (flying)"
#: Names of the real-data sections by format (``--real`` folders add their path).
REAL_NAMES = {"middlebury": "Middlebury MiddEval3", "kitti": "KITTI", "eth3d": "ETH3D",
              "sceneflow": "SceneFlow", "ours": "mocha-synth corpus"}


def _corpora(out: Path, plan: Plan, log) -> dict[str, Path]:
    configs = REPO / "configs" / "families"
    paths = {}
    for family, n in plan.train_counts.items():
        log(f"generating {n} {family} pairs")
        paths[family] = out / "data" / family
        generate(configs / f"{family}.yaml", paths[family], n, seed=1, spp=plan.spp,
                 size=plan.size, workers=plan.workers)
    log(f"generating {plan.val_count} held-out flying pairs")
    paths["val"] = out / "data" / "val"
    generate(configs / "flying.yaml", paths["val"], plan.val_count, seed=2, spp=plan.spp,
             size=plan.size, workers=plan.workers)
    for suite in ("thin", "reflective"):
        log(f"rendering the {suite} stress suite")
        paths[suite] = out / "data" / f"stress_{suite}"
        render_stress(suite, paths[suite], *plan.stress_size, spp=plan.spp,
                      workers=plan.workers)
    return paths


def _train(out: Path, plan: Plan, paths: dict[str, Path], log) -> list[dict]:
    """Train the plan's recipe into ``out/run``; its held-out learning curve."""
    cfg = train_config(plan, [{"format": "ours", "path": str(paths[f]), "weight": float(n)}
                              for f, n in plan.train_counts.items()])
    path = out / "train.yaml"
    path.write_text(yaml.safe_dump(cfg))
    log(f"training {plan.steps} steps (held-out flying evaluated {plan.curve_points} times)")
    return train_with_curve(load_train_config(path), out / "run", paths["val"], "ours",
                            plan.curve_points, log)


def _learning_section(plan: Plan, curve: list[dict], sgbm: dict) -> list[str]:
    """The report's learning section: the picture, the held-out flying errors before and
    after training beside SGBM's, and whether the run is long enough to learn."""
    first, last = curve[0], curve[-1]
    s = sgbm["regions"]["all"]
    lines = ["## Learning", "",
             "Training loss and held-out flying EPE (all valid pixels) against steps; "
             "the dashed line is SGBM on the same pairs.", "",
             "![learning](pictures/learning.png)", "",
             "| held-out flying | step | training time s | EPE | bad 2 % |",
             "|---|---|---|---|---|",
             f"| MoCha-V2 before training | 0 | 0 | {first['epe']:.3f} | "
             f"{100 * first['bad_2']:.2f} |",
             f"| MoCha-V2 after training | {last['step']} | {last['train_s']:.0f} | "
             f"{last['epe']:.3f} | {100 * last['bad_2']:.2f} |",
             f"| SGBM | - | - | {s['epe']:.3f} | {100 * s['bad_2']:.2f} |", "",
             f"EPE after / before training: {last['epe'] / first['epe']:.2f}.", ""]
    if not plan.learns:
        lines += [f"Quick mode: {plan.steps} steps of a tiny network at {plan.size[0]}x"
                  f"{plan.size[1]} are far too short to learn stereo matching. This run "
                  "shows that every stage of the pipeline works end to end; run the demo "
                  "without `--quick` to see the network learn.", ""]
    return lines


def _example(method_model, method_sgbm, dataset, png: Path) -> None:
    """GT | MoCha-V2 | SGBM of a data set's first sample, one colour scale."""
    s = dataset[0]
    gt = s["disparity"][0].numpy()
    vmax = float(gt.max()) or 1.0
    row = [colourise(np.where(s["valid"][0].numpy(), gt, 0), vmax),
           colourise(method_model(s).numpy(), vmax), colourise(method_sgbm(s).numpy(), vmax)]
    write_png_rgb(png, np.concatenate(row, axis=1))


def run_demo(out: Path, quick: bool = False, real: list[tuple[Path, str]] = (),
             log=print, focus: bool = False) -> Path:
    """Run the demo into ``out``; returns the path of ``report.md``.

    ``real``: extra (folder, format) real benchmarks to evaluate on, beside the built-in
    Motorcycle pair. Relative paths are taken against the working directory, once.
    ``focus``: also run the focus round (:mod:`train.focus_round`).
    """
    out = Path(out).absolute()
    plan = QUICK if quick else FULL
    paths = _corpora(out, plan, log)
    curve = _train(out, plan, paths, log)
    ckpt = out / "run" / "checkpoints" / "last.pt"
    model = ModelMethod(load_model(ckpt))
    sgbm = SGBMMethod()
    sets = [(HELD_OUT, "ours", paths["val"]),
            ("stress: thin", "ours", paths["thin"]),
            ("stress: reflective", "ours", paths["reflective"]),
            ("Middlebury 2014 Motorcycle (real, built in)", "builtin", None)]
    sets += [(f"{REAL_NAMES.get(fmt, fmt)} (real, {Path(folder).absolute()})", fmt,
              Path(folder).absolute()) for folder, fmt in real]
    pictures = out / "pictures"
    pictures.mkdir(parents=True, exist_ok=True)
    results, sections = {"learning curve": curve}, []
    for k, (name, fmt, folder) in enumerate(sets):
        log(f"evaluating on {name}")
        res = {"MoCha-V2": evaluate(model, folder, fmt), "SGBM": evaluate(sgbm, folder, fmt)}
        results[name] = res
        picture = f"pictures/example_{k}.png"
        _example(model, sgbm, open_dataset(fmt, folder), out / picture)
        b = res["MoCha-V2"]["benchmark"]
        sections += [f"## {name}", "", f"{res['MoCha-V2']['samples']} samples; benchmark "
                     f"rule: `{b['metric']}` on `{b['region']}`.", "", markdown_table(res),
                     f"Ground truth | MoCha-V2 | SGBM: ![example]({picture})", ""]
    held_out_sgbm = results[HELD_OUT]["SGBM"]
    plot_curve(out / "run", curve, held_out_sgbm["regions"]["all"]["epe"],
               pictures / "learning.png")
    lines = ["# mocha-synth demo report", "",
             f"Mode: {'quick' if quick else 'full'}; image size {plan.size[0]}x{plan.size[1]}, "
             f"{sum(plan.train_counts.values())} training pairs "
             f"({', '.join(f'{n} {f}' for f, n in plan.train_counts.items())}), "
             f"{plan.steps} steps of batch {plan.batch_size}, model "
             f"`{plan.model['backbone']}` (random initialisation).", "",
             f"Classical baseline (SGBM): {sgbm.describe()}.", "",
             *_learning_section(plan, curve, held_out_sgbm), *sections]
    if focus:
        section, results["focus round"] = focus_round(
            out, plan, paths, ckpt, results[HELD_OUT]["MoCha-V2"], REPO / "configs" / "families",
            log)
        lines += section
    (out / "metrics.json").write_text(json.dumps(results, indent=2) + "\n")
    report = out / "report.md"
    report.write_text("\n".join(lines))
    log(f"wrote {report}")
    return report
