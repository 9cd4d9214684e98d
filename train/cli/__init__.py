"""The ``mocha-synth`` console command: a thin layer over the Python APIs.

``main`` assembles the parser from the command groups (:mod:`train.cli.render_commands`,
:mod:`train.cli.train_commands`, :mod:`train.cli.install_commands`, each adding its
subcommands), checks ``--out`` and turns user mistakes into error lines. The package sits
under ``train/``, the top of the import graph (it imports render, scenes and train).

User mistakes (bad config values, missing files, invalid scenes) print one line
``error: ...`` naming what is wrong and exit with code 2; nothing half-written is left.
"""

from __future__ import annotations

import argparse
import sys

from scenes.errors import SpecError
from train.cli import install_commands, render_commands, train_commands
from train.cli.arguments import absolute_paths

#: The command groups, each registering its subcommands (in this order in ``--help``).
GROUPS = (render_commands, train_commands, install_commands)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mocha-synth", description="Synthetic stereo data with exact ground truth, "
        "and a MoCha-V2 trainer.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.add_commands(sub)
    return parser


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
    absolute_paths(args)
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
