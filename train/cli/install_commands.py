"""``doctor``: what the installation provides (libLLVM, Mitsuba variants, bpy, torch)."""

from __future__ import annotations

import argparse


def _cmd_doctor(args: argparse.Namespace) -> int:
    from render.doctor import doctor_report

    for line in doctor_report():
        print(line)
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``doctor`` on ``sub``."""
    p = sub.add_parser("doctor", help="report libLLVM, Mitsuba variants, bpy and torch")
    p.set_defaults(func=_cmd_doctor)
