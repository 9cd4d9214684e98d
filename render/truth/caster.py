"""What the ground truth asks of a renderer: first hits of rays (the ray-caster interface).

Ground truth (:mod:`render.truth`) talks only to a :class:`RayCaster`; the Mitsuba one
(:class:`render.mitsuba.raycast.MitsubaCaster`) is the implementation the pipeline uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Hits:
    """First hits of N rays.

    Attributes:
        t: (N,) float64 distance along the unit direction in metres, +inf for no hit.
        index: (N,) int32 surface index (objects, then area lights), -1 for no hit.
        normal: (N, 3) float64 unit geometric normal in world space, 0 for no hit.
    """

    t: np.ndarray
    index: np.ndarray
    normal: np.ndarray


class RayCaster(Protocol):
    """Exact first hits against one scene's surfaces (world frame, metres)."""

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> Hits:
        """Rays from ``origins`` (N, 3) or (3,) along unit ``directions`` (N, 3)."""

    def distances(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(N,) first-hit distances only (+inf for no hit)."""
