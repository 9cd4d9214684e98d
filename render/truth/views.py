"""Exact ground truth by ray casting through pixel centres of both views (docs/architecture.md).

Per view: camera-z depth, disparity ``d = fx * B / Z - doffs``, unit normals in the
camera frame (OpenCV axes, facing the camera), instance ids (object index + 1, 0 = sky),
material classes and the uint16 mask bitfield:

* VALID where the centre ray hits a surface; SKY where it does not (depth +inf,
  disparity 0, never a sentinel).
* OUT_OF_VIEW where the seen 3D point projects outside the other view's image (or
  behind it); OCCLUDED where a ray from the other camera's centre to that point hits
  something first (by more than :data:`OCCLUSION_TOLERANCE` of the distance).
* EDGE where the 4x4 sub-pixel rays of the pixel (at (k + 0.5) / 4) see disparities
  spread by more than 1 px; a no-hit sub-ray counts as disparity 0
  (:mod:`render.truth.edges`: cast for candidate pixels only, or for all as reference;
  sub-rays through the cracks of closed meshes cast again).
* SPECULAR / TRANSPARENT / TEXTURELESS from the hit surface's material, THIN from its
  ``thin`` tag, PARTICLE where a ``particle``-tagged object lies in front of the
  surface (particles never change depth or disparity).
* Layer 2 on SPECULAR and TRANSPARENT pixels: the virtual surface seen in the mirror or
  through the glass (:mod:`render.truth.layers`).
* With fog: the transmittance exp(-density * s) along the pixel-centre ray, s the ray
  length inside the fog ball up to the surface (exact for a homogeneous medium), and
  LOW_VISIBILITY where it is below :data:`LOW_VISIBILITY_TRANSMITTANCE` (sky included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.masks import Mask
from render.rig import StereoRig
from render.truth.caster import Hits, RayCaster
from render.truth.edges import RiskyGeometry, edge_mask, exhaustive_edge_mask
from render.truth.layers import SecondLayer, SurfaceOptics, second_layer
from scenes.materials import MaterialClass, is_textureless, material_class
from scenes.spec import FogSpec, SceneSpec

#: Relative distance below which a hit in front of the target point counts as occluding.
OCCLUSION_TOLERANCE = 1e-4
#: Fog transmittance below which a pixel gets LOW_VISIBILITY.
LOW_VISIBILITY_TRANSMITTANCE = 0.25


@dataclass
class ViewTruth:
    """Ground truth of one view, every array (H, W) unless noted.

    Attributes:
        depth: float32 camera-z depth in metres, +inf where no surface.
        disparity: float32 pixels (left view: x1 = x0 - d; right view: x0 = x1 + d), 0 sky.
        normal: (H, W, 3) float32 unit normals in the camera frame, 0 for sky.
        instance: uint32 object index + 1 (area lights follow the objects), 0 sky.
        material: uint32 :class:`MaterialClass`.
        masks: uint16 :class:`Mask` bitfield.
        transmittance: float32 fog transmittance in [0, 1], or None without fog.
        layer2: the second layer on SPECULAR / TRANSPARENT pixels (:mod:`render.truth.layers`).
    """

    depth: np.ndarray
    disparity: np.ndarray
    normal: np.ndarray
    instance: np.ndarray
    material: np.ndarray
    masks: np.ndarray
    transmittance: np.ndarray | None = None
    layer2: SecondLayer | None = None


@dataclass(frozen=True)
class SurfaceTable:
    """Per-surface lookup arrays (index = surface index + 1; row 0 = sky)."""

    material: np.ndarray  # (S + 1,) uint32 MaterialClass
    bits: np.ndarray  # (S + 1,) uint16 mask bits implied by the surface
    optics: SurfaceOptics  # what the second layer's path does at each surface

    @classmethod
    def from_spec(cls, spec: SceneSpec) -> SurfaceTable:
        mats, bits, optical = [MaterialClass.NONE], [0], []
        for obj in spec.objects:
            cls_ = material_class(obj.material)
            b = 0
            if cls_ == MaterialClass.SPECULAR:
                b |= Mask.SPECULAR
            if cls_ == MaterialClass.TRANSPARENT:
                b |= Mask.TRANSPARENT
            if is_textureless(obj.material):
                b |= Mask.TEXTURELESS
            if obj.is_thin:
                b |= Mask.THIN
            mats.append(cls_)
            bits.append(int(b))
            optical.append(obj.material)
        for light in spec.lights:
            if light.type == "area":
                mats.append(MaterialClass.EMITTER)
                bits.append(int(Mask.TEXTURELESS))
                optical.append(None)
        return cls(np.asarray(mats, np.uint32), np.asarray(bits, np.uint16),
                   SurfaceOptics.from_materials(optical))


def pixel_rays(rig: StereoRig, view: int, du: float = 0.5, dv: float = 0.5
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays through the points (u + du, v + dv) of every pixel of one view.

    Returns:
        origin (3,) world position of the optical centre,
        directions (H*W, 3) unit world directions (row-major pixel order),
        z_per_t (H*W,) camera-z depth per metre of ray length.
    """
    h, w = rig.height, rig.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pix = np.stack([u.ravel() + du, v.ravel() + dv, np.ones(h * w)], axis=1)
    cam = pix @ np.linalg.inv(rig.K(view)).T  # z = 1
    norm = np.linalg.norm(cam, axis=1)
    c2w = rig.camera_to_world(view)
    return c2w[:3, 3].copy(), (cam / norm[:, None]) @ c2w[:3, :3].T, 1.0 / norm


