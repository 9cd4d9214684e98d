"""The Cycles backend (Blender's bpy, in-process): SceneSpec -> left/right images + Z pass.

``CyclesRenderer(spec).render_view(view, spp)`` implements
:class:`render.backends.ImageBackend` as :class:`render.mitsuba.renderer.MitsubaRenderer`
does (same linear RGB radiance); ground truth still comes from the exact ray caster
(:func:`render.pipeline.ground_truth`). The scene mapping is in :mod:`render.cycles.scene`.

Render settings: CPU, ``spp`` samples without adaptive sampling, clamping or glossy
filtering, and without denoising unless ``render.denoise`` is ``oidn``: then Cycles' own
OpenImageDenoise (CPU, albedo and normal guides, accurate prefilter, high quality) denoises
each view's Combined pass, as :func:`render.imaging.denoise.denoise` does for Mitsuba (not for the
depth render); seed ``2 * render.seed + view`` (as Mitsuba, modulo 2^31 - 1); a one-pixel
box pixel filter; path length: Mitsuba's ``max_depth`` counts the camera segment and the light
segment, Cycles' ``max_bounces`` counts neither, so ``max_bounces = max_depth - 2``
(at least 0); view transform "Standard", and the image is read as float from an
OpenEXR file, so it is scene-linear (Linear Rec.709 = Mitsuba's linear sRGB).

Depth: Cycles' Z pass is, for perspective cameras, the planar camera-space depth
(distance along the optical axis: our camera z, not the ray length; the tests check
this against the ray caster), taken from the first sample of each pixel. The depth
render therefore uses one sample and the narrowest pixel filter Cycles allows (0.01 px),
so its single ray goes through the pixel centre (within 0.005 px). Misses are +inf.

Measured against Mitsuba (tests/test_cycles.py, same scenes and spp): mean brightness
within 2-7 %, Cycles darker on rough diffuse surfaces (Blender's Principled diffuse is
Lambertian, Mitsuba's principled adds Disney's retro-reflection); the Z pass within
3e-4 relative of the exact depth off edges.

Blender is one session per process (:mod:`render.cycles.session`): a renderer rebuilds its
scene whenever someone else (another renderer, an asset import) used the session.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from render.cycles.scene import CLIP_END, BlenderScene, build_scene
from render.cycles.session import blender, fresh_session, owns, quiet
from render.io import read_exr
from render.sample_assets import SampleAssets
from scenes.spec import SceneSpec

#: The narrowest pixel filter Cycles accepts (pixels): depth rays at the pixel centre.
POINT_FILTER_WIDTH = 0.01
_LAYER = "ViewLayer"


class CyclesRenderer:
    """Renders the views of one SceneSpec with Cycles (the Blender scene built on demand)."""

    def __init__(self, spec: SceneSpec, assets: SampleAssets | None = None):
        self.spec = spec
        self.assets = SampleAssets(spec) if assets is None else assets
        self._token = object()
        self._built: BlenderScene | None = None
        self._scene()  # build now, so that spec errors surface here

    def _scene(self) -> BlenderScene:
        if self._built is None or not owns(self._token):
            bpy = fresh_session(self._token)
            self._built = build_scene(bpy, self.spec, self.assets)
            self._configure(self._built.scene)
        return self._built

    def _configure(self, scene) -> None:
        scene.render.engine = "CYCLES"
        c = scene.cycles
        c.device = "CPU"
        c.use_adaptive_sampling = False
        c.use_denoising = False  # per render: see _render
        c.denoiser = "OPENIMAGEDENOISE"
        c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        c.denoising_prefilter = "ACCURATE"
        c.denoising_quality = "HIGH"
        c.denoising_use_gpu = False
        c.use_animated_seed = False
        c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
        c.blur_glossy = 0.0
        c.pixel_filter_type = "BOX"
        bounces = max(0, self.spec.render.max_depth - 2)
        c.max_bounces = c.diffuse_bounces = c.glossy_bounces = bounces
        c.transmission_bounces = c.volume_bounces = bounces
        c.transparent_max_bounces = self.spec.render.max_depth + 2  # panes, the fog ball
        r = scene.render
        r.resolution_x, r.resolution_y = self.assets.rig.width, self.assets.rig.height
        r.resolution_percentage = 100
        r.pixel_aspect_x = r.pixel_aspect_y = 1.0
        r.film_transparent = False
        r.use_compositing = r.use_sequencer = False
        fmt = r.image_settings
        fmt.media_type = "MULTI_LAYER_IMAGE"
        fmt.file_format = "OPEN_EXR_MULTILAYER"
        fmt.color_depth = "32"
        fmt.exr_codec = "ZIP"
        fmt.use_exr_interleave = True  # one part holding every pass (render.io reads part 0)
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.look = "None"
        scene.view_settings.exposure = 0.0
        scene.view_settings.gamma = 1.0
        scene.view_layers[_LAYER].use_pass_z = True

    def _render(self, view: int, samples: int, filter_width: float,
                geometry_only: bool) -> dict[str, np.ndarray]:
        """Render camera ``view``; the EXR channels by name, each (H, W) float32.

        ``geometry_only``: what the ground truth sees, for the Z pass: no particles, no
        fog ball, every surface opaque (a thin pane's Transparent BSDF would otherwise
        pass the Z pass on to what lies behind it), direct lighting only.
        """
        built = self._scene()
        scene, c = built.scene, built.scene.cycles
        scene.camera = built.cameras[view]
        for obj, spec_obj in built.objects:
            particle = geometry_only and spec_obj.is_particle
            obj.hide_render = particle or not spec_obj.in_view(view)
        if built.fog is not None:
            built.fog.hide_render = geometry_only
        scene.view_layers[_LAYER].material_override = built.opaque if geometry_only else None
        c.samples = samples
        c.seed = (2 * self.spec.render.seed + view) % (2**31 - 1)  # Blender takes an int32
        c.filter_width = filter_width
        c.use_denoising = self.spec.render.denoise == "oidn" and not geometry_only
        bounces = c.max_bounces
        if geometry_only:
            c.max_bounces = 0
        with tempfile.TemporaryDirectory(prefix="cycles_") as tmp:
            scene.render.filepath = str(Path(tmp) / "view.exr")
            try:
                with quiet():
                    blender().ops.render.render(write_still=True, scene=scene.name)
            finally:
                c.max_bounces = bounces
            return read_exr(Path(scene.render.filepath))

    def render_view(self, view: int, spp: int | None = None) -> np.ndarray:
        """(H, W, 3) float32 linear RGB radiance of view 0 (left) or 1 (right)."""
        ch = self._render(view, spp or self.spec.render.spp, 1.0, geometry_only=False)
        return np.stack([ch[f"{_LAYER}.Combined.{k}"] for k in "RGB"], -1).astype(np.float32)

    def denoised(self, view: int, radiance: np.ndarray, spp: int | None = None) -> np.ndarray:
        """``radiance`` as :meth:`render_view` returned it: Cycles applied ``render.denoise``
        itself (its OpenImageDenoise, see the module docstring)."""
        return radiance

    def depth_pass(self, view: int) -> np.ndarray:
        """(H, W) float32 camera-z depth in metres from Cycles' Z pass, +inf where no hit.

        Shows what the ground truth shows: particles and the fog ball are hidden.
        """
        ch = self._render(view, 1, POINT_FILTER_WIDTH, geometry_only=True)
        z = ch[f"{_LAYER}.Depth.Z"]
        return np.where(z < CLIP_END, z, np.inf).astype(np.float32)
