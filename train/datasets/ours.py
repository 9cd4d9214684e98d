"""Our corpora in their native layout (``dataset.json``, ``manifest.jsonl``, ``samples/``).

:func:`decode_ours` turns the bytes of one sample's files into a sample dict; the folder
loader here and the shard stream (:mod:`train.datasets.shards`) both use it, so a sample
decodes to the same arrays from a folder and from a tar shard.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from render.dataset import Dataset
from render.io import decode_pfm, decode_png
from render.masks import Mask, has
from render.rig import parse_calib_txt
from scenes.errors import SpecError
from train.datasets.base import StereoDataset, Transform
from train.datasets.sample import make_sample, parse_calib_json, rgb_of

#: The files of a sample that the loaders decode.
DECODED_FILES = ("im0.png", "im1.png", "disp0.pfm", "masks0.png", "calib.json", "calib.txt")


def decode_ours(name: str, files: Mapping[str, bytes], where: str) -> dict:
    """One sample dict from the bytes of its files (:data:`DECODED_FILES`, by file name;
    ``where`` names the folder or shard member in errors).

    ``valid`` is the VALID bit of ``masks0.png``; ``calib`` is ``calib.json`` as written;
    ``ndisp`` the ``calib.txt`` bound when it has one.
    """
    missing = [f for f in DECODED_FILES if f not in files]
    if missing:
        raise SpecError(f"{where}: missing {', '.join(missing)}")
    masks = decode_png(files["masks0.png"], f"{where}/masks0.png").astype(np.int32)
    sample = make_sample(name, rgb_of(decode_png(files["im0.png"], f"{where}/im0.png")),
                         rgb_of(decode_png(files["im1.png"], f"{where}/im1.png")),
                         decode_pfm(files["disp0.pfm"], f"{where}/disp0.pfm"),
                         has(masks, Mask.VALID),
                         parse_calib_json(files["calib.json"], f"{where}/calib.json"), masks)
    calib_txt = files["calib.txt"].decode("utf-8", errors="replace")
    ndisp = parse_calib_txt(calib_txt, f"{where}/calib.txt")[1].get("ndisp")
    if ndisp is not None:
        sample["ndisp"] = int(ndisp)
    return sample


class OurCorpus(StereoDataset):
    """Every sample with an ``ok`` manifest line, in index order.

    Reads ``im0.png``, ``im1.png``, ``disp0.pfm``, ``masks0.png`` (uint16 bits; ``valid``
    is the VALID bit), ``calib.json`` (K0, K1, R, T as written) and ``calib.txt``
    (``ndisp``). Names are ``"ours/<dataset folder>/<sample id>"``.
    """

    def __init__(self, root: Path, transform: Transform | None = None, seed: int = 0) -> None:
        ds = Dataset(Path(root))
        if not (ds.root / "dataset.json").is_file():
            raise SpecError(f"{root}: not a dataset folder (no dataset.json)")
        items = [(ds.sample_dir(i), f"ours/{ds.root.name}/{e['id']}")
                 for i, e in sorted(ds.finished().items())]
        super().__init__(items, transform, seed, where=f"{root}: manifest.jsonl")

    def load(self, item: tuple[Path, str]) -> dict:
        folder, name = item
        files = {f: (folder / f).read_bytes() for f in DECODED_FILES if (folder / f).is_file()}
        return decode_ours(name, files, str(folder))
