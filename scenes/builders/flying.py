"""FlyingThings3D-style random shapes: warped primitives, superquadrics, deformed blobs,
extruded and lathed random splines, boolean-cut primitives, thin shells and perforated
plates.

Shapes are centred near the origin, about ``size`` metres across, and closed
(watertight, outward wound). Thin shells and perforated plates carry the ``"thin"`` tag.
The randomness comes only from the ``rng`` argument; placement and orientation are the
caller's.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.interpolate import CubicSpline

from scenes.builders.fences import perforated_panel
from scenes.builders.parts import MeshPart
from scenes.builders.primitives import superellipsoid, unit_icosphere
from scenes.tags import THIN

PRIMITIVES = ("box", "sphere", "cylinder", "torus")
#: Kinds whose walls are a few percent of ``size`` thick: tagged ``"thin"``.
THIN_KINDS = ("shell", "perforated")
KINDS = (*PRIMITIVES, "extrusion", "superquadric", "blob", "spline_extrusion", "lathe", "cut",
         *THIN_KINDS)
_MAX_SUBDIVISIONS = 4
#: Subdivision stops before a mesh would exceed this many faces (scene size, validation).
_MAX_FACES = 4096


def smooth_warp(vertices: np.ndarray, *, rng: np.random.Generator, wavelength: float,
                strain: float, waves: int = 4) -> np.ndarray:
    """Vertices moved by a smooth random displacement field ``g`` (sum of sine waves).

    ``g(p) = sum_k A d_k sin(w_k . p + phi_k)`` with random unit ``d_k``, random
    directions of ``w_k`` (``|w_k| = 2 pi / wavelength``) and ``A`` chosen so that
    ``|Dg| <= strain < 1``: the map ``p + g(p)`` is then injective and orientation
    preserving, so a closed mesh fine against ``wavelength`` stays closed, free of
    self-intersections and outward wound.

    Args:
        vertices: (V, 3) metres. wavelength: metres, > 0. strain: in [0, 1).
    Returns:
        (V, 3) float64 metres.
    """
    if not (0.0 <= strain < 1.0 and wavelength > 0 and waves >= 1):
        raise ValueError("smooth_warp: needs 0 <= strain < 1, wavelength > 0, waves >= 1")
    v = np.asarray(vertices, np.float64)
    dirs = rng.normal(size=(2, waves, 3))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    omega = dirs[0] * (2.0 * np.pi / wavelength)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=waves)
    amplitude = strain * wavelength / (2.0 * np.pi * waves)
    return v + amplitude * np.sin(v @ omega.T + phase) @ dirs[1]


def _subdivided(mesh: trimesh.Trimesh, max_edge: float) -> trimesh.Trimesh:
    """``mesh`` split uniformly (each triangle into 4) until edges are <= ``max_edge``, at
    most :data:`_MAX_SUBDIVISIONS` times and to at most :data:`_MAX_FACES` faces."""
    for _ in range(_MAX_SUBDIVISIONS):
        if mesh.edges_unique_length.max() <= max_edge or 4 * len(mesh.faces) > _MAX_FACES:
            break
        mesh = mesh.subdivide()
    return mesh


def _primitive(kind: str, rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """Unwarped primitive with random proportions, at most ``size`` metres across."""
    half = size / 2.0
    if kind == "box":
        return trimesh.creation.box(extents=size * rng.uniform(0.4, 1.0, size=3))
    if kind == "sphere":
        return superellipsoid(half * rng.uniform(0.6, 1.0, size=3), 2.0, 3)
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=half * rng.uniform(0.3, 1.0),
                                         height=size * rng.uniform(0.4, 1.0), sections=32)
    minor = half * rng.uniform(0.15, 0.35)
    return trimesh.creation.torus(half - minor, minor, major_sections=32, minor_sections=16)


def _fan_extrusion(angles: np.ndarray, radii: np.ndarray, depth: float) -> trimesh.Trimesh:
    """Polygon star-shaped about the origin (corners at increasing ``angles``, gaps < pi),
    fan-triangulated from its centre and extruded along z, centred on z = 0."""
    outline = np.stack([np.cos(angles), np.sin(angles)], 1) * radii[:, None]
    vertices = np.concatenate([[[0.0, 0.0]], outline])
    n = len(angles)
    i = np.arange(1, n + 1)
    faces = np.stack([np.zeros(n, int), i, i % n + 1], 1)
    mesh = trimesh.creation.extrude_triangulation(vertices, faces, depth)
    mesh.apply_translation([0.0, 0.0, -depth / 2.0])
    return mesh


def _star_extrusion(rng: np.random.Generator, size: float, corners: tuple[int, int]
                    ) -> trimesh.Trimesh:
    """Random star-shaped polygon extruded along z."""
    n = int(rng.integers(corners[0], corners[1] + 1))
    # angle gaps stay below pi, so the polygon is star-shaped about the origin
    angles = 2.0 * np.pi * (np.arange(n) + rng.uniform(-0.35, 0.35, size=n)) / n
    radii = size / 2.0 * rng.uniform(0.35, 1.0, size=n)
    return _fan_extrusion(angles, radii, size * rng.uniform(0.15, 0.8))


def _radial_field(directions: np.ndarray, rng: np.random.Generator, waves: int,
                  frequency: float, amplitude: float) -> np.ndarray:
    """``exp(sum_k a_k sin(f_k d_k . n + phi_k))`` over unit ``directions`` (N, D): a
    smooth positive low-frequency field (random unit ``d_k``, ``f_k`` up to ``frequency``)."""
    d = rng.normal(size=(waves, directions.shape[1]))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    f = rng.uniform(0.5, 1.0, waves) * frequency
    a = rng.normal(0.0, amplitude, waves) / np.sqrt(waves)
    phase = rng.uniform(0.0, 2.0 * np.pi, waves)
    return np.exp(np.sin(directions @ (d * f[:, None]).T + phase) @ a)


def _spline_extrusion(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """A smooth random closed curve ``r(theta)`` (positive, so star-shaped) extruded."""
    angles = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], 1)
    radii = _radial_field(ring, rng, 5, 4.0, 0.6)
    return _fan_extrusion(angles, size / 2.0 * radii / radii.max(), size * rng.uniform(0.1, 0.7))


def _blob(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """An icosphere whose radius follows a smooth positive field over the directions
    (star-shaped, so closed and free of self-intersections), on random semi-axes."""
    vertices, faces = unit_icosphere(3)
    n = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    r = _radial_field(n, rng, 6, 3.0, 0.7)
    v = n * (r / r.max())[:, None] * (size / 2.0 * rng.uniform(0.5, 1.0, 3))
    return trimesh.Trimesh(v, faces, process=False)


def _lathe(profile: np.ndarray, poles: tuple[float, float], sections: int = 32
           ) -> trimesh.Trimesh:
    """Closed surface of revolution about z: rings at the ``profile`` points (M, 2) of
    (radius > 0, z), closed by fans to the axis points ``(0, 0, poles[0])`` before the
    first ring and ``(0, 0, poles[1])`` after the last; wound outward."""
    m = len(profile)
    t = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    rings = np.stack([profile[:, None, 0] * np.cos(t), profile[:, None, 0] * np.sin(t),
                      np.repeat(profile[:, 1:2], sections, 1)], -1).reshape(-1, 3)
    vertices = np.concatenate([[[0.0, 0.0, poles[0]]], rings, [[0.0, 0.0, poles[1]]]])
    j, j1 = np.arange(sections), (np.arange(sections) + 1) % sections
    top = len(vertices) - 1
    faces = [np.stack([np.zeros(sections, int), 1 + j1, 1 + j], 1)]
    for i in range(m - 1):
        a, b = 1 + i * sections + j, 1 + i * sections + j1
        c, d = b + sections, a + sections
        faces += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    last = 1 + (m - 1) * sections
    faces.append(np.stack([np.full(sections, top), last + j, last + j1], 1))
    mesh = trimesh.Trimesh(vertices, np.concatenate(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _random_lathe(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """A vase-like solid: a cubic spline through 4-7 random radii, revolved about z."""
    knots = int(rng.integers(4, 8))
    height = size * rng.uniform(0.5, 1.0)
    z = np.linspace(-height / 2.0, height / 2.0, 24)
    spline = CubicSpline(np.linspace(z[0], z[-1], knots),
                         size / 2.0 * rng.uniform(0.2, 1.0, knots))
    radii = np.clip(spline(z), 0.06 * size, size / 2.0)
    return _lathe(np.stack([radii, z], 1), (z[0], z[-1]))


def _shell(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """A thin bowl or cup: a spherical cap of opening ``phi_max`` and wall 1.5-4 % of
    ``size`` revolved about z (outer surface, rim, inner surface), squashed along z."""
    outer = size / 2.0
    wall = size * rng.uniform(0.015, 0.04)
    phi = np.linspace(0.05, rng.uniform(0.45, 0.8) * np.pi, 16)
    aspect = rng.uniform(0.5, 1.4)
    out = np.stack([outer * np.sin(phi), -outer * np.cos(phi) * aspect], 1)
    inn = np.stack([(outer - wall) * np.sin(phi), -(outer - wall) * np.cos(phi) * aspect], 1)
    mesh = _lathe(np.concatenate([out, inn[::-1]]), (-outer * aspect, -(outer - wall) * aspect))
    mesh.apply_translation([0.0, 0.0, outer * aspect / 2.0])
    return mesh


def _perforated(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """A plate 1-3 % of ``size`` thick with a grid of square through holes, centred."""
    width, height = size * rng.uniform(0.6, 1.0), size * rng.uniform(0.4, 1.0)
    pitch = size * rng.uniform(0.1, 0.2)
    plate = perforated_panel(width=width, height=height,
                             thickness=size * rng.uniform(0.01, 0.03),
                             hole_size=pitch * rng.uniform(0.35, 0.7), pitch=pitch,
                             margin=pitch * 0.4)[0].mesh
    plate.apply_translation([-width / 2.0, 0.0, -height / 2.0])
    return plate


def _cut(rng: np.random.Generator, size: float) -> trimesh.Trimesh:
    """A box, cylinder or superquadric minus a sphere or a through cylinder (manifold3d
    booleans); the uncut primitive when the result would not be a closed solid."""
    base = _primitive(str(rng.choice(["box", "cylinder"])), rng, size)
    extent = float(base.extents.min())
    if rng.random() < 0.5:
        cutter = trimesh.creation.icosphere(3, radius=extent * rng.uniform(0.3, 0.6))
        cutter.apply_translation(rng.uniform(-0.5, 0.5, 3) * base.extents)
    else:
        cutter = trimesh.creation.cylinder(radius=extent * rng.uniform(0.15, 0.35),
                                           height=2.0 * size, sections=32)
        cutter.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    try:
        out = trimesh.boolean.difference([base, cutter], engine="manifold")
    except (ImportError, ValueError):  # pragma: no cover - manifold3d missing
        return base
    ok = (out.is_watertight and out.volume > 0.3 * base.volume
          and out.area_faces.min() > 1e-12 * size**2 and out.body_count == 1)
    return out if ok else base


def flying_shape(*, rng: np.random.Generator, kind: str | None = None, size: float = 1.0,
                 strain: float = 0.5, corners: tuple[int, int] = (5, 12),
                 role: str = "plastic", name: str = "shape") -> list[MeshPart]:
    """One random FlyingThings-style shape, warped (all kinds but ``perforated``).

    Args:
        rng: the only source of randomness.
        kind: one of :data:`KINDS`; random when None. ``box``, ``sphere``, ``cylinder``,
            ``torus``: primitives of random proportions; ``extrusion``: a star polygon
            extruded; ``superquadric``: superellipsoid, exponent 2.5-8; ``blob``: an
            icosphere with low-frequency radial noise; ``spline_extrusion``: a smooth
            random closed curve extruded; ``lathe``: a random spline profile revolved;
            ``cut``: a box or cylinder minus a sphere or a through cylinder (manifold3d);
            ``shell`` (thin): a bowl or cup with a 1.5-4 % wall; ``perforated`` (thin): a
            1-3 % plate with square through holes.
        size: largest extent before warping, metres.
        strain: warp strength in [0, 1) (see :func:`smooth_warp`); the warp wavelength is
            0.5..1.5 x ``size``; the mesh is first split towards edges <= wavelength / 8
            (at most 4 uniform subdivisions).
        corners: inclusive (min, max) polygon corners of an extrusion (>= 3).
        role: material role of the part.

    Returns:
        one closed part ``<name>``, tagged ``"thin"`` for :data:`THIN_KINDS`.
    """
    kind = KINDS[int(rng.integers(len(KINDS)))] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"flying_shape: kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if size <= 0 or not 3 <= corners[0] <= corners[1]:
        raise ValueError("flying_shape: needs size > 0 and 3 <= corners[0] <= corners[1]")
    if kind == "extrusion":
        base = _star_extrusion(rng, size, corners)
    elif kind == "superquadric":
        base = superellipsoid(size / 2.0 * rng.uniform(0.4, 1.0, size=3),
                              float(rng.uniform(2.5, 8.0)), 3)
    elif kind in _BUILDERS:
        base = _BUILDERS[kind](rng, size)
    else:
        base = _primitive(kind, rng, size)
    tags = (THIN,) if kind in THIN_KINDS else ()
    if kind == "perforated":  # flat; subdividing its long slab faces would be costly
        mesh = trimesh.Trimesh(base.vertices, np.asarray(base.faces, np.int64), process=False)
        return [MeshPart(name, mesh, role, tags)]
    wavelength = size * rng.uniform(0.5, 1.5)
    mesh = _subdivided(base, wavelength / 8.0)
    warped = smooth_warp(mesh.vertices, rng=rng, wavelength=wavelength, strain=strain)
    out = trimesh.Trimesh(warped, np.asarray(mesh.faces, np.int64), process=False)
    return [MeshPart(name, out, role, tags)]


_BUILDERS = {"blob": _blob, "spline_extrusion": _spline_extrusion, "lathe": _random_lathe,
             "cut": _cut, "shell": _shell, "perforated": _perforated}
