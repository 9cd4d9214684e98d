"""``mocha-synth export``: our corpora in the published SceneFlow, Middlebury and KITTI
layouts, so existing stereo training code reads them unchanged (checked against the
loaders of RAFT-Stereo, IGEV-Stereo and torchvision). Sample ``NNNNNN`` keeps its id.

* ``sceneflow`` (FlyingThings3D; point a loader's ``FlyingThings3D`` root here):
  ``frames_finalpass/<split>/A/NNNNNN/{left,right}/0000.png`` and
  ``disparity/<split>/A/NNNNNN/{left,right}/0000.pfm`` (positive disparities, PFM, both
  views). Samples that kept their clean pass (``im0_clean.png``, ``im1_clean.png``;
  :data:`render.sample_folder.CLEAN_FILES`) also give
  ``frames_cleanpass/<split>/A/NNNNNN/{left,right}/0000.png`` (the same file names), which
  SceneFlow readers read by default (torchvision's ``SceneFlowStereo``); a corpus
  exports with a clean pass when every sample has one, without when none has, and
  refuses a mix. SceneFlow has no invalid-pixel value, so pixels without ground truth (mask bit
  VALID off: sky, ...) are ``inf`` in these PFMs; the loaders drop them (RAFT-Stereo and
  IGEV-Stereo keep ``|d| < 512``, torchvision's ``MakeValidDisparityMask`` ``0 < d <
  max``, ours keeps finite values). ``<split>`` is ``TRAIN``, or ``TEST`` for the held-out
  samples (``things_test=True`` reads ``TEST``): with ``test_fraction`` F and n samples,
  TEST holds the last ``ceil(F * n)`` samples in sample-index order, at least one when
  n >= 2 and F > 0, never all (TRAIN keeps at least one; n = 1 goes to TRAIN).
* ``middlebury`` (MiddEval3; the export root is the ``MiddEval3`` folder):
  ``trainingF/NNNNNN/{im0.png, im1.png, disp0GT.pfm, mask0nocc.png, calib.txt}``;
  unknown disparities are ``inf`` as in Middlebury. ``official_train.txt`` lists the
  scene names, one a line (RAFT-Stereo reads it). ``trainingH`` and ``trainingQ`` are
  relative symlinks to ``trainingF`` (copies where the file system has no symlinks), so
  ``H`` and ``Q`` loaders find the scenes (IGEV-Stereo lists ``trainingH``): they hold
  the full-resolution data, the resolution is not reduced.
* ``kitti`` (KITTI 2015): ``training/{image_2,image_3}/NNNNNN_10.png``,
  ``training/disp_occ_{0,1}`` (all valid pixels) and ``training/disp_noc_{0,1}``
  (non-occluded) as uint16 PNG (d * 256, 0 = invalid); disparities above 255.99 px are
  invalid there. ``_0`` is the left view (``disp0``, ``masks0``), ``_1`` the right view
  (``disp1``, ``masks1``), as torchvision's ``Kitti2015Stereo`` reads ``disp_occ_1``
  (in real KITTI 2015 ``_1`` is the second frame's disparity in the left view).

* ``webdataset``: tar shards of ``shard_size`` samples and ``index.json`` (every file of
  each sample unchanged; :mod:`render.corpus.shards`), streamed by ``format: shards``
  (:mod:`train.datasets.shards`).

Layer 2 (``disp{0,1}_layer2.pfm``, :mod:`render.truth.layers`), where a sample has it, goes
beside layer 1 in each layout's own convention, in places the published loaders do not
look: ``disparity_layer2/<split>/A/NNNNNN/{left,right}/0000.pfm`` (``inf`` where invalid),
``trainingF/NNNNNN/disp0GT_layer2.pfm`` (``inf`` where invalid) and
``training/disp_layer2_{0,1}/NNNNNN_10.png`` (KITTI uint16, 0 where invalid). The layer-2
weights stay in the native and ``webdataset`` layouts.

``test_fraction`` splits the ``sceneflow`` layout only; the others export every
sample as training data.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import numpy as np

from render.corpus.dataset import Dataset
from render.corpus.shards import export_shards
from render.io import read_pfm, read_png, write_kitti_disparity, write_pfm
from render.masks import Mask, has
from render.names import LAYOUTS
from render.paths import check_output_folder
from render.sample_folder import CLEAN_FILES
from render.truth.layers import layer_files, read_second_layer
from scenes.errors import SpecError

PER_SAMPLE = ("sceneflow", "middlebury", "kitti")  # layouts written sample by sample
DEFAULT_TEST_FRACTION = 0.1
KITTI_MAX_DISPARITY = 255.99
MIDDLEBURY_ALIASES = ("trainingH", "trainingQ")


def held_out(indices: list[int], fraction: float) -> set[int]:
    """The sample indices of the SceneFlow ``TEST`` split (see the module docstring)."""
    if not 0.0 <= fraction < 1.0:
        raise SpecError(f"--test-fraction: {fraction} is not in [0, 1)")
    n = len(indices)
    if fraction == 0.0 or n < 2:
        return set()
    count = min(n - 1, max(1, math.ceil(round(fraction * n, 9))))
    return set(sorted(indices)[n - count:])


def _view(src: Path, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """View ``k``'s disparity, VALID pixels and hidden (occluded or out-of-view) pixels."""
    masks = read_png(src / f"masks{k}.png")
    hidden = has(masks, Mask.OCCLUDED) | has(masks, Mask.OUT_OF_VIEW)
    return read_pfm(src / f"disp{k}.pfm"), has(masks, Mask.VALID), hidden


