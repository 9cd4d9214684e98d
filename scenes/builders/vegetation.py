"""Vegetation: trees (recursively splitting branches with seeded randomness, optional
leaf clusters) and lumpy bushes."""

from __future__ import annotations

import numpy as np
import trimesh

from scenes.builders.flying import smooth_warp
from scenes.builders.parts import MeshPart
from scenes.builders.primitives import merge, superellipsoid, transformed, translation, tube
from scenes.tags import THIN
from scenes.vectors import cross

_BEND = 0.08  # lateral wander of a branch's inner points, as a fraction of its length
_POINTS = 4  # centreline points per branch


def _perpendicular(d: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit part of ``v`` perpendicular to unit ``d`` (``v`` must not be parallel to it)."""
    p = v - np.dot(v, d) * d
    return p / np.linalg.norm(p)


def _child_directions(rng: np.random.Generator, d: np.ndarray, n: int, spread: float,
                      tropism: float) -> list[np.ndarray]:
    """``n`` unit directions about ``spread`` radians off ``d``, spread evenly around it."""
    u = _perpendicular(d, np.eye(3)[np.argmin(np.abs(d))])
    w = cross(d, u)
    out = []
    start = rng.uniform(0.0, 2.0 * np.pi)
    for i in range(n):
        phi = start + 2.0 * np.pi * (i + rng.uniform(-0.2, 0.2)) / n
        tilt = spread * rng.uniform(0.7, 1.2)
        c = (np.cos(tilt) * d + np.sin(tilt) * (np.cos(phi) * u + np.sin(phi) * w)
             + tropism * np.array([0.0, 0.0, 1.0]))
        out.append(c / np.linalg.norm(c))
    return out


def tree(*, rng: np.random.Generator, trunk_height: float = 2.5, trunk_radius: float = 0.15,
         levels: int = 4, children: tuple[int, int] = (2, 3), length_ratio: float = 0.7,
         radius_ratio: float = 0.6, spread: float = 0.6, tropism: float = 0.15,
         thin_radius: float = 0.02, leaves: bool = True, leaf_size: float = 0.35,
         sides: int = 8, name: str = "tree") -> list[MeshPart]:
    """Recursive tree: a trunk splitting ``levels`` times into thinner, shorter branches.

    Args:
        rng: the only source of randomness (bends, branch counts, angles, lengths).
        trunk_height: trunk length, metres, growing up from the origin.
        trunk_radius: trunk base radius, metres.
        levels: branching generations after the trunk (>= 0).
        children: inclusive (min, max) branches per split.
        length_ratio: child length / parent length (times a random 0.8..1.1).
        radius_ratio: each branch tapers linearly to ``radius_ratio`` of its base radius;
            its children start with that end radius.
        spread: angle between parent and child direction, radians (times 0.7..1.2).
        tropism: upward pull added to each child direction (0 = none).
        thin_radius: branches whose base radius is below this (metres) go to the thin part.
        leaves: put a leaf cluster (ellipsoid, semi-axes 0.6..1 x ``leaf_size`` metres) at
            each outermost branch tip.
        sides: vertices per branch ring.

    Returns:
        ``<name>_wood`` (bark: trunk and branches at least ``thin_radius`` thick),
        ``<name>_twigs`` (bark, tagged thin) and ``<name>_leaves`` (leaf); empty ones are
        left out. Every branch is its own closed tube overlapping its parent's tip.
    """
    lo, hi = children
    if not (levels >= 0 and 1 <= lo <= hi and 0 < length_ratio and 0 < radius_ratio <= 1
            and trunk_height > 0 and trunk_radius > 0 and leaf_size > 0):
        raise ValueError("tree: needs levels >= 0, 1 <= children[0] <= children[1], "
                         "positive sizes and 0 < radius_ratio <= 1")
    wood, twigs, foliage = [], [], []
    # depth-first stack of (start point, unit direction, length, base radius, level)
    stack = [(np.zeros(3), np.array([0.0, 0.0, 1.0]), trunk_height, trunk_radius, 0)]
    while stack:
        start, d, length, r0, level = stack.pop()
        along = np.linspace(0.0, 1.0, _POINTS)
        path = start + np.outer(along * length, d)
        wander = rng.normal(size=(_POINTS - 2, 3)) * _BEND * length
        path[1:-1] += wander - np.outer(wander @ d, d)
        r1 = r0 * radius_ratio
        branch = tube(path, r0 + (r1 - r0) * along, sides)
        (twigs if r0 < thin_radius else wood).append(branch)
        tip = path[-1]
        if level == levels:
            if leaves:
                axes = leaf_size * rng.uniform(0.6, 1.0, size=3)
                foliage.append(transformed(superellipsoid(axes, 2.0, 1), translation(tip)))
            continue
        n = int(rng.integers(lo, hi + 1))
        base = tip - d * r1
        for c in _child_directions(rng, d, n, spread, tropism):
            stack.append((base, c, length * length_ratio * rng.uniform(0.8, 1.1), r1,
                          level + 1))
    parts = []
    for label, meshes, role, tags in (("wood", wood, "bark", ()),
                                      ("twigs", twigs, "bark", (THIN,)),
                                      ("leaves", foliage, "leaf", ())):
        if meshes:
            parts.append(MeshPart(f"{name}_{label}", merge(meshes), role, tags))
    return parts


def bush(*, rng: np.random.Generator, length: float = 1.5, width: float = 0.8,
         height: float = 1.0, roundness: float = 2.5, subdivisions: int = 2,
         name: str = "bush") -> list[MeshPart]:
    """Bush or hedge: a rounded box (superellipsoid of ``roundness`` >= 2) ``length`` (x)
    by ``width`` (y) by ``height`` (z) metres, standing on z = 0, with a smooth random
    lumpiness (the warp of :func:`scenes.builders.flying.smooth_warp`, which keeps the
    mesh closed).

    Returns:
        ``<name>_leaves`` (leaf).
    """
    if min(length, width, height) <= 0:
        raise ValueError("bush: length, width and height must be > 0")
    body = superellipsoid([length / 2, width / 2, height / 2], roundness, subdivisions)
    lumpy = smooth_warp(np.asarray(body.vertices), rng=rng,
                        wavelength=0.6 * min(length, width, height), strain=0.4)
    lumpy[:, 2] -= lumpy[:, 2].min()
    mesh = trimesh.Trimesh(lumpy, np.asarray(body.faces), process=False)
    return [MeshPart(f"{name}_leaves", mesh, "leaf")]
