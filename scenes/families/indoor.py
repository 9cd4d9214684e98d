"""``indoor``: rooms of varied size and shape (boxes, L-shapes, corridors, open plans
with partitions) with furniture, windows onto the sky or a lit exterior, mirrors and
glass in many poses, boxes and balls, and (often) textureless walls.

Disparity targeting (scenes/families/rooms.py): the back wall stands at a drawn
fraction of the span up to the far depth; walls, floor and ceiling are pushed out until
the cameras never see them nearer than the near depth, and no plan corner lies beyond
the far depth; everything placed inside (furniture, partitions, mirrors, panes, boxes)
keeps every corner of its footprint between the two depths, and what is seen through a
window (reveal, exterior plane) lies no deeper than the far depth.
"""

from __future__ import annotations

from collections import Counter
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, Field, model_validator

from scenes import material_library as lib
from scenes.families.common import (
    apply_weather,
    choose,
    environment_light,
    family_scene,
    integer,
    material,
    sample_rig,
    target_depths,
    uniform,
)
from scenes.families.config import (
    FAR_FRACTION,
    MAX_EXTENT,
    Count,
    Family,
    FamilyConfigBase,
    Prob,
    Range,
    default_range,
    inside,
    positive,
    weights_model,
)
from scenes.families.furniture import KINDS, Furniture
from scenes.families.pieces import Piece, block, panel, placed, scaled, upright
from scenes.families.roles import role_material
from scenes.families.rooms import (
    Room,
    Wall,
    Window,
    floor_and_ceiling,
    sample_room,
    wall_pieces,
    window_depths,
    window_pieces,
)
from scenes.spec import MaterialSpec, ObjectSpec, RigSpec, SceneSpec, ShapeSpec
from scenes.strict import Strict

RoomLayouts = weights_model(
    "RoomLayouts", __name__, "Room shapes: a rectangular ``box``, an ``l_shape`` (one back corner "
    "cut off), a ``corridor`` (narrow and deep, sometimes branching at its end), an "
    "``open_plan`` (wide, with partition walls).", box=0.35, l_shape=0.2, corridor=0.2,
    open_plan=0.25)
FurnitureKinds = weights_model("FurnitureKinds", __name__,
                               "Furniture kinds (scenes/families/furniture.py).",
                               table=1.0, chair=0.6, shelf=1.0, cabinet=1.0, sofa=0.7, lamp=0.5)


#: A room length (m): > 0 and at most :data:`MAX_EXTENT`.
RoomLength = Annotated[Range, AfterValidator(positive), AfterValidator(inside(0.0, MAX_EXTENT))]


class IndoorParams(Strict):
    """``indoor`` draws (docs/scenes.md, Indoor); lengths in metres, angles in radians.

    Room: ``layout`` kind; ``width`` (``open_width`` for open plans, ``corridor_width``
    for corridors), ``height`` and the ``camera_height`` above the floor, each widened
    or raised where the near depth needs; the back wall at ``depth`` (a fraction of the
    span from the near to the far depth); the room turned by ``yaw`` about the vertical
    (``|yaw| <= 0.6``). Open plans get ``partitions``. ``windows``: openings in the walls
    showing the sky or (``window_backdrop``) a lit, textured exterior plane, glazed with
    probability ``window_glass``. ``furniture`` pieces drawn from ``furniture_kinds``,
    sized by ``furniture_scale``; ``objects``: boxes and balls on the floor and on
    furniture; ``mirrors`` and ``glass`` panes in random poses (on walls, free-standing);
    ``textureless_walls``: share of rooms with untextured walls.
    """

    layout: RoomLayouts = Field(default_factory=RoomLayouts)
    width: RoomLength = default_range(3.0, 7.0)
    open_width: RoomLength = default_range(6.0, 12.0)
    corridor_width: RoomLength = default_range(1.2, 2.2)
    depth: Annotated[Range, AfterValidator(inside(0.05, 1.0))] = default_range(0.6, 1.0)
    height: RoomLength = default_range(2.4, 3.2)
    camera_height: RoomLength = default_range(1.0, 1.7)
    yaw: Annotated[Range, AfterValidator(inside(-0.6, 0.6))] = default_range(-0.35, 0.35)
    partitions: Count = default_range(1, 3)
    windows: Count = default_range(0, 2)
    window_backdrop: Prob = 0.5
    window_glass: Prob = 0.7
    furniture: Count = default_range(2, 6)
    furniture_kinds: FurnitureKinds = Field(default_factory=FurnitureKinds)
    furniture_scale: Annotated[Range, AfterValidator(inside(0.25, 4.0))] = default_range(0.85, 1.15)
    objects: Count = default_range(3, 8)
    mirrors: Count = default_range(0, 2)
    glass: Count = default_range(0, 2)
    textureless_walls: Prob = 0.5

    @model_validator(mode="after")
    def _ceiling_above_camera(self) -> IndoorParams:
        if self.height.low <= self.camera_height.high:
            raise ValueError(f"indoor.height low {self.height.low:g} must be above "
                             f"indoor.camera_height high {self.camera_height.high:g} (the "
                             f"ceiling above the camera)")
        return self