def _layer2(src: Path, k: int) -> tuple[np.ndarray, np.ndarray] | None:
    """View ``k``'s layer-2 disparity and valid pixels, or None without layer-2 files."""
    if not (src / layer_files(k)[0]).is_file():
        return None
    layer = read_second_layer(src, k)
    return layer.disparity, layer.valid


def _write_pfm_inf(path: Path, view: tuple[np.ndarray, np.ndarray] | None) -> None:
    """A (disparity, valid) view as PFM with ``inf`` where invalid (nothing for None)."""
    if view is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_pfm(path, np.where(view[1], view[0], np.float32(np.inf)))


def has_clean_pass(samples: list[Path]) -> bool:
    """Whether the sample folders ``samples`` all keep their clean pass (False when none
    does); a mix raises :class:`SpecError`."""
    kept = [all((src / name).is_file() for name in CLEAN_FILES) for src in samples]
    if any(kept) and not all(kept):
        missing = samples[kept.index(False)]
        raise SpecError(f"{missing}: no clean pass ({', '.join(CLEAN_FILES)}) while "
                        f"{sum(kept)} of {len(kept)} samples have one; export needs all or none")
    return bool(kept) and all(kept)


def _sceneflow(src: Path, out: Path, name: str, split: str, clean: bool) -> None:
    for side, k in (("left", 0), ("right", 1)):
        disp, valid, _ = _view(src, k)
        passes = {"frames_finalpass": f"im{k}.png"}
        if clean:
            passes["frames_cleanpass"] = CLEAN_FILES[k]
        for folder, image in passes.items():
            frames = out / folder / split / "A" / name / side
            frames.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src / image, frames / "0000.png")
        _write_pfm_inf(out / "disparity" / split / "A" / name / side / "0000.pfm",
                       (disp, valid))
        _write_pfm_inf(out / "disparity_layer2" / split / "A" / name / side / "0000.pfm",
                       _layer2(src, k))


