"""Blender's ``bpy`` as one process-wide session, shared by the Cycles backend and asset import.

``bpy`` is a singleton: one Blender main database per process. Whoever builds in it
first calls :func:`fresh_session` with an owner token, which resets Blender to empty
factory settings; before reusing what it built, an owner checks :func:`owns` (someone
else may have reset the session since, e.g. an asset import or a second renderer).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from types import ModuleType

from scenes.errors import SpecError

_owner: object | None = None


def blender() -> ModuleType:
    """The ``bpy`` module (imported on first use; about half a second)."""
    try:
        import bpy
    except ImportError as exc:
        raise SpecError(f"the Cycles backend needs Blender's bpy module ({exc})") from None
    return bpy


def fresh_session(owner: object) -> ModuleType:
    """Reset Blender to empty factory settings, record ``owner`` as its user; return bpy."""
    global _owner
    bpy = blender()
    with quiet():
        bpy.ops.wm.read_factory_settings(use_empty=True)
    _owner = owner
    return bpy


def owns(owner: object) -> bool:
    """Whether the Blender session still holds what ``owner`` built after its reset."""
    return _owner is owner


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence Blender's C-level stdout (render progress lines) inside the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
