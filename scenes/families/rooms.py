"""Room layouts for ``indoor``: floor plans, walls with window openings, and the depth
rules that keep every visible surface inside the requested depth interval.

Room frame: x right, y forward, z up, metres; the floor at z = 0 and the left camera at
``(0, 0, camera_height)`` looking along +y turned by ``yaw`` about z
(:func:`room_to_camera`). The floor plan is a union of axis-aligned rectangles
(``cells``); its boundary gives the walls, full height from floor to ceiling. Camera-z
depth does not depend on height (the camera is level), so depth rules are checked on
the plan: every plan corner lies at most ``far`` deep, and every wall the cameras can
see is at least ``near`` deep where they see it (:func:`scenes.placement.nearest_seen_depth`).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np

from scenes.builders import Z_UP_TO_WORLD
from scenes.builders.primitives import rotation_z, translation
from scenes.families.common import choose, uniform
from scenes.families.pieces import Piece, scaled
from scenes.placement import nearest_seen_depth, plane_offset_for_depth
from scenes.spec import RigSpec

if TYPE_CHECKING:  # (indoor.py imports this module)
    from scenes.families.indoor import IndoorParams

#: Distance (m) the room reaches behind the camera.
REAR = 0.5
#: Relative margin by which walls, floor and ceiling are pushed past their least offset.
MARGIN = 1.02


@dataclass(frozen=True)
class Wall:
    """A wall of the plan from ``start`` to ``end`` (room-frame (2,) points, metres).

    Wall frame (:meth:`frame`): u along the wall from ``start``, z up, w outward (away
    from the room); the room lies on the side of ``-outward``.
    """

    start: np.ndarray
    end: np.ndarray
    outward: np.ndarray

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    def frame(self) -> np.ndarray:
        """(4, 4) wall frame (u, z, w) -> room frame; a rotation, det +1."""
        u = (self.end - self.start) / self.length
        m = np.eye(4)
        m[:3, 0] = [u[0], u[1], 0.0]
        m[:3, 1] = [0.0, 0.0, 1.0]
        m[:3, 2] = [self.outward[0], self.outward[1], 0.0]
        m[:2, 3] = self.start
        return m


@dataclass(frozen=True)
class Room:
    """A sampled room.

    Attributes:
        kind: layout kind (a key of ``IndoorParams.layout``).
        cells: floor-plan rectangles (x0, x1, y0, y1), room frame, metres.
        height: floor to ceiling, metres. camera_height: camera above the floor, metres.
        yaw: the room's turn about the vertical relative to the camera, radians.
        walls: the plan's boundary walls.
    """

    kind: str
    cells: tuple[tuple[float, float, float, float], ...]
    height: float
    camera_height: float
    yaw: float
    walls: tuple[Wall, ...]

    @property
    def to_camera(self) -> np.ndarray:
        return room_to_camera(self.yaw, self.camera_height)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Camera-z depth (m) of room-frame points (..., 2 or 3)."""
        p = np.asarray(points, np.float64)
        s, c = np.sin(self.yaw), np.cos(self.yaw)
        return p[..., 0] * s + p[..., 1] * c

    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the plan's bounding box."""
        c = np.asarray(self.cells)
        return float(c[:, 0].min()), float(c[:, 1].max()), float(c[:, 2].min()), float(
            c[:, 3].max())

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        """Whether every (2,) point of ``xy`` (N, 2) lies in the plan, ``margin`` metres
        inside a cell (cells share edges, so points on shared edges count as inside)."""
        xy = np.atleast_2d(xy)
        c = np.asarray(self.cells)[None]
        x, y = xy[:, None, 0], xy[:, None, 1]
        hit = ((x >= c[..., 0] + margin) & (x <= c[..., 1] - margin)
               & (y >= c[..., 2] + margin) & (y <= c[..., 3] - margin))
        return bool(hit.any(axis=1).all())

    def wall_normal_in_camera(self, wall: Wall) -> np.ndarray:
        return self.to_camera[:3, :3] @ np.array([*wall.outward, 0.0])


def room_to_camera(yaw: float, camera_height: float) -> np.ndarray:
    """(4, 4) room frame -> camera frame (x right, y down, z forward)."""
    return Z_UP_TO_WORLD @ rotation_z(yaw) @ translation([0.0, 0.0, -camera_height])


