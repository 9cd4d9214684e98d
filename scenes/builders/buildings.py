"""Buildings: box blocks with recessed, framed windows on chosen facades, ground-floor
shop windows and balconies with solid, glass or railing parapets.

A building stands on z = 0 centred on the z axis; its ``front`` facade faces -y, then
``right`` (+x), ``back`` (+y) and ``left`` (-x). Units: metres.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenes.builders.fences import railing
from scenes.builders.parts import MeshPart
from scenes.builders.primitives import box, grid_slab, merge, rotation_z, transformed, translation
from scenes.tags import THIN

FACADES = ("front", "right", "back", "left")
#: Balcony parapet styles: a wall, a glass pane or a railing with thin balusters.
PARAPETS = ("solid", "glass", "railing")
_PARAPET_HEIGHT = 1.0


def storeys(height: float, floor_height: float) -> int:
    """Whole storeys of ``floor_height`` in ``height`` (a height of n storeys gives n)."""
    return int(np.floor(height / floor_height + 1e-9))


def window_rects(length: float, height: float, floor_height: float, bay_width: float,
                 window_width: float, window_height: float, sill_height: float,
                 ground: tuple[float, float, float] | None = None) -> np.ndarray:
    """(W, 4) window rectangles (u0, u1, z0, z1) on a facade ``length`` x ``height``,
    bay-major (window ``bay * floors + floor``): one per bay and floor; ``ground``
    (width, height, sill) sizes the ground floor's windows instead (shop windows)."""
    bays, floors = int(length // bay_width), storeys(height, floor_height)
    u = length / 2 + (np.arange(bays) - (bays - 1) / 2) * bay_width
    z = np.arange(floors) * floor_height
    uu, zz = (g.ravel() for g in np.meshgrid(u, z, indexing="ij"))
    ww = np.full(uu.shape, window_width)
    hh = np.full(uu.shape, window_height)
    ss = np.full(uu.shape, sill_height)
    if ground is not None:
        first = zz == 0
        ww[first], hh[first], ss[first] = ground
    return np.stack([uu - ww / 2, uu + ww / 2, zz + ss, zz + ss + hh], 1)


def _lines(rects: np.ndarray, inset: float, length: float, height: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """Grid lines through the rectangles' edges and their edges moved ``inset`` inwards."""
    xs = [0.0, length, *rects[:, 0], *rects[:, 1], *(rects[:, 0] + inset),
          *(rects[:, 1] - inset)]
    zs = [0.0, height, *rects[:, 2], *rects[:, 3], *(rects[:, 2] + inset),
          *(rects[:, 3] - inset)]
    return np.unique(xs), np.unique(zs)


def _inside(rects: np.ndarray, xs: np.ndarray, zs: np.ndarray, inset: float) -> np.ndarray:
    """(nx, nz): grid cells inside some rectangle shrunk by ``inset``."""
    cu = ((xs[:-1] + xs[1:]) / 2)[None, :, None]
    cz = ((zs[:-1] + zs[1:]) / 2)[None, None, :]
    r = rects[:, :, None, None]
    return ((r[:, 0] + inset < cu) & (cu < r[:, 1] - inset) & (r[:, 2] + inset < cz)
            & (cz < r[:, 3] - inset)).any(axis=0)


def facade(length: float, height: float, rects: np.ndarray, recess: float, frame: float,
           pane: float) -> tuple:
    """Wall slab with window openings, and one mesh each for all window frames and all
    panes of the facade (None without windows).

    Facade frame: u along x in [0, length], outside face at y = 0 looking -y, wall from
    y = 0 to y = recess, openings backed by the building core at y = recess; frames sit
    at the back half of the openings, panes in the middle of the frames.
    """
    xs = np.unique(np.concatenate([[0.0, length], rects[:, 0], rects[:, 1]]))
    zs = np.unique(np.concatenate([[0.0, height], rects[:, 2], rects[:, 3]]))
    wall = grid_slab(xs, zs, ~_inside(rects, xs, zs, 0.0), 0.0, recess)
    if not len(rects):
        return wall, None, None
    xs, zs = _lines(rects, frame, length, height)
    opening, glass = _inside(rects, xs, zs, 0.0), _inside(rects, xs, zs, frame)
    depth = recess / 2
    frames = grid_slab(xs, zs, opening & ~glass, recess - depth, recess)
    y_mid = recess - depth / 2
    panes = grid_slab(xs, zs, glass, y_mid - pane / 2, y_mid + pane / 2)
    return wall, frames, panes


def _balcony(rect: np.ndarray, floor_z: float, depth: float, style: str, span: float
             ) -> tuple[list, list, list[MeshPart]]:
    """Slab and parapet of one balcony under window ``rect`` in a facade frame (outward
    -y): (slab meshes, solid or glass parapet meshes, railing parts)."""
    u0, u1 = rect[0] - span, rect[1] + span
    slab = box([u0, -depth, floor_z - 0.15], [u1, 0.0, floor_z])
    top = floor_z + _PARAPET_HEIGHT
    if style == "railing":
        rails = railing(length=u1 - u0, height=_PARAPET_HEIGHT - 0.03, baluster_spacing=0.15,
                        baluster_radius=0.01, rail_radius=0.02, bottom_rail_height=0.08,
                        post_spacing=u1 - u0, sides=4)
        place = translation([u0, -depth + 0.03, floor_z])
        return [slab], [], [MeshPart(p.name, transformed(p.mesh, place), p.role, p.tags)
                            for p in rails]
    t = 0.04 if style == "solid" else 0.012
    walls = [box([u0, -depth, floor_z], [u1, -depth + t, top]),
             box([u0, -depth + t, floor_z], [u0 + t, 0.0, top]),
             box([u1 - t, -depth + t, floor_z], [u1, 0.0, top])]
    return [slab], walls, []


def building(*, width: float, depth: float, height: float, floor_height: float = 3.0,
             bay_width: float = 2.5, window_width: float = 1.2, window_height: float = 1.4,
             sill_height: float = 0.9, recess: float = 0.2, frame_width: float = 0.06,
             pane_thickness: float = 0.01, wall_role: str = "brick", frame_role: str = "frame",
             facades: Sequence[str] = FACADES, shopfront: tuple[float, float, float] | None = None,
             balconies: Sequence[tuple[int, int]] = (), balcony_depth: float = 1.0,
             parapet: str = "solid", name: str = "building") -> list[MeshPart]:
    """Box building with recessed, framed windows on the ``facades`` named (others plain).

    Footprint ``width`` (x) by ``depth`` (y), centred on the origin, ``height`` (z) metres
    tall. Each floor (``floor_height``) of a windowed facade has one window per
    ``bay_width`` metres, ``window_width`` x ``window_height`` with its bottom
    ``sill_height`` above the floor; ``shopfront`` (width, height, sill) sizes the ground
    floor's windows instead. Openings are ``recess`` metres deep; at their back sits a
    frame (``frame_width`` wide, recess / 2 deep, ``frame_role``) holding a pane
    (``pane_thickness``) in its middle. ``balconies``: (bay, floor >= 1) windows of the
    front facade (it must be windowed) with a balcony slab ``balcony_depth`` deep under
    them and a ``parapet`` (one of :data:`PARAPETS`) one metre high.

    Returns:
        ``<name>_walls`` (``wall_role``) and, when any window fits, ``<name>_frames``
        (``frame_role``) and ``<name>_glass`` (glass); with balconies
        ``<name>_balconies`` (``wall_role``) and ``<name>_parapets`` (``wall_role``, or
        glass) or the railing's ``<name>_railing_rails`` / ``_posts`` (metal) and
        ``_balusters`` (metal, thin).
    """
    ground = shopfront or (window_width, window_height, sill_height)
    if not (max(sill_height + window_height, ground[2] + ground[1]) < floor_height
            and max(window_width, ground[0]) < bay_width
            and 2 * frame_width < min(window_width, window_height, ground[0], ground[1])
            and 0 < pane_thickness < recess / 2 and 2 * recess < min(width, depth)):
        raise ValueError("building: windows must fit their bay and floor, frames their "
                         "windows, panes the recess, and the recess the footprint")
    if not set(facades) <= set(FACADES) or parapet not in PARAPETS:
        raise ValueError(f"building: facades must be among {FACADES} and parapet one of "
                         f"{PARAPETS}")
    if balconies and ("front" not in facades or min(f for _, f in balconies) < 1):
        raise ValueError("building: balconies need a windowed front facade and floor >= 1")
    core = box([-width / 2 + recess, -depth / 2 + recess, 0.0],
               [width / 2 - recess, depth / 2 - recess, height])
    walls, frames, panes, slabs, parapets, rails = [core], [], [], [], [], []
    # (facade length, distance of its outer face from the centre, heading of its normal)
    sides = dict(zip(FACADES, ((width, depth / 2, 0.0), (depth - 2 * recess, width / 2,
                                                          np.pi / 2),
                               (width, depth / 2, np.pi), (depth - 2 * recess, width / 2,
                                                           -np.pi / 2)), strict=True))
    for label, (length, half, angle) in sides.items():
        rects = (window_rects(length, height, floor_height, bay_width, window_width,
                              window_height, sill_height, shopfront) if label in facades
                 else np.zeros((0, 4)))
        wall, f, p = facade(length, height, rects, recess, frame_width, pane_thickness)
        place = rotation_z(angle) @ translation([-length / 2, -half, 0.0])
        walls.append(transformed(wall, place))
        if f is not None:
            frames.append(transformed(f, place))
            panes.append(transformed(p, place))
        if label != "front":
            continue
        floors = storeys(height, floor_height)
        for bay, floor in balconies:
            s, w, r = _balcony(rects[bay * floors + floor], floor * floor_height, balcony_depth,
                               parapet, max(0.0, min(0.3, (bay_width - window_width) / 2 - 0.05)))
            slabs += [transformed(m, place) for m in s]
            parapets += [transformed(m, place) for m in w]
            rails += [MeshPart(p.name, transformed(p.mesh, place), p.role, p.tags) for p in r]
    parts = [MeshPart(f"{name}_walls", merge(walls), wall_role)]
    if panes:
        parts += [MeshPart(f"{name}_frames", merge(frames), frame_role),
                  MeshPart(f"{name}_glass", merge(panes), "glass")]
    if slabs:
        parts.append(MeshPart(f"{name}_balconies", merge(slabs), wall_role))
    if parapets:
        parts.append(MeshPart(f"{name}_parapets", merge(parapets),
                              "glass" if parapet == "glass" else wall_role))
    for role_tags in sorted({(p.role, p.tags) for p in rails}):
        same = [p.mesh for p in rails if (p.role, p.tags) == role_tags]
        label = "balusters" if THIN in role_tags[1] else "rails"
        parts.append(MeshPart(f"{name}_railing_{label}", merge(same), role_tags[0],
                              role_tags[1]))
    return parts
