"""Layered ground truth: the virtual surface a matcher sees in mirrors and through glass.

Layer 1 is the ground truth of :mod:`render.truth.views`: the first surface along each pixel-
centre ray. Where that surface is SPECULAR or TRANSPARENT (material classes of
:mod:`scenes.materials`) the image shows another surface, seen by way of it. Layer 2 is
that surface, along one ideal path from the first hit (roughness taken as 0):

* **SPECULAR** (mirrors, metals, car paint, puddles): the mirror reflection about the
  geometric normal.
* **TRANSPARENT, thin** (``material.thin``, window panes): straight through.
* **TRANSPARENT, solid**: Snell refraction at the first hit, then at the next hit if that
  is the same object (leaving it), at the material's ``ior``; entering or leaving is
  told by the side of the geometric normal, as the renderer tells it. Total internal
  reflection at either interface ends the path: layer 2 is invalid there.

The path ends at the next surface it hits, whatever its material (first path only: no
further bounce). The virtual point is the point on the primary ray at the total path
length ``L = t1 + t2 (+ t3)``; its camera-z depth is ``L * z_per_t`` and its disparity
``d = fx * B / Z - doffs`` (:meth:`render.rig.StereoRig.disparity_from_depth`), in the
view's own camera, like layer 1. For a planar mirror this is exactly the mirror image of
the reflected point, which both cameras see at one place; for a thin pane it is the
point behind the pane. For curved mirrors and refraction it is the unfolded path's
point, a convention: the true stereo correspondence of a caustic has no single depth.

The weight ``W`` is the share of the first hit's light that the second path carries
(defined on every SPECULAR or TRANSPARENT pixel, whether or not the path ends on a
surface; 0 elsewhere), with ``c`` the cosine of incidence and ``F(c, eta)`` the smooth
dielectric's unpolarised Fresnel reflectance (:func:`fresnel_dielectric`):

* SPECULAR: ``metallic * Schlick(c, F0 = mean base colour) + (1 - metallic) * F(c, eta)``,
  where ``eta`` is the IOR that the renderers give an opaque material,
  ``F(1, eta) = 0.08 * specular`` (:func:`opaque_eta`); at normal incidence the
  dielectric part is ``((eta - 1) / (eta + 1))^2``. A perfect mirror (``mirror()``:
  metallic 1, base colour 0.95) has ``W`` = 0.95 at normal incidence, rising to 1 at
  grazing incidence. Textures are not sampled: the base colour stands for them.
* TRANSPARENT, thin: the pane's transmittance with its internal reflections,
  ``(1 - R) / (1 + R)``, ``R = F(c, ior)`` (Mitsuba's ``thindielectric``).
* TRANSPARENT, solid: the product over its interfaces of
  ``transmission * (1 - metallic) * (1 - F(c_k, eta_k))``; 0 at total internal reflection.

Only SPECULAR and TRANSPARENT pixels cast second rays (one ray each, two for solid
dielectrics), vectorised through :class:`render.truth.caster.RayCaster`.

Files (docs/architecture.md, "Sample folder"): ``disp{v}_layer2.pfm`` (float32 pixels,
0 where layer 2 is invalid) and ``layer2_weight{v}.exr`` (``W`` float32 in [0, 1],
``valid`` uint32 0 / 1), readers beside the writers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from render.io import decode_exr, decode_pfm, write_exr, write_pfm
from render.rig import StereoRig
from render.truth.caster import Hits, RayCaster
from scenes.errors import SpecError
from scenes.materials import MaterialClass, material_class
from scenes.spec import MaterialSpec

#: Second-path kinds per surface.
NONE, REFLECT, PASS, REFRACT = 0, 1, 2, 3
#: New rays start this far (relative to 1 + the largest coordinate of the hit point, in
#: metres) off the surface, measured along its normal, so they do not hit it again.
SPAWN_EPSILON = 1e-5
#: Cosine below which the offset along a grazing ray stops growing.
SPAWN_MIN_COS = 0.05
#: The opaque principled materials' F0 per unit ``specular`` (Mitsuba and Cycles).
F0_PER_SPECULAR = 0.08


def layer_files(view: int) -> tuple[str, str]:
    """The layer-2 file names of ``view``: (disparity PFM, weight EXR)."""
    return f"disp{view}_layer2.pfm", f"layer2_weight{view}.exr"


#: Every layer-2 file of a sample folder.
LAYER_FILES = (*layer_files(0), *layer_files(1))


@dataclass
class SecondLayer:
    """Layer 2 of one view, every array (H, W).

    Attributes:
        disparity: float32 pixels of the virtual point (same convention as layer 1),
            0 where not ``valid``.
        weight: float32 in [0, 1], the share of light the second path carries (module
            docstring); 0 off SPECULAR / TRANSPARENT pixels.
        valid: bool, the second path ends on a surface (no sky, no total internal
            reflection).
    """

    disparity: np.ndarray
    weight: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class SurfaceOptics:
    """Per-surface optics (index = surface index + 1; row 0 = sky), all (S + 1,).

    Attributes:
        kind: uint8 :data:`NONE`, :data:`REFLECT`, :data:`PASS` or :data:`REFRACT`.
        eta: float64 IOR (transmissive: ``ior``; opaque: :func:`opaque_eta`).
        metallic, transmission: float64 material parameters.
        f0_metal: float64 Schlick F0 of the metallic part (mean base colour).
    """

    kind: np.ndarray
    eta: np.ndarray
    metallic: np.ndarray
    transmission: np.ndarray
    f0_metal: np.ndarray

    @classmethod
    def from_materials(cls, materials: Sequence[MaterialSpec | None]) -> SurfaceOptics:
        """Optics of surfaces 0 .. S - 1 (None: an area light, no second path)."""
        rows = [(NONE, 1.0, 0.0, 0.0, 0.0)]
        for m in materials:
            cls_ = None if m is None else material_class(m)
            if cls_ == MaterialClass.SPECULAR:
                rows.append((REFLECT, opaque_eta(m.specular), m.metallic, 0.0,
                             float(np.mean(m.base_color))))
            elif cls_ == MaterialClass.TRANSPARENT:
                rows.append((PASS if m.thin else REFRACT, m.ior, m.metallic, m.transmission,
                             0.0))
            else:
                rows.append((NONE, 1.0, 0.0, 0.0, 0.0))
        kind, eta, metallic, transmission, f0 = (np.asarray(c) for c in zip(*rows, strict=True))
        return cls(kind.astype(np.uint8), eta.astype(np.float64), metallic.astype(np.float64),
                   transmission.astype(np.float64), f0.astype(np.float64))


# ----------------------------------------------------------------------------- optics
def opaque_eta(specular: float) -> float:
    """IOR of an opaque principled material: ``F(1, eta) = 0.08 * specular``."""
    s = np.sqrt(F0_PER_SPECULAR * specular)
    return float((1.0 + s) / (1.0 - s))


def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a smooth dielectric interface.

    cos_i: (N,) cosine of incidence in [0, 1]; eta: (N,) or scalar ``n_t / n_i``
    (transmitted over incident side). Returns (N,) in [0, 1]; 1 at total internal
    reflection; ``((eta - 1) / (eta + 1))^2`` at normal incidence.
    """
    cos_i = np.clip(np.asarray(cos_i, np.float64), 0.0, 1.0)
    eta = np.asarray(eta, np.float64)
    sin2_t = (1.0 - cos_i**2) / eta**2
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return np.where(sin2_t >= 1.0, 1.0, 0.5 * (rs**2 + rp**2))


