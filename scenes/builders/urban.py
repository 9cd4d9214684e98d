"""Street furniture and the built environment: poles, roads and cars (buildings are in
scenes/builders/buildings.py).

Objects stand on the ground (z = 0) of the local frame, centred on the z axis unless
said otherwise. Units: metres and radians.
"""

from __future__ import annotations

import numpy as np

from scenes.builders.parts import MeshPart
from scenes.builders.primitives import (
    box,
    merge,
    rotation_z,
    superellipsoid,
    transformed,
    translation,
    tube,
)


def pole(*, height: float = 8.0, radius: float = 0.12, top_radius: float | None = None,
         kind: str = "utility", arm_length: float = 2.0, insulators: int = 3,
         heading: float = 0.0, name: str = "pole") -> list[MeshPart]:
    """Utility pole with a cross-arm and insulators, or street light with an arm and lamp.

    Args:
        height: pole height, metres. radius: base radius, metres; ``top_radius`` the top
            radius (default 0.7 * radius), linear taper.
        kind: ``"utility"`` (wooden, cross-arm at right angles to ``heading``, the line
            direction, with ``insulators`` >= 1 evenly spaced on top) or
            ``"street_light"`` (metal, horizontal arm of ``arm_length`` pointing at
            ``heading`` with a lamp head at its end).
        arm_length: cross-arm length (utility) or arm reach (street light), metres.
        heading: arm direction, radians counter-clockwise from +x about +z.

    Returns:
        utility: ``<name>_pole``, ``<name>_arm`` (role wood), ``<name>_insulators``
        (plastic). street_light: ``<name>_pole``, ``<name>_arm``, ``<name>_lamp`` (metal),
        ``<name>_lens`` (glass, facing down).
    """
    if kind not in ("utility", "street_light"):
        raise ValueError(f"pole: kind must be 'utility' or 'street_light', got {kind!r}")
    r_top = 0.7 * radius if top_radius is None else top_radius
    if not (height > 0 and radius > 0 and r_top > 0 and arm_length > 0 and insulators >= 1):
        raise ValueError("pole: height, radius, top_radius, arm_length must be > 0 and "
                         "insulators >= 1")
    shaft = tube(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, height]]), [radius, r_top], 24)
    turn = rotation_z(heading)
    if kind == "utility":
        t = 0.05  # half the square cross-arm section, metres
        z_arm = height - 0.3
        arm = box([-t, -arm_length / 2, z_arm - t], [t, arm_length / 2, z_arm + t])
        ys = np.linspace(-0.45, 0.45, insulators) * arm_length if insulators > 1 else [0.0]
        caps = [tube(np.array([[0.0, y, z_arm + t], [0.0, y, z_arm + t + 0.15]]), 0.04, 12)
                for y in ys]
        return [MeshPart(f"{name}_pole", shaft, "wood"),
                MeshPart(f"{name}_arm", transformed(arm, turn), "wood"),
                MeshPart(f"{name}_insulators", transformed(merge(caps), turn), "plastic")]
    z_arm = height - 0.1
    arm = tube(np.array([[0.0, 0.0, z_arm], [arm_length, 0.0, z_arm]]), 0.5 * r_top, 16)
    lamp = box([arm_length - 0.25, -0.15, z_arm - 0.12], [arm_length + 0.25, 0.15, z_arm + 0.05])
    lens = box([arm_length - 0.2, -0.12, z_arm - 0.14], [arm_length + 0.2, 0.12, z_arm - 0.12])
    return [MeshPart(f"{name}_pole", shaft, "metal"),
            MeshPart(f"{name}_arm", transformed(arm, turn), "metal"),
            MeshPart(f"{name}_lamp", transformed(lamp, turn), "metal"),
            MeshPart(f"{name}_lens", transformed(lens, turn), "glass")]


