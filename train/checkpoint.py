"""Checkpoints that make resume exact: model, optimiser, scheduler, grad scaler, RNG
states and the step, written atomically (temporary file, then rename)."""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from render.paths import temporary


def rng_states() -> dict[str, Any]:
    states = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
              "python": random.getstate()}
    if torch.cuda.is_available():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def set_rng_states(states: dict[str, Any]) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])  # noqa: NPY002
    random.setstate(states["python"])
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def save(path: Path, step: int, model, optimizer, scheduler, scaler, config: dict) -> None:
    """Write a checkpoint atomically (``model`` unwrapped from DDP)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary(path)
    torch.save({"step": step, "model": model.state_dict(), "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(), "scaler": scaler.state_dict(),
                "rng": rng_states(), "config": config}, tmp)
    os.replace(tmp, path)


def load(path: Path, map_location="cpu") -> dict[str, Any]:
    return torch.load(Path(path), map_location=map_location, weights_only=False)
