"""Geometry builders: valid closed meshes, determinism, exact catenaries, real holes, frames."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import rig_dict, scene_dict

from render.masks import Mask
from scenes.builders import (
    FLYING_KINDS,
    PARAPETS,
    ROLES,
    Z_UP_TO_WORLD,
    MeshPart,
    building,
    bush,
    cables,
    car,
    catenary_constant,
    catenary_points,
    catenary_sag,
    chain_link_fence,
    flying_shape,
    perforated_panel,
    perforation_centres,
    pole,
    radius_for_pixel_width,
    railing,
    road,
    tree,
)
from scenes.builders.primitives import _slab_topology, grid_slab, unit_icosphere
from scenes.meshes import load_mesh, shape_from_trimesh
from scenes.spec import ObjectSpec, SceneSpec
from scenes.vectors import cross

WIRE_R = radius_for_pixel_width(0.5, 20.0, 1000.0)  # 5 mm: half a pixel wide at 20 m

BUILDERS = {
    "cables": lambda: cables(start=(-15, 0, 10), end=(15, 4, 11), radius=WIRE_R, sag=1.2,
                             wires=3),
    "chain_link_fence": lambda: chain_link_fence(length=2.0, height=1.5),
    "railing": lambda: railing(length=2.0),
    "perforated_panel": lambda: perforated_panel(width=0.6, height=0.4),
    "pole_utility": lambda: pole(),
    "pole_street_light": lambda: pole(kind="street_light", heading=0.7),
    "building": lambda: building(width=10.0, depth=7.0, height=9.0),
    "road": lambda: road(length=30.0),
    "car": lambda: car(subdivisions=3),
    "car_van": lambda: car(subdivisions=2, height=1.9, body=0.45, cabin_length=0.85,
                           cabin_shift=0.05),
    "bush": lambda: bush(rng=np.random.default_rng(2), length=2.0, width=0.7, height=1.1),
    **{f"building_balconies_{style}": (lambda style=style: building(
        width=10.0, depth=7.0, height=9.0, facades=("front",), shopfront=(2.0, 2.2, 0.3),
        balconies=[(0, 1), (2, 2)], parapet=style)) for style in PARAPETS},
    "tree": lambda: tree(rng=np.random.default_rng(3), levels=3),
    **{f"flying_{k}": (lambda k=k: flying_shape(rng=np.random.default_rng(5), kind=k))
       for k in FLYING_KINDS},
}
SEEDED = {
    "tree": lambda seed: tree(rng=np.random.default_rng(seed), levels=3),
    "bush": lambda seed: bush(rng=np.random.default_rng(seed)),
    **{f"flying_{k or 'random'}": (lambda seed, k=k: flying_shape(rng=np.random.default_rng(seed),
                                                                 kind=k))
       for k in (*FLYING_KINDS, None)},
}


def assert_valid(part: MeshPart) -> None:
    """Finite vertices, faces on existing vertices, no zero-area face, closed, outward."""
    m = part.mesh
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    assert part.role in ROLES and isinstance(part.tags, tuple)
    assert v.ndim == 2 and v.shape[1] == 3 and len(f) > 0 and np.all(np.isfinite(v))
    assert f.min() >= 0 and f.max() < len(v)
    assert np.all(m.area_faces > 0), f"{part.name}: zero-area faces"
    assert np.all(f[:, 0] != f[:, 1]) and np.all(f[:, 1] != f[:, 2]) and np.all(f[:, 0] != f[:, 2])
    assert m.is_watertight and m.is_winding_consistent, f"{part.name}: not closed"
    assert m.volume > 0, f"{part.name}: inward winding"


@pytest.mark.parametrize("which", sorted(BUILDERS))
def test_every_builder_returns_valid_closed_parts(which):
    parts = BUILDERS[which]()
    assert parts and all(isinstance(p, MeshPart) for p in parts)
    assert len({p.name for p in parts}) == len(parts)
    for part in parts:
        assert_valid(part)


@pytest.mark.parametrize("which", sorted(SEEDED))
def test_same_seed_same_mesh_other_seed_other_mesh(which):
    def vertices(seed):
        return np.concatenate([p.mesh.vertices for p in SEEDED[which](seed)])

    a, b, c = vertices(7), vertices(7), vertices(8)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_cached_topology_and_spheres_do_not_leak_between_calls():
    """grid_slab reuses one topology per solid pattern and superellipsoids one icosphere
    per level: the meshes are the same as computed afresh, and callers get their own
    arrays."""
    ring = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], bool)  # a frame round a hole
    first = grid_slab(np.arange(4.0), np.arange(4.0), ring, 0.0, 1.0)
    first.faces[:] = 0  # a caller editing its mesh
    xs, zs = np.array([-2.0, -1.5, 0.25, 3.0]), np.array([0.0, 0.1, 0.2, 0.9])
    cached = grid_slab(xs, zs, ring, -0.3, 0.02)
    _slab_topology.cache_clear()
    fresh = grid_slab(xs, zs, ring, -0.3, 0.02)
    assert cached.vertices.tobytes() == fresh.vertices.tobytes()
    assert cached.faces.tobytes() == fresh.faces.tobytes()
    assert_valid(MeshPart("frame", cached, "metal"))
    vertices, faces = unit_icosphere(2)
    vertices[:], faces[:] = 0.0, 0
    sphere = trimesh.creation.icosphere(subdivisions=2)
    again = unit_icosphere(2)
    np.testing.assert_array_equal(again[0], sphere.vertices)
    np.testing.assert_array_equal(again[1], sphere.faces)


def test_cross_is_numpys_bit_for_bit():
    rng = np.random.default_rng(4)
    for shape_a, shape_b in (((3,), (3,)), ((64, 3), (64, 3)), ((4, 5, 3), (3,)),
                             ((3,), (7, 3))):
        a = rng.normal(size=shape_a) * 10.0 ** rng.uniform(-6, 6, shape_a)
        b = rng.normal(size=shape_b) * 10.0 ** rng.uniform(-6, 6, shape_b)
        ours, numpys = cross(a, b), np.cross(a, b)
        assert ours.shape == numpys.shape and ours.tobytes() == numpys.tobytes()


def test_thin_tags():
    for part in BUILDERS["cables"]():
        assert part.tags == ("thin",) and part.role == "wire"
    fence = {p.name: p.tags for p in chain_link_fence(length=2.0, height=1.5)}
    assert fence == {"fence_wires": ("thin",), "fence_posts": (), "fence_rail": ()}
    rail = {p.name: p.tags for p in railing(length=2.0)}
    assert rail["railing_balusters"] == ("thin",) and rail["railing_rails"] == ()
    rng = np.random.default_rng(0)
    assert {p.name: p.tags for p in tree(rng=rng, levels=3, thin_radius=0.05)} == {
        "tree_wood": (), "tree_twigs": ("thin",), "tree_leaves": ()}
    assert {p.name for p in tree(rng=rng, levels=3, thin_radius=0.0)} == {
        "tree_wood", "tree_leaves"}
    for which in ("building", "road", "car", "pole_utility", "perforated_panel"):
        assert all("thin" not in p.tags for p in BUILDERS[which]())


def test_radius_for_pixel_width_is_the_silhouette_width():
    assert WIRE_R == pytest.approx(0.005)
    # an on-axis cylinder's exact silhouette half-angle is asin(r / Z)
    width = 2 * 1000.0 * np.tan(np.arcsin(WIRE_R / 20.0))
    assert width == pytest.approx(0.5, rel=1e-6)
    with pytest.raises(ValueError, match="must be > 0"):
        radius_for_pixel_width(0.5, -1.0, 1000.0)


def test_catenary_centreline_is_the_analytic_catenary():
    a, half, z_support = 60.0, 15.0, 10.0
    pts = catenary_points((-half, 0, z_support), (half, 0, z_support), a, 500)
    analytic = z_support - a * np.cosh(half / a) + a * np.cosh(pts[:, 0] / a)
    assert np.abs(pts[:, 2] - analytic).max() < 1e-3 * WIRE_R
    assert catenary_sag((-half, 0, 10), (half, 0, 10), a) == pytest.approx(
        a * (np.cosh(half / a) - 1), rel=1e-12)
    # a requested sag gives the catenary constant back
    assert catenary_constant((-half, 0, 10), (half, 0, 10), a * (np.cosh(half / a) - 1)
                             ) == pytest.approx(a, rel=1e-9)
    # uneven supports: ends exact, and z'' = sqrt(1 + z'^2) / a (the catenary ODE) holds
    p0, p1 = np.array([0.0, 0.0, 4.0]), np.array([24.0, 18.0, 9.0])
    pts = catenary_points(p0, p1, a, 3000)
    np.testing.assert_allclose(pts[[0, -1]], [p0, p1], atol=1e-12)
    t = np.hypot(pts[:, 0], pts[:, 1])
    dt = t[1] - t[0]
    dz = (pts[2:, 2] - pts[:-2, 2]) / (2 * dt)
    d2z = (pts[2:, 2] - 2 * pts[1:-1, 2] + pts[:-2, 2]) / dt**2
    np.testing.assert_allclose(d2z, np.sqrt(1 + dz**2) / a, rtol=1e-4)


def _distance_to_level_catenary(points, a, z_lowest):
    """Distance from points (N, 3) to the curve y = 0, z = z_lowest + a (cosh(x / a) - 1)."""
    x, y, z = points.T
    t = x.copy()
    for _ in range(30):  # Newton on d/dt [(t - x)^2 + (f(t) - z)^2] = 0
        f, df, d2f = z_lowest + a * (np.cosh(t / a) - 1), np.sinh(t / a), np.cosh(t / a) / a
        g = (t - x) + (f - z) * df
        t -= g / (1 + df**2 + (f - z) * d2f)
    f = z_lowest + a * (np.cosh(t / a) - 1)
    return np.sqrt((t - x) ** 2 + (f - z) ** 2 + y**2)


def test_catenary_tube_follows_the_curve_at_the_requested_radius():
    a, half, z_support, sides = 80.0, 15.0, 10.0, 8
    (part,) = cables(start=(-half, 0, z_support), end=(half, 0, z_support), radius=WIRE_R,
                     catenary_a=a, sides=sides)
    z_lowest = z_support - a * (np.cosh(half / a) - 1)
    ring_vertices = np.asarray(part.mesh.vertices)[:-2]  # the last two are the cap centres
    dist = _distance_to_level_catenary(ring_vertices, a, z_lowest)
    np.testing.assert_allclose(dist, WIRE_R, rtol=1e-3)
    # the polyline between rings stays within a small fraction of the radius of the curve
    centres = ring_vertices.reshape(-1, sides, 3).mean(axis=1)
    mid = (centres[1:] + centres[:-1]) / 2
    assert _distance_to_level_catenary(mid, a, z_lowest).max() < 0.02 * WIRE_R
    # parallel wires: one per lateral offset, same sag
    three = cables(start=(-half, 0, 10), end=(half, 0, 10), radius=WIRE_R, sag=1.0, wires=3,
                   spacing=0.6)
    np.testing.assert_allclose([p.mesh.vertices[:, 1].mean() for p in three], [0.6, 0, -0.6],
                               atol=1e-9)
    lowest = [p.mesh.vertices[:, 2].min() for p in three]
    np.testing.assert_allclose(lowest, 9.0 - WIRE_R, atol=1e-3 * WIRE_R)


def _ray_hits(mesh: trimesh.Trimesh, origin, direction) -> bool:
    """Whether the ray meets a triangle (Moller-Trumbore over all faces).

    trimesh's ``mesh.ray.intersects_any`` needs rtree, which the project does not install.
    """
    tri = np.asarray(mesh.triangles)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = q @ direction * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    return bool(np.any(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)))


def test_perforated_panel_has_real_holes():
    args = {"width": 0.5, "height": 0.3, "hole_size": 0.02, "pitch": 0.05, "margin": 0.03}
    (part,) = perforated_panel(**args, thickness=0.004)
    centres = perforation_centres(**args)
    assert len(centres) == 9 * 5
    assert part.mesh.euler_number == 2 - 2 * len(centres)  # genus = number of holes
    forward = np.array([0.0, 1.0, 0.0])
    for x, z in centres[[0, 7, len(centres) // 2, -1]]:
        assert not _ray_hits(part.mesh, np.array([x, -1.0, z]), forward)
        assert _ray_hits(part.mesh, np.array([x + 0.025, -1.0, z]), forward)  # between holes
        assert _ray_hits(part.mesh, np.array([x, -1.0, z + 0.025]), forward)


def test_building_windows_are_recessed_glass():
    parts = {p.role: p.mesh for p in building(width=10.0, depth=7.0, height=9.0)}
    assert set(parts) == {"brick", "frame", "glass"}
    # 4 bays x 3 floors on the long facades, 2 x 3 on the short ones
    assert parts["glass"].body_count == 2 * 12 + 2 * 6
    glass_front = parts["glass"].vertices[:, 1].min()
    assert -3.5 + 0.05 < glass_front < -3.5 + 0.2  # behind the facade, inside the recess


def test_building_facades_shopfronts_and_balconies():
    """Windows only on the facades named; shop windows on the ground floor; balconies
    jut out of the front under the chosen windows, their railings' balusters thin."""
    front = {p.name: p for p in building(width=10.0, depth=7.0, height=9.0,
                                         facades=("front",), shopfront=(2.0, 2.2, 0.3),
                                         balconies=[(0, 1), (2, 2)], parapet="railing")}
    glass = front["building_glass"].mesh
    assert glass.body_count == 4 * 3  # 4 bays x 3 floors on the front only
    assert glass.vertices[:, 1].max() < -3.5 + 0.2  # all in the front facade's recess
    tall = [b for b in glass.split(only_watertight=False) if b.bounds[0, 2] < 1.0]
    assert len(tall) == 4 and all(b.extents[2] > 2.0 - 0.2 for b in tall)  # shop windows
    slabs = front["building_balconies"].mesh
    assert slabs.body_count == 2 and slabs.bounds[0, 1] == pytest.approx(-3.5 - 1.0)
    assert sorted(np.round(b.bounds[1, 2], 3) for b in slabs.split()) == [3.0, 6.0]
    assert front["building_railing_balusters"].tags == ("thin",)
    assert front["building_railing_rails"].tags == ()
    plain = {p.role for p in building(width=10.0, depth=7.0, height=9.0, facades=())}
    assert plain == {"brick"}  # no window anywhere
    with pytest.raises(ValueError, match="balconies"):
        building(width=10.0, depth=7.0, height=9.0, facades=("left",), balconies=[(0, 1)])


