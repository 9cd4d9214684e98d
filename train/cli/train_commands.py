"""The commands over the trainer and the real-data tools: ``train``, ``evaluate``,
``predict``, ``demo``, ``stats`` and ``fit-camera``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from scenes.errors import SpecError
from train.cli.arguments import positive_int
from train.formats import FORMATS, STREAMED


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


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the training and real-data commands' subparsers on ``sub``."""
    p = sub.add_parser("train", help="train MoCha-V2 (resumes from OUT/checkpoints/last.pt; "
                       "multi-GPU / multi-node under torchrun)")
    p.add_argument("config", type=Path, help="training YAML, e.g. configs/train/small.yaml")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config value, e.g. --set optim.steps=100 (repeatable)")
    p.add_argument("--no-resume", action="store_true", help="start over even if a "
                   "checkpoint exists")
    p.add_argument("--stop-at", type=positive_int, help="stop after this step (resumable)")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="metrics of a checkpoint (or SGBM) on a data set")
    p.add_argument("--checkpoint", type=Path, help="training checkpoint (.pt)")
    p.add_argument("--method", choices=("model", "sgbm"), default="model")
    p.add_argument("--data", type=Path, help="data folder (not with --format builtin)")
    p.add_argument("--format", required=True, choices=[f for f in FORMATS if f not in STREAMED],
                   help="layout of --data; builtin: the real Middlebury pair in scikit-image")
    p.add_argument("--out", type=Path, default=Path("evaluation"),
                   help="folder for metrics.json and metrics.md")
    p.add_argument("--iters", type=positive_int, help="update iterations (default: config)")
    p.add_argument("--max-disp", type=positive_int, default=192,
                   help="SGBM search range for samples whose format states no ndisp")
    p.add_argument("--limit", type=positive_int, help="evaluate the first N samples only")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("predict", help="disparity (and depth) of one image pair")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("left", type=Path)
    p.add_argument("right", type=Path)
    p.add_argument("--calib", type=Path, help="calib.json or Middlebury calib.txt")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--iters", type=positive_int)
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
    p.add_argument("--limit", type=positive_int, help="pairs per data set")
    p.add_argument("--no-builtin", action="store_true",
                   help="leave out the built-in Middlebury Motorcycle reference")
    p.set_defaults(func=_cmd_stats)

    p = sub.add_parser("fit-camera", help="fit the rig and sensor model to real pairs: a "
                       "camera.yaml for the family configs' camera key (docs/realism.md)")
    p.add_argument("--real", required=True, metavar="DIR[:FORMAT]",
                   help="real pairs (MiddEval3, KITTI 2012/2015, ETH3D, SceneFlow, ours; "
                   "FORMAT guessed when omitted)")
    p.add_argument("--out", type=Path, required=True, help="camera YAML to write")
    p.add_argument("--limit", type=positive_int, help="use the first N pairs only")
    p.add_argument("--family", type=Path, metavar="CONFIG",
                   help="family config whose pilot renders through the camera set its "
                   "sharpening and noise level (the config you will generate with)")
    p.add_argument("--pilots", type=positive_int,
                   help="pilot samples of --family (default: train.fit_camera.PILOTS)")
    p.add_argument("--spp", type=positive_int,
                   help="samples per pixel of the pilots (default: the config's)")
    p.set_defaults(func=_cmd_fit_camera)
