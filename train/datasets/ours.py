"""Our corpora in their native layout (``dataset.json``, ``manifest.jsonl``, ``samples/``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from render.dataset import Dataset
from render.io import read_pfm, read_png
from render.masks import Mask, has
from render.rig import read_calib_txt
from scenes.errors import SpecError
from train.datasets.base import StereoDataset, Transform
from train.datasets.sample import make_sample, read_calib_json, read_rgb


class OurCorpus(StereoDataset):
    """Every sample with an ``ok`` manifest line, in index order.

    Reads ``im0.png``, ``im1.png``, ``disp0.pfm``, ``masks0.png`` (uint16 bits; ``valid``
    is the VALID bit) and ``calib.json`` (K0, K1, R, T as written). Names are
    ``"ours/<dataset folder>/<sample id>"``.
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
        masks = read_png(folder / "masks0.png").astype(np.int32)
        sample = make_sample(name, read_rgb(folder / "im0.png"), read_rgb(folder / "im1.png"),
                             read_pfm(folder / "disp0.pfm"), has(masks, Mask.VALID),
                             read_calib_json(folder / "calib.json"), masks)
        ndisp = read_calib_txt(folder / "calib.txt")[1].get("ndisp")
        if ndisp is not None:
            sample["ndisp"] = int(ndisp)
        return sample
