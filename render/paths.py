"""Output paths checked before any work: a bad ``--out`` fails fast, nothing written.

Every command that writes checks its output first, before a scene is built or a ray
traced: the nearest existing ancestor must be a writable folder (not a regular file),
and the output itself must not be a regular file where a folder is needed, nor an
existing folder where a new one is required. Errors are :class:`SpecError` lines naming
the path.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from scenes.errors import SpecError

FORCE_HINT = " (use --force to replace it)"


def _writable_ancestor(path: Path, what: str) -> None:
    """Raise unless the nearest existing ancestor of ``path`` is a writable folder."""
    parent = path.parent
    while not os.path.lexists(parent) and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise SpecError(f"{path}: cannot create the {what}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SpecError(f"{path}: cannot create the {what}: {parent} is not writable")


def check_output_folder(path: Path | str, overwrite: bool = False, resumable: bool = False,
                        exists_hint: str = FORCE_HINT) -> Path:
    """Check that folder ``path`` can be written; returns it as a :class:`Path`.

    Args:
        overwrite: an existing folder will be replaced (``render --force``).
        resumable: an existing folder is reused and written into (datasets, run folders).
        exists_hint: appended to the error for an existing folder that may not be reused.
    """
    path = Path(path)
    if os.path.lexists(path):
        if not path.is_dir():
            raise SpecError(f"{path}: exists and is not a folder")
        if not (overwrite or resumable):
            raise SpecError(f"{path}: output folder exists{exists_hint}")
        if not overwrite:  # written into, not replaced
            if not os.access(path, os.W_OK | os.X_OK):
                raise SpecError(f"{path}: output folder is not writable")
            return path
    _writable_ancestor(path, "folder")
    return path


def check_output_file(path: Path | str) -> Path:
    """Check that file ``path`` can be (over)written; returns it as a :class:`Path`."""
    path = Path(path)
    if path.is_dir():
        raise SpecError(f"{path}: is a folder, not a file")
    if os.path.lexists(path) and not os.access(path, os.W_OK):
        raise SpecError(f"{path}: file is not writable")
    _writable_ancestor(path, "file")
    return path


#: Marks in the names of atomic writers' temporaries (``.NAME.tmp-PID`` files and
#: folders, ``.NAME.old-PID`` folders being replaced): :func:`temporary`.
TEMPORARY_MARKS = (".tmp-", ".old-")


def temporary(path: Path | str, mark: str = ".tmp-") -> Path:
    """The temporary sibling ``.NAME.tmp-PID`` (or ``.old-``) that an atomic writer of
    ``path`` fills and renames; :func:`drop_stale_temporaries` knows the pattern."""
    path = Path(path)
    return path.with_name(f".{path.name}{mark}{os.getpid()}")


def replace_text(path: Path | str, text: str) -> None:
    """Write ``text`` to ``path`` atomically: into its :func:`temporary`, then renamed
    over it, so a reader sees the old file or the new one, never half of one."""
    tmp = temporary(path)
    tmp.write_text(text)
    os.replace(tmp, path)


def drop_stale_temporaries(folder: Path | str) -> list[Path]:
    """Remove every :func:`temporary` (file or folder) in ``folder`` (not below it), as
    left by a killed writer; returns what was removed. Call only where no writer of that
    folder can be running (a resume, before any work)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    stale = sorted(p for p in folder.iterdir() if p.name.startswith(".")
                   and any(m in p.name for m in TEMPORARY_MARKS))
    for p in stale:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return stale
