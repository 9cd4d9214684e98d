"""The demo's training recipes: what one ``mocha-synth demo`` run generates and trains.

:data:`FULL` is the CPU recipe that learns on 2 cores in the demo's minutes
(docs/training.md, "The demo's CPU recipe"); :data:`QUICK` runs the same path at toy
sizes. :func:`train_config` turns a plan into a training configuration; the demo, its
focus round and ``bench/data_value.py`` train through it.
"""

from __future__ import annotations

from dataclasses import dataclass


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
    lr: float = 4e-4  # AdamW peak learning rate of the OneCycle schedule
    batch_size: int = 2
    curve_points: int = 4  # held-out evaluations during training (besides step 0)
    learns: bool = True  # long enough to learn (quick: no; the report says so)
    workers: int = 1  # generation processes (two keep both cores busy while rendering)


#: The CPU recipe (docs/training.md, "The demo's CPU recipe"): a narrow MoCha-V2 (the
#: paper's architecture with timm's tiny ``test_efficientnet`` backbone and small widths)
#: trained for many cheap steps on mostly flying pairs; measured to learn on 2 cores.
FULL = Plan(size=(160, 120), train_counts={"flying": 80, "street": 4, "indoor": 4},
            val_count=6, spp=8, steps=1400, crop=(96, 160),
            model={"backbone": "test_efficientnet", "train_iters": 3, "valid_iters": 3,
                   "max_disp": 64, "feature_dims": [48, 32, 32, 32],
                   "context_dims": [32, 32, 32], "hidden_dims": [32, 32, 32],
                   "volume_dims": [8, 8, 16, 16], "motion_dim": 32, "mask_dim": 64,
                   "remp_dim": 8},
            stress_size=(160, 120), focus_steps=300, lr=5e-4, curve_points=7, workers=2)
QUICK = Plan(size=(64, 48), train_counts={"flying": 4, "street": 1, "indoor": 1}, val_count=2,
             spp=4, steps=12, crop=(32, 64),
             model={"backbone": "test_efficientnet", "train_iters": 2, "valid_iters": 2,
                    "max_disp": 32, "feature_dims": [32, 16, 16, 16],
                    "context_dims": [16, 16, 16], "hidden_dims": [16, 16, 16],
                    "volume_dims": [4, 4, 8, 8], "motion_dim": 16, "remp_dim": 8},
             stress_size=(64, 48), focus_steps=6, curve_points=2, learns=False)


def train_config(plan: Plan, sources: list[dict], seed: int = 0) -> dict:
    """The training configuration (a ``train.yaml`` mapping) of ``plan``'s recipe on
    ``sources`` (``data.train`` entries: format, absolute path, weight); the demo and
    ``bench/data_value.py`` train through this one recipe."""
    return {"model": plan.model, "data": {"train": sources, "crop": list(plan.crop)},
            "optim": {"steps": plan.steps, "batch_size": plan.batch_size, "lr": plan.lr},
            "log_every": 1, "ckpt_every": max(1, plan.steps // 4), "seed": seed}