def _middlebury(src: Path, out: Path, name: str) -> None:
    dst = out / "trainingF" / name
    dst.mkdir(parents=True, exist_ok=True)
    for f in ("im0.png", "im1.png", "mask0nocc.png", "calib.txt"):
        shutil.copyfile(src / f, dst / f)
    disp, valid, _ = _view(src, 0)
    _write_pfm_inf(dst / "disp0GT.pfm", (disp, valid))
    _write_pfm_inf(dst / "disp0GT_layer2.pfm", _layer2(src, 0))


def _middlebury_index(out: Path, names: list[str]) -> None:
    """``official_train.txt`` and the ``trainingH`` / ``trainingQ`` aliases of trainingF."""
    (out / "trainingF").mkdir(parents=True, exist_ok=True)
    (out / "official_train.txt").write_text("".join(f"{n}\n" for n in sorted(names)))
    for alias in MIDDLEBURY_ALIASES:
        try:
            os.symlink("trainingF", out / alias, target_is_directory=True)
        except OSError:
            shutil.copytree(out / "trainingF", out / alias)


def _kitti(src: Path, out: Path, name: str) -> None:
    root = out / "training"
    for folder in ("image_2", "image_3", "disp_occ_0", "disp_noc_0", "disp_occ_1",
                   "disp_noc_1"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src / "im0.png", root / "image_2" / f"{name}_10.png")
    shutil.copyfile(src / "im1.png", root / "image_3" / f"{name}_10.png")
    for k in (0, 1):
        disp, valid, hidden = _view(src, k)
        encodable = valid & (disp < KITTI_MAX_DISPARITY)
        write_kitti_disparity(root / f"disp_occ_{k}" / f"{name}_10.png", disp, encodable)
        write_kitti_disparity(root / f"disp_noc_{k}" / f"{name}_10.png", disp,
                              encodable & ~hidden)
        second = _layer2(src, k)
        if second is not None:
            (root / f"disp_layer2_{k}").mkdir(exist_ok=True)
            write_kitti_disparity(root / f"disp_layer2_{k}" / f"{name}_10.png", second[0],
                                  second[1] & (second[0] < KITTI_MAX_DISPARITY))


def export_dataset(root: Path, layout: str, out: Path,
                   test_fraction: float = DEFAULT_TEST_FRACTION,
                   shard_size: int | None = None) -> int:
    """Export every ``ok`` sample; returns how many. Refuses an existing ``out``.

    ``test_fraction``: the share of samples in SceneFlow's ``TEST`` split (``sceneflow``
    only, module docstring). ``shard_size``: samples per shard (``webdataset`` only;
    default :data:`render.corpus.shards.DEFAULT_SHARD_SIZE`).
    """
    check_output_folder(out, exists_hint="")
    if layout not in LAYOUTS:
        raise SpecError(f"--layout: unknown layout '{layout}' ({', '.join(LAYOUTS)})")
    ds = Dataset(Path(root))
    if not (ds.root / "dataset.json").is_file():
        raise SpecError(f"{root}: not a dataset folder (no dataset.json)")
    out = Path(out)
    if out.exists():
        raise SpecError(f"{out}: output folder exists")
    finished = ds.finished()
    test = held_out(list(finished), test_fraction)
    clean = layout == "sceneflow" and has_clean_pass([ds.sample_dir(i) for i in finished])
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        if layout == "webdataset":  # the shards and, last, their index
            tmp.mkdir(parents=True)
            export_shards(ds.root, tmp, shard_size)
        for index, entry in sorted(finished.items()) if layout in PER_SAMPLE else ():
            src = ds.sample_dir(index)
            if layout == "sceneflow":
                _sceneflow(src, tmp, entry["id"], "TEST" if index in test else "TRAIN",
                           clean)
            elif layout == "middlebury":
                _middlebury(src, tmp, entry["id"])
            else:
                _kitti(src, tmp, entry["id"])
        tmp.mkdir(parents=True, exist_ok=True)
        if layout == "middlebury":
            _middlebury_index(tmp, [e["id"] for e in finished.values()])
        tmp.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return len(finished)