def boundary_walls(cells) -> tuple[Wall, ...]:
    """The boundary of a union of axis-aligned rectangles as maximal straight walls."""
    c = np.asarray(cells, np.float64)
    xs, ys = np.unique(c[:, :2]), np.unique(c[:, 2:])
    mx, my = (xs[:-1] + xs[1:]) / 2, (ys[:-1] + ys[1:]) / 2
    occ = np.zeros((len(mx) + 2, len(my) + 2), bool)  # padded by empty cells
    for x0, x1, y0, y1 in c:
        occ[1:-1, 1:-1] |= ((mx[:, None] > x0) & (mx[:, None] < x1)
                            & (my[None] > y0) & (my[None] < y1))
    walls = []
    for axis in (0, 1):  # walls on x grid lines (axis 0), then on y grid lines
        lines, spans = (xs, ys) if axis == 0 else (ys, xs)
        o = occ if axis == 0 else occ.T
        for i, at in enumerate(lines):
            left, right = o[i, 1:-1], o[i + 1, 1:-1]  # cells before / after the line
            for side, edge in ((-1.0, left & ~right), (1.0, right & ~left)):
                # side -1: room before the line, outward +; side +1: outward -
                run = None
                for j in range(len(edge) + 1):
                    if j < len(edge) and edge[j]:
                        run = j if run is None else run
                        continue
                    if run is not None:
                        a, b = spans[run], spans[j]
                        walls.append(_wall(axis, at, a, b, -side))
                        run = None
    return tuple(walls)


def _wall(axis: int, at: float, a: float, b: float, out: float) -> Wall:
    """Wall on the grid line ``x = at`` (axis 0) or ``y = at`` (axis 1) from ``a`` to
    ``b`` along it, outward ``out`` (+-1) across it, oriented so that u x z = w."""
    outward = np.array([out, 0.0]) if axis == 0 else np.array([0.0, out])
    p, q = ((np.array([at, a]), np.array([at, b])) if axis == 0
            else (np.array([a, at]), np.array([b, at])))
    # u must be (-w_y, w_x) for u x z = w
    if np.dot(q - p, [-outward[1], outward[0]]) < 0:
        p, q = q, p
    return Wall(p, q, outward)


def sample_room(p: IndoorParams, rig: RigSpec, near: float, far: float,
                rng: np.random.Generator) -> Room:
    """A room of kind ``p.layout`` whose visible surfaces lie in ``[near, far]``.

    Every draw is made up front; a layout that breaks a depth rule at the drawn yaw is
    tried again at yaw 0, then as a plain box at yaw 0, which always holds.
    """
    kind = choose(p.layout, rng)
    width = uniform({"open_plan": p.open_width, "corridor": p.corridor_width}.get(
        kind, p.width), rng)
    draws = {"height": uniform(p.height, rng), "camera": uniform(p.camera_height, rng),
             "yaw": uniform(p.yaw, rng), "depth": uniform(p.depth, rng),
             "offset": float(rng.uniform(-0.3, 0.3)) * width, "width": width,
             "side": float(rng.choice([-1.0, 1.0])), "notch_x": float(rng.uniform(0.35, 0.65)),
             "notch_y": float(rng.uniform(0.45, 0.75)), "branch": bool(rng.random() < 0.5),
             "branch_length": float(rng.uniform(1.0, 3.0)),
             "branch_width": float(rng.uniform(0.8, 1.0))}
    for k, yaw in ((kind, draws["yaw"]), (kind, 0.0), ("box", 0.0)):
        room = _layout(k, yaw, draws, rig, near, far)
        if room is not None:
            return room
    raise AssertionError("a box room at yaw 0 always meets the depth rules")


def _layout(kind: str, yaw: float, d: dict, rig: RigSpec, near: float, far: float
            ) -> Room | None:
    """The room of ``kind`` at ``yaw`` from the draws ``d``, or None if it breaks a rule."""
    cam = max(d["camera"], MARGIN * plane_offset_for_depth(rig, (0.0, 1.0, 0.0), near))
    ceiling = max(d["height"] - cam, MARGIN * plane_offset_for_depth(rig, (0.0, -1.0, 0.0),
                                                                     near), 0.3)
    rot = room_to_camera(yaw, cam)[:3, :3]
    left = max(d["width"] / 2 + d["offset"],
               MARGIN * plane_offset_for_depth(rig, rot @ [-1.0, 0.0, 0.0], near))
    right = max(d["width"] / 2 - d["offset"],
                MARGIN * plane_offset_for_depth(rig, rot @ [1.0, 0.0, 0.0], near))
    s, c = np.sin(yaw), np.cos(yaw)
    target = near + d["depth"] * (far - near)  # camera-z depth of the back wall's centre
    back = min(target / c, (far - max(-left * s, right * s, 0.0)) / c)
    cells = [(-left, right, -REAR, back)]
    if kind == "l_shape":  # the back corner on one side cut off
        xn = -left + d["notch_x"] * (left + right)
        yn = d["notch_y"] * back
        keep = (-left, xn) if d["side"] > 0 else (xn, right)
        cells = [(-left, right, -REAR, yn), (*keep, yn, back)]
    elif kind == "corridor" and d["branch"]:  # a side branch at the end
        bw = d["branch_width"] * (left + right)
        x0, x1 = ((right, right + d["branch_length"]) if d["side"] > 0
                  else (-left - d["branch_length"], -left))
        cells.append((x0, x1, back - bw, back))
    room = Room(kind, tuple(tuple(float(v) for v in cell) for cell in cells), cam + ceiling,
                cam, yaw, boundary_walls(cells))
    return room if depth_rules_hold(room, rig, near, far) else None