def test_z_up_to_world_frame():
    m = Z_UP_TO_WORLD
    np.testing.assert_array_equal(m[:3, :3] @ [0, 0, 1], [0, -1, 0])  # up -> world -y
    np.testing.assert_array_equal(m[:3, :3] @ [0, 1, 0], [0, 0, 1])  # forward -> world +z
    np.testing.assert_array_equal(m[:3, :3] @ [1, 0, 0], [1, 0, 0])
    assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_array_equal(m[3], [0, 0, 0, 1])
    with pytest.raises(ValueError):
        m[0, 0] = 2.0


def _objects(parts: list[MeshPart]) -> list[dict]:
    return [ObjectSpec(name=p.name, shape=shape_from_trimesh(p.mesh),
                       to_world=Z_UP_TO_WORLD.tolist(), tags=list(p.tags)).model_dump(mode="json")
            for p in parts]


def test_parts_become_valid_scene_objects():
    parts = [*BUILDERS["railing"](), *BUILDERS["car"](), *BUILDERS["flying_extrusion"]()]
    spec = SceneSpec.from_dict(scene_dict(rig_dict(), _objects(parts)))
    assert [o.name for o in spec.objects] == [p.name for p in parts]
    for obj, part in zip(spec.objects, parts, strict=True):
        tri = load_mesh(obj.shape, None)
        np.testing.assert_array_equal(tri.vertices, part.mesh.vertices)
        assert obj.tags == list(part.tags)