class IndoorConfig(FamilyConfigBase):
    """A ``family: indoor`` config: the common blocks and ``indoor``. Its depth interval
    must span :attr:`min_depth_span` 1 cm: its boxes are 10-35 % of the span, so they
    stay >= 1 mm (smaller scales are not invertible transforms for ``SceneSpec``)."""

    min_depth_span = 0.01

    family: Literal["indoor"]
    indoor: IndoorParams = Field(default_factory=IndoorParams)


#: Tries to place one item before it is left out.
TRIES = 12
#: World size (m) of one copy of a textured rectangle's texture (walls, floor, ceiling).
TILE_M = 2.0


class _Scene:
    """What one sample accumulates: objects (camera frame), footprints on the plan (room
    frame AABBs x0, x1, y0, y1) and used rectangles per wall (u0, u1, z0, z1)."""

    def __init__(self, room: Room, rig: RigSpec, near: float, far: float):
        self.room, self.rig, self.near, self.far = room, rig, near, far
        self.objects: list[ObjectSpec] = []
        self.footprints: list[np.ndarray] = []
        self.used: dict[int, list[tuple[float, float, float, float]]] = {
            i: [] for i in range(len(room.walls))}
        self.lamps: list[np.ndarray] = []
        self.outdoor: list[dict] = []
        self.tops: list[tuple[tuple[float, float, float, float, float], np.ndarray]] = []

    def fits(self, xy: np.ndarray) -> bool:
        """All room-frame points between the near and far depths."""
        d = self.room.depth(np.atleast_2d(xy))
        return bool(d.min() >= self.near and d.max() <= self.far)

    def free(self, corners: np.ndarray) -> bool:
        """The AABB of ``corners`` (N, 2) overlaps no footprint."""
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        return not any(np.all(lo < f[1]) and np.all(f[0] < hi) for f in self.footprints)

    def add(self, name: str, piece: Piece, placement: np.ndarray, mat: MaterialSpec) -> None:
        """Append ``piece`` as an object; a textured rectangle (wall, floor, ceiling,
        partition) repeats its texture once per :data:`TILE_M` metres along each side, so
        it is neither stretched nor coarser on a long wall than on a short one."""
        to_world = self.room.to_camera @ placement @ piece.matrix
        if piece.shape == "rectangle" and mat.texture is not None:
            sides = 2.0 * np.linalg.norm(to_world[:3, :2], axis=0)  # UV [0, 1] spans [-1, 1]
            mat = mat.updated(texture_repeat=[float(x) for x in sides / TILE_M])
        self.objects.append(ObjectSpec(name=name, shape=ShapeSpec(type=piece.shape),
                                       to_world=to_world.tolist(), material=mat,
                                       tags=list(piece.tags)))

    def camera_point(self, p: np.ndarray) -> np.ndarray:
        return (self.room.to_camera @ [*p, 1.0])[:3]

    def seen_walls(self, length: float) -> list[int]:
        """Indices of walls at least ``length`` long that face the left camera and reach
        beyond the near depth."""
        out = []
        for i, w in enumerate(self.room.walls):
            ends = self.room.depth(np.stack([w.start, w.end]))
            if w.length >= length and np.dot(w.outward, w.start) > 0 and ends.max() > self.near:
                out.append(i)
        return out

    def in_view(self, xy: np.ndarray) -> bool:
        """Whether the room-frame plan point ``xy`` at camera height is in front of the
        left camera and inside its image's columns."""
        x, _, z = self.camera_point(np.array([*xy, self.room.camera_height]))
        return bool(z > 0 and 0 <= self.rig.fx * x / z + self.rig.cx <= self.rig.width)

    def wall_slot(self, rng: np.random.Generator, width: float, height: float,
                  bottom: tuple[float, float]) -> tuple[int, tuple] | None:
        """A free ``width`` x ``height`` rectangle on a seen wall, both ends between the
        near and far depths and its centre in view, its bottom drawn from ``bottom`` (m
        above the floor)."""
        walls = self.seen_walls(width + 0.4)
        for _ in range(TRIES if walls else 0):
            i = walls[int(rng.integers(len(walls)))]
            w = self.room.walls[i]
            u0 = float(rng.uniform(0.2, w.length - width - 0.2))
            z0 = float(rng.uniform(*bottom))
            rect = (u0, u0 + width, z0, z0 + height)
            ends = w.start + np.outer([u0, u0 + width], (w.end - w.start) / w.length)
            clear = all(rect[1] + 0.15 < r[0] or r[1] + 0.15 < rect[0] or rect[3] < r[2]
                        or r[3] < rect[2] for r in self.used[i])
            if (clear and self.fits(ends) and self.in_view(ends.mean(axis=0))
                    and z0 + height < self.room.height - 0.1):
                return i, rect
        return None

    def claim(self, corners: np.ndarray, top: float, margin: float = 0.005) -> bool:
        """Take the footprint with plan ``corners`` (N, 2) for an item ``top`` metres tall
        if it lies inside the plan (``margin`` m in), between the depths, clear of other
        footprints, and does not hide most of the view (over 60 % of the image width
        while reaching above the camera)."""
        if not (self.room.inside(corners, margin) and self.fits(corners)
                and self.free(corners)):
            return False
        if top > self.room.camera_height - 0.2:
            pts = np.c_[corners, np.full(len(corners), self.room.camera_height),
                        np.ones(len(corners))] @ self.room.to_camera.T
            u = np.clip(self.rig.fx * pts[:, 0] / pts[:, 2] + self.rig.cx, 0, self.rig.width)
            if u.max() - u.min() > 0.6 * self.rig.width:
                return False
        self.footprints.append(np.stack([corners.min(axis=0), corners.max(axis=0)]))
        return True

    def spot(self, rng: np.random.Generator, half: tuple[float, float], top: float,
             against_wall: bool, visible: bool = False) -> np.ndarray | None:
        """A placement (4x4) for a footprint of ``half`` extents and ``top`` height: its
        back against a seen wall facing into the room, or anywhere at any heading
        (:meth:`claim` decides; ``visible``: its centre in view)."""
        hx, hy = half
        walls = self.seen_walls(2 * hx + 0.1)
        x0, x1, y0, y1 = self.room.bounds()
        for _ in range(TRIES):
            if against_wall and walls:
                w = self.room.walls[walls[int(rng.integers(len(walls)))]]
                u = float(rng.uniform(hx + 0.05, w.length - hx - 0.05))
                inward = -w.outward
                xy = w.start + (w.end - w.start) / w.length * u + inward * (hy + 0.01)
                heading = float(np.arctan2(inward[0], -inward[1]))
            else:
                xy = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
                heading = float(rng.uniform(-np.pi, np.pi))
            m = placed(xy[0], xy[1], heading)
            if (not visible or self.in_view(xy)) and self.claim(_footprint(m, hx, hy), top):
                return m
        return None


