"""Furniture as compositions of canonical primitives: tables (with chairs), chairs,
shelves with books, cabinets, sofas and floor lamps.

Local frame of each piece of furniture: x right, y back (its front faces -y), z up, the
floor at z = 0 and the footprint centred on the origin; metres. Sizes are drawn from
plausible ranges and multiplied by ``scale``; every draw comes from the given generator.
Roles (materials, scenes/families/roles.py): ``wood``, ``metal``, ``plastic``,
``fabric``, ``glass`` (thin panes), ``mirror`` and ``book`` (a material per book).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from scenes.families.common import choose
from scenes.families.pieces import Piece, block, disk, moved, panel, placed, rod, scaled


@dataclass(frozen=True)
class Furniture:
    """One piece of furniture in its local frame.

    Attributes:
        kind: a key of :data:`KINDS`.
        pieces: its primitives.
        half_size: (x, y) half extents of the footprint, metres.
        height: top of the highest piece above the floor, metres.
        supports: free tops things can stand on: (cx, cy, hx, hy, z) rectangles, metres.
        bulbs: (3,) positions of lamp bulbs (local frame, metres).
    """

    kind: str
    pieces: list[Piece]
    half_size: tuple[float, float]
    height: float
    supports: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    bulbs: list[np.ndarray] = field(default_factory=list)


def _legs(hx: float, hy: float, z1: float, rng: np.random.Generator, role: str,
          inset: float) -> list[Piece]:
    """Four legs under the corners of a ``2 hx`` x ``2 hy`` top, from the floor to ``z1``:
    round rods (thin below THIN_RADIUS) or square posts."""
    xs, ys = (hx - inset, -(hx - inset)), (hy - inset, -(hy - inset))
    if rng.random() < 0.5:
        r = float(rng.uniform(0.012, 0.03))
        return [rod(x, y, 0.0, z1, r, role) for x in xs for y in ys]
    a = float(rng.uniform(0.02, 0.035))
    return [block([x - a, y - a, 0.0], [x + a, y + a, z1], role) for x in xs for y in ys]


def chair(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Seat on four legs with a solid or slatted back at +y."""
    s = float(rng.uniform(0.4, 0.5)) * scale / 2  # half seat side
    z = float(rng.uniform(0.42, 0.48)) * scale
    t = 0.04 * scale
    frame = choose({"wood": 0.6, "metal": 0.4}, rng)
    seat = choose({"wood": 0.4, "fabric": 0.4, "plastic": 0.2}, rng)
    pieces = _legs(s, s, z - t, rng, frame, 0.03 * scale)
    pieces.append(block([-s, -s, z - t], [s, s, z], seat))
    top = z + float(rng.uniform(0.35, 0.5)) * scale
    y0, y1 = s - 0.03 * scale, s
    if rng.random() < 0.5:
        pieces.append(block([-s, y0, z + 0.05 * scale], [s, y1, top], seat))
    else:  # two posts, a top rail and thin slats
        r = float(rng.uniform(0.008, 0.012)) * scale
        y = (y0 + y1) / 2
        pieces += [rod(x, y, z, top, 2 * r, frame) for x in (-s + 2 * r, s - 2 * r)]
        pieces.append(block([-s, y0, top - 0.06 * scale], [s, y1, top], frame))
        pieces += [rod(float(x), y, z, top - 0.06 * scale, r, frame)
                   for x in np.linspace(-s, s, int(rng.integers(3, 6)) + 2)[1:-1]]
    return Furniture("chair", pieces, (s, s), top)


