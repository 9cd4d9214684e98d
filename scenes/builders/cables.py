"""Power lines and cables: catenary tubes hanging between two support points.

A cable of catenary constant ``a`` (metres; horizontal tension / weight per metre) hangs
in the vertical plane through its supports. With ``t`` the horizontal distance from the
first support and ``t0`` that of the lowest point, its height is
``z(t) = z_low + a * (cosh((t - t0) / a) - 1)``, i.e. the classic ``a * cosh(x / a)``
shifted to pass through both supports.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq

from scenes.builders.parts import MeshPart
from scenes.builders.primitives import tube
from scenes.tags import THIN

#: Catenary constants searched for a requested sag, as multiples of the span.
_A_RANGE = (1.0 / 500.0, 1e6)
_MAX_SEGMENTS = 100_000


def _frame(p0: Sequence[float], p1: Sequence[float]) -> tuple[np.ndarray, np.ndarray, float,
                                                                 float]:
    """Supports as arrays, the horizontal span (m) and the height rise p1 - p0 (m)."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    span = float(np.hypot(*(p1 - p0)[:2]))
    if span <= 0:
        raise ValueError("catenary: supports must be horizontally apart")
    return p0, p1, span, float(p1[2] - p0[2])


def _lowest_point(span: float, rise: float, a: float) -> float:
    """Horizontal distance (m) from the first support to the catenary's vertex."""
    return span / 2.0 - a * np.arcsinh(rise / (2.0 * a * np.sinh(span / (2.0 * a))))


def _height_above_vertex(t: np.ndarray, t0: float, a: float) -> np.ndarray:
    """``a * (cosh((t - t0) / a) - 1)`` computed without cancellation for large ``a``."""
    return 2.0 * a * np.sinh((t - t0) / (2.0 * a)) ** 2


def catenary_points(p0: Sequence[float], p1: Sequence[float], catenary_a: float,
                    segments: int) -> np.ndarray:
    """(segments + 1, 3) points of the catenary through supports ``p0`` and ``p1``.

    Points are evenly spaced in horizontal distance, which makes every chord's deviation
    from the curve the same, ``dt ** 2 / (8 a)``. Supports are local-frame points (m),
    ``catenary_a`` in metres (> 0).
    """
    p0, p1, span, rise = _frame(p0, p1)
    if catenary_a <= 0 or segments < 1:
        raise ValueError("catenary: needs catenary_a > 0 and segments >= 1")
    t = np.linspace(0.0, span, segments + 1)
    t0 = _lowest_point(span, rise, catenary_a)
    z_low = p0[2] - _height_above_vertex(np.zeros(1), t0, catenary_a)[0]
    pts = p0 + np.outer(t / span, p1 - p0)
    pts[:, 2] = z_low + _height_above_vertex(t, t0, catenary_a)
    pts[[0, -1]] = p0, p1
    return pts


def catenary_sag(p0: Sequence[float], p1: Sequence[float], catenary_a: float) -> float:
    """Sag (m): how far the cable at mid-span hangs below the chord between the supports."""
    return float((p0[2] + p1[2]) / 2.0 - catenary_points(p0, p1, catenary_a, 2)[1, 2])


def catenary_constant(p0: Sequence[float], p1: Sequence[float], sag: float) -> float:
    """Catenary constant ``a`` (m) whose cable between ``p0`` and ``p1`` sags ``sag`` metres."""
    span = _frame(p0, p1)[2]
    lo, hi = (f * span for f in _A_RANGE)
    if not catenary_sag(p0, p1, hi) < sag < catenary_sag(p0, p1, lo):
        raise ValueError(f"catenary: sag {sag} m out of range for a {span:.3g} m span")
    return float(brentq(lambda a: catenary_sag(p0, p1, a) - sag, lo, hi, xtol=1e-12 * span,
                        rtol=1e-14))


def cables(*, start: Sequence[float], end: Sequence[float], radius: float,
           sag: float | None = None, catenary_a: float | None = None, wires: int = 1,
           spacing: float = 0.5, sides: int = 8, max_error: float | None = None,
           name: str = "cable", role: str = "wire") -> list[MeshPart]:
    """Parallel catenary cables (power lines) between two supports, as closed thin tubes.

    Args:
        start, end: (3,) support points of the middle of the bundle, local frame, metres;
            they must be horizontally apart.
        radius: tube radius, metres (may be a fraction of a pixel: see
            :func:`scenes.builders.radius_for_pixel_width`).
        sag: mid-span sag below the chord, metres; or give ``catenary_a`` (metres) instead.
        wires: number of parallel cables, side by side horizontally, ``spacing`` metres
            apart, centred on the support line.
        sides: vertices per tube ring.
        max_error: largest allowed distance (m) between a chord of the centreline and the
            true catenary; default ``radius / 100``.
        name: prefix of the part names (``<name>_<i>``).
        role: material role of every wire.

    Returns:
        one part per wire, tagged ``("thin",)``, in order of the lateral offset (left to
        right seen from ``start`` looking at ``end``).
    """
    if (sag is None) == (catenary_a is None):
        raise ValueError("cables: give exactly one of sag or catenary_a")
    if radius <= 0 or wires < 1 or spacing <= 0:
        raise ValueError("cables: needs radius > 0, wires >= 1 and spacing > 0")
    p0, p1, span, _ = _frame(start, end)
    a = catenary_constant(p0, p1, sag) if catenary_a is None else float(catenary_a)
    error = radius / 100.0 if max_error is None else max_error
    segments = int(np.ceil(span / np.sqrt(8.0 * a * error)))
    if segments > _MAX_SEGMENTS:
        raise ValueError(f"cables: max_error {error} m needs {segments} segments "
                         f"(> {_MAX_SEGMENTS})")
    direction = (p1 - p0)[:2] / span
    left = np.array([-direction[1], direction[0], 0.0])
    parts = []
    for i in range(wires):
        offset = (i - (wires - 1) / 2.0) * spacing * -left
        centreline = catenary_points(p0 + offset, p1 + offset, a, segments)
        parts.append(MeshPart(f"{name}_{i}", tube(centreline, radius, sides), role, (THIN,)))
    return parts
