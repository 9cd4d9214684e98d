"""Training with a held-out learning curve (``mocha-synth demo``).

The real training loop runs in chunks: ``train(cfg, run, stop_at=k)`` checkpoints at
step ``k`` and the next call resumes from there exactly (the loop's resume is
bit-exact), so the chunked run ends with the same weights as an uninterrupted one. The
held-out set is evaluated with the network a run starts from (step 0: the seeded
initialisation of :func:`train.loop.initial_model`, with the ``init`` weights where the
config names them) and with the checkpoint after each chunk. Points go to
``RUN/curve.jsonl`` as they are measured; a second call (an interrupted demo run again)
evaluates and trains only what is missing.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import torch
from matplotlib.figure import Figure

from render.paths import drop_stale_temporaries, temporary
from scenes.errors import SpecError
from train.config import TrainConfig
from train.evaluate import ModelMethod, evaluate, load_model
from train.loop import init_weights, initial_model, train

CURVE = "curve.jsonl"


def curve_steps(steps: int, points: int) -> list[int]:
    """The ``points`` (at most ``steps``) evaluation steps, evenly spread over ``1 ..
    steps`` and ending at ``steps``."""
    if steps < 1 or points < 1:
        raise ValueError(f"steps {steps} and points {points} must be >= 1")
    return sorted({max(1, round(steps * k / points)) for k in range(1, points + 1)})


def _point(step: int, train_s: float, result: dict) -> dict:
    m = result["regions"]["all"]
    return {"step": step, "train_s": train_s, "epe": m["epe"], "bad_2": m["bad_2"],
            "pixels": m["n"]}


def read_curve(run: Path) -> list[dict]:
    """The points measured so far in ``run`` (step order); a last line cut short by a
    kill while it was written is dropped (that point is measured again)."""
    path = Path(run) / CURVE
    rows = []
    for line in path.read_text().splitlines() if path.is_file() else []:
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return sorted(rows, key=lambda r: r["step"])


def train_with_curve(cfg: TrainConfig, run: Path, held_out: Path, fmt: str, points: int,
                     log=print) -> list[dict]:
    """Train ``cfg`` into ``run`` with ``points`` held-out evaluations (plus step 0).

    ``held_out``: a data folder in layout ``fmt``. Returns the curve: per point
    ``step``, cumulative training wall time ``train_s`` (seconds, this call's chunks plus
    those recorded before), ``epe`` (px) and ``bad_2`` (fraction) over all valid pixels,
    and their count ``pixels``.
    """
    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    drop_stale_temporaries(run)  # the curve a killed call was rewriting
    rows = read_curve(run)
    done = {r["step"] for r in rows}

    def record(row: dict) -> None:
        rows.append(row)
        with open(path, "a") as f:
            f.write(json.dumps(row) + "\n")

    path = run / CURVE
    if path.is_file() and len(rows) < len(path.read_text().splitlines()):  # a torn line
        tmp = temporary(path)
        tmp.write_text("".join(json.dumps(r) + "\n" for r in rows))
        tmp.replace(path)
    if 0 not in done:
        start = initial_model(cfg)
        if cfg.init is not None:
            init_weights(start, Path(cfg.init), torch.device("cpu"))
        record(_point(0, 0.0, evaluate(ModelMethod(start.eval()), held_out, fmt)))
    for step in curve_steps(cfg.optim.steps, points):
        if step in done:
            continue
        spent = max(r["train_s"] for r in rows)
        t0 = time.perf_counter()
        reached = train(cfg, run, stop_at=step)["step"]
        if reached != step:
            raise SpecError(f"{run}: its checkpoint is at step {reached}, past the missing "
                            f"curve point {step}; train into a new folder")
        spent += time.perf_counter() - t0
        model = load_model(run / "checkpoints" / "last.pt")
        record(_point(step, spent, evaluate(ModelMethod(model), held_out, fmt)))
        log(f"step {step}: held-out EPE {rows[-1]['epe']:.2f} px, "
            f"bad-2 {100 * rows[-1]['bad_2']:.1f} %")
    return sorted(rows, key=lambda r: r["step"])


def plot_curve(run: Path, curve: list[dict], baseline_epe: float | None, png: Path) -> None:
    """Training loss (``metrics.jsonl``, mean over windows of 10 steps) and held-out EPE
    against steps, with the classical baseline's held-out EPE as a dashed line."""
    rows = [json.loads(x) for x in (Path(run) / "metrics.jsonl").read_text().splitlines()]
    window = [rows[i:i + 10] for i in range(0, len(rows), 10)]
    fig = Figure(figsize=(7, 3.2), dpi=80)
    ax = fig.subplots()
    ax.plot([w[-1]["step"] for w in window], [sum(r["loss"] for r in w) / len(w)
                                              for w in window], label="training loss (Eq. 11)")
    ax.plot([r["step"] for r in curve], [r["epe"] for r in curve], "o-",
            label="held-out EPE (px)")
    if baseline_epe is not None:
        ax.axhline(baseline_epe, ls="--", c="grey", label="SGBM held-out EPE (px)")
    ax.set_xlabel("step")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
