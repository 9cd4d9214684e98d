"""Tar shards in the ``webdataset`` convention, for corpora at cluster scale
(``mocha-synth export --layout webdataset``, ``mocha-synth generate --shards``; the
loader is :mod:`train.datasets.shards`; docs/training-data.md, "Shards").

A shard set is a folder::

    shard-000000.tar shard-000001.tar ...   consecutive samples, shard_size per shard
    index.json                              per shard: count, keys, sha256, bytes

Inside a shard every sample is a run of tar members ``<key>.<field>``: the key is the
sample id (``000123``), a field is one file of the sample folder with its bytes
unchanged (``im0.png``, ``disp0.pfm``, ``depth0.exr``, ``calib.json``, ``scene.json``,
...). A file in a sub-folder has its ``/`` written as ``.`` (``meshes/000.ply`` is the
field ``meshes.000.ply``), since webdataset splits a member name at the first dot of its
last path component. Members are sorted by field within a sample and carry no time,
owner or mode of their own (mtime 0, uid/gid 0, mode 0444, USTAR), so a shard's bytes
are a pure function of its samples' files: re-packing the same samples gives the same
file and the same sha256.

Every shard and the index are written to a hidden temporary name and renamed into place.
``export`` cuts the ``ok`` samples, in index order, into runs of ``shard_size`` and writes
the index last. ``generate --shards`` renders into the dataset folder as always and
packs shard ``k`` (sample indices ``k*S .. k*S+S-1``, the last one shorter) as soon as
all of its samples have ``ok`` manifest lines, rewriting the index after each shard; a
killed run resumes from the manifest and the index, so the shard set ends up the same
as an uninterrupted run's, byte for byte. For a complete corpus both give the same
shards.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import tarfile
import tempfile
from pathlib import Path
from typing import Any

from render.corpus.check import SampleCheck, check_contents
from render.corpus.dataset import Dataset, sample_id, sha256, write_json_atomic
from render.paths import check_output_folder, drop_stale_temporaries, temporary
from render.sample_folder import SAMPLE_FILES
from scenes.errors import SpecError

INDEX = "index.json"
FORMAT = "webdataset"
FORMAT_VERSION = 1
DEFAULT_SHARD_SIZE = 100
#: Fields every sample of a shard has (:data:`render.sample_folder.SAMPLE_FILES`).
REQUIRED_FIELDS = SAMPLE_FILES


def shard_name(k: int) -> str:
    return f"shard-{k:06d}.tar"


def field_name(rel: str) -> str:
    """The webdataset field of a file at ``rel`` (relative to its sample folder)."""
    field = rel.replace("/", ".")
    if folder_path(field) != rel:
        raise SpecError(f"{rel}: a file name that a shard field cannot hold (one dot only)")
    return field


def folder_path(field: str) -> str:
    """Inverse of :func:`field_name`: ``meshes.000.ply`` -> ``meshes/000.ply``."""
    head, dot, ext = field.rpartition(".")
    return f"{head.replace('.', '/')}{dot}{ext}" if dot else field


def dataset_identity(ds: Dataset) -> dict[str, Any]:
    """What makes a dataset's samples what they are: its seed and a hash of its config."""
    path = ds.root / "dataset.json"
    if not path.is_file():
        raise SpecError(f"{ds.root}: not a dataset folder (no dataset.json)")
    info = json.loads(path.read_text())
    config = json.dumps(info.get("config"), sort_keys=True).encode()
    return {"seed": info.get("seed"), "config_sha256": hashlib.sha256(config).hexdigest()}


def write_shard(path: Path, samples: list[tuple[str, Path, dict[str, str]]]) -> dict:
    """Write one shard atomically from ``(key, sample folder, {file: sha256})`` triples
    (the manifest's ``files``); returns its index entry. A file whose bytes do not match
    its recorded sha256 is a :class:`SpecError` (nothing is written)."""
    tmp = temporary(path)
    try:
        with open(tmp, "wb") as f:
            with tarfile.open(fileobj=f, mode="w", format=tarfile.USTAR_FORMAT) as tar:
                for key, folder, files in samples:
                    for field, rel in sorted((field_name(r), r) for r in files):
                        data = (folder / rel).read_bytes()
                        if hashlib.sha256(data).hexdigest() != files[rel]:
                            raise SpecError(f"{folder / rel}: sha256 differs from the "
                                            "manifest; run mocha-synth check")
                        info = tarfile.TarInfo(f"{key}.{field}")
                        info.size, info.mtime, info.mode = len(data), 0, 0o444
                        tar.addfile(info, io.BytesIO(data))
            f.flush()
            os.fsync(f.fileno())
        digest = sha256(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return {"name": path.name, "count": len(samples), "keys": [s[0] for s in samples],
            "sha256": digest, "bytes": path.stat().st_size}


def _index(ds: Dataset, shard_size: int, shards: list[dict], complete: bool) -> dict:
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "name": ds.root.name,
            "dataset": dataset_identity(ds), "shard_size": shard_size,
            "samples": sum(s["count"] for s in shards), "complete": complete,
            "shards": sorted(shards, key=lambda s: s["name"])}


