"""The demo's optional second round (``mocha-synth demo --focus-round``; docs/focus.md).

After the first round has trained a model and evaluated it on the held-out split, this
round writes that evaluation as a metrics file, generates a focused corpus of each
family from it (``generate --focus``: the same counts, another seed), trains on from the
first model's weights over the first-round and the focused corpora, evaluates the new
model on the same held-out split, and reports per class: the pixel shares of the
corpora before and after focusing, the factor the rule gave, and the EPE before and
after. The extra training steps count too (the second model has seen more steps), so
the comparison shows the loop working, not a controlled ablation.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import yaml

from render.api import generate
from render.corpus.dataset import mask_shares
from train.config import load_train_config
from train.evaluate import ModelMethod, evaluate, load_model
from train.loop import train
from train.metrics import CLASSES
from train.recipe import train_config

#: Dataset seed of the focused corpora (the first round uses 1, the held-out split 2).
FOCUS_SEED = 3
#: Peak learning rate of the round: it trains on from the first model's weights.
FOCUS_LR = 2e-4


def _epe(metrics: dict) -> str:
    return "-" if metrics.get("epe") is None else f"{metrics['epe']:.3f}"


def focus_round(out: Path, plan, paths: dict[str, Path], ckpt: Path, before: dict,
                configs: Path, log) -> tuple[list[str], dict]:
    """Run the round into ``out`` (``focus/``, ``data/focus_<family>``, ``run_focus``);
    returns the report's lines and the metrics block (``before`` / ``after`` of the
    held-out split, the focus records of the corpora)."""
    metrics = out / "focus" / "metrics.json"
    metrics.parent.mkdir(parents=True, exist_ok=True)
    metrics.write_text(json.dumps({"MoCha-V2": before}, indent=2) + "\n")
    focused = {}
    for family, n in plan.train_counts.items():
        log(f"generating {n} focused {family} pairs")
        focused[family] = out / "data" / f"focus_{family}"
        generate(configs / f"{family}.yaml", focused[family], n, seed=FOCUS_SEED,
                 spp=plan.spp, size=plan.size, focus=metrics, workers=plan.workers)
    sources = [{"format": "ours", "path": str(p), "weight": float(plan.train_counts[f])}
               for f in plan.train_counts for p in (paths[f], focused[f])]
    cfg = {**train_config(replace(plan, steps=plan.focus_steps, lr=FOCUS_LR), sources,
                          seed=1), "init": str(ckpt)}
    path = out / "train_focus.yaml"
    path.write_text(yaml.safe_dump(cfg))
    log(f"training on {plan.focus_steps} steps over the first-round and focused corpora")
    train(load_train_config(path), out / "run_focus")
    log("evaluating the focused model on the held-out split")
    after = evaluate(ModelMethod(load_model(out / "run_focus" / "checkpoints" / "last.pt")),
                     paths["val"], "ours")
    records = {f: json.loads((p / "dataset.json").read_text())["focus"]
               for f, p in focused.items()}
    factors = next(iter(records.values()))["factors"]
    shares0 = mask_shares([paths[f] for f in plan.train_counts], CLASSES)
    shares1 = mask_shares(list(focused.values()), CLASSES)
    lines = ["## Focus round", "",
             f"The held-out evaluation above, as a metrics file, reweighted each family "
             f"config (`generate --focus`, docs/focus.md); {sum(plan.train_counts.values())} "
             f"focused pairs (seed {FOCUS_SEED}); the model trained on for "
             f"{plan.focus_steps} steps from its first-round weights over both corpora. "
             "Shares are of all pixels of the training corpora, pooled; EPE on the "
             "held-out split (more training steps count too: not an ablation).", "",
             "| class | factor | share before % | share after % | pixels | EPE before | "
             "EPE after |", "|---|---|---|---|---|---|---|"]
    for region in CLASSES:
        b, a = before["regions"].get(region, {}), after["regions"].get(region, {})
        lines.append(f"| {region} | {factors.get(region, 1.0):.2f} | "
                     f"{100 * shares0[region]:.2f} | {100 * shares1[region]:.2f} "
                     f"| {b.get('n', 0)} | {_epe(b)} | {_epe(a)} |")
    lines.append("")
    return lines, {"before": before, "after": after, "focus": records,
                   "shares_before": shares0, "shares_after": shares1}
