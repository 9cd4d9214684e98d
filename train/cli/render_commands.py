"""The commands that render and handle corpora: ``render``, ``stress``, ``generate``,
``preview``, ``check`` and ``export`` (over :mod:`render.api` and :mod:`render.corpus`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from render.names import BACKENDS, DEFAULT_BACKEND, ENGINES, LAYOUTS
from scenes.errors import SpecError
from scenes.suite_names import SUITE_NAMES
from train.cli.arguments import positive_int


def _cmd_render(args: argparse.Namespace) -> int:
    from render.api import render_file
    from render.options import RenderOptions

    stats = render_file(args.scene, args.out, RenderOptions(
        backend=args.backend, spp=args.spp, overwrite=args.force,
        linear_exr=args.linear_exr, clean_pass=args.clean_pass))
    total = stats.build_s + stats.images_s + stats.truth_s + stats.write_s
    print(f"wrote {args.out} ({stats.variant}: {total:.2f} s, images {stats.images_s:.2f} s, "
          f"ground truth {stats.truth_s:.2f} s)")
    return 0


def _with_progress(label: str, run) -> dict[str, int]:
    """Run ``run(progress_callback)`` under a progress bar with pairs/min and ETA."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"),
               TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(label, total=None, rate="")
        start = time.perf_counter()
        first: list[int] = []

        def update(i: int, n: int) -> None:
            first.append(i)  # the first report includes skipped samples
            rendered = i - first[0] + 1
            minutes = (time.perf_counter() - start) / 60
            bar.update(task, completed=i, total=n, rate=f"{rendered / minutes:.1f} pairs/min")

        return run(update)


def _report(out: Path, counts: dict[str, int]) -> int:
    print(f"{out}: {counts['done']} rendered, {counts['skipped']} already done, "
          f"{counts['failed']} failed")
    return 1 if counts["failed"] else 0


def _cmd_stress(args: argparse.Namespace) -> int:
    from render.api import render_stress

    return _report(args.out, _with_progress(f"stress {args.suite}", lambda cb: render_stress(
        args.suite, args.out, args.width, args.height, args.spp, args.seed, args.workers, cb)))


def _cmd_generate(args: argparse.Namespace) -> int:
    from render.api import generate

    shards = None
    if args.shards is not None:  # packed as samples finish, from the manifest
        from render.corpus.shards import CorpusShards

        shards = CorpusShards(args.out, args.shards, args.shard_size, args.n)
    elif args.shard_size is not None:
        raise SpecError("--shard-size: only with --shards")

    def run(bar_update):
        def progress(i: int, n: int) -> None:  # called after each manifest line
            if shards is not None:
                shards.update()
            bar_update(i, n)

        return generate(args.config, args.out, args.n, args.seed, args.spp, args.workers,
                        args.engine, args.ray_address, args.backend, progress=progress,
                        focus=args.focus)

    counts = _with_progress(f"generate {args.config.name}", run)
    if shards is not None:
        index = shards.finish()
        print(f"{args.shards}: {len(index['shards'])} shards, {index['samples']} samples"
              + ("" if index["complete"] else " (incomplete: run again to finish)"))
    return _report(args.out, counts)


def _cmd_preview(args: argparse.Namespace) -> int:
    from render.corpus.preview import preview_dataset

    shown = preview_dataset(args.dataset, args.out, args.n)
    print(f"wrote {args.out} ({shown} samples)")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from render.corpus.check import check_dataset
    from render.corpus.shards import check_shard_set, is_shard_set

    shards = is_shard_set(args.dataset)  # then L/R and warp are of each shard's 1st sample
    if shards:
        (checks, index), failed = check_shard_set(args.dataset), []
    else:
        checks, failed = check_dataset(args.dataset)
    table = Table(title=f"check {args.dataset}")
    for col in ("shard" if shards else "sample", "status", "L/R consistent",
                "warp error (levels)", "problems"):
        table.add_column(col)
    for c in checks:
        table.add_row(c.id, "ok" if c.ok else "BAD",
                      "-" if c.lr_fraction is None else f"{100 * c.lr_fraction:.2f} %",
                      "-" if c.warp_error is None else f"{c.warp_error:.2f}",
                      "; ".join(c.problems))
    for f in failed:
        table.add_row(f["id"], "FAILED", "-", "-", f.get("error", ""))
    Console(width=160).print(table)
    bad = sum(not c.ok for c in checks) + len(failed)
    if shards:
        print(f"{len(index['shards'])} shards checked ({index['samples']} samples, "
              f"{'complete' if index['complete'] else 'incomplete'}), {bad} bad")
    else:
        print(f"{len(checks)} samples checked, {bad} bad")
    return 1 if bad else 0


