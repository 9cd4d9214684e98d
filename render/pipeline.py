"""One sample, end to end: images from a backend, exact ground truth, development, files.

The corpus engines (:mod:`render.corpus.engines`) and the ``render`` command call
:func:`render_sample`; it imports nothing of them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from render.backends import image_backend
from render.imaging.develop import develop
from render.io import recording_digests
from render.mitsuba.env import choose_variant
from render.mitsuba.geometry import mitsuba_ground_truth
from render.options import DEFAULT_OPTIONS, RenderOptions
from render.paths import check_output_folder
from render.sample_assets import SampleAssets
from render.sample_folder import atomic_folder, write_sample_files
from render.truth.ground_truth import GroundTruth
from scenes.spec import SceneSpec


@dataclass(frozen=True)
class RenderStats:
    """Timings of one stereo pair, seconds (``images_s`` includes developing), and the
    sha256 of each file written (path relative to the sample folder -> hex digest)."""

    variant: str
    build_s: float
    images_s: float
    truth_s: float
    write_s: float
    files: dict[str, str]


def ground_truth(spec: SceneSpec, assets: SampleAssets | None = None,
                 images=None) -> GroundTruth:
    """The exact ground truth of ``spec`` (Mitsuba ray casting), with the sample's
    ``assets`` (its rig, and meshes resolved from its ``base_dir``; a fresh
    :class:`~render.sample_assets.SampleAssets` of ``spec`` without a base folder when
    None). ``images``, the sample's image backend, lends its scene where that is exactly
    the truth's geometry (:attr:`render.mitsuba.renderer.MitsubaRenderer.solid_scene`)."""
    assets = SampleAssets(spec) if assets is None else assets
    return mitsuba_ground_truth(spec, assets, getattr(images, "solid_scene", None))


def render_sample(spec: SceneSpec, out: Path, options: RenderOptions = DEFAULT_OPTIONS,
                  base_dir: Path | None = None) -> RenderStats:
    """Render ``spec`` into the sample folder ``out`` (created atomically).

    Args:
        spec: the validated scene.
        out: the sample folder to create (im0.png, disp0.pfm, ... directly inside).
        options: the backend, spp override, which optional files to write and whether
            to replace an existing ``out`` (:class:`render.options.RenderOptions`).
        base_dir: folder that relative mesh and image texture paths are resolved from.

    ``out`` is checked (writable, and new unless ``options.overwrite``) before any
    rendering. The rig, textures and meshes are made once for all of the sample's scenes
    (:class:`render.sample_assets.SampleAssets`).
    """
    out = check_output_folder(out, options.overwrite)
    spec = spec.with_spp(options.spp)
    t0 = time.perf_counter()
    assets = SampleAssets(spec, base_dir)
    images_from = image_backend(options.backend, spec, assets)
    truth = ground_truth(spec, assets, images_from)
    t1 = time.perf_counter()
    linear = (images_from.render_view(0), images_from.render_view(1))
    linear = tuple(images_from.denoised(v, x) for v, x in enumerate(linear))
    t2 = time.perf_counter()
    truths = (truth.truth(0), truth.truth(1))
    flow = truth.flow()  # None for a perfect rig
    t3 = time.perf_counter()
    images, linear, clean = develop(spec, assets.rig, linear, truth.imaged(truths),
                                    options.clean_pass)
    t4 = time.perf_counter()
    files: dict[str, str] = {}

    def fill(tmp: Path) -> None:
        with recording_digests() as digests:
            write_sample_files(tmp, spec, assets, images, truths,
                               linear if options.linear_exr else None, flow, clean)
        files.update({p.relative_to(tmp).as_posix(): h for p, h in digests.items()})

    atomic_folder(out, fill, overwrite=options.overwrite)
    t5 = time.perf_counter()
    # developing (fog, exposure, sensor) counts with the images
    return RenderStats(choose_variant().variant, t1 - t0, t2 - t1 + t4 - t3, t3 - t2, t5 - t4,
                       dict(sorted(files.items())))
