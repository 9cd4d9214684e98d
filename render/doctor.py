"""``mocha-synth doctor``: what this machine offers (libLLVM, Mitsuba variants, bpy and its
HDR environments, torch)."""

from __future__ import annotations

import importlib.metadata as md
import os
import subprocess
import sys

from render.mitsuba.env import MIN_LLVM_MAJOR, choose_variant, find_libllvm


def _version(dist: str) -> str:
    try:
        return md.version(dist)
    except md.PackageNotFoundError:
        return "not installed"


def _bpy_line() -> str:
    """bpy is probed in a child process: importing it costs seconds and memory."""
    code = "import bpy; print(bpy.app.version_string)"
    try:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"bpy: cannot start ({exc})"
    if res.returncode != 0:
        last = (res.stderr.strip().splitlines() or ["import failed"])[-1]
        return f"bpy {_version('bpy')}: import failed: {last}"
    return f"bpy {_version('bpy')}: Blender {res.stdout.strip().splitlines()[-1]} (Cycles)"


def _environments_line() -> str:
    """The built-in HDR environments (``envmap`` lights' ``builtin`` names) found in bpy."""
    from scenes.environments import builtin_environments

    found = builtin_environments()
    if not found:
        return "environments: none found (bpy is not installed or ships no studiolights)"
    folder = next(iter(found.values())).parent
    return f"environments: {len(found)} built-in ({', '.join(found)}) in {folder}"


def doctor_report() -> list[str]:
    """Lines describing the rendering and training environment."""
    lines = [f"python {sys.version.split()[0]} at {sys.executable}"]
    candidates = find_libllvm()
    if not candidates:
        lines.append("libLLVM: none found")
    for c in candidates:
        verdict = "usable" if c.usable else f"unusable (drjit 1.5 needs >= {MIN_LLVM_MAJOR})"
        lines.append(f"libLLVM {c.major}: {c.path} [{verdict}]")
    choice = choose_variant()
    import mitsuba as mi

    lines.append(f"DRJIT_LIBLLVM_PATH={os.environ.get('DRJIT_LIBLLVM_PATH', '')}")
    lines.append(f"mitsuba {mi.__version__}, drjit {_version('drjit')}; "
                 f"variants: {', '.join(mi.variants())}")
    lines.append(f"mitsuba variant in use: {choice.variant} ({choice.reason})")
    lines.append(_bpy_line())
    lines.append(_environments_line())
    try:
        import torch

        dev = (f"cuda ({torch.cuda.get_device_name(0)})" if torch.cuda.is_available()
               else "cpu")
        lines.append(f"torch {torch.__version__}: device {dev}, {torch.get_num_threads()} "
                     f"CPU threads")
    except ImportError:
        lines.append("torch: not installed")
    for dist in ("timm", "trimesh", "OpenEXR", "numpy"):
        lines.append(f"{dist} {_version(dist)}")
    return lines
