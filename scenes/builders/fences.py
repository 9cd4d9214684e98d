"""Fences: chain-link fence, railing and perforated panel.

All three stand in the x-z plane of the local frame (the camera looks along +y at them),
start at x = 0 and stand on the ground (z = 0). Units: metres.
"""

from __future__ import annotations

import numpy as np

from scenes.builders.parts import MeshPart
from scenes.builders.primitives import box, grid_slab, merge, tube
from scenes.tags import THIN


def _posts_x(length: float, post_spacing: float) -> np.ndarray:
    """x positions (m) of evenly spaced posts from 0 to ``length``, at most ``post_spacing``
    apart."""
    return np.linspace(0.0, length, int(np.ceil(length / post_spacing)) + 1)


def _diagonal_wires(length: float, bottom: float, top: float, mesh_size: float, slope: float,
                    y: float, radius: float, sides: int) -> list:
    """Straight tubes along z = slope * x + c (slope +-1) clipped to the fence rectangle."""
    wires = []
    for ci in np.arange(bottom - length, top + length, mesh_size):
        xa, xb = sorted(((bottom - ci) / slope, (top - ci) / slope))
        x0, x1 = max(0.0, xa), min(length, xb)
        if x1 - x0 > 2.0 * radius:
            ends = np.array([[x0, y, slope * x0 + ci], [x1, y, slope * x1 + ci]])
            wires.append(tube(ends, radius, sides))
    return wires


def chain_link_fence(*, length: float, height: float, mesh_size: float = 0.06,
                     wire_radius: float = 0.0015, post_spacing: float = 3.0,
                     post_radius: float = 0.03, clearance: float = 0.05, sides: int = 6,
                     name: str = "fence") -> list[MeshPart]:
    """Chain-link fence: a diamond lattice of thin wires on round posts with a top rail.

    Args:
        length: fence length along x, metres.
        height: post and top-rail height, metres.
        mesh_size: diamond width (horizontal diagonal), metres; the wires run at +-45 deg.
        wire_radius: lattice wire radius, metres. The two wire directions lie at
            y = -wire_radius and y = +wire_radius, touching where they cross.
        post_spacing: largest distance between posts, metres.
        post_radius: radius of posts and top rail, metres; they stand behind the lattice.
        clearance: gap between the ground and the lattice, metres.
        sides: vertices per lattice-wire ring.

    Returns:
        ``<name>_wires`` (role wire, tagged thin), ``<name>_posts`` and ``<name>_rail``
        (role metal).
    """
    top = height - post_radius
    if not (length > 0 and 0 <= clearance < top and mesh_size > 4 * wire_radius > 0):
        raise ValueError("chain_link_fence: needs length > 0, 0 <= clearance < height - "
                         "post_radius and mesh_size > 4 * wire_radius > 0")
    wires = [w for slope, y in ((1.0, -wire_radius), (-1.0, wire_radius))
             for w in _diagonal_wires(length, clearance, top, mesh_size, slope, y,
                                      wire_radius, sides)]
    y_post = wire_radius * 2 + post_radius
    posts = [tube(np.array([[x, y_post, 0.0], [x, y_post, height]]), post_radius, 16)
             for x in _posts_x(length, post_spacing)]
    rail = tube(np.array([[0.0, y_post, top], [length, y_post, top]]), post_radius, 16)
    return [MeshPart(f"{name}_wires", merge(wires), "wire", (THIN,)),
            MeshPart(f"{name}_posts", merge(posts), "metal"),
            MeshPart(f"{name}_rail", rail, "metal")]


