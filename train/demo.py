"""``mocha-synth demo``: the whole pipeline on built-in defaults, on a CPU.

1. Generates a small corpus over the three families and a held-out synthetic split
   (another seed), plus the ``thin`` and ``reflective`` stress suites.
2. Trains a small MoCha-V2 (mobilenetv2_100 backbone; ``--quick``: a tiny test backbone).
3. Evaluates it and OpenCV SGBM (each sample's own disparity range, colour input) by
   the same code on the held-out split, the stress suites, the real Middlebury 2014
   Motorcycle pair that scikit-image ships (always there) and every real benchmark
   folder given with ``--real DIR[:FORMAT]``.
4. Writes ``report.md`` with the loss curve, metric tables and example disparities.
5. Optionally (``--focus-round``), a second round: generate data focused on the classes
   with the highest held-out error, train on, and report per-class errors before and
   after (:mod:`train.focus_round`).

Everything lands in ``OUT``; re-running resumes (corpora and training are resumable).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from matplotlib.figure import Figure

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
from train.loop import train

REPO = Path(__file__).resolve().parents[1]
#: Names of the real-data sections by format (``--real`` folders add their path).
REAL_NAMES = {"middlebury": "Middlebury MiddEval3", "kitti": "KITTI", "eth3d": "ETH3D",
              "sceneflow": "SceneFlow", "ours": "mocha-synth corpus"}


@dataclass(frozen=True)
class Plan:
    """Sizes of one demo run."""

    size: tuple[int, int]
    train_counts: dict[str, int]
    val_count: int
    spp: int
    steps: int
    crop: tuple[int, int]
    model: dict
    stress_size: tuple[int, int]
    focus_steps: int  # training steps of the optional focus round


FULL = Plan(size=(160, 120), train_counts={"flying": 20, "street": 6, "indoor": 6}, val_count=6,
            spp=8, steps=150, crop=(96, 160),
            model={"backbone": "mobilenetv2_100", "train_iters": 4, "valid_iters": 8,
                   "max_disp": 64}, stress_size=(160, 120), focus_steps=75)
QUICK = Plan(size=(64, 48), train_counts={"flying": 4, "street": 1, "indoor": 1}, val_count=2,
             spp=4, steps=12, crop=(32, 64),
             model={"backbone": "test_efficientnet", "train_iters": 2, "valid_iters": 2,
                    "max_disp": 32, "feature_dims": [32, 16, 16, 16],
                    "context_dims": [16, 16, 16], "hidden_dims": [16, 16, 16],
                    "volume_dims": [4, 4, 8, 8], "motion_dim": 16, "remp_dim": 8},
             stress_size=(64, 48), focus_steps=6)


def _corpora(out: Path, plan: Plan, log) -> dict[str, Path]:
    configs = REPO / "configs" / "families"
    paths = {}
    for family, n in plan.train_counts.items():
        log(f"generating {n} {family} pairs")
        paths[family] = out / "data" / family
        generate(configs / f"{family}.yaml", paths[family], n, seed=1, spp=plan.spp,
                 size=plan.size)
    log(f"generating {plan.val_count} held-out flying pairs")
    paths["val"] = out / "data" / "val"
    generate(configs / "flying.yaml", paths["val"], plan.val_count, seed=2, spp=plan.spp,
             size=plan.size)
    for suite in ("thin", "reflective"):
        log(f"rendering the {suite} stress suite")
        paths[suite] = out / "data" / f"stress_{suite}"
        render_stress(suite, paths[suite], *plan.stress_size, spp=plan.spp)
    return paths


def _train(out: Path, plan: Plan, paths: dict[str, Path], log) -> Path:
    cfg = {"model": plan.model, "data": {"train": [
        {"format": "ours", "path": str(paths[f]), "weight": float(n)}
        for f, n in plan.train_counts.items()], "crop": list(plan.crop)},
        "optim": {"steps": plan.steps, "batch_size": 2, "lr": 4e-4},
        "log_every": 1, "ckpt_every": max(1, plan.steps // 4), "seed": 0}
    path = out / "train.yaml"
    path.write_text(yaml.safe_dump(cfg))
    log(f"training {plan.steps} steps")
    train(load_train_config(path), out / "run")
    return out / "run" / "checkpoints" / "last.pt"


def _loss_plot(run: Path, png: Path) -> None:
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    fig = Figure(figsize=(6, 3), dpi=80)
    ax = fig.subplots()
    ax.plot([r["step"] for r in rows], [r["loss"] for r in rows], label="loss (Eq. 11)")
    ax.plot([r["step"] for r in rows], [r["epe"] for r in rows], label="EPE (px)")
    ax.set_xlabel("step")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(png)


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
    ckpt = _train(out, plan, paths, log)
    model = ModelMethod(load_model(ckpt))
    sgbm = SGBMMethod()
    sets = [("held-out synthetic (flying)", "ours", paths["val"]),
            ("stress: thin", "ours", paths["thin"]),
            ("stress: reflective", "ours", paths["reflective"]),
            ("Middlebury 2014 Motorcycle (real, built in)", "builtin", None)]
    sets += [(f"{REAL_NAMES.get(fmt, fmt)} (real, {Path(folder).absolute()})", fmt,
              Path(folder).absolute()) for folder, fmt in real]
    pictures = out / "pictures"
    pictures.mkdir(parents=True, exist_ok=True)
    _loss_plot(out / "run", pictures / "loss.png")
    lines = ["# mocha-synth demo report", "",
             f"Mode: {'quick' if quick else 'full'}; image size {plan.size[0]}x{plan.size[1]}, "
             f"{sum(plan.train_counts.values())} training pairs "
             f"({', '.join(f'{n} {f}' for f, n in plan.train_counts.items())}), "
             f"{plan.steps} steps, model `{plan.model['backbone']}`.", "",
             f"Classical baseline (SGBM): {sgbm.describe()}.", "",
             "## Training", "", "![loss](pictures/loss.png)", ""]
    results = {}
    for k, (name, fmt, folder) in enumerate(sets):
        log(f"evaluating on {name}")
        res = {"MoCha-V2": evaluate(model, folder, fmt), "SGBM": evaluate(sgbm, folder, fmt)}
        results[name] = res
        picture = f"pictures/example_{k}.png"
        _example(model, sgbm, open_dataset(fmt, folder), out / picture)
        b = res["MoCha-V2"]["benchmark"]
        lines += [f"## {name}", "", f"{res['MoCha-V2']['samples']} samples; benchmark rule: "
                  f"`{b['metric']}` on `{b['region']}`.", "", markdown_table(res),
                  f"Ground truth | MoCha-V2 | SGBM: ![example]({picture})", ""]
    if focus:
        held_out = sets[0][0]
        section, results["focus round"] = focus_round(
            out, plan, paths, ckpt, results[held_out]["MoCha-V2"], REPO / "configs" / "families",
            log)
        lines += section
    (out / "metrics.json").write_text(json.dumps(results, indent=2) + "\n")
    report = out / "report.md"
    report.write_text("\n".join(lines))
    log(f"wrote {report}")
    return report
