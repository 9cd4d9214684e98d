"""Scenes built to break an adaptive EDGE test (issue 24): geometry that pixel-centre
rays do not see, or see without a disparity jump, while sub-pixel rays do.

Each builder returns a scene dict for a 160 x 120 rig (f = 100 px, baseline 0.1 m, so
disparity = 10 / Z px) looking along +z (OpenCV axes: x right, y down). Distances in
pixels are placed relative to pixel centres (u + 0.5, v + 0.5), so that the features
fall *between* centres. Used by tests/test_edge_cases.py and bench/edge_masks.py.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

W, H, F, BASELINE = 160, 120, 100.0, 0.1


def _affine(scale=(1.0, 1.0, 1.0), translate=(0.0, 0.0, 0.0), rotation=None) -> list:
    m = np.eye(4)
    m[:3, :3] = (np.eye(3) if rotation is None else np.asarray(rotation)) @ np.diag(scale)
    m[:3, 3] = translate
    return m.tolist()


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _world(u: float, v: float, z: float) -> tuple[float, float, float]:
    """The point at depth ``z`` seen through the continuous image point (u, v)."""
    return ((u - W / 2) * z / F, (v - H / 2) * z / F, z)


def _scene(objects: list[dict], lights: list[dict] | None = None) -> dict:
    rig = {"width": W, "height": H, "fx": F, "fy": F, "cx": W / 2, "cy": H / 2,
           "baseline": BASELINE}
    return {"rig": rig, "objects": objects,
            "lights": [{"type": "constant", "radiance": 1.0}] + (lights or []),
            "render": {"spp": 1}}


def _wall(z: float = 8.0, rotation=None) -> dict:
    return {"name": "wall", "shape": {"type": "rectangle"},
            "to_world": _affine((8.0, 8.0, 1.0), (0, 0, z), rotation)}


def _mesh(mesh: trimesh.Trimesh) -> dict:
    return {"type": "mesh", "vertices": mesh.vertices.tolist(), "faces": mesh.faces.tolist()}


def gap_boards() -> dict:
    """Two boards at the same depth (2 m) with a 0.4 px gap between them, turned 10 deg
    in the image, in front of a wall: the gap shows the wall to sub-rays only."""
    z, px = 2.0, 2.0 / F
    rot = _rot("z", 10.0)
    left = rot @ np.array([-0.6 - 0.2 * px, 0, 0]) + [0.5 * px, 0.5 * px, z]
    right = rot @ np.array([0.6 + 0.2 * px, 0, 0]) + [0.5 * px, 0.5 * px, z]
    return _scene([_wall(), *({"name": n, "shape": {"type": "rectangle"},
                               "to_world": _affine((0.6, 0.5, 1.0), c.tolist(), rot)}
                              for n, c in (("board_a", left), ("board_b", right)))])


def folded_step() -> dict:
    """One mesh folded into a ledge: a floor 1 m below the camera ends at depth 3.87 m,
    a steep ramp down and away drops 1.1 px of disparity within 0.7 px of image height
    (centred on a row of pixel centres, so inside its sub-rays' 0.75 px), a lower floor
    goes on. Continuous and seen throughout, one instance, the centre differences each
    about half the drop."""
    z0 = F / (25.5 + 0.35)  # the floor's far edge at v - cy = 25.85
    d1 = 10.0 / z0 - 1.1
    z1 = 10.0 / d1
    y1 = (25.5 - 0.35) * z1 / F  # the lower floor's near edge at v - cy = 25.15
    v = np.array([[-3, 1, 1.5], [3, 1, 1.5], [3, 1, z0], [-3, 1, z0],
                  [3, y1, z1], [-3, y1, z1], [3, y1, 40.0], [-3, y1, 40.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [3, 2, 4], [3, 4, 5], [5, 4, 6], [5, 6, 7]])
    return _scene([{"name": "ledge", "shape": {"type": "mesh", "vertices": v.tolist(),
                                              "faces": faces.tolist()},
                    "to_world": _affine()}])


def thin_area_light() -> dict:
    """An area light 0.5 px wide and 2 m long, 3 m in front of the camera, before a wall
    at 8 m, turned 8 deg from the vertical (its projected bounds 10 px wide), centred
    between two columns of centres: most of it lies between them."""
    z = 3.0
    c = _world(81.0, 60.0, z)
    return _scene([_wall()], [{"type": "area", "radiance": 2.0, "to_world": _affine(
        (0.25 * z / F, 1.0, 1.0), c, _rot("z", 8.0) @ _rot("y", 180.0))}])


def _wire(name: str, centre, radius_px: float, z: float, rotation) -> dict:
    """A cylinder (local axis z, length 8 m, centred on ``centre``) ``radius_px`` px thick."""
    r = radius_px * z / F
    axis = np.asarray(rotation) @ [0, 0, 1.0]
    start = np.asarray(centre) - 4.0 * axis
    return {"name": name, "shape": {"type": "cylinder"},
            "to_world": _affine((r, r, 8.0), start.tolist(), rotation)}


def sky_wire() -> dict:
    """An untagged straight wire 0.4 px thick across the sky at 4 m, 3 deg from the
    horizontal (it passes most pixel centres by)."""
    rot = _rot("z", 3.0) @ _rot("y", 90.0)
    return _scene([_wire("wire", _world(80.0, 60.0, 4.0), 0.2, 4.0, rot)])


def wire_before_oblique_wall() -> dict:
    """An untagged wire 0.5 px thick at 3 m, slightly diagonal, in front of a wall
    turned 60 deg (its disparity steep in u)."""
    rot = _rot("z", 8.0) @ _rot("y", 90.0)
    return _scene([_wall(6.0, _rot("y", 60.0)),
                   _wire("wire", _world(80.0, 60.0, 3.0), 0.25, 3.0, rot)])


def fence() -> dict:
    """A fence of 10 bars 0.4 px wide, 3.3 px apart, as one untagged mesh at 2.5 m,
    before a wall (no centre ray hits a bar)."""
    z = 2.5
    px = z / F
    bars = [trimesh.creation.box(extents=(0.4 * px, 1.6, 0.05), transform=trimesh.transformations
                                 .translation_matrix(_world(60.75 + 0.05 + 3.3 * k, 60.0, z)))
            for k in range(10)]
    return _scene([_wall(), {"name": "fence", "shape": _mesh(trimesh.util.concatenate(bars)),
                             "to_world": _affine()}])


def slit_sheet() -> dict:
    """One open mesh sheet at 2 m with a slot 0.4 px wide through it (two quads of one
    mesh that share no edge), before a wall: the same instance on both sides."""
    z = 2.0
    a, b = _world(80.55, 0, z)[0], _world(80.95, 0, z)[0]
    v = [[-1.5, -1, z], [a, -1, z], [a, 1, z], [-1.5, 1, z],
         [b, -1, z], [1.5, -1, z], [1.5, 1, z], [b, 1, z]]
    faces = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    return _scene([_wall(), {"name": "sheet", "shape": {"type": "mesh", "vertices": v,
                                                       "faces": faces},
                             "to_world": _affine(rotation=_rot("z", 4.0))}])


def ridge() -> dict:
    """A wedge (triangular prism, closed mesh) whose edge points at the camera, faces
    at 80 deg to the view: the disparity peaks on the ridge line between centres."""
    z = 3.0
    half = np.tan(np.radians(10.0)) * 1.0
    profile = np.array([[0, 0, 0], [-half, 0, 1.0], [half, 0, 1.0]])
    prism = trimesh.creation.extrude_triangulation(profile[:, [0, 2]], [[0, 1, 2]], 1.2)
    m = np.eye(4)
    m[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]])  # extrusion (z) -> image v
    m[:3, 3] = [_world(80.3, 0, z)[0], -0.6, z]
    prism.apply_transform(m)
    return _scene([_wall(), {"name": "wedge", "shape": _mesh(prism), "to_world": _affine()}])


def specks() -> dict:
    """Objects smaller than a pixel between centres: a sphere 0.6 px across, a disk seen
    edge-on, a cube 0.5 px wide; and a closed sphere mesh larger than a pixel."""
    z = 2.0
    px = z / F
    ball = trimesh.creation.icosphere(subdivisions=3, radius=6 * px)
    ball.apply_translation(_world(40.0, 40.0, z))
    return _scene([
        _wall(),
        {"name": "speck", "shape": {"type": "sphere"},
         "to_world": _affine((0.3 * px,) * 3, _world(101.0, 31.0, z))},
        {"name": "coin", "shape": {"type": "disk"},
         "to_world": _affine((3 * px,) * 3, _world(120.0, 80.0, z), _rot("y", 90.0))},
        {"name": "grain", "shape": {"type": "cube"},
         "to_world": _affine((0.25 * px, 2 * px, 0.25 * px), _world(60.0, 90.0, z),
                             _rot("z", 30.0))},
        {"name": "ball", "shape": _mesh(ball), "to_world": _affine()}])


EDGE_CASES: dict[str, Callable[[], dict]] = {
    "gap_boards": gap_boards, "folded_step": folded_step, "thin_area_light": thin_area_light,
    "sky_wire": sky_wire, "wire_before_oblique_wall": wire_before_oblique_wall,
    "fence": fence, "slit_sheet": slit_sheet, "ridge": ridge, "specks": specks,
}
