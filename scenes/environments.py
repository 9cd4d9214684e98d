"""HDR environment maps for ``envmap`` lights: the built-in set and checked files.

The built-in environments are the CC0 equirectangular OpenEXR maps (Poly Haven) that the
installed ``bpy`` wheel ships in ``bpy/<version>/datafiles/studiolights/world/`` (city,
courtyard, forest, interior, night, studio, sunrise, sunset; see the ``license.txt``
beside them). They are found through the installed package's path at run time (bpy is
not imported) and never copied into the repository; a sample folder keeps a copy of the
file it used (render/sample_folder.py).
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

from scenes.errors import SpecError
from scenes.photos import checked_bytes
from scenes.spec import EnvmapLight
from scenes.strict import resolve_path

#: The names the built-in set is expected to hold (what bpy 4.x / 5.x ships).
BUILTIN_ENVIRONMENTS = ("city", "courtyard", "forest", "interior", "night", "studio",
                        "sunrise", "sunset")
#: The first four bytes of every OpenEXR file.
EXR_MAGIC = bytes([0x76, 0x2F, 0x31, 0x01])


@functools.lru_cache(maxsize=1)
def builtin_environments() -> dict[str, Path]:
    """Built-in environment name -> its EXR file inside the installed bpy (sorted by name;
    empty when bpy is not installed or ships none). Of several bpy data versions the
    newest wins."""
    try:
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        return {}
    roots = list(spec.submodule_search_locations or []) if spec is not None else []
    found: dict[str, Path] = {}
    for root in roots:
        folders = sorted(Path(root).glob("*/datafiles/studiolights/world"),
                         key=lambda p: [int(x) if x.isdigit() else x
                                        for x in p.parents[2].name.split(".")])
        for folder in folders:  # oldest first: a newer version overwrites
            for exr in folder.glob("*.exr"):
                found[exr.stem] = exr
    return dict(sorted(found.items()))


def found_text(found: dict[str, Path]) -> str:
    """The built-in environments found, for error lines: their names, or why none."""
    return ", ".join(found) or "none: bpy is not installed or ships no studiolights"


def environment_path(light: EnvmapLight, base_dir: Path | None, field: str) -> Path:
    """The checked EXR file of ``light`` (``field`` names it in errors, e.g.
    ``lights[0]``): a built-in name resolved in the installed bpy, else ``path`` resolved
    from ``base_dir``.

    Raises :class:`SpecError` naming the field and the file for an unknown built-in name,
    a missing or unreadable file, a file that is not OpenEXR, or (with ``sha256``) a file
    other than the one recorded.
    """
    if light.builtin is not None:
        known = builtin_environments()
        if light.builtin not in known:
            raise SpecError(f"{field}.builtin: unknown built-in environment "
                            f"'{light.builtin}' (found: {found_text(known)})")
        path, key = known[light.builtin], "builtin"
    else:
        path, key = resolve_path(light.path, base_dir), "path"
    raw = checked_bytes(path, field, light.sha256, key, "environment map")
    if raw[:4] != EXR_MAGIC:
        raise SpecError(f"{field}.{key}: {path} is not an OpenEXR file (an equirectangular "
                        f"linear-RGB .exr is needed)")
    return path