def project(rig: StereoRig, view: int, points: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N,) camera-z depth and continuous pixel coordinates u, v of world ``points``
    (N, 3) in camera ``view`` (u, v mean nothing where z <= 0)."""
    c2w = rig.camera_to_world(view)
    cam = (points - c2w[:3, 3]) @ c2w[:3, :3]  # world -> camera frame
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = cam @ rig.K(view).T
        return cam[:, 2], proj[:, 0] / proj[:, 2], proj[:, 1] / proj[:, 2]


def _visibility_bits(caster: RayCaster, rig: StereoRig, view: int, points: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """OUT_OF_VIEW and OCCLUDED (N,) bool for world points seen by ``view``."""
    other = 1 - view
    c2w = rig.camera_to_world(other)
    z, u, v = project(rig, other, points)
    inside = (z > 0) & (u >= 0) & (u < rig.width) & (v >= 0) & (v < rig.height)
    out_of_view = ~inside
    occluded = np.zeros(len(points), dtype=bool)
    idx = np.nonzero(inside)[0]
    if len(idx):
        to_point = points[idx] - c2w[:3, 3]
        dist = np.linalg.norm(to_point, axis=1)
        t = caster.distances(c2w[:3, 3], to_point / dist[:, None])
        occluded[idx] = t < dist * (1.0 - OCCLUSION_TOLERANCE)
    return out_of_view, occluded


def fog_transmittance(fog: FogSpec, centre: np.ndarray, origin: np.ndarray, dirs: np.ndarray,
                      t_hit: np.ndarray) -> np.ndarray:
    """(N,) exp(-density * length of ray o + s d, s in [0, t_hit], inside the fog ball).

    The camera is inside the ball (``centre``, ``fog.radius``), so the ray leaves it once,
    at s_exit = -b + sqrt(b^2 - |o - c|^2 + R^2) with b = d . (o - c).
    """
    oc = origin - centre
    b = dirs @ oc
    s_exit = -b + np.sqrt(np.maximum(b * b - oc @ oc + fog.radius**2, 0.0))
    return np.exp(-fog.density * np.minimum(t_hit, s_exit))


def view_truth(caster: RayCaster, rig: StereoRig, view: int, table: SurfaceTable,
               particles: RayCaster | None = None, fog: FogSpec | None = None,
               risky: RiskyGeometry | None = None, exhaustive: bool = False) -> ViewTruth:
    """Ground truth of one view (0 = left, 1 = right).

    ``risky``, the scene's surfaces as the EDGE test needs them, selects the adaptive
    EDGE test (:func:`render.truth.edges.edge_mask`); ``exhaustive`` (or no ``risky``)
    casts every pixel's sub-pixel rays instead (the reference,
    :func:`render.truth.edges.exhaustive_edge_mask`, re-casting rays through the cracks
    of ``risky``'s closed surfaces), with the same result.
    """
    h, w = rig.height, rig.width
    origin, dirs, z_per_t = pixel_rays(rig, view)
    hits: Hits = caster.cast(origin, dirs)
    hit = np.isfinite(hits.t)
    depth = np.where(hit, hits.t * z_per_t, np.inf)
    disparity = rig.disparity_from_depth(depth)

    c2w = rig.camera_to_world(view)
    normal = hits.normal @ c2w[:3, :3]  # world -> camera frame
    facing_away = np.einsum("ij,ij->i", normal, dirs @ c2w[:3, :3]) > 0
    normal[facing_away] *= -1.0

    instance = np.where(hit, hits.index + 1, 0).astype(np.uint32)
    masks = table.bits[instance] | np.where(hit, Mask.VALID, Mask.SKY).astype(np.uint16)
    points = origin + dirs[hit] * hits.t[hit, None]
    out_of_view, occluded = _visibility_bits(caster, rig, view, points)
    masks[hit] |= (np.where(out_of_view, Mask.OUT_OF_VIEW, 0)
                   | np.where(occluded, Mask.OCCLUDED, 0)).astype(np.uint16)
    if risky is None or exhaustive:
        edge = exhaustive_edge_mask(caster, rig, view, None if risky is None else risky.closed)
    else:
        edge = edge_mask(caster, rig, view, disparity, instance, risky)
    masks[edge] |= Mask.EDGE
    if particles is not None:
        masks[particles.distances(origin, dirs) < hits.t] |= Mask.PARTICLE
    transmittance = None
    if fog is not None:
        transmittance = fog_transmittance(fog, rig.to_world[:3, 3], origin, dirs, hits.t)
        masks[transmittance < LOW_VISIBILITY_TRANSMITTANCE] |= Mask.LOW_VISIBILITY
        transmittance = transmittance.reshape(h, w).astype(np.float32)

    return ViewTruth(
        depth=depth.reshape(h, w).astype(np.float32),
        disparity=disparity.reshape(h, w).astype(np.float32),
        normal=normal.reshape(h, w, 3).astype(np.float32),
        instance=instance.reshape(h, w),
        material=table.material[instance].reshape(h, w),
        masks=masks.reshape(h, w),
        transmittance=transmittance,
        layer2=second_layer(caster, rig, table.optics, origin, dirs, z_per_t, hits),
    )


def view_transmittance(caster: RayCaster, rig: StereoRig, view: int, fog: FogSpec
                       ) -> np.ndarray:
    """(H, W) float32 fog transmittance along the pixel-centre rays of ``view`` of
    ``rig`` (the true camera of a miscalibrated rig, for compositing its image)."""
    origin, dirs, _ = pixel_rays(rig, view)
    t = fog_transmittance(fog, rig.to_world[:3, 3], origin, dirs, caster.distances(origin, dirs))
    return t.reshape(rig.height, rig.width).astype(np.float32)


def correspondence_flow(caster: RayCaster, rig: StereoRig) -> np.ndarray:
    """(H, W, 3) float32 ``flow0``: where each left pixel's surface point lands in the
    right image of ``rig`` (its true cameras), as (dx, dy, valid).

    The point seen through the centre of left pixel (u, v) projects to continuous right
    coordinates (u + 0.5 + dx, v + 0.5 + dy), so for a perfect rig dx = -disparity and
    dy = 0. dx, dy are written wherever the left ray hits a surface in front of the right
    camera (0 elsewhere: sky, or behind it); ``valid`` is 1 where the point is also
    inside the right image and not occluded from the right camera (the tests of
    OUT_OF_VIEW and OCCLUDED, against the true right camera), else 0.
    """
    h, w = rig.height, rig.width
    origin, dirs, _ = pixel_rays(rig, 0)
    t = caster.distances(origin, dirs)
    hit = np.isfinite(t)
    points = origin + dirs[hit] * t[hit, None]
    z, u1, v1 = project(rig, 1, points)
    out_of_view, occluded = _visibility_bits(caster, rig, 0, points)
    v0, u0 = np.mgrid[0:h, 0:w].reshape(2, -1)[:, hit] + 0.5
    front = z > 0
    flow = np.zeros((h * w, 3))
    flow[hit, 0] = np.where(front, u1 - u0, 0.0)
    flow[hit, 1] = np.where(front, v1 - v0, 0.0)
    flow[hit, 2] = ~(out_of_view | occluded)
    return flow.reshape(h, w, 3).astype(np.float32)