def _footprint(m: np.ndarray, hx: float, hy: float) -> np.ndarray:
    """(4, 2) plan corners of the rectangle ``[-hx, hx] x [-hy, hy]`` placed by ``m``."""
    local = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    return (local @ m.T)[:, :2]


def _wall_frame(wall: Wall, rect: tuple, inset: float) -> np.ndarray:
    """4x4 placement of an item centred on ``rect`` of ``wall``, ``inset`` m inside."""
    u0, u1, z0, z1 = rect
    return wall.frame() @ placed((u0 + u1) / 2, (z0 + z1) / 2, 0.0, -inset)


def _materials(pieces: list[Piece], rng: np.random.Generator) -> list[MaterialSpec]:
    """One material per role for a piece of furniture (a fresh one per book)."""
    cache: dict[str, MaterialSpec] = {}
    out = []
    for p in pieces:
        if p.role == "book":
            out.append(lib.matte_plastic(rng, textured=bool(rng.random() < 0.15)))
            continue
        if p.role not in cache:
            cache[p.role] = role_material(p.role, rng)
        out.append(cache[p.role])
    return out


def _windows(s: _Scene, cfg: IndoorConfig, rng: np.random.Generator,
             wall_mats: list[MaterialSpec]) -> list[str]:
    p, room = cfg.indoor, s.room
    views = []
    for k in range(integer(p.windows, rng)):
        width = float(rng.uniform(0.6, 2.2))
        height = float(rng.uniform(0.8, 1.8))
        slot = s.wall_slot(rng, width, height, (0.4, max(0.45, room.height - height - 0.3)))
        reveal = float(rng.uniform(0.1, 0.3))
        distance = float(rng.uniform(0.5, 4.0)) if rng.random() < p.window_backdrop else None
        glazed = rng.random() < p.window_glass
        if slot is None:
            continue
        i, rect = slot
        window = Window(room.walls[i], rect, reveal, distance)
        if distance is not None and window_depths(room, s.rig, window).max() > s.far:
            window = Window(room.walls[i], rect, reveal, None)  # the sky instead
        if window_depths(room, s.rig, window).max() > s.far:
            continue
        s.used[i].append(rect)
        outdoor = lib.matte_plastic(rng, True)
        for j, piece in enumerate(window_pieces(room, s.rig, window, glazed)):
            mat = {"wall": wall_mats[i], "glass": lib.glass_pane(), "backdrop": outdoor}[piece.role]
            s.add(f"window{k}_{j}", piece, np.eye(4), mat)
        if window.backdrop is not None:  # daylight on the exterior plane
            half = window.backdrop / 2
            light = window.wall.frame() @ [(rect[0] + rect[1]) / 2, (rect[2] + rect[3]) / 2,
                                           window.reveal + half, 1.0]
            s.outdoor.append({"type": "point", "position": s.camera_point(light[:3]).tolist(),
                              "intensity": float(rng.uniform(1.0, 4.0)) * (half + 0.3) ** 2})
        views.append("sky" if window.backdrop is None else "backdrop")
    return views


