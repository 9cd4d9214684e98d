"""Small vector helpers for the samplers' many tiny numpy calls."""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of float (..., 3) arrays, broadcast like ``np.cross``.

    The same products and differences as ``np.cross`` (so the same bits) without its
    general-axis overhead, which dominates for one vector or a few: the samplers call it
    thousands of times per street scene.
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape == b.shape == (3,):
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()  # Python floats: IEEE doubles
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
