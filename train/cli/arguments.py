"""What the command modules share about arguments: the ``positive_int`` type and the
resolution of path arguments."""

from __future__ import annotations

import argparse
from pathlib import Path


def positive_int(text: str) -> int:
    """The argparse type of counts and sizes: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def absolute_paths(args: argparse.Namespace) -> None:
    """Resolve every path argument once, against the working directory, so nothing
    downstream (e.g. a config the demo writes) resolves a relative path a second time."""
    for name, value in vars(args).items():
        if isinstance(value, Path):
            setattr(args, name, value.absolute())
        elif isinstance(value, list) and value and all(isinstance(v, Path) for v in value):
            setattr(args, name, [v.absolute() for v in value])

