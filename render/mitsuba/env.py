"""Choosing Mitsuba's variant: find a usable libLLVM before drjit is imported.

drjit 1.5's LLVM backend aborts the whole process with libLLVM 15 or 16 on this kind of
CPU, and works with 17 and newer (19 from apt is what CI installs). So before the first
``import drjit`` we look for the newest libLLVM with major version >= 17 and point
``DRJIT_LIBLLVM_PATH`` at it; if none exists we point it at a path that does not
exist, so drjit cannot pick a broken one by itself, and fall back to ``scalar_rgb``
with a one-line warning. ``cuda_ad_rgb`` is chosen when drjit sees a CUDA device.

Environment overrides: ``MOCHA_SYNTH_VARIANT`` (a Mitsuba variant name) and
``MOCHA_SYNTH_LLVM_DIRS`` (colon-separated folders searched instead of the defaults).
"""

from __future__ import annotations

import glob
import os
import re
import sys
from dataclasses import dataclass
from types import ModuleType

from scenes.errors import SpecError

#: Oldest libLLVM major version drjit 1.5 works with here; 15 and 16 abort the process.
MIN_LLVM_MAJOR = 17
DEFAULT_LLVM_DIRS = (
    "/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
    "/usr/local/lib", "/usr/lib/llvm-*/lib", "/opt/homebrew/opt/llvm/lib",
)
_DISABLED_LLVM = "/nonexistent/mocha-synth-no-usable-libLLVM.so"
_LLVM_NAME = re.compile(r"libLLVM(?:-(\d+)(?:\.\d+)*)?\.(?:so|dylib)(?:\.(\d+))?")


@dataclass(frozen=True)
class LLVMCandidate:
    path: str
    major: int

    @property
    def usable(self) -> bool:
        return self.major >= MIN_LLVM_MAJOR


def find_libllvm(dirs: list[str] | None = None) -> list[LLVMCandidate]:
    """Every libLLVM shared library found, newest major version first (deduplicated)."""
    if dirs is None:
        env = os.environ.get("MOCHA_SYNTH_LLVM_DIRS")
        dirs = env.split(":") if env else list(DEFAULT_LLVM_DIRS)
    found: dict[str, LLVMCandidate] = {}
    for pattern in dirs:
        for folder in glob.glob(pattern):
            for path in sorted(glob.glob(os.path.join(folder, "libLLVM*"))):
                m = _LLVM_NAME.fullmatch(os.path.basename(path))
                if not m or not (m.group(1) or m.group(2)):
                    continue
                real = os.path.realpath(path)
                major = int(m.group(1) or m.group(2))
                if real not in found and os.path.isfile(real):
                    found[real] = LLVMCandidate(path, major)
    return sorted(found.values(), key=lambda c: (-c.major, c.path))


@dataclass(frozen=True)
class VariantChoice:
    variant: str
    llvm: LLVMCandidate | None
    reason: str


_CHOICE: VariantChoice | None = None


def _configure_llvm() -> LLVMCandidate | None:
    """Point DRJIT_LIBLLVM_PATH at the newest usable libLLVM (or at nothing)."""
    usable = [c for c in find_libllvm() if c.usable]
    if "drjit" not in sys.modules:
        os.environ["DRJIT_LIBLLVM_PATH"] = usable[0].path if usable else _DISABLED_LLVM
    return usable[0] if usable else None


def choose_variant() -> VariantChoice:
    """Decide the variant once per process (CUDA > LLVM >= 17 > scalar)."""
    global _CHOICE
    if _CHOICE is not None:
        return _CHOICE
    llvm = _configure_llvm()
    import drjit as dr
    import mitsuba as mi

    available = set(mi.variants())
    forced = os.environ.get("MOCHA_SYNTH_VARIANT")
    if forced:
        if forced not in available:
            raise SpecError(f"MOCHA_SYNTH_VARIANT: unknown Mitsuba variant '{forced}'")
        _CHOICE = VariantChoice(forced, llvm, "set by MOCHA_SYNTH_VARIANT")
    elif "cuda_ad_rgb" in available and dr.has_backend(dr.JitBackend.CUDA):
        _CHOICE = VariantChoice("cuda_ad_rgb", llvm, "CUDA device found")
    elif llvm is not None and "llvm_ad_rgb" in available and dr.has_backend(dr.JitBackend.LLVM):
        _CHOICE = VariantChoice("llvm_ad_rgb", llvm, f"libLLVM {llvm.major} at {llvm.path}")
    else:
        why = (f"no libLLVM >= {MIN_LLVM_MAJOR} found (apt-get install libllvm19)"
               if llvm is None else "drjit could not start its LLVM backend")
        print(f"warning: mitsuba falls back to scalar_rgb (slow): {why}", file=sys.stderr)
        _CHOICE = VariantChoice("scalar_rgb", llvm, why)
    return _CHOICE


def mitsuba() -> ModuleType:
    """The ``mitsuba`` module with the chosen variant set (idempotent)."""
    choice = choose_variant()
    import mitsuba as mi

    if mi.variant() != choice.variant:
        mi.set_variant(choice.variant)
        mi.set_log_level(mi.LogLevel.Error)
    return mi


def is_vectorised() -> bool:
    """True for JIT (llvm/cuda) variants, where rays are traced in wide arrays."""
    return not choose_variant().variant.startswith("scalar")