def _cmd_export(args: argparse.Namespace) -> int:
    from render.corpus.export import export_dataset

    if args.shard_size is not None and args.layout != "webdataset":
        raise SpecError("--shard-size: only with --layout webdataset")
    count = export_dataset(args.dataset, args.layout, args.out, args.test_fraction,
                           args.shard_size)
    print(f"wrote {args.out}: {count} samples in the {args.layout} layout")
    if args.layout == "sceneflow" and count and not (Path(args.out) / "frames_cleanpass").is_dir():
        print("note: no frames_cleanpass (the samples kept no clean pass: generate with "
              "sensor: {clean_pass: true}); read the final pass (pass_name='final')")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the render commands' subparsers on ``sub``."""
    p = sub.add_parser("render", help="render one scene file into a sample folder")
    p.add_argument("scene", type=Path, help="scene description (.json or .yaml)")
    p.add_argument("--out", type=Path, required=True, help="sample folder to create")
    p.add_argument("--spp", type=positive_int, help="samples per pixel (overrides the scene)")
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    p.add_argument("--linear-exr", action="store_true", help="also write linear im*.exr")
    p.add_argument("--clean-pass", action="store_true",
                   help="also write im*_clean.png (before sensor noise, vignetting, JPEG)")
    p.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                   help="image renderer (ground truth always from the exact ray caster)")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("stress", help="render a stress-test suite as a dataset folder")
    p.add_argument("--suite", required=True, help=f"{', '.join(SUITE_NAMES)} or all")
    p.add_argument("--out", type=Path, required=True, help="dataset folder (resumable)")
    p.add_argument("--width", type=positive_int, default=320)
    p.add_argument("--height", type=positive_int, default=240)
    p.add_argument("--spp", type=positive_int, help="samples per pixel (default per suite)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=positive_int, default=1, help="parallel renderers")
    p.set_defaults(func=_cmd_stress)

    p = sub.add_parser("generate", help="render a corpus from a family config (resumable)")
    p.add_argument("config", type=Path, help="family YAML, e.g. configs/families/flying.yaml")
    p.add_argument("--out", type=Path, required=True, help="dataset folder")
    p.add_argument("-n", type=positive_int, default=8, help="number of samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--spp", type=positive_int, help="samples per pixel (overrides the config)")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel renderers")
    p.add_argument("--engine", choices=ENGINES, default=ENGINES[0])
    p.add_argument("--ray-address", help="an existing Ray cluster (default: start a local one)")
    p.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                   help="image renderer (ground truth always from the exact ray caster)")
    p.add_argument("--shards", type=Path, metavar="DIR", help="also pack the samples into "
                   "webdataset tar shards in DIR as they finish (resumable)")
    p.add_argument("--shard-size", type=positive_int, help="samples per shard (default 100)")
    p.add_argument("--focus", type=Path, metavar="METRICS.json", help="reweight the config "
                   "toward the mask classes with the highest error in this metrics.json of "
                   "`evaluate` (docs/focus.md)")
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("preview", help="contact sheet and disparity histogram of a dataset")
    p.add_argument("dataset", type=Path)
    p.add_argument("--out", type=Path, required=True, help="PNG to write")
    p.add_argument("-n", type=positive_int, default=16, help="samples to show")
    p.set_defaults(func=_cmd_preview)

    p = sub.add_parser("check", help="verify files, hashes, shapes and ground-truth QA "
                       "(of a dataset folder or a shard set)")
    p.add_argument("dataset", type=Path)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("export", help="write a dataset in the SceneFlow, Middlebury or "
                       "KITTI layout, or as webdataset tar shards")
    p.add_argument("dataset", type=Path)
    p.add_argument("--layout", required=True, choices=LAYOUTS)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--test-fraction", type=float, default=0.1,
                   help="sceneflow: share of samples (the last by index) in the TEST split, "
                   "in [0, 1); at least one when there are >= 2 samples (default 0.1)")
    p.add_argument("--shard-size", type=positive_int,
                   help="webdataset: samples per shard (default 100)")
    p.set_defaults(func=_cmd_export)
