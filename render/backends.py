"""The image backends: one interface, and the table of their names the CLI offers.

Both backends render the linear radiance of a sample's two views from the same
:class:`scenes.spec.SceneSpec`; the ground truth never comes from them but from the
exact ray caster (:mod:`render.truth`, :func:`render.pipeline.ground_truth`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol

import numpy as np

from render.names import BACKENDS
from scenes.errors import SpecError

if TYPE_CHECKING:
    from render.sample_assets import SampleAssets
    from scenes.spec import SceneSpec


class ImageBackend(Protocol):
    """Renders the views of one scene."""

    def render_view(self, view: int, spp: int | None = None) -> np.ndarray:
        """(H, W, 3) float32 linear RGB radiance of view 0 (left) or 1 (right), with
        ``spp`` samples per pixel (default: the scene's)."""

    def denoised(self, view: int, radiance: np.ndarray, spp: int | None = None
                 ) -> np.ndarray:
        """``radiance`` of ``view`` (from :meth:`render_view` at ``spp``) after the
        scene's ``render.denoise`` (unchanged for ``off``)."""


#: Each backend's renderer class, as (module, class): imported on first use, so that
#: choosing Mitsuba never imports bpy. Its keys are :data:`render.names.BACKENDS`.
_RENDERERS = {"mitsuba": ("render.mitsuba.renderer", "MitsubaRenderer"),
              "cycles": ("render.cycles.renderer", "CyclesRenderer")}


def image_backend(name: str, spec: SceneSpec,
                  assets: SampleAssets | None = None) -> ImageBackend:
    """The backend ``name`` (one of :data:`render.names.BACKENDS`) for ``spec``, its scene built
    (the rig, textures and meshes from ``assets``, whose ``base_dir`` resolves relative
    paths; a fresh :class:`~render.sample_assets.SampleAssets` of ``spec`` without one when
    None)."""
    if name not in _RENDERERS:
        raise SpecError(f"--backend: unknown backend '{name}' ({' or '.join(BACKENDS)})")
    module, cls = _RENDERERS[name]
    return getattr(importlib.import_module(module), cls)(spec, assets)