def depth_rules_hold(room: Room, rig: RigSpec, near: float, far: float) -> bool:
    """Every plan corner at most ``far`` deep (bounding box included: floor and ceiling
    cover it); every wall either at least ``near`` deep at both ends, hidden from both
    cameras (they stand on its outer side), or seen no nearer than ``near``; the same
    for the floor and ceiling planes."""
    x0, x1, y0, y1 = room.bounds()
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    if room.depth(corners).max() > far * (1 + 1e-9):
        return False
    right_cam = np.linalg.inv(room.to_camera) @ [rig.baseline, 0.0, 0.0, 1.0]
    for wall in room.walls:
        ends = room.depth(np.stack([wall.start, wall.end]))
        if ends.max() > far * (1 + 1e-9):
            return False
        if ends.min() >= near:
            continue
        offsets = [float(np.dot(wall.outward, wall.start - cam[:2]))
                   for cam in (np.zeros(2), right_cam)]
        if max(offsets) <= 0:
            continue  # both cameras outside its plane: they never see its room side
        normal = room.wall_normal_in_camera(wall)
        if min(offsets) <= 0 or nearest_seen_depth(rig, normal, offsets[0]) < near * (1 - 1e-9):
            return False
    h = room.camera_height
    return (nearest_seen_depth(rig, (0.0, 1.0, 0.0), h) >= near * (1 - 1e-9)
            and nearest_seen_depth(rig, (0.0, -1.0, 0.0), room.height - h) >= near * (1 - 1e-9))


def wall_strips(length: float, height: float, openings) -> list[tuple[float, float, float,
                                                                       float]]:
    """Rectangles (u0, u1, z0, z1) covering a ``length`` x ``height`` wall except its
    ``openings`` (u0, u1, z0, z1): one per vertical run of solid grid cells."""
    o = np.asarray(openings, np.float64).reshape(-1, 4)
    us = np.unique(np.concatenate([[0.0, length], o[:, 0], o[:, 1]]))
    zs = np.unique(np.concatenate([[0.0, height], o[:, 2], o[:, 3]]))
    mz = (zs[:-1] + zs[1:]) / 2
    out = []
    for a, b in pairwise(us):
        mu = (a + b) / 2
        hole = ((o[:, 0] < mu) & (mu < o[:, 1]))[:, None] & (o[:, 2:3] < mz) & (mz < o[:, 3:4])
        solid = np.concatenate([[False], ~hole.any(axis=0), [False]])
        starts = np.flatnonzero(solid[1:] & ~solid[:-1])
        ends = np.flatnonzero(~solid[1:] & solid[:-1])
        out += [(float(a), float(b), float(zs[i]), float(zs[j]))
                for i, j in zip(starts, ends, strict=True)]
    return out


def wall_pieces(room: Room, wall: Wall, openings, role: str) -> list[Piece]:
    """Rectangles of ``wall`` around its ``openings`` (wall-frame u, z), room frame."""
    frame = wall.frame()
    return [Piece("rectangle", frame @ scaled(np.eye(3), ((b - a) / 2, (d - c) / 2, 1.0),
                                              ((a + b) / 2, (c + d) / 2, 0.0)), role)
            for a, b, c, d in wall_strips(wall.length, room.height, openings)]


def floor_and_ceiling(room: Room) -> list[Piece]:
    """Floor (role ``floor``) and ceiling (role ``ceiling``) over the plan's bounding box."""
    x0, x1, y0, y1 = room.bounds()
    half = ((x1 - x0) / 2, (y1 - y0) / 2, 1.0)
    return [Piece("rectangle", scaled(np.eye(3), half, ((x0 + x1) / 2, (y0 + y1) / 2, z)), role)
            for z, role in ((0.0, "floor"), (room.height, "ceiling"))]


