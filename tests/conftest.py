"""Shared fixtures: scene dictionaries and ground truth from the real Mitsuba backend."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from render.pipeline import ground_truth
from scenes.spec import SceneSpec

REPO = Path(__file__).resolve().parents[1]
REAL_DATA = REPO.parent / "shared" / "data" / "real"


def real_data(*parts: str) -> Path:
    """Path inside ../shared/data/real; skips the test (with reason) when absent."""
    path = REAL_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"real benchmark samples not found at {path}")
    return path


def rig_dict(width=96, height=72, f=80.0, cx=None, cy=None, baseline=0.1, doffs=0.0,
             to_world=None) -> dict:
    return {"width": width, "height": height, "fx": f, "fy": f,
            "cx": width / 2 if cx is None else cx, "cy": height / 2 if cy is None else cy,
            "baseline": baseline, "doffs": doffs,
            "to_world": np.eye(4).tolist() if to_world is None else np.asarray(to_world).tolist()}


def scene_dict(rig: dict, objects: list[dict], lights=None, spp: int = 4) -> dict:
    return {"rig": rig, "objects": copy.deepcopy(objects),
            "lights": lights if lights is not None else [{"type": "constant", "radiance": 1.0}],
            "render": {"spp": spp}}


def affine(scale=(1, 1, 1), translate=(0, 0, 0), rotation=None) -> list[list[float]]:
    m = np.eye(4)
    m[:3, :3] = (np.eye(3) if rotation is None else np.asarray(rotation)) @ np.diag(scale)
    m[:3, 3] = translate
    return m.tolist()


def rotation_xyz(ax: float, ay: float, az: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


@pytest.fixture(scope="session")
def truth_of():
    """Callable: scene dict -> (its GroundTruth, left truth, right truth)."""
    def run(data: dict):
        r = ground_truth(SceneSpec.from_dict(data))
        return r, r.truth(0), r.truth(1)
    return run