def test_cable_in_the_ray_cast_truth(truth_of):
    """A 3 px cable 10 m ahead: THIN pixels, the expected width and its sag in the image."""
    f, depth, rise = 100.0, 10.0, 0.5
    radius = radius_for_pixel_width(3.0, depth, f)
    parts = cables(start=(-8, depth, rise), end=(8, depth, rise), radius=radius, sag=1.0,
                   sides=16)
    rig = rig_dict(width=96, height=72, f=f)
    _, t0, _ = truth_of(scene_dict(rig, _objects(parts)))
    hit = t0.instance == 1
    assert np.all(t0.masks[hit] & Mask.THIN)
    centre = hit[:, 48]
    rows = np.nonzero(centre)[0]
    assert len(rows) == 3  # 3 px wide where the cable is horizontal
    # lowest point 0.5 m below the camera: y = +0.5 m, row cy + f * 0.5 / depth
    assert rows.mean() + 0.5 == pytest.approx(36 + f * (1.0 - rise) / depth, abs=0.5)
    assert np.median(t0.depth[hit]) == pytest.approx(depth - radius, abs=0.02)


def test_bad_arguments_raise_one_clear_error():
    with pytest.raises(ValueError, match="exactly one of sag or catenary_a"):
        cables(start=(0, 0, 5), end=(10, 0, 5), radius=0.01)
    with pytest.raises(ValueError, match="out of range"):
        cables(start=(0, 0, 5), end=(10, 0, 5), radius=0.01, sag=1e-9)
    with pytest.raises(ValueError, match="unknown role"):
        MeshPart("x", trimesh.creation.box(), "chrome")
    with pytest.raises(ValueError, match="only at a corner"):
        grid_slab(np.arange(3.0), np.arange(3.0), np.eye(2, dtype=bool), 0.0, 1.0)
    with pytest.raises(ValueError, match="kind must be one of"):
        flying_shape(rng=np.random.default_rng(0), kind="cone")
