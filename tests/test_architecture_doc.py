"""docs/architecture.md's module tables name every module of the tree, once, and nothing
that is not there (issue 26: "the module table matches the tree").

Each package section (``### `scenes/```, ...) is a table whose first column names modules
relative to that package: ``strict.py``, ``families/config.py``, or several in one cell
(``families/flying.py``, ``street.py``: the later names share the first one's folder).
A sub-package row (``textures/``) stands for its ``__init__.py`` and names its modules in
its own text. An ``__init__.py``
that holds only a docstring needs no row.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
PACKAGES = ("scenes", "render", "mocha", "train")
NAME = re.compile(r"`([^`]+)`")


def _sections() -> dict[str, list[tuple[str, str]]]:
    """Package -> its table rows as (first cell, whole row)."""
    out: dict[str, list[tuple[str, str]]] = {}
    current = None
    for line in DOC.read_text().splitlines():
        if line.startswith("#"):
            m = re.fullmatch(r"### `(\w+)/`", line.strip())
            current = m.group(1) if m and m.group(1) in PACKAGES else None
        elif current and line.startswith("| `"):
            out.setdefault(current, []).append((line.split("|")[1], line))
    return out


def _named(rows: list[tuple[str, str]]) -> list[str]:
    """Module paths (relative to the package) the rows name, a name once per mention."""
    names: list[str] = []
    for cell, row in rows:
        folder = ""
        for name in NAME.findall(cell):
            if "/" in name:
                folder = name.rsplit("/", 1)[0] + "/"
                name = name.rsplit("/", 1)[1] or name
            if name.endswith("/"):  # a sub-package (its __init__.py), modules named in the text
                inside = [n for n in NAME.findall(row)
                          if n.endswith(".py") and ("/" not in n or n.startswith(name))]
                names += [name + n.rsplit("/", 1)[-1] for n in ["__init__.py", *inside]]
            else:
                names.append(folder + name)
    return names


def _needs_row(path: Path) -> bool:
    """A module needs a row unless it is ``__main__.py`` or an ``__init__.py`` of only a
    docstring (and ``from __future__`` imports)."""
    if path.name == "__main__.py":
        return False
    if path.name != "__init__.py":
        return True
    return any(not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))
               and not (isinstance(s, ast.ImportFrom) and s.module == "__future__")
               for s in ast.parse(path.read_text()).body)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_module_has_one_row_and_every_row_a_module(package):
    named = _named(_sections()[package])
    tree = {p.relative_to(ROOT / package).as_posix() for p in (ROOT / package).rglob("*.py")}
    needed = {p for p in tree if _needs_row(ROOT / package / p)}
    assert not (set(named) - tree), f"rows for modules that do not exist: {set(named) - tree}"
    assert not (needed - set(named)), f"modules without a row: {needed - set(named)}"
    twice = sorted({n for n in named if named.count(n) > 1})
    assert not twice, f"modules with two rows: {twice}"


def test_the_check_reads_the_tables():
    """The parser finds the rows it must (a check that reads nothing would pass)."""
    named = _named(_sections()["scenes"])
    assert {"strict.py", "families/flying.py", "families/street.py",
            "textures/noise.py"} <= set(named)
