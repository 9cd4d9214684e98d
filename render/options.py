"""How the samples of one run are rendered and written: one object, bound by the API.

:mod:`render.api` binds a run's choices (``--backend``, ``--spp``, ``--force``,
``--linear-exr``, ``--clean-pass``, or a family config's ``sensor: {clean_pass: true}``)
into one :class:`RenderOptions`; the corpus engines, their workers (it is pickled with
each pool or Ray worker) and :func:`render.pipeline.render_sample` take it whole.
"""

from __future__ import annotations

from dataclasses import dataclass

from render.names import DEFAULT_BACKEND


@dataclass(frozen=True)
class RenderOptions:
    """The per-run options of :func:`render.pipeline.render_sample`.

    Attributes:
        backend: one of :data:`render.names.BACKENDS` for the images; the ground truth
            always comes from the exact Mitsuba ray caster.
        spp: samples per pixel, overriding each scene's ``render.spp`` (None: the scene's).
        overwrite: replace an existing sample folder.
        linear_exr: also write im0.exr / im1.exr with the linear radiance.
        clean_pass: also write im0_clean.png / im1_clean.png, the same render before the
            sensor's noise, vignetting and JPEG (:func:`render.imaging.develop.develop`).
    """

    backend: str = DEFAULT_BACKEND
    spp: int | None = None
    overwrite: bool = False
    linear_exr: bool = False
    clean_pass: bool = False


#: Every option at its default (the signatures' default: a frozen, shared instance).
DEFAULT_OPTIONS = RenderOptions()
