"""Placing things for a rig: depth ranges from disparity targets, frustum sampling, poses.

Families build scenes in the left camera frame (rig ``to_world`` = identity), so world
coordinates are OpenCV camera coordinates: x right, y down, z forward, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.spec import RigSpec
from scenes.vectors import cross


@dataclass(frozen=True)
class DepthRange:
    """Camera-z interval [near, far] in metres whose disparities are [d_max, d_min]."""

    near: float
    far: float


def depth_range(rig: RigSpec, d_min: float, d_max: float) -> DepthRange:
    """Depths whose disparity d = fx * B / Z - doffs lies in [d_min, d_max] (d_min > -doffs)."""
    fb = rig.fx * rig.baseline
    far = fb / (d_min + rig.doffs) if d_min + rig.doffs > 0 else np.inf
    return DepthRange(near=fb / (d_max + rig.doffs), far=far)


def frustum_point(rig: RigSpec, z: float, rng: np.random.Generator, margin: float = 0.0
                  ) -> np.ndarray:
    """(3,) a uniformly random point at depth ``z`` whose projection lies inside the left
    image shrunk by ``margin`` (fraction of width/height on each side)."""
    u = rng.uniform(margin, 1 - margin) * rig.width
    v = rng.uniform(margin, 1 - margin) * rig.height
    return np.array([(u - rig.cx) / rig.fx * z, (v - rig.cy) / rig.fy * z, z])


def half_extent_at(rig: RigSpec, z: float) -> tuple[float, float, float, float]:
    """(x_left, x_right, y_top, y_bottom) of the left view's frustum at depth ``z``."""
    return (-rig.cx / rig.fx * z, (rig.width - rig.cx) / rig.fx * z,
            -rig.cy / rig.fy * z, (rig.height - rig.cy) / rig.fy * z)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """(3, 3) uniformly random rotation (QR of a Gaussian matrix, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def pose(rotation: np.ndarray | None = None, scale=(1.0, 1.0, 1.0), translate=(0.0, 0.0, 0.0)
         ) -> list[list[float]]:
    """4x4 row-major ``to_world`` = T @ R @ S as nested lists."""
    m = np.eye(4)
    m[:3, :3] = (np.eye(3) if rotation is None else rotation) @ np.diag(scale)
    m[:3, 3] = translate
    return m.tolist()


def facing_camera(normal_towards: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose third column (a rectangle's normal) is ``normal_towards``."""
    z = np.asarray(normal_towards, float)
    z = z / np.sqrt(z.dot(z))  # np.linalg.norm of a vector, without its overhead
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = cross(helper, z)
    x /= np.sqrt(x.dot(x))
    return np.stack([x, cross(z, x), z], axis=1)


def _corner_slopes(rig: RigSpec, normal: np.ndarray) -> list[tuple[float, float]]:
    """Per camera of the rig: (``normal . centre``, the largest ``normal . r`` over the four
    image-corner rays ``r = ((u - cx) / fx, (v - cy) / fy, 1)``), left camera first."""
    out = []
    for centre_x, cx in ((0.0, rig.cx), (rig.baseline, rig.cx + rig.doffs)):
        slope = max(normal[0] * (u - cx) / rig.fx + normal[1] * (v - rig.cy) / rig.fy
                    + normal[2] for u in (0.0, rig.width) for v in (0.0, rig.height))
        out.append((normal[0] * centre_x, slope))
    return out


def nearest_seen_depth(rig: RigSpec, normal, offset: float) -> float:
    """Least camera-z depth (m) at which either camera of ``rig`` sees the plane
    ``normal . X = offset`` (left camera frame; ``normal`` a unit vector pointing away from
    the left camera, ``offset`` its distance in metres).

    On a plane, 1 / z is linear in pixel coordinates, so the least depth is seen at an
    image corner; ``inf`` when no pixel of either camera sees the plane in front of it.
    """
    n = np.asarray(normal, np.float64)
    depth = np.inf
    for along, slope in _corner_slopes(rig, n):
        if slope > 0:
            depth = min(depth, max(offset - along, 0.0) / slope)
    return float(depth)


def plane_offset_for_depth(rig: RigSpec, normal, near: float) -> float:
    """Least ``offset`` (m) at which :func:`nearest_seen_depth` of the plane ``normal . X =
    offset`` is ``near`` or more (0 when the plane's direction is never seen)."""
    n = np.asarray(normal, np.float64)
    return float(max([0.0] + [near * slope + along
                              for along, slope in _corner_slopes(rig, n) if slope > 0]))
