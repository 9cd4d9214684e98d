"""Python API of the render-side commands (the CLI is a thin layer over these)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from render.corpus import Job, run_corpus
from render.develop import develop
from render.mitsuba_backend import MitsubaRenderer
from render.mitsuba_env import choose_variant
from render.paths import check_output_folder
from render.sample import atomic_folder, write_sample_files
from scenes.errors import SpecError
from scenes.families import load_family_config
from scenes.families.focus import focus_config
from scenes.spec import SceneSpec
from scenes.stress import SUITES, default_rig, suite_cases


@dataclass(frozen=True)
class RenderStats:
    """Timings of one stereo pair, seconds."""

    variant: str
    build_s: float
    images_s: float
    truth_s: float
    write_s: float


def image_renderer(backend: str, spec: SceneSpec, base_dir: Path | None,
                   truth: MitsubaRenderer):
    """The renderer of the images: Mitsuba (the truth renderer itself) or Cycles."""
    if backend == "mitsuba":
        return truth
    if backend == "cycles":
        from render.cycles_backend import CyclesRenderer

        return CyclesRenderer(spec, base_dir)
    raise SpecError(f"--backend: unknown backend '{backend}' (mitsuba or cycles)")


def render_sample(spec: SceneSpec, out: Path, base_dir: Path | None = None,
                  spp: int | None = None, overwrite: bool = False,
                  linear_exr: bool = False, backend: str = "mitsuba") -> RenderStats:
    """Render ``spec`` into the sample folder ``out`` (created atomically).

    Args:
        spec: the validated scene.
        out: the sample folder to create (im0.png, disp0.pfm, ... directly inside).
        base_dir: folder that relative mesh paths are resolved from.
        spp: samples per pixel, overriding ``spec.render.spp``.
        overwrite: replace an existing ``out``.
        linear_exr: also write im0.exr / im1.exr with linear radiance.
        backend: ``mitsuba`` or ``cycles`` for the images; ground truth always comes
            from the exact Mitsuba ray caster.

    ``out`` is checked (writable, and new unless ``overwrite``) before any rendering.
    """
    out = check_output_folder(out, overwrite)
    spec = spec.with_spp(spp)
    t0 = time.perf_counter()
    renderer = MitsubaRenderer(spec, base_dir)
    images_from = image_renderer(backend, spec, base_dir, renderer)
    t1 = time.perf_counter()
    linear = (images_from.render_view(0), images_from.render_view(1))
    linear = tuple(images_from.denoised(v, x) for v, x in enumerate(linear))  # render.denoise
    t2 = time.perf_counter()
    truths = (renderer.truth(0), renderer.truth(1))
    flow = renderer.flow()  # None for a perfect rig
    t3 = time.perf_counter()
    images, linear = develop(spec, renderer.rig, linear, renderer.imaged(truths))
    t4 = time.perf_counter()
    atomic_folder(out, lambda tmp: write_sample_files(
        tmp, spec, renderer.rig, images, truths, linear if linear_exr else None, flow),
        overwrite=overwrite)
    t5 = time.perf_counter()
    # developing (fog, exposure, sensor) counts with the images
    return RenderStats(choose_variant().variant, t1 - t0, t2 - t1 + t4 - t3, t3 - t2, t5 - t4)


def render_file(scene_path: Path, out: Path, spp: int | None = None, overwrite: bool = False,
                linear_exr: bool = False, backend: str = "mitsuba") -> RenderStats:
    """``mocha-synth render``: load a JSON/YAML scene file and render it into ``out``."""
    scene_path = Path(scene_path)
    spec = SceneSpec.load(scene_path)
    return render_sample(spec, out, scene_path.parent.resolve(), spp, overwrite, linear_exr,
                         backend)


def render_stress(suite: str, out: Path, width: int = 320, height: int = 240,
                  spp: int | None = None, seed: int = 0, workers: int = 1,
                  progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """``mocha-synth stress``: render a stress suite (or ``all``) as a dataset folder."""
    if suite not in (*SUITES, "all"):
        raise SpecError(f"--suite: unknown suite '{suite}' (choose from "
                        f"{', '.join([*SUITES, 'all'])})")
    out = check_output_folder(out, resumable=True)
    rig = default_rig(width, height)
    jobs = [Job(i, "spec", {"scene": case.scene, "spp": spp},
                {"family": f"stress/{name}", "suite": name, "case": case.name,
                 "params": case.params})
            for i, (name, case) in enumerate(suite_cases(suite, rig, seed))]
    meta = {"kind": "stress", "seed": seed,
            "config": {"suite": suite, "width": width, "height": height, "spp": spp}}
    return run_corpus(Path(out), jobs, meta, workers=workers, progress=progress)


def generate(config: Path, out: Path, n: int, seed: int = 0, spp: int | None = None,
             workers: int = 1, engine: str = "local", ray_address: str | None = None,
             backend: str = "mitsuba", size: tuple[int, int] | None = None,
             progress: Callable[[int, int], None] | None = None,
             focus: Path | None = None) -> dict[str, int]:
    """``mocha-synth generate``: ``n`` samples of a family config into a dataset folder.

    Sample ``i`` is a pure function of (config, seed, i); re-running the same command
    resumes. ``size`` = (width, height) overrides the config's image size. ``focus``, a
    metrics file of ``evaluate``, reweights the config toward the classes with the
    highest error (:func:`scenes.families.focus.focus_config`); ``dataset.json`` then
    holds the focused config and, under ``focus``, the weights used.
    """
    out = check_output_folder(out, resumable=True)
    cfg = load_family_config(config)
    if size is not None:
        cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(
            update={"width": size[0], "height": size[1]})})
    focused = None
    if focus is not None:
        cfg, focused = focus_config(cfg, focus)
    payload = {"config": cfg.model_dump(mode="json"), "seed": seed, "spp": spp}
    jobs = [Job(i, "family", payload, {}) for i in range(n)]
    meta = {"kind": "corpus", "seed": seed, "config": cfg.model_dump(mode="json"),
            "spp_override": spp, "backend": backend}
    if focused is not None:
        meta["focus"] = focused
    return run_corpus(Path(out), jobs, meta, workers, engine, ray_address, backend, progress)