def table(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Rectangular table on four legs or round table on a pedestal, sometimes with
    chairs pulled up to its long sides."""
    h = float(rng.uniform(0.7, 0.78)) * scale
    t = float(rng.uniform(0.025, 0.05)) * scale
    top = choose({"wood": 0.55, "glass": 0.2, "plastic": 0.25}, rng)
    legs = choose({"wood": 0.5, "metal": 0.5}, rng)
    if rng.random() < 0.25:  # round
        r = float(rng.uniform(0.4, 0.6)) * scale
        base = 0.25 * r / 0.5
        pieces = [Piece("cylinder", scaled(np.eye(3), (r, r, t), (0.0, 0.0, h - t)), top),
                  disk(0.0, 0.0, h, r, top), disk(0.0, 0.0, h - t, r, top),
                  rod(0.0, 0.0, 0.02 * scale, h - t, float(rng.uniform(0.04, 0.07)) * scale,
                      legs),
                  rod(0.0, 0.0, 0.0, 0.02 * scale, base, legs),
                  disk(0.0, 0.0, 0.02 * scale, base, legs)]
        hx = hy = r
    else:
        hx = float(rng.uniform(0.8, 1.8)) * scale / 2
        hy = float(rng.uniform(0.6, 1.0)) * scale / 2
        pieces = [block([-hx, -hy, h - t], [hx, hy, h], top)]
        pieces += _legs(hx, hy, h - t, rng, legs, 0.05 * scale)
    supports = [(0.0, 0.0, 0.8 * hx, 0.8 * hy, h)]
    height = h
    if rng.random() < 0.6 and hx > 0.35 * scale:  # chairs at the long sides, facing in
        seat = chair(rng, scale)
        reach = hy + 0.1 * scale
        wide = hx > 0.6 * scale
        for side in (-1.0, 1.0):
            n = int(rng.integers(0, 3 if wide else 2))
            for k in range(n):
                x = (k - 0.5) * hx if n == 2 else 0.0
                # a chair's front faces its -y: turn those at -y to face the table
                heading = np.pi if side < 0 else 0.0
                pieces += moved(seat.pieces, placed(x, side * reach, heading))
        hy = reach + seat.half_size[1]
        height = max(h, seat.height)
    return Furniture("table", pieces, (hx, hy), height, supports)


def shelf(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Bookcase: sides, top, plinth, back panel and shelves, most rows holding books."""
    hx = float(rng.uniform(0.6, 1.6)) * scale / 2
    hy = float(rng.uniform(0.25, 0.42)) * scale / 2
    h = float(rng.uniform(0.9, 2.2)) * scale
    t = float(rng.uniform(0.018, 0.03)) * scale
    wood = choose({"wood": 0.7, "plastic": 0.3}, rng)
    pieces = [block([-hx, -hy, 0.0], [-hx + t, hy, h], wood),
              block([hx - t, -hy, 0.0], [hx, hy, h], wood),
              block([-hx + t, -hy, h - t], [hx - t, hy, h], wood),
              block([-hx + t, -hy + 0.01 * scale, 0.0], [hx - t, hy, 0.06 * scale], wood),
              block([-hx + t, hy - 0.008 * scale, 0.06 * scale], [hx - t, hy, h - t], wood)]
    rows = max(2, round((h - 0.1 * scale) / (rng.uniform(0.28, 0.42) * scale)))
    levels = np.linspace(0.06 * scale, h - t, rows + 1)
    for z in levels[1:-1]:
        pieces.append(block([-hx + t, -hy, z - t], [hx - t, hy - 0.008 * scale, z], wood))
    for z0, z1 in pairwise(levels):
        if rng.random() < 0.75:
            pieces += _books(rng, -hx + t, hx - t, -hy, hy - 0.01 * scale, z0, z1 - t, scale)
    supports = [(0.0, 0.0, 0.8 * hx, 0.8 * hy, h)] if h < 1.5 else []
    return Furniture("shelf", pieces, (hx, hy), h, supports)


def _books(rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float, z0: float,
           z1: float, scale: float) -> list[Piece]:
    """Upright books from the left end of a shelf row, filling part of it (at most 12)."""
    end = x0 + (x1 - x0) * float(rng.uniform(0.3, 1.0))
    gap = z1 - z0
    books, x = [], x0 + 0.002
    while len(books) < 12:
        w = float(rng.uniform(0.015, 0.06)) * scale
        if x + w > end:
            break
        d = (y1 - y0) * float(rng.uniform(0.6, 0.95))
        books.append(block([x, y0 + 0.005, z0], [x + w, y0 + 0.005 + d,
                                                z0 + gap * float(rng.uniform(0.55, 0.92))],
                           "book"))
        x += w + 0.002
    return books


def cabinet(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Low sideboard or tall wardrobe: body, doors or drawers (wooden, glass or mirror
    fronts), handles, on short legs or a plinth."""
    tall = rng.random() < 0.35
    hx = float(rng.uniform(0.5, 1.2 if tall else 1.8)) * scale / 2
    hy = float(rng.uniform(0.35, 0.6)) * scale / 2
    h = float(rng.uniform(1.6, 2.2) if tall else rng.uniform(0.5, 1.1)) * scale
    body = choose({"wood": 0.6, "plastic": 0.4}, rng)
    front = choose({body: 0.6, "glass": 0.2, "mirror": 0.2 if tall else 0.0}, rng)
    z0 = 0.0
    pieces: list[Piece] = []
    if rng.random() < 0.5:
        z0 = float(rng.uniform(0.08, 0.15)) * scale
        pieces += _legs(hx, hy, z0, rng, "metal", 0.04 * scale)
    pieces.append(block([-hx, -hy, z0], [hx, hy, h], body))
    f, gap = 0.018 * scale, 0.003 * scale
    y = -hy - f
    if not tall and rng.random() < 0.4:  # a stack of drawers
        edges = np.linspace(z0, h, int(rng.integers(2, 5)) + 1)
        fronts = [(-hx, hx, a, b) for a, b in pairwise(edges)]
    else:
        edges = np.linspace(-hx, hx, max(1, round(2 * hx / (rng.uniform(0.4, 0.6) * scale)))
                            + 1)
        fronts = [(a, b, z0, h) for a, b in pairwise(edges)]
    for a, b, c, d in fronts:
        lo, hi = [a + gap, y, c + gap], [b - gap, -hy, d - gap]
        if front == "mirror":  # a mirror pane on a wooden door
            pieces.append(block(lo, hi, body))
            pieces.append(panel([(a + b) / 2, y - 0.001, (c + d) / 2], b - a - 4 * gap,
                                d - c - 4 * gap, "mirror"))
        else:
            pieces.append(block(lo, hi, front))
        hz = min(0.2 * scale, (d - c) / 4)
        cz = (c + d) / 2 if d - c < 0.6 * scale else c + 0.55 * (d - c)
        cx = (a + b) / 2 if b - a > 2 * (d - c) else b - 0.06 * scale
        pieces.append(block([cx - 0.008 * scale, y - 0.02 * scale, cz - hz / 2],
                            [cx + 0.008 * scale, y, cz + hz / 2], "metal"))
    supports = [(0.0, 0.0, 0.8 * hx, 0.8 * hy, h)] if h < 1.3 * scale else []
    return Furniture("cabinet", pieces, (hx, hy + f + 0.02 * scale), h, supports)


def sofa(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Sofa on four feet: base, two or three seat cushions, back and arm rests."""
    hx = float(rng.uniform(1.4, 2.4)) * scale / 2
    hy = float(rng.uniform(0.8, 1.0)) * scale / 2
    fabric = choose({"fabric": 0.85, "plastic": 0.15}, rng)
    feet, base, seat = 0.08 * scale, 0.3 * scale, float(rng.uniform(0.4, 0.47)) * scale
    arm_w = float(rng.uniform(0.12, 0.25)) * scale
    arm_h = float(rng.uniform(0.55, 0.68)) * scale
    back_t = float(rng.uniform(0.15, 0.25)) * scale
    back_h = seat + float(rng.uniform(0.35, 0.5)) * scale
    a = 0.025 * scale
    pieces = [block([x - a, y - a, 0.0], [x + a, y + a, feet], "wood")
              for x in (-hx + 0.08 * scale, hx - 0.08 * scale)
              for y in (-hy + 0.08 * scale, hy - 0.08 * scale)]
    pieces += [block([-hx, -hy, feet], [hx, hy, base], fabric),
               block([-hx, hy - back_t, base], [hx, hy, back_h], fabric),
               block([-hx, -hy, base], [-hx + arm_w, hy - back_t, arm_h], fabric),
               block([hx - arm_w, -hy, base], [hx, hy - back_t, arm_h], fabric)]
    edges = np.linspace(-hx + arm_w, hx - arm_w, int(rng.integers(2, 4)) + 1)
    pieces += [block([x0 + 0.004, -hy, base], [x1 - 0.004, hy - back_t, seat], fabric)
               for x0, x1 in pairwise(edges)]
    supports = [(0.0, -back_t / 2, hx - arm_w - 0.05 * scale, hy - back_t - 0.05 * scale, seat)]
    return Furniture("sofa", pieces, (hx, hy), back_h, supports)


def lamp(rng: np.random.Generator, scale: float = 1.0) -> Furniture:
    """Floor lamp: weighted base, thin pole, open cylindrical shade with a bulb inside."""
    base = float(rng.uniform(0.12, 0.2)) * scale
    top = float(rng.uniform(1.3, 1.8)) * scale
    r = float(rng.uniform(0.15, 0.25)) * scale
    sh = float(rng.uniform(0.18, 0.3)) * scale
    metal = choose({"metal": 0.7, "wood": 0.3}, rng)
    z = 0.03 * scale
    pieces = [rod(0.0, 0.0, 0.0, z, base, metal), disk(0.0, 0.0, z, base, metal),
              rod(0.0, 0.0, z, top, float(rng.uniform(0.008, 0.015)) * scale, metal),
              Piece("cylinder", scaled(np.eye(3), (r, r, sh), (0.0, 0.0, top - 0.6 * sh)),
                    choose({"fabric": 0.7, "plastic": 0.3}, rng))]
    return Furniture("lamp", pieces, (r, r), top + 0.4 * sh,
                     bulbs=[np.array([0.0, 0.0, top - 0.1 * sh])])


#: kind -> builder ``(rng, scale) -> Furniture``.
KINDS: dict[str, Callable[[np.random.Generator, float], Furniture]] = {
    "table": table, "chair": chair, "shelf": shelf, "cabinet": cabinet, "sofa": sofa,
    "lamp": lamp}