def road(*, length: float, road_width: float = 7.0, kerb_width: float = 0.15,
         kerb_height: float = 0.15, sidewalk_width: float = 2.5, thickness: float = 0.3,
         start: float = 0.0, name: str = "road") -> list[MeshPart]:
    """Straight road along +y with a kerb and a sidewalk on each side (flat slabs).

    The carriageway is centred on x = 0, ``road_width`` wide, its surface at z = 0, from
    y = ``start`` to ``start + length``. Kerbs (``kerb_width`` x ``kerb_height``) and
    sidewalks (``sidewalk_width``, surface at ``kerb_height``) follow on both sides. Every
    slab reaches ``thickness`` metres below z = 0.

    Returns:
        ``<name>_asphalt`` (asphalt), ``<name>_kerbs`` (kerb), ``<name>_sidewalks``
        (concrete).
    """
    if min(length, road_width, kerb_width, kerb_height, sidewalk_width, thickness) <= 0:
        raise ValueError("road: all sizes must be > 0")
    y0, y1, zb = start, start + length, -thickness
    x_kerb = road_width / 2 + kerb_width
    x_walk = x_kerb + sidewalk_width

    def strips(x_in: float, x_out: float) -> list:
        return [box([x_in, y0, zb], [x_out, y1, kerb_height]),
                box([-x_out, y0, zb], [-x_in, y1, kerb_height])]

    asphalt = box([-road_width / 2, y0, zb], [road_width / 2, y1, 0.0])
    return [MeshPart(f"{name}_asphalt", asphalt, "asphalt"),
            MeshPart(f"{name}_kerbs", merge(strips(road_width / 2, x_kerb)), "kerb"),
            MeshPart(f"{name}_sidewalks", merge(strips(x_kerb, x_walk)), "concrete")]


def car(*, length: float = 4.4, width: float = 1.8, height: float = 1.45,
        wheel_radius: float = 0.32, wheel_width: float = 0.22, clearance: float = 0.15,
        roundness: float = 4.0, body: float = 0.55, cabin_length: float = 0.6,
        cabin_shift: float = -0.05, subdivisions: int = 4, name: str = "car"
        ) -> list[MeshPart]:
    """Car-like glossy body: rounded lower body, glass cabin and four wheels.

    The car points along +y, centred on the z axis, wheels on the ground.

    Args:
        length (y), width (x), height (z): overall size, metres.
        wheel_radius, wheel_width: wheel cylinders (axis along x), metres.
        clearance: gap between the ground and the lower body, metres.
        roundness: superellipsoid exponent of body and cabin (2 = ellipsoid, larger =
            boxier); subdivisions: their icosphere level (20 * 4 ** level faces each).
        body: the lower body's share of the height above the clearance (the cabin has
            the rest); cabin_length: the cabin's share of the length; cabin_shift: the
            cabin's centre along +y as a share of the length (vans: long cabins near
            the front, saloons: shorter ones behind mid-length).

    Returns:
        ``<name>_body`` (paint), ``<name>_windows`` (glass cabin, its lower part inside the
        body), ``<name>_wheels`` (rubber).
    """
    body_h = body * (height - clearance)
    cabin_h = height - clearance - body_h
    if not (0 < clearance < wheel_radius < body_h and 2 * wheel_width < width
            and 4 * wheel_radius < length and 0 < body < 1
            and 0 < cabin_length and abs(cabin_shift) + cabin_length / 2 <= 0.5):
        raise ValueError("car: needs 0 < clearance < wheel_radius < lower-body height, "
                         "2 * wheel_width < width, 4 * wheel_radius < length, 0 < body < 1 "
                         "and the cabin inside the length")
    z_body = clearance + body_h / 2
    body = superellipsoid([width / 2, length / 2, body_h / 2], roundness, subdivisions)
    # cabin: its lower half hidden in the body
    cabin = superellipsoid([0.42 * width, cabin_length / 2 * length, cabin_h], roundness,
                           subdivisions)
    wheels = []
    for y in (-0.32 * length, 0.32 * length):
        for x in (-1.0, 1.0):
            x_out = x * (width / 2 - 0.02)
            x_in = x_out - x * wheel_width
            axle = np.array([[min(x_in, x_out), y, wheel_radius],
                             [max(x_in, x_out), y, wheel_radius]])
            wheels.append(tube(axle, wheel_radius, 32))
    return [MeshPart(f"{name}_body", transformed(body, translation([0, 0, z_body])), "paint"),
            MeshPart(f"{name}_windows", transformed(
                cabin, translation([0, cabin_shift * length, clearance + body_h])), "glass"),
            MeshPart(f"{name}_wheels", merge(wheels), "rubber")]