@dataclass(frozen=True)
class Window:
    """A window opening: its rectangle on the wall (u0, u1, z0, z1, metres), the reveal
    depth ``reveal`` (m), and the exterior plane's distance beyond it (m; None: sky)."""

    wall: Wall
    rect: tuple[float, float, float, float]
    reveal: float
    backdrop: float | None


def window_pieces(room: Room, rig: RigSpec, window: Window, glazed: bool) -> list[Piece]:
    """The reveal (four rectangles through the wall, role ``wall``), a glass pane in its
    middle when ``glazed`` (role ``glass``) and the exterior plane (role ``backdrop``)."""
    u0, u1, z0, z1 = window.rect
    t = window.reveal
    frame = window.wall.frame()
    side = upright_frame()
    pieces = [Piece("rectangle", frame @ m, "wall") for m in (
        scaled(side, (t / 2, (z1 - z0) / 2, 1.0), (u0, (z0 + z1) / 2, t / 2)),
        scaled(side, (t / 2, (z1 - z0) / 2, 1.0), (u1, (z0 + z1) / 2, t / 2)),
        scaled(_flat(), ((u1 - u0) / 2, t / 2, 1.0), ((u0 + u1) / 2, z0, t / 2)),
        scaled(_flat(), ((u1 - u0) / 2, t / 2, 1.0), ((u0 + u1) / 2, z1, t / 2)))]
    if glazed:
        pieces.append(Piece("rectangle", frame @ scaled(
            np.eye(3), ((u1 - u0) / 2, (z1 - z0) / 2, 1.0), ((u0 + u1) / 2, (z0 + z1) / 2,
                                                             t / 2)), "glass"))
    if window.backdrop is not None:
        a, b, c, d = backdrop_rect(room, rig, window)
        pieces.append(Piece("rectangle", frame @ scaled(
            np.eye(3), ((b - a) / 2, (d - c) / 2, 1.0), ((a + b) / 2, (c + d) / 2,
                                                         t + window.backdrop)), "backdrop"))
    return pieces


def upright_frame() -> np.ndarray:
    """(3, 3) rotation putting a rectangle in the wall frame's (w, z) plane."""
    return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]).T


def _flat() -> np.ndarray:
    """(3, 3) rotation putting a rectangle in the wall frame's (u, w) plane."""
    return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def backdrop_rect(room: Room, rig: RigSpec, window: Window) -> tuple[float, float, float,
                                                                     float]:
    """(u0, u1, z0, z1) of the exterior plane ``window.backdrop`` metres beyond the
    reveal: what either camera sees through the opening, with a 10 % (>= 0.1 m) margin."""
    u0, u1, z0, z1 = window.rect
    frame = window.wall.frame()
    to_wall = np.linalg.inv(frame)
    cams = [to_wall @ np.linalg.inv(room.to_camera) @ [x, 0.0, 0.0, 1.0]
            for x in (0.0, rig.baseline)]
    w = window.reveal + window.backdrop
    hits = []
    for cam in cams:
        for u in (u0, u1):
            for z in (z0, z1):
                ray = np.array([u, z, 0.0]) - cam[:3]  # cam[2] < 0: inside the room
                hits.append(cam[:3] + ray * (w - cam[2]) / ray[2])
    hits = np.asarray(hits)
    lo, hi = hits[:, :2].min(axis=0), hits[:, :2].max(axis=0)
    pad = np.maximum(0.1 * (hi - lo), 0.1)
    return float(lo[0] - pad[0]), float(hi[0] + pad[0]), float(lo[1] - pad[1]), float(
        hi[1] + pad[1])


def window_depths(room: Room, rig: RigSpec, window: Window) -> np.ndarray:
    """Camera-z depths (m) of the corners of the reveal and of the exterior plane."""
    u0, u1 = window.rect[:2]
    frame = window.wall.frame()
    pts = [(u, 0.0, w) for u in (u0, u1) for w in (0.0, window.reveal)]
    if window.backdrop is not None:
        a, b, _, _ = backdrop_rect(room, rig, window)
        pts += [(u, 0.0, window.reveal + window.backdrop) for u in (a, b)]
    room_pts = np.asarray([frame @ [*p, 1.0] for p in pts])[:, :3]
    return room.depth(room_pts)
