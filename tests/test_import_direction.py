"""Imports go one way (docs/architecture.md, "Direction of imports"):
``scenes <- render <- train -> mocha``; ``scenes`` imports no renderer, ``mocha`` only
torch, timm and pydantic besides the standard library. Every import statement of every
module counts, those inside functions too."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"scenes", "render", "train", "mocha"}
#: Package -> the packages (ours, or renderers) it must never import.
FORBIDDEN = {
    "scenes": {"render", "train", "mocha", "mitsuba", "drjit", "bpy"},
    "render": {"train", "mocha"},
    "mocha": {"scenes", "render", "train"},
}
MOCHA_THIRD_PARTY = {"torch", "timm", "pydantic"}


def module_imports(source: str) -> set[str]:
    """Top-level names a module's source imports (absolute imports, at any depth)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def imported(package: str) -> dict[str, set[str]]:
    """Module path -> what it imports, for every module of ``package``."""
    return {p.relative_to(ROOT).as_posix(): module_imports(p.read_text())
            for p in sorted((ROOT / package).rglob("*.py"))}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_import_runs_back_up(package):
    bad = {m: sorted(n & FORBIDDEN[package]) for m, n in imported(package).items()
           if n & FORBIDDEN[package]}
    assert not bad, f"{package} imports what it must not: {bad}"


def test_mocha_needs_only_torch_timm_and_pydantic():
    allowed = MOCHA_THIRD_PARTY | OURS | set(sys.stdlib_module_names)
    bad = {m: sorted(n - allowed) for m, n in imported("mocha").items() if n - allowed}
    assert not bad, f"mocha imports more than torch, timm and pydantic: {bad}"


def test_the_check_sees_imports_inside_functions():
    """An import inside a function counts (a check of the file's top would miss it)."""
    source = "import numpy\n\ndef f():\n    from render.api import generate\n    import train.cli\n"
    assert module_imports(source) == {"numpy", "render", "train"}