def _partitions(s: _Scene, cfg: IndoorConfig, rng: np.random.Generator, wall_mat) -> int:
    room = s.room
    x0, x1, y0, y1 = room.bounds()
    count = 0
    for k in range(integer(cfg.indoor.partitions, rng) if room.kind == "open_plan" else 0):
        along_x = rng.random() < 0.5
        length = float(rng.uniform(1.0, 3.0))
        t = float(rng.uniform(0.08, 0.15)) / 2
        top = room.height + 0.01 if rng.random() < 0.6 else float(
            rng.uniform(1.0, max(1.0, room.height - 0.3)))
        glass = rng.random() < 0.25
        half = (length / 2, t) if along_x else (t, length / 2)
        for _ in range(TRIES):
            c = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if s.claim(_footprint(placed(c[0], c[1], 0.0), *half), top, margin=0.0):
                piece = block([*(c - half), -0.01], [*(c + half), top], "wall")
                s.add(f"partition{k}", piece, np.eye(4), lib.glass_pane() if glass else wall_mat)
                count += 1
                break
    return count


def _furniture(s: _Scene, cfg: IndoorConfig, rng: np.random.Generator) -> Counter:
    p = cfg.indoor
    placed_kinds: Counter = Counter()
    for k in range(integer(p.furniture, rng)):
        kind = choose(p.furniture_kinds, rng)
        item: Furniture = KINDS[kind](rng, uniform(p.furniture_scale, rng))
        wall_share = {"table": 0.3, "chair": 0.2, "lamp": 0.5}.get(kind, 0.85)
        m = s.spot(rng, item.half_size, item.height, bool(rng.random() < wall_share),
                   visible=bool(rng.random() < 0.75))  # most pieces in view
        if m is None:
            continue
        for j, (piece, mat) in enumerate(zip(item.pieces, _materials(item.pieces, rng),
                                             strict=True)):
            s.add(f"{kind}{k}_{j}", piece, m, mat)
        s.tops += [(top, m) for top in item.supports]
        s.lamps += [s.camera_point((m @ [*b, 1.0])[:3]) for b in item.bulbs]
        placed_kinds[kind] += 1
    return placed_kinds


