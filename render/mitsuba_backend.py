"""The Mitsuba backend: SceneSpec -> path-traced left/right images + exact ground truth."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from render.denoise import denoise
from render.mitsuba_env import mitsuba
from render.mitsuba_scene import build_scene, surface_keys
from render.raycast import RayCaster
from render.rig import StereoRig
from render.truth import (
    SurfaceTable,
    ViewTruth,
    correspondence_flow,
    view_transmittance,
    view_truth,
)
from scenes.spec import SceneSpec


def _is_particle(obj) -> bool:
    return "particle" in obj.tags


class MitsubaRenderer:
    """Builds the Mitsuba scenes of one SceneSpec once; renders views and ground truth.

    Ground truth is cast against the scene without ``particle``-tagged objects (and
    without the fog ball), so rain, snow, lens droplets and fog never change depth or
    disparity; particles only set PARTICLE bits, fog LOW_VISIBILITY and transmittance.
    Objects tagged ``view0`` / ``view1`` exist only in that camera's render.
    """

    def __init__(self, spec: SceneSpec, base_dir: Path | None = None):
        self.spec = spec
        self.rig = StereoRig.from_spec(spec.rig)
        keys = surface_keys(spec)
        per_view = any(not (o.in_view(0) and o.in_view(1)) for o in spec.objects)
        if per_view:
            self._render = {v: (build_scene(spec, self.rig, base_dir,
                                            lambda o, v=v: o.in_view(v), sensors=(v,)), 0)
                            for v in (0, 1)}
        else:
            both = build_scene(spec, self.rig, base_dir, lambda o: True, sensors=(0, 1))
            self._render = {0: (both, 0), 1: (both, 1)}
        has_particles = any(_is_particle(o) for o in spec.objects)
        volumetric = spec.fog is not None and spec.fog.mode == "volumetric"
        if has_particles or volumetric or per_view:
            solid = build_scene(spec, self.rig, base_dir, lambda o: not _is_particle(o))
        else:
            solid = self._render[0][0]
        self.caster = RayCaster(solid, keys)
        self.particles: dict[int, RayCaster | None] = {0: None, 1: None}
        for v in (0, 1):
            if any(_is_particle(o) and o.in_view(v) for o in spec.objects):
                scene = build_scene(spec, self.rig, base_dir,
                                    lambda o, v=v: _is_particle(o) and o.in_view(v),
                                    lights=False)
                self.particles[v] = RayCaster(scene, keys)
        self.table = SurfaceTable.from_spec(spec)
        self._aov_integrator = None  # built on first use (render_aovs)

    def render_view(self, view: int, spp: int | None = None) -> np.ndarray:
        """(H, W, 3) float32 linear RGB radiance of view 0 (left) or 1 (right)."""
        mi = mitsuba()
        scene, sensor = self._render[view]
        spp = spp or self.spec.render.spp
        img = mi.render(scene, sensor=sensor, spp=spp, seed=2 * self.spec.render.seed + view)
        return np.array(img, dtype=np.float32)[..., :3]

    def render_aovs(self, view: int, spp: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(albedo, normal) of view 0/1 for the denoiser, each (H, W, 3) float32.

        Mitsuba's ``aov`` integrator on its own (``albedo``: the first hit's diffuse
        reflectance, 0 on the sky and on purely specular BSDFs; ``sh_normal``: its world
        space shading normal, 0 on the sky), rendered with the radiance's sensor, spp and
        seed, so its pixels average the same sub-pixel positions as the radiance. A
        separate pass, not the ``aov`` integrator wrapping the path integrator: that
        would trace every path twice (Mitsuba 3.5+ renders the inner integrator and the
        AOV pass apart) and the radiance is bit-identical either way.
        """
        mi = mitsuba()
        if self._aov_integrator is None:
            self._aov_integrator = mi.load_dict({"type": "aov",
                                                 "aovs": "albedo:albedo,nn:sh_normal"})
        scene, sensor = self._render[view]
        img = mi.render(scene, sensor=sensor, integrator=self._aov_integrator,
                        spp=spp or self.spec.render.spp, seed=2 * self.spec.render.seed + view)
        img = np.array(img, dtype=np.float32)
        return img[..., 0:3], img[..., 3:6]

    def denoised(self, view: int, radiance: np.ndarray, spp: int | None = None) -> np.ndarray:
        """``radiance`` of ``view`` (from :meth:`render_view` with the same ``spp``) after
        ``render.denoise``: unchanged for ``off``; for ``oidn``, :func:`render.denoise.denoise`
        with this view's own AOVs."""
        if self.spec.render.denoise == "off":
            return radiance
        return denoise(radiance, *self.render_aovs(view, spp))

    def truth(self, view: int) -> ViewTruth:
        """Ground truth of ``view`` for the nominal rig (what a perfect rig would give;
        the rig itself when it is not miscalibrated)."""
        return view_truth(self.caster, self.rig.nominal(), view, self.table,
                          self.particles[view], self.spec.fog)

    def flow(self) -> np.ndarray | None:
        """``flow0`` (H, W, 3) float32 under the true geometry
        (:func:`render.truth.correspondence_flow`), or None for a perfect rig."""
        if self.rig.miscalibration is None:
            return None
        return correspondence_flow(self.caster, self.rig)

    def imaged(self, truths: tuple[ViewTruth, ViewTruth]) -> tuple[ViewTruth, ViewTruth]:
        """``truths`` as the images see them, for developing (fog compositing): for a
        miscalibrated rig with fog, the right view's transmittance along the true right
        camera's rays; otherwise ``truths`` unchanged."""
        if self.rig.miscalibration is None or self.spec.fog is None:
            return truths
        t1 = view_transmittance(self.caster, self.rig, 1, self.spec.fog)
        return truths[0], replace(truths[1], transmittance=t1)
