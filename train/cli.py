"""The ``mocha-synth`` console command: a thin layer over the Python APIs.

User mistakes (bad config values, missing files, invalid scenes) print one line
``error: ...`` naming what is wrong and exit with code 2; nothing half-written is left.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from render.names import BACKENDS, DEFAULT_BACKEND, ENGINES, LAYOUTS
from scenes.errors import SpecError
from scenes.suite_names import SUITE_NAMES
from train.formats import FORMATS, STREAMED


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


def _cmd_train(args: argparse.Namespace) -> int:
    from train.config import load_train_config
    from train.loop import train

    cfg = load_train_config(args.config, args.set or [])
    result = train(cfg, args.out, resume=not args.no_resume, stop_at=args.stop_at)
    if os.environ.get("RANK", "0") == "0":
        print(f"{args.out}: step {result['step']}, parameters {result['parameters_sha256'][:16]}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from train.evaluate import ModelMethod, SGBMMethod, evaluate, load_model, write_report

    if args.method == "model":
        if args.checkpoint is None:
            raise SpecError("--checkpoint: required with --method model")
        method = ModelMethod(load_model(args.checkpoint), args.iters)
    else:
        method = SGBMMethod(args.max_disp)
    result = evaluate(method, args.data, args.format, args.limit)
    write_report({args.method: result}, args.out)
    b = result["benchmark"]
    value = "-" if b["value"] is None else f"{b['value']:.4f}"
    print(f"{args.method} on {result['data']} ({args.format}, {result['samples']} samples): "
          f"{b['metric']} ({b['region']}) = {value}; tables in {args.out}/metrics.md")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from train.evaluate import load_model, predict_pair

    files = predict_pair(load_model(args.checkpoint), args.left, args.right, args.calib,
                         args.out, args.iters)
    print(f"wrote {args.out}: {', '.join(files.values())}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from train.demo import run_demo
    from train.evaluate import parse_real

    run_demo(args.out, quick=args.quick, real=[parse_real(text) for text in args.real],
             focus=args.focus_round)
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    from train.stats import markdown_table, resolve_datasets, run_stats

    result = run_stats(resolve_datasets(args.dataset, args.datasets or []), args.out,
                       args.limit, builtin=not args.no_builtin)
    print(markdown_table(result), end="")
    print(f"wrote {args.out / 'stats.json'} and {args.out / 'stats.png'}")
    return 0


def _cmd_fit_camera(args: argparse.Namespace) -> int:
    from train.evaluate import parse_real
    from train.fit_camera import fit_camera, write_camera

    folder, fmt = parse_real(args.real)
    camera = fit_camera(folder, fmt, args.limit, log=print, family=args.family,
                        pilots=args.pilots, spp=args.spp)
    write_camera(camera, args.out)
    print(f"wrote {args.out}")
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    from render.doctor import doctor_report

    for line in doctor_report():
        print(line)
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mocha-synth", description="Synthetic stereo data with exact ground truth, "
        "and a MoCha-V2 trainer.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("render", help="render one scene file into a sample folder")
    p.add_argument("scene", type=Path, help="scene description (.json or .yaml)")
    p.add_argument("--out", type=Path, required=True, help="sample folder to create")
    p.add_argument("--spp", type=_positive_int, help="samples per pixel (overrides the scene)")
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
    p.add_argument("--width", type=_positive_int, default=320)
    p.add_argument("--height", type=_positive_int, default=240)
    p.add_argument("--spp", type=_positive_int, help="samples per pixel (default per suite)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=_positive_int, default=1, help="parallel renderers")
    p.set_defaults(func=_cmd_stress)

    p = sub.add_parser("generate", help="render a corpus from a family config (resumable)")
    p.add_argument("config", type=Path, help="family YAML, e.g. configs/families/flying.yaml")
    p.add_argument("--out", type=Path, required=True, help="dataset folder")
    p.add_argument("-n", type=_positive_int, default=8, help="number of samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--spp", type=_positive_int, help="samples per pixel (overrides the config)")
    p.add_argument("--workers", type=_positive_int, default=1, help="parallel renderers")
    p.add_argument("--engine", choices=ENGINES, default=ENGINES[0])
    p.add_argument("--ray-address", help="an existing Ray cluster (default: start a local one)")
    p.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                   help="image renderer (ground truth always from the exact ray caster)")
    p.add_argument("--shards", type=Path, metavar="DIR", help="also pack the samples into "
                   "webdataset tar shards in DIR as they finish (resumable)")
    p.add_argument("--shard-size", type=_positive_int, help="samples per shard (default 100)")
    p.add_argument("--focus", type=Path, metavar="METRICS.json", help="reweight the config "
                   "toward the mask classes with the highest error in this metrics.json of "
                   "`evaluate` (docs/focus.md)")
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("preview", help="contact sheet and disparity histogram of a dataset")
    p.add_argument("dataset", type=Path)
    p.add_argument("--out", type=Path, required=True, help="PNG to write")
    p.add_argument("-n", type=_positive_int, default=16, help="samples to show")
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
    p.add_argument("--shard-size", type=_positive_int,
                   help="webdataset: samples per shard (default 100)")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("train", help="train MoCha-V2 (resumes from OUT/checkpoints/last.pt; "
                       "multi-GPU / multi-node under torchrun)")
    p.add_argument("config", type=Path, help="training YAML, e.g. configs/train/small.yaml")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config value, e.g. --set optim.steps=100 (repeatable)")
    p.add_argument("--no-resume", action="store_true", help="start over even if a "
                   "checkpoint exists")
    p.add_argument("--stop-at", type=_positive_int, help="stop after this step (resumable)")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="metrics of a checkpoint (or SGBM) on a data set")
    p.add_argument("--checkpoint", type=Path, help="training checkpoint (.pt)")
    p.add_argument("--method", choices=("model", "sgbm"), default="model")
    p.add_argument("--data", type=Path, help="data folder (not with --format builtin)")
    p.add_argument("--format", required=True, choices=[f for f in FORMATS if f not in STREAMED],
                   help="layout of --data; builtin: the real Middlebury pair in scikit-image")
    p.add_argument("--out", type=Path, default=Path("evaluation"),
                   help="folder for metrics.json and metrics.md")
    p.add_argument("--iters", type=_positive_int, help="update iterations (default: config)")
    p.add_argument("--max-disp", type=_positive_int, default=192,
                   help="SGBM search range for samples whose format states no ndisp")
    p.add_argument("--limit", type=_positive_int, help="evaluate the first N samples only")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("predict", help="disparity (and depth) of one image pair")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("left", type=Path)
    p.add_argument("right", type=Path)
    p.add_argument("--calib", type=Path, help="calib.json or Middlebury calib.txt")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--iters", type=_positive_int)
    p.set_defaults(func=_cmd_predict)

    p = sub.add_parser("demo", help="generate, train, evaluate and report on a CPU")
    p.add_argument("--out", type=Path, default=Path("out/demo"))
    p.add_argument("--real", action="append", default=[], metavar="DIR[:FORMAT]",
                   help="also evaluate on a real benchmark folder (MiddEval3, KITTI 2012/2015, "
                   "ETH3D two-view; FORMAT guessed when omitted; repeatable)")
    p.add_argument("--quick", action="store_true", help="tiny sizes (CI): same path, minutes")
    p.add_argument("--focus-round", action="store_true", help="a second round: generate data "
                   "focused on the classes with the highest held-out error (generate --focus), "
                   "train on, report per-class errors before and after")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("stats", help="image statistics of a corpus against real references")
    p.add_argument("dataset", type=Path, help="the corpus (format ours unless --format follows)")
    p.add_argument("--reference", dest="datasets", action="append", metavar="DIR[:FORMAT]",
                   type=lambda text: ("reference", text),
                   help="a reference data set (repeatable; the built-in pair is always one)")
    p.add_argument("--format", dest="datasets", action="append", metavar="FORMAT",
                   type=lambda text: ("format", text), help="layout of the --reference "
                   "before it (of DATASET when first): middlebury, kitti, eth3d, ours, ...")
    p.add_argument("--out", type=Path, default=Path("stats"),
                   help="folder for stats.json and stats.png")
    p.add_argument("--limit", type=_positive_int, help="pairs per data set")
    p.add_argument("--no-builtin", action="store_true",
                   help="leave out the built-in Middlebury Motorcycle reference")
    p.set_defaults(func=_cmd_stats)

    p = sub.add_parser("fit-camera", help="fit the rig and sensor model to real pairs: a "
                       "camera.yaml for the family configs' camera key (docs/realism.md)")
    p.add_argument("--real", required=True, metavar="DIR[:FORMAT]",
                   help="real pairs (MiddEval3, KITTI 2012/2015, ETH3D, SceneFlow, ours; "
                   "FORMAT guessed when omitted)")
    p.add_argument("--out", type=Path, required=True, help="camera YAML to write")
    p.add_argument("--limit", type=_positive_int, help="use the first N pairs only")
    p.add_argument("--family", type=Path, metavar="CONFIG",
                   help="family config whose pilot renders through the camera set its "
                   "sharpening and noise level (the config you will generate with)")
    p.add_argument("--pilots", type=_positive_int,
                   help="pilot samples of --family (default: train.fit_camera.PILOTS)")
    p.add_argument("--spp", type=_positive_int,
                   help="samples per pixel of the pilots (default: the config's)")
    p.set_defaults(func=_cmd_fit_camera)

    p = sub.add_parser("doctor", help="report libLLVM, Mitsuba variants, bpy and torch")
    p.set_defaults(func=_cmd_doctor)
    return parser


def _absolute_paths(args: argparse.Namespace) -> None:
    """Resolve every path argument once, against the working directory, so nothing
    downstream (e.g. a config the demo writes) resolves a relative path a second time."""
    for name, value in vars(args).items():
        if isinstance(value, Path):
            setattr(args, name, value.absolute())
        elif isinstance(value, list) and value and all(isinstance(v, Path) for v in value):
            setattr(args, name, [v.absolute() for v in value])


#: ``--out`` of the commands whose APIs do not check it themselves (render, generate,
#: stress and export do): a file to write, or a folder that may exist and is written into.
OUT_CHECKS = {"preview": "file", "fit-camera": "file", "train": "folder", "evaluate": "folder",
              "predict": "folder", "demo": "folder"}


def check_out(args: argparse.Namespace) -> None:
    """Fail before any work when ``args.out`` cannot be written (:mod:`render.paths`)."""
    from render.paths import check_output_file, check_output_folder

    kind = OUT_CHECKS.get(args.command)
    if kind == "file":
        check_output_file(args.out)
    elif kind == "folder":
        check_output_folder(args.out, resumable=True)


def os_error_line(exc: OSError) -> str:
    """``<path>: <reason>`` of a failed file operation (permission, disk full, ...)."""
    reason = exc.strerror or str(exc).splitlines()[0] or type(exc).__name__
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    return ": ".join([" -> ".join(paths), reason] if paths else [reason])


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _absolute_paths(args)
    try:
        check_out(args)
        return args.func(args)
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