def _mirrors_and_glass(s: _Scene, cfg: IndoorConfig, rng: np.random.Generator) -> tuple[int, int]:
    """Wall mirrors and standing mirrors; glazed pictures and free-standing glass screens,
    each turned any way about the vertical and leaning."""
    room = s.room
    counts = []
    for what, n in (("mirror", integer(cfg.indoor.mirrors, rng)),
                    ("glass", integer(cfg.indoor.glass, rng))):
        done = 0
        for k in range(n):
            width, height = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.5, 1.5))
            on_wall = rng.random() < 0.5
            tilt = float(rng.uniform(0.0, 0.25) if what == "mirror" else rng.uniform(-0.2, 0.2))
            name = f"{what}{k}"
            front = lib.mirror() if what == "mirror" else lib.glass_pane()
            if on_wall:
                slot = s.wall_slot(rng, width, height, (0.3, max(0.35, room.height - height
                                                                 - 0.2)))
                if slot is None:
                    continue
                i, rect = slot
                s.used[i].append(rect)
                wall = room.walls[i]
                rect_piece = panel([0.0, 0.0, 0.0], width, height, "mirror", np.eye(4))
                if what == "glass":  # a picture behind the glass
                    s.add(f"{name}_picture", rect_piece, _wall_frame(wall, rect, 0.005),
                          lib.matte_plastic(rng, True))
                s.add(name, rect_piece, _wall_frame(wall, rect, 0.015), front)
                done += 1
                continue
            lean = np.sin(abs(tilt)) * height
            m = s.spot(rng, (width / 2 + 0.03, 0.15 + lean), height, against_wall=False,
                       visible=True)
            if m is None:
                continue
            rot = upright(0.0, tilt)
            centre = rot[:3, :3] @ [0.0, height / 2, 0.0] + [0.0, 0.0, 0.06]
            s.add(name, Piece("rectangle", scaled(rot, (width / 2, height / 2, 1.0), centre),
                              "mirror"), m, front)
            back = rot[:3, :3] @ [0.0, 0.0, -0.012]  # behind the mirror's face
            if what == "mirror":
                s.add(f"{name}_back", Piece("cube", scaled(rot, (width / 2 + 0.03,
                                                                 height / 2 + 0.03, 0.01),
                                                           centre + back), "wood"), m,
                      role_material("wood", rng))
            for j, x in enumerate((-width / 3, width / 3)):
                s.add(f"{name}_foot{j}", block([x - 0.03, -0.12, 0.0], [x + 0.03, 0.12, 0.06],
                                               "metal"), m, role_material("metal", rng))
            done += 1
        counts.append(done)
    return counts[0], counts[1]


