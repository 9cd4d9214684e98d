"""Canonical primitives placed in a local frame: the parts of rooms and furniture.

A :class:`Piece` is one of the scene format's canonical shapes (``cube`` [-1, 1]^3,
``cylinder`` of radius 1 along z in [0, 1], open at both ends, ``disk`` of radius 1 and
``rectangle`` [-1, 1]^2 at z = 0, both facing +z) with a 4x4 placement. Canonical shapes
keep their UV coordinates (textures map per face) and need no vertex lists, so rooms and
furniture stay cheap to build, validate and render. Local frames are z up, metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scenes.builders.primitives import rotation_z, translation
from scenes.tags import THIN

#: Rods thinner than this radius (m) are tagged ``thin``, as the builders' twigs are.
THIN_RADIUS = 0.02


@dataclass(frozen=True)
class Piece:
    """One canonical primitive.

    Attributes:
        shape: ``cube``, ``cylinder``, ``disk`` or ``rectangle``.
        matrix: (4, 4) placement of the canonical shape in the local frame (rotation times
            axis scales, then translation; metres).
        role: material slot (scenes/families/roles.py, or ``book``: a material per piece).
        tags: object tags, e.g. ``("thin",)``.
    """

    shape: str
    matrix: np.ndarray
    role: str
    tags: tuple[str, ...] = ()


def scaled(rotation: np.ndarray, half: Sequence[float], centre: Sequence[float]) -> np.ndarray:
    """4x4 ``T(centre) @ R @ diag(half, 1)``; ``rotation`` (3, 3) or (4, 4)."""
    m = np.eye(4)
    m[:3, :3] = np.asarray(rotation)[:3, :3] @ np.diag(half)
    m[:3, 3] = centre
    return m


def block(lo: Sequence[float], hi: Sequence[float], role: str, tags: tuple[str, ...] = ()
          ) -> Piece:
    """Axis-aligned box between corners ``lo`` and ``hi`` (3-vectors, lo < hi)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if not np.all(hi > lo):
        raise ValueError(f"block: needs lo < hi on every axis (got {lo}, {hi})")
    return Piece("cube", scaled(np.eye(3), (hi - lo) / 2, (lo + hi) / 2), role, tags)


def rod(x: float, y: float, z0: float, z1: float, radius: float, role: str) -> Piece:
    """Vertical open cylinder from ``z0`` to ``z1`` (tagged thin below THIN_RADIUS)."""
    return Piece("cylinder", scaled(np.eye(3), (radius, radius, z1 - z0), (x, y, z0)), role,
                 (THIN,) if radius < THIN_RADIUS else ())


def disk(x: float, y: float, z: float, radius: float, role: str) -> Piece:
    """Horizontal disk at height ``z``."""
    return Piece("disk", scaled(np.eye(3), (radius, radius, 1.0), (x, y, z)), role)


def upright(heading: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """(4, 4) rotation taking a rectangle's plane (x, y; normal +z) upright, facing -y
    turned by ``heading`` about z and leaning back by ``tilt`` (radians)."""
    c, s = np.cos(np.pi / 2 - tilt), np.sin(np.pi / 2 - tilt)
    stand = np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])
    return rotation_z(heading) @ stand


def panel(centre: Sequence[float], width: float, height: float, role: str,
          rotation: np.ndarray | None = None) -> Piece:
    """Rectangle ``width`` x ``height`` centred at ``centre``, upright facing -y unless
    ``rotation`` (4, 4, from :func:`upright`) turns it."""
    rot = upright() if rotation is None else rotation
    return Piece("rectangle", scaled(rot, (width / 2, height / 2, 1.0), centre), role)


def moved(pieces: Sequence[Piece], placement: np.ndarray) -> list[Piece]:
    """``pieces`` with ``placement`` (4x4) applied on the left of their matrices."""
    return [Piece(p.shape, placement @ p.matrix, p.role, p.tags) for p in pieces]


def placed(x: float, y: float, heading: float, z: float = 0.0) -> np.ndarray:
    """4x4: turn by ``heading`` about z, then move to ``(x, y, z)``."""
    return translation([x, y, z]) @ rotation_z(heading)