def railing(*, length: float, height: float = 1.0, baluster_spacing: float = 0.12,
            baluster_radius: float = 0.008, rail_radius: float = 0.025,
            bottom_rail_height: float = 0.1, post_spacing: float = 2.0, post_width: float = 0.05,
            sides: int = 8, name: str = "railing") -> list[MeshPart]:
    """Railing: square posts, round top and bottom rails and thin round balusters.

    Args:
        length: along x, metres. height: top-rail centre height, metres.
        baluster_spacing: centre distance between balusters, metres.
        baluster_radius, rail_radius: tube radii, metres.
        bottom_rail_height: bottom-rail centre height, metres.
        post_spacing: largest distance between posts, metres; post_width: square post side.
        sides: vertices per baluster ring.

    Returns:
        ``<name>_rails`` and ``<name>_posts`` (role metal), ``<name>_balusters`` (role
        metal, tagged thin).
    """
    if not (length > 0 and rail_radius < bottom_rail_height < height - 2 * rail_radius
            and baluster_spacing > 2 * baluster_radius > 0):
        raise ValueError("railing: needs length > 0, rail_radius < bottom_rail_height < "
                         "height - 2 * rail_radius and baluster_spacing > 2 * baluster_radius")
    rails = [tube(np.array([[0.0, 0.0, z], [length, 0.0, z]]), rail_radius, 16)
             for z in (bottom_rail_height, height)]
    n = int(np.floor(length / baluster_spacing))
    xs = (np.arange(n) + 0.5) * baluster_spacing + (length - n * baluster_spacing) / 2
    balusters = [tube(np.array([[x, 0.0, bottom_rail_height], [x, 0.0, height]]),
                      baluster_radius, sides) for x in xs]
    h = post_width / 2
    posts = [box([x - h, -h, 0.0], [x + h, h, height + rail_radius])
             for x in _posts_x(length, post_spacing)]
    parts = [MeshPart(f"{name}_rails", merge(rails), "metal"),
             MeshPart(f"{name}_posts", merge(posts), "metal")]
    if balusters:
        parts.append(MeshPart(f"{name}_balusters", merge(balusters), "metal", (THIN,)))
    return parts


def _hole_centres_1d(extent: float, hole_size: float, pitch: float, margin: float
                     ) -> np.ndarray:
    n = int(np.floor((extent - 2 * margin - hole_size) / pitch)) + 1
    if n < 1:
        raise ValueError("perforated_panel: no hole fits between the margins")
    return extent / 2 + (np.arange(n) - (n - 1) / 2) * pitch


def perforation_centres(*, width: float, height: float, hole_size: float, pitch: float,
                        margin: float, bottom: float = 0.0) -> np.ndarray:
    """(H, 2) hole centres (x, z), metres, of :func:`perforated_panel` with these arguments."""
    cx = _hole_centres_1d(width, hole_size, pitch, margin)
    cz = bottom + _hole_centres_1d(height, hole_size, pitch, margin)
    return np.stack(np.meshgrid(cx, cz, indexing="ij"), -1).reshape(-1, 2)


def perforated_panel(*, width: float, height: float, thickness: float = 0.003,
                     hole_size: float = 0.02, pitch: float = 0.04, margin: float = 0.03,
                     bottom: float = 0.0, role: str = "metal", name: str = "panel"
                     ) -> list[MeshPart]:
    """Flat plate with a square grid of square through holes (real holes in the mesh).

    Args:
        width: along x (from 0), metres. height: along z (from ``bottom``), metres.
        thickness: along y (from -thickness / 2 to +thickness / 2), metres.
        hole_size: side of each square hole, metres; pitch: centre distance (> hole_size).
        margin: smallest solid border between the plate edge and a hole, metres.
        bottom: height of the plate's lower edge, metres.

    Returns:
        one closed part ``<name>`` (genus = number of holes); hole centres are given by
        :func:`perforation_centres`.
    """
    if not (pitch > hole_size > 0 and thickness > 0 and margin > 0):
        raise ValueError("perforated_panel: needs pitch > hole_size > 0, thickness > 0 and "
                         "margin > 0")
    h = hole_size / 2
    cx = _hole_centres_1d(width, hole_size, pitch, margin)
    cz = _hole_centres_1d(height, hole_size, pitch, margin)
    xs = np.concatenate([[0.0, width], cx - h, cx + h])
    zs = np.concatenate([[0.0, height], cz - h, cz + h])
    xs, zs = np.unique(xs), np.unique(zs)
    in_hole_x = np.isin(np.arange(len(xs) - 1), np.searchsorted(xs, cx - h))
    in_hole_z = np.isin(np.arange(len(zs) - 1), np.searchsorted(zs, cz - h))
    solid = ~(in_hole_x[:, None] & in_hole_z[None, :])
    plate = grid_slab(xs, zs + bottom, solid, -thickness / 2, thickness / 2)
    return [MeshPart(name, plate, role)]