def schlick(cos_i: np.ndarray, f0: np.ndarray) -> np.ndarray:
    """Schlick's reflectance ``F0 + (1 - F0)(1 - cos_i)^5``, (N,)."""
    return f0 + (1.0 - f0) * (1.0 - np.clip(cos_i, 0.0, 1.0)) ** 5


def reflect(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(N, 3) mirror reflection of unit directions ``d`` about unit normals ``n``."""
    return d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n


def refract(d: np.ndarray, n: np.ndarray, eta_ratio: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Snell refraction of unit ``d`` (N, 3) at unit normals ``n`` facing against ``d``.

    eta_ratio: (N,) ``n_i / n_t``. Returns the unit refracted directions (N, 3) and the
    (N,) bool total internal reflection (direction 0 there).
    """
    cos_i = -np.einsum("ij,ij->i", d, n)
    sin2_t = eta_ratio**2 * (1.0 - cos_i**2)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    out = eta_ratio[:, None] * d + (eta_ratio * cos_i - cos_t)[:, None] * n
    out /= np.maximum(np.linalg.norm(out, axis=1), 1e-30)[:, None]
    return np.where(tir[:, None], 0.0, out), tir


# ------------------------------------------------------------------------ second path
def _spawn(points: np.ndarray, dirs: np.ndarray, normals: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Origins just off the surface along ``dirs`` and their offsets (N,) in metres."""
    clearance = SPAWN_EPSILON * (1.0 + np.abs(points).max(axis=1))
    cos = np.abs(np.einsum("ij,ij->i", dirs, normals))
    offset = clearance / np.maximum(cos, SPAWN_MIN_COS)
    return points + offset[:, None] * dirs, offset


def _interface(d: np.ndarray, n_raw: np.ndarray, eta: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refraction at a solid dielectric's surface whose geometric normal ``n_raw`` points
    out of it: entering where ``d . n_raw < 0``, leaving elsewhere.

    Returns, per ray, the refracted unit direction, the transmitted share
    ``1 - F(c, n_t / n_i)`` and the total internal reflection flag.
    """
    cos = -np.einsum("ij,ij->i", d, n_raw)
    entering = cos > 0
    ratio = np.where(entering, 1.0 / eta, eta)  # n_i / n_t
    out, tir = refract(d, np.where(entering[:, None], n_raw, -n_raw), ratio)
    return out, 1.0 - fresnel_dielectric(np.abs(cos), 1.0 / ratio), tir


@dataclass
class _Path:
    """Second paths under way, one row per ray: the weight so far, whether the path is
    still defined, whether it already ended on a surface, and the last segment's start
    point, direction, surface normal there and the length travelled (metres)."""

    share: np.ndarray
    ok: np.ndarray
    ended: np.ndarray
    points: np.ndarray
    dirs: np.ndarray
    normals: np.ndarray
    length: np.ndarray


def second_layer(caster: RayCaster, rig: StereoRig, optics: SurfaceOptics,
                 origin: np.ndarray, dirs: np.ndarray, z_per_t: np.ndarray, hits: Hits
                 ) -> SecondLayer:
    """Layer 2 of one view from its primary rays (:func:`render.truth.views.pixel_rays`) and
    their first hits: ``origin`` (3,), ``dirs`` (H*W, 3) unit, ``z_per_t`` (H*W,),
    ``hits`` of ``dirs``. Arrays come back (H, W)."""
    h, w = rig.height, rig.width
    surface = np.where(np.isfinite(hits.t), hits.index + 1, 0)
    sel = np.nonzero(optics.kind[surface] != NONE)[0]
    disparity = np.zeros(h * w, np.float32)
    weight = np.zeros(h * w, np.float32)
    valid = np.zeros(h * w, bool)
    if len(sel):
        path = _first_bounce(caster, optics, surface[sel], dirs[sel], hits.normal[sel],
                             origin + dirs[sel] * hits.t[sel, None], hits.t[sel])
        todo = path.ok & ~path.ended
        start, offset = _spawn(path.points[todo], path.dirs[todo], path.normals[todo])
        rest = caster.distances(start, path.dirs[todo])
        path.length[todo] += offset + rest
        path.ok[todo] &= np.isfinite(rest)
        disparity[sel] = np.where(path.ok, rig.disparity_from_depth(path.length * z_per_t[sel]),
                                  0.0)
        weight[sel] = path.share
        valid[sel] = path.ok
    return SecondLayer(disparity.reshape(h, w), weight.reshape(h, w), valid.reshape(h, w))


def _first_bounce(caster: RayCaster, optics: SurfaceOptics, s: np.ndarray, d: np.ndarray,
                  n_raw: np.ndarray, points: np.ndarray, t1: np.ndarray) -> _Path:
    """The path up to its last segment: reflected, passed or refracted at the first hit
    ``points`` of surfaces ``s`` (index + 1), for primary directions ``d`` of length ``t1``."""
    kind = optics.kind[s]
    c = np.abs(np.einsum("ij,ij->i", d, n_raw))
    metal, eta = optics.metallic[s], optics.eta[s]
    r = fresnel_dielectric(c, eta)
    share = np.where(kind == REFLECT, metal * schlick(c, optics.f0_metal[s]) + (1 - metal) * r,
                     np.where(kind == PASS, (1.0 - r) / (1.0 + r), 0.0))
    refl = kind == REFLECT
    out = d.copy()
    out[refl] = reflect(d[refl], n_raw[refl])
    path = _Path(share, np.ones(len(s), bool), np.zeros(len(s), bool), points, out,
                 n_raw.copy(), t1.copy())
    solid = np.nonzero(kind == REFRACT)[0]
    if len(solid):
        _through_solid(caster, optics, s[solid], path, solid)
    return path


def _through_solid(caster: RayCaster, optics: SurfaceOptics, s: np.ndarray, path: _Path,
                   rows: np.ndarray) -> None:
    """Refract ``rows`` of ``path`` (first hits on solid dielectrics ``s``) into the
    object, trace to the next hit and, where that is the same object, refract out of it;
    where it is another surface, the path has ended there."""
    eta, tau = optics.eta[s], optics.transmission[s] * (1.0 - optics.metallic[s])
    inside, kept, tir = _interface(path.dirs[rows], path.normals[rows], eta)
    share, ok = np.where(tir, 0.0, tau * kept), ~tir
    traced = np.nonzero(ok)[0]
    start, offset = _spawn(path.points[rows[traced]], inside[traced], path.normals[rows[traced]])
    nxt = caster.cast(start, inside[traced])
    ok[traced] = np.isfinite(nxt.t)
    hit = traced[ok[traced]]
    index = np.full(len(rows), -2)
    index[traced] = nxt.index
    normal = np.zeros((len(rows), 3))
    normal[traced] = nxt.normal
    points, length = path.points[rows].copy(), path.length[rows].copy()
    on = ok[traced]
    points[hit] = start[on] + inside[hit] * nxt.t[on, None]
    length[hit] += offset[on] + nxt.t[on]
    exits = ok & (index + 1 == s)  # the same object again: leave it
    direction = inside.copy()
    if exits.any():
        out, kept2, tir2 = _interface(inside[exits], normal[exits], eta[exits])
        direction[exits] = out
        share[exits] *= np.where(tir2, 0.0, tau[exits] * kept2)
        ok[exits] &= ~tir2
    path.share[rows], path.ok[rows], path.ended[rows] = share, ok, ok & ~exits
    path.points[rows], path.dirs[rows], path.normals[rows] = points, direction, normal
    path.length[rows] = length


# ------------------------------------------------------------------------------ files
def write_second_layer(folder: Path, view: int, layer: SecondLayer) -> None:
    """``disp{view}_layer2.pfm`` and ``layer2_weight{view}.exr`` into ``folder``."""
    disp_name, weight_name = layer_files(view)
    write_pfm(folder / disp_name, layer.disparity)
    write_exr(folder / weight_name, {"W": layer.weight.astype(np.float32),
                                     "valid": layer.valid.astype(np.uint32)})


def decode_second_layer(disp_raw: bytes, weight_raw: bytes, where: str) -> SecondLayer:
    """A view's layer 2 from the bytes of its two files (``where`` names them in errors)."""
    disparity = decode_pfm(disp_raw, f"{where} (layer-2 disparity)")
    channels = decode_exr(weight_raw, f"{where} (layer-2 weight)")
    if set(channels) != {"W", "valid"}:
        raise SpecError(f"{where}: layer-2 weight EXR has channels {sorted(channels)}, "
                        "expected W and valid")
    if channels["W"].shape != disparity.shape or channels["valid"].shape != disparity.shape:
        raise SpecError(f"{where}: layer-2 disparity and weight sizes differ")
    return SecondLayer(disparity, channels["W"].astype(np.float32), channels["valid"] != 0)


def read_second_layer(folder: Path, view: int) -> SecondLayer:
    """Layer 2 of ``view`` from sample ``folder``; :class:`SpecError` if a file is missing."""
    paths = [Path(folder) / name for name in layer_files(view)]
    for path in paths:
        if not path.is_file():
            raise SpecError(f"{path}: layer-2 file not found")
    return decode_second_layer(paths[0].read_bytes(), paths[1].read_bytes(),
                               str(Path(folder) / paths[0].name))
