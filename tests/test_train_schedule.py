"""The OneCycle learning-rate schedule of the training loop at any step count."""

from __future__ import annotations

import pytest
import torch

from train.config import TrainConfig
from train.loop import one_cycle


@pytest.mark.parametrize("steps, pct", [(20, 0.05), (10, 0.1), (2, 0.5), (12, 0.05)])
def test_one_cycle_schedule_takes_any_step_count(steps, pct):
    """A warm-up of exactly one step (PyTorch divides by pct * steps - 1) still schedules:
    finite learning rates up to ``lr`` that fall below their peak at the end."""
    cfg = TrainConfig.model_validate({"data": {"train": [{"format": "ours", "path": "x"}]},
                                      "optim": {"steps": steps, "pct_start": pct,
                                                "lr": 1e-3}})
    opt = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    sched = one_cycle(opt, cfg)
    rates = []
    for _ in range(steps):
        rates.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert all(0 < r <= 1e-3 * (1 + 1e-9) for r in rates) and rates[-1] < max(rates)