def _shard_size(shard_size: int | None) -> int:
    """``shard_size``, or :data:`DEFAULT_SHARD_SIZE` for None; at least 1."""
    if shard_size is None:
        return DEFAULT_SHARD_SIZE
    if shard_size < 1:
        raise SpecError(f"--shard-size: must be >= 1, got {shard_size}")
    return shard_size


def export_shards(root: Path, out: Path, shard_size: int | None = None) -> int:
    """Every ``ok`` sample of dataset ``root`` into the shard set ``out`` (an existing,
    empty folder: :func:`render.corpus.export.export_dataset` renames it into place), in runs
    of ``shard_size`` (default :data:`DEFAULT_SHARD_SIZE`); the index is written last.
    Returns the number of samples."""
    shard_size = _shard_size(shard_size)
    ds = Dataset(Path(root))
    finished = sorted(ds.finished().items())
    shards = []
    for k in range(math.ceil(len(finished) / shard_size)):
        run = finished[k * shard_size:(k + 1) * shard_size]
        shards.append(write_shard(Path(out) / shard_name(k), [
            (e["id"], ds.sample_dir(i), e["files"]) for i, e in run]))
    write_json_atomic(Path(out) / INDEX, _index(ds, shard_size, shards, complete=True))
    return len(finished)


class CorpusShards:
    """``generate --shards``: packs the samples of dataset ``root`` into the shard set
    ``out`` while they are rendered (module docstring).

    Call :meth:`update` whenever a manifest line may have been appended (the CLI calls it
    from ``generate``'s progress callback, which runs right after each append) and
    :meth:`finish` at the end. It reads only the manifest lines added since its last
    call, packs every shard whose samples are all ``ok`` and rewrites the index.
    """

    def __init__(self, root: Path, out: Path, shard_size: int | None, total: int) -> None:
        self.ds, self.size, self.total = Dataset(Path(root)), _shard_size(shard_size), total
        self.out = check_output_folder(out, resumable=True)
        self.entries: dict[int, dict] = {}
        self.offset = 0
        self.shards: dict[str, dict] | None = None  # read on first use (dataset.json)

    def _open(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        drop_stale_temporaries(self.out)  # shards and the index a killed run left
        self.shards = {}
        path = self.out / INDEX
        if not path.is_file():
            return
        old = parse_index(path.read_text(), str(path))
        if old["dataset"] != dataset_identity(self.ds) or old["shard_size"] != self.size:
            raise SpecError(f"{path}: shards of another dataset or --shard-size "
                            f"({old['shard_size']}); use a new --shards folder")
        for s in old["shards"]:
            f = self.out / s["name"]
            if f.is_file() and f.stat().st_size == s["bytes"]:
                self.shards[s["name"]] = s

    def _read_manifest(self) -> set[int]:
        """Read the lines appended since the last call; returns their ``ok`` indices."""
        path = self.ds.manifest_path
        if not path.is_file():
            return set()
        with open(path, "rb") as f:
            f.seek(self.offset)
            raw = f.read()
        end = raw.rfind(b"\n") + 1  # a torn last line is read next time
        self.offset += end
        new = set()
        for line in raw[:end].splitlines():
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue
            if e.get("status") == "ok":
                self.entries[e["index"]] = e
                new.add(e["index"])
        return new

    def _block(self, k: int) -> range:
        return range(k * self.size, min((k + 1) * self.size, self.total))

    def update(self) -> int:
        """Pack every shard that has become complete; returns how many were written."""
        first = self.shards is None
        if first:
            if not (self.ds.root / "dataset.json").is_file():
                return 0
            self._open()
        new = self._read_manifest()
        touched = {i // self.size for i in new if i < self.total}
        written = 0
        for k in range(math.ceil(self.total / self.size)) if first else sorted(touched):
            block, name = self._block(k), shard_name(k)
            keys = [sample_id(i) for i in block]
            if name in self.shards and self.shards[name]["keys"] == keys:
                continue
            if not all(i in self.entries and self.ds.sample_dir(i).is_dir() for i in block):
                continue
            self.shards[name] = write_shard(self.out / name, [
                (sample_id(i), self.ds.sample_dir(i), self.entries[i]["files"])
                for i in block])
            written += 1
            self._write_index()
        return written

    def _write_index(self) -> None:
        plan = {shard_name(k) for k in range(math.ceil(self.total / self.size))}
        shards = [s for name, s in self.shards.items() if name in plan]
        write_json_atomic(self.out / INDEX, _index(self.ds, self.size, shards,
                                                   complete=len(shards) == len(plan)))

    def finish(self) -> dict:
        """Pack what is left and write the index; returns it."""
        self.update()
        if self.shards is None:
            raise SpecError(f"{self.ds.root}: no dataset was written")
        self._write_index()
        return json.loads((self.out / INDEX).read_text())


def parse_index(text: str | bytes, where: str) -> dict:
    """A shard set's ``index.json``, checked for the keys the readers use."""
    try:
        index = json.loads(text)
        if index.get("format") != FORMAT:
            raise ValueError(f"format is {index.get('format')!r}, not {FORMAT!r}")
        for s in index["shards"]:
            if not (isinstance(s["name"], str) and isinstance(s["keys"], list)
                    and s["count"] == len(s["keys"]) and isinstance(s["sha256"], str)):
                raise ValueError(f"shard entry {s.get('name')!r} is malformed")
        missing = [k for k in ("name", "shard_size", "samples") if k not in index]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SpecError(f"{where}: not a shard index ({exc})") from None
    return index


def is_shard_set(folder: Path) -> bool:
    return (Path(folder) / INDEX).is_file() and not (Path(folder) / "dataset.json").exists()


def _members(path: Path) -> list[tuple[str, str, bytes | None]]:
    """``(key, field, bytes of the first sample's members else None)`` of a shard."""
    out: list[tuple[str, str, bytes | None]] = []
    with tarfile.open(path, "r:") as tar:
        for member in tar:
            if not member.isfile():
                continue
            key, dot, field = member.name.partition(".")
            if not dot or "/" in key:
                raise SpecError(f"member {member.name!r} is not <key>.<field>")
            first = not out or out[0][0] == key
            out.append((key, field, tar.extractfile(member).read() if first else None))
    return out


def check_shard(root: Path, entry: dict) -> SampleCheck:
    """Hash, count and keys of one shard against its index entry, and the first sample
    decoded and checked like a sample folder (:func:`render.corpus.check.check_contents`)."""
    res = SampleCheck(entry["name"], [])
    path = Path(root) / entry["name"]
    if not path.is_file():
        res.problems.append("missing")
        return res
    if sha256(path) != entry["sha256"]:
        res.problems.append("sha256 mismatch")
    try:
        members = _members(path)
    except (tarfile.TarError, SpecError, OSError) as exc:
        res.problems.append(f"not a readable tar ({str(exc).splitlines()[0]})")
        return res
    keys = list(dict.fromkeys(k for k, _, _ in members))
    if keys != entry["keys"]:
        res.problems.append(f"{len(keys)} samples in the tar, {entry['count']} in the index"
                            if len(keys) != entry["count"] else "keys differ from the index")
    fields: dict[str, set[str]] = {}
    for key, field, _ in members:
        if field in fields.setdefault(key, set()):
            res.problems.append(f"{key}: field {field} twice")
        fields[key].add(field)
    for key, have in fields.items():
        missing = sorted(set(REQUIRED_FIELDS) - {folder_path(f) for f in have})
        if missing:
            res.problems.append(f"{key}: missing {', '.join(missing)}")
            break
    if not keys or res.problems:
        return res
    with tempfile.TemporaryDirectory() as tmp:
        for key, field, data in members:
            if key == keys[0]:
                target = Path(tmp) / folder_path(field)
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
        return check_contents(Path(tmp), res)


def check_shard_set(root: Path) -> tuple[list[SampleCheck], dict]:
    """(one check per shard, plus one for ``index.json`` when it disagrees with the
    shards, and the index) of a shard set folder."""
    root = Path(root)
    path = root / INDEX
    if not path.is_file():
        raise SpecError(f"{root}: not a shard set (no {INDEX})")
    index = parse_index(path.read_text(), str(path))
    checks = [check_shard(root, s) for s in index["shards"]]
    problems = []
    keys = [k for s in index["shards"] for k in s["keys"]]
    if len(set(keys)) != len(keys):
        problems.append(f"{len(keys) - len(set(keys))} sample keys in more than one shard")
    if index.get("samples") != len(keys):
        problems.append(f"'samples' is {index.get('samples')}, the shards hold {len(keys)}")
    listed = {s["name"] for s in index["shards"]}
    extra = sorted(p.name for p in root.glob("shard-*.tar") if p.name not in listed)
    if extra:
        problems.append(f"shards not in the index: {', '.join(extra[:3])}"
                        + (" ..." if len(extra) > 3 else ""))
    if problems:
        checks.append(SampleCheck(INDEX, problems))
    return checks, index