def _things(s: _Scene, cfg: IndoorConfig, rng: np.random.Generator) -> int:
    """Boxes and balls on the floor and on furniture tops (sizes as a share of the span
    so that they fit any depth interval)."""
    span = min(1.0, s.far - s.near)
    x0, x1, y0, y1 = s.room.bounds()
    count = 0
    for k in range(integer(cfg.indoor.objects, rng)):
        mat = material(cfg.materials, rng)
        kind = "sphere" if rng.random() < 0.4 else "cube"
        heading = float(rng.uniform(-np.pi, np.pi))
        for _ in range(TRIES):
            if s.tops and rng.random() < 0.5:
                (cx, cy, hx, hy, z), m = s.tops[int(rng.integers(len(s.tops)))]
                size = min(float(rng.uniform(0.05, 0.2)) * span, 0.9 * min(hx, hy))
                local = [cx + rng.uniform(-1, 1) * (hx - size),
                         cy + rng.uniform(-1, 1) * (hy - size)]
                centre = (m @ [*local, z + size, 1.0])[:3]
                on_floor = False
            else:
                size = float(rng.uniform(0.1, 0.35)) * span
                centre = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), size])
                on_floor = True
            corners = _footprint(placed(centre[0], centre[1], 0.0), 1.5 * size, 1.5 * size)
            if not (s.claim(corners, 2 * size) if on_floor else s.fits(corners)):
                continue
            piece = Piece(kind, scaled(placed(0, 0, heading)[:3, :3], (size,) * 3, centre),
                          "plastic")
            s.add(f"thing{k}", piece, np.eye(4), mat)
            count += 1
            break
    return count


def sample(cfg: IndoorConfig, rng: np.random.Generator) -> tuple[SceneSpec, dict]:
    """One scene and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    p = cfg.indoor
    near, far = depths.near, depths.far * FAR_FRACTION  # far - near >= 0.01 (validation)
    room = sample_room(p, rig, near, far, rng)
    s = _Scene(room, rig, near, far)
    plain = rng.random() < p.textureless_walls

    def wall_mat() -> MaterialSpec:
        return lib.textureless(rng) if plain else lib.matte_plastic(rng, True)

    wall_mats = [wall_mat() for _ in room.walls]
    views = _windows(s, cfg, rng, wall_mats)
    for i, wall in enumerate(room.walls):
        for j, piece in enumerate(wall_pieces(room, wall, s.used[i], "wall")):
            s.add(f"wall{i}_{j}", piece, np.eye(4), wall_mats[i])
    floor, ceiling = floor_and_ceiling(room)
    s.add("floor", floor, np.eye(4), lib.matte_plastic(rng, True))
    s.add("ceiling", ceiling, np.eye(4), wall_mat())
    partitions = _partitions(s, cfg, rng, wall_mat())
    kinds = _furniture(s, cfg, rng)
    mirrors, panes = _mirrors_and_glass(s, cfg, rng)
    things = _things(s, cfg, rng)

    ceiling_lamps = []
    for _ in range(2):  # inside a random cell of the plan, under the ceiling (in front of
        # the camera where the cell reaches there; a cell wholly behind it: at its far end)
        cx0, cx1, cy0, cy1 = room.cells[int(rng.integers(len(room.cells)))]
        ceiling_lamps.append(s.camera_point(np.array([
            rng.uniform(cx0, cx1), rng.uniform(min(max(cy0, 0.0), cy1), cy1),
            room.height - 0.1])))
    # the world outside: an HDR map (``environments``: through the windows, in mirrors)
    # or a constant ambient
    lights = [environment_light(cfg, rng)
              or {"type": "constant", "radiance": float(rng.uniform(0.2, 0.5))}]
    lights += [{"type": "point", "position": lamp.tolist(),
                "intensity": float(rng.uniform(0.1, 0.3)) * far**2} for lamp in ceiling_lamps]
    lights += [{"type": "point", "position": lamp.tolist(),
                "intensity": float(rng.uniform(0.3, 2.0))} for lamp in s.lamps] + s.outdoor
    extra, params = apply_weather(cfg, rig, rng, depths, s.objects, lights,
                                  ceiling_lamps + s.lamps, [])
    scene = family_scene(cfg, rig, s.objects, lights, extra)
    x0, x1, _, y1 = room.bounds()
    return scene, {"layout": room.kind, "room_width_m": x1 - x0, "room_depth_m": y1,
                   "room_height_m": room.height, "camera_height_m": room.camera_height,
                   "yaw": room.yaw, "walls": len(room.walls), "partitions": partitions,
                   "windows": views, "furniture": dict(sorted(kinds.items())),
                   "mirrors": mirrors, "glass": panes, "objects": things,
                   "textureless_walls": plain, **params}


#: The indoor family's registration (scenes/families/__init__.py).
FAMILY = Family(IndoorConfig, sample)
