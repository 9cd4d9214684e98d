"""Python API of the render-side commands (the CLI is a thin layer over these).

One sample is :func:`render.pipeline.render_sample`; corpora go through
:mod:`render.corpus.engines`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from render.corpus.engines import FamilyJob, SceneJob, run_corpus
from render.names import DEFAULT_BACKEND
from render.options import DEFAULT_OPTIONS, RenderOptions
from render.paths import check_output_folder
from render.pipeline import RenderStats, render_sample
from scenes.errors import SpecError
from scenes.families import load_family_config
from scenes.families.focus import focus_config
from scenes.photos import pool_fingerprint
from scenes.spec import SceneSpec
from scenes.stress import default_rig, suite_cases
from scenes.suite_names import SUITE_NAMES


def render_file(scene_path: Path, out: Path,
                options: RenderOptions = DEFAULT_OPTIONS) -> RenderStats:
    """``mocha-synth render``: load a JSON/YAML scene file and render it into ``out`` with
    ``options`` (:func:`render.pipeline.render_sample`)."""
    scene_path = Path(scene_path)
    spec = SceneSpec.load(scene_path)
    return render_sample(spec, out, options, scene_path.parent.resolve())


def render_stress(suite: str, out: Path, width: int = 320, height: int = 240,
                  spp: int | None = None, seed: int = 0, workers: int = 1,
                  progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """``mocha-synth stress``: render a stress suite (or ``all``) as a dataset folder."""
    if suite not in (*SUITE_NAMES, "all"):
        raise SpecError(f"--suite: unknown suite '{suite}' (choose from "
                        f"{', '.join([*SUITE_NAMES, 'all'])})")
    out = check_output_folder(out, resumable=True)
    rig = default_rig(width, height)
    jobs = [SceneJob(i, case.scene, {"family": f"stress/{name}", "suite": name,
                                     "case": case.name, "params": case.params})
            for i, (name, case) in enumerate(suite_cases(suite, rig, seed))]
    meta = {"kind": "stress", "seed": seed,
            "config": {"suite": suite, "width": width, "height": height, "spp": spp}}
    return run_corpus(Path(out), jobs, meta, RenderOptions(spp=spp), workers=workers,
                      progress=progress)


def generate(config: Path, out: Path, n: int, seed: int = 0, spp: int | None = None,
             workers: int = 1, engine: str = "local", ray_address: str | None = None,
             backend: str = DEFAULT_BACKEND, size: tuple[int, int] | None = None,
             progress: Callable[[int, int], None] | None = None,
             focus: Path | None = None) -> dict[str, int]:
    """``mocha-synth generate``: ``n`` samples of a family config into a dataset folder.

    Sample ``i`` is a pure function of (config, seed, i); re-running the same command
    resumes. ``size`` = (width, height) renders the config's cameras at that resolution
    (:meth:`~scenes.families.config.FamilyConfigBase.at_size`: focal length, doffs and the
    disparity range scale with the width). ``focus``, a
    metrics file of ``evaluate``, reweights the config toward the classes with the
    highest error (:func:`scenes.families.focus.focus_config`); ``dataset.json`` then
    holds the focused config and, under ``focus``, the weights used. The samples are
    rendered with ``backend`` and ``spp`` and keep their clean pass where the config says
    ``sensor: {clean_pass: true}`` (:class:`render.options.RenderOptions`).
    """
    out = check_output_folder(out, resumable=True)
    cfg = load_family_config(config)
    if size is not None:
        cfg = cfg.at_size(*size)
    focused = None
    if focus is not None:
        cfg, focused = focus_config(cfg, focus)
    jobs = [FamilyJob(i, cfg, seed) for i in range(n)]
    options = RenderOptions(backend=backend, spp=spp, clean_pass=cfg.sensor.clean_pass)
    meta = {"kind": "corpus", "seed": seed, "config": cfg.model_dump(mode="json"),
            "spp_override": spp, "backend": backend}
    if cfg.textures is not None:  # resuming needs the same pool content
        meta["texture_pool"] = pool_fingerprint(cfg.textures.folder)
    if focused is not None:
        meta["focus"] = focused
    return run_corpus(Path(out), jobs, meta, options, workers, engine, ray_address, progress)
