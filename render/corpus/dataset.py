"""Dataset folders: ``dataset.json``, ``manifest.jsonl`` and ``samples/NNNNNN/``
(docs/architecture.md, "Dataset folder").

A sample's manifest line is appended only after its folder is complete (the folder
itself is created atomically), so a job interrupted at any point resumes by skipping
the indices whose ``ok`` line exists and re-rendering the rest; a folder without a
manifest line (killed between rename and append) is replaced.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from render.io import read_pfm, read_png
from render.masks import Mask
from render.paths import replace_text
from scenes.errors import SpecError

GENERATOR = "mocha-synth"
FORMAT_VERSION = 1
CONVENTIONS = {
    "frame": "OpenCV: x right, y down, z forward", "pixel_centre": "u + 0.5, v + 0.5",
    "extrinsics": "X1 = R @ X0 + T", "disparity": "x1 = x0 - d, d = fx * B / Z - doffs",
    "depth": "camera z, metres, +inf for sky", "masks": {m.name: int(m) for m in Mask},
}


#: ``dataset.json`` keys that must match for a run to resume into an existing folder.
IDENTITY_KEYS = ("config", "seed", "texture_pool")


def package_versions() -> dict[str, str]:
    """Versions of the packages that determine a sample's bytes."""
    out = {}
    for dist in ("mocha-synth", "mitsuba", "drjit", "bpy", "numpy", "trimesh", "pillow",
                 "OpenEXR"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def sample_id(index: int) -> str:
    return f"{index:06d}"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_json_atomic(path: Path, data: Any) -> None:
    replace_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def sample_stats(folder: Path) -> dict[str, Any]:
    """Summary numbers of a written sample (for the manifest and ``check``)."""
    disp = read_pfm(folder / "disp0.pfm")
    masks = read_png(folder / "masks0.png")
    valid = (masks & Mask.VALID) != 0
    d = disp[valid]
    return {
        "valid_fraction": float(valid.mean()),
        "disparity_min": float(d.min()) if d.size else None,
        "disparity_max": float(d.max()) if d.size else None,
        "mask_pixels": {m.name: int(((masks & m) != 0).sum()) for m in Mask},
    }


def mask_shares(roots: list[Path], classes: dict[str, int]) -> dict[str, float]:
    """Class name -> the share of all left-view pixels whose ``masks0.png`` has any of the
    class's bits (e.g. :data:`train.metrics.CLASSES`), pooled over the ``ok`` samples of
    the dataset folders ``roots``."""
    hits = dict.fromkeys(classes, 0)
    total = 0
    for root in roots:
        ds = Dataset(root)
        for index in sorted(ds.finished()):
            masks = read_png(ds.sample_dir(index) / "masks0.png")
            total += masks.size
            for name, bits in classes.items():
                hits[name] += int(np.count_nonzero(masks & int(bits)))
    return {name: count / total if total else 0.0 for name, count in hits.items()}


@dataclass
class Dataset:
    """A dataset folder, opened for writing (created if needed) or reading."""

    root: Path

    def __post_init__(self) -> None:
        self.root = Path(self.root)

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.jsonl"

    def sample_dir(self, index: int) -> Path:
        return self.root / "samples" / sample_id(index)

    def create(self, meta: dict[str, Any]) -> None:
        """Create the folder and ``dataset.json`` (kept if it already says the same: the
        same identity keys, a stored family config read by
        :func:`scenes.families.stored_config`)."""
        from scenes.families import stored_config  # (the samplers: only when generating)

        (self.root / "samples").mkdir(parents=True, exist_ok=True)
        info = {"generator": GENERATOR, "format_version": FORMAT_VERSION,
                "versions": package_versions(), "conventions": CONVENTIONS, **meta}
        path = self.root / "dataset.json"
        if path.exists():
            old = json.loads(path.read_text())
            current = {**old, "config": stored_config(old.get("config"))}
            if any(current.get(k) != info.get(k) for k in IDENTITY_KEYS):
                raise SpecError(f"{path}: an existing dataset with another config, seed or "
                                "texture pool (its listing changed); use a new --out folder")
            # the config as stored (the hash of shard sets made from it): an older
            # version's records every family's block (stored_config)
            info["config"], info["counts"] = old.get("config"), old.get("counts")
        write_json_atomic(path, info)

    def read_manifest(self) -> list[dict[str, Any]]:
        """Manifest lines in file order (a torn last line from a crash is ignored)."""
        if not self.manifest_path.exists():
            return []
        lines = []
        for raw in self.manifest_path.read_text().splitlines():
            try:
                lines.append(json.loads(raw))
            except json.JSONDecodeError:
                continue
        return lines

    def finished(self) -> dict[int, dict[str, Any]]:
        """Index -> the last manifest line of every sample recorded as ``ok``."""
        return {e["index"]: e for e in self.read_manifest() if e.get("status") == "ok"}

    def append(self, entry: dict[str, Any]) -> None:
        """Append one manifest line atomically with respect to other writers (flock)."""
        line = json.dumps(entry, sort_keys=True) + "\n"
        with open(self.manifest_path, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                f.write(line)
                f.flush()
                os.fsync(f.fileno())
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def entry_for(self, index: int, extra: dict[str, Any],
                  digests: dict[str, str] | None = None) -> dict[str, Any]:
        """The ``ok`` manifest line of a finished sample: file hashes, stats, ``extra``.

        ``digests`` (relative path -> sha256, as the writers hashed the bytes they wrote:
        :func:`render.io.recording_digests`) must name exactly the folder's files; without
        it every file is read and hashed.
        """
        folder = self.sample_dir(index)
        names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                       if p.is_file())
        if digests is None:
            files = {name: sha256(folder / name) for name in names}
        elif sorted(digests) != names:
            raise RuntimeError(f"{folder}: the files written ({sorted(digests)}) are not the "
                               f"files in the folder ({names})")
        else:
            files = {name: digests[name] for name in names}
        return {"id": sample_id(index), "index": index, "status": "ok", "files": files,
                "stats": sample_stats(folder), **extra}

    def set_counts(self, counts: dict[str, int]) -> None:
        path = self.root / "dataset.json"
        info = json.loads(path.read_text())
        info["counts"] = counts
        write_json_atomic(path, info)

