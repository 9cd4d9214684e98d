"""The Mitsuba image backend: SceneSpec -> path-traced left/right linear radiance.

Implements :class:`render.backends.ImageBackend`. Its scene also serves the ground truth
where it holds exactly the truth's geometry (:attr:`MitsubaRenderer.solid_scene`,
:mod:`render.mitsuba.geometry`).
"""

from __future__ import annotations

import numpy as np

from render.imaging.denoise import denoise
from render.mitsuba.env import mitsuba
from render.mitsuba.geometry import solid_geometry_is_everything
from render.mitsuba.scene import SceneBsdfs, build_scene
from render.sample_assets import SampleAssets
from scenes.spec import SceneSpec


class MitsubaRenderer:
    """Builds the Mitsuba image scene(s) of one SceneSpec once; renders its views.

    Objects tagged ``view0`` / ``view1`` exist only in that camera's render (then each
    view has its own scene; otherwise one scene holds both cameras). The rig, textures
    and meshes come from ``assets`` (a fresh cache of ``spec`` when None), bitmaps and
    BSDFs are shared between scenes (:class:`render.mitsuba.scene.SceneBsdfs`;
    ``reference``: its mapping before BSDFs were shared, for the tests that compare
    with it).
    """

    def __init__(self, spec: SceneSpec, assets: SampleAssets | None = None,
                 reference: bool = False):
        self.spec = spec
        assets = SampleAssets(spec) if assets is None else assets
        bsdfs = SceneBsdfs(assets, reference=reference)
        if any(not (o.in_view(0) and o.in_view(1)) for o in spec.objects):
            self._render = {v: (build_scene(spec, assets, lambda o, v=v: o.in_view(v),
                                            sensors=(v,), bsdfs=bsdfs), 0)
                            for v in (0, 1)}
        else:
            both = build_scene(spec, assets, lambda o: True, sensors=(0, 1), bsdfs=bsdfs)
            self._render = {0: (both, 0), 1: (both, 1)}
        #: The image scene when it is exactly the ground truth's geometry, else None.
        self.solid_scene = (self._render[0][0] if solid_geometry_is_everything(spec)
                            and not bsdfs.tessellated else None)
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
        ``render.denoise``: unchanged for ``off``; for ``oidn``,
        :func:`render.imaging.denoise.denoise` with this view's own AOVs."""
        if self.spec.render.denoise == "off":
            return radiance
        return denoise(radiance, *self.render_aovs(view, spp))
