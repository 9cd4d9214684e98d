"""Our corpora in their native layout (``dataset.json``, ``manifest.jsonl``, ``samples/``).

:func:`decode_ours` turns the bytes of one sample's files into a sample dict; the folder
loader here and the shard stream (:mod:`train.datasets.shards`) both use it, so a sample
decodes to the same arrays from a folder and from a tar shard.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from render.corpus.dataset import Dataset
from render.io import decode_pfm, decode_png
from render.masks import Mask, has
from render.rig import parse_calib_txt
from render.truth.layers import decode_second_layer, layer_files
from scenes.errors import SpecError
from train.datasets.base import StereoDataset, Transform
from train.datasets.sample import add_layer2, make_sample, parse_calib_json, rgb_of

#: The files of a sample that the loaders decode.
DECODED_FILES = ("im0.png", "im1.png", "disp0.pfm", "masks0.png", "calib.json", "calib.txt")
#: The left view's layer-2 files, decoded with ``layers=True`` where the sample has them.
LAYER_DECODED = layer_files(0)


def decode_ours(name: str, files: Mapping[str, bytes], where: str, layers: bool = False
                ) -> dict:
    """One sample dict from the bytes of its files (:data:`DECODED_FILES`, by file name;
    ``where`` names the folder or shard member in errors).

    ``valid`` is the VALID bit of ``masks0.png``; ``calib`` is ``calib.json`` as written;
    ``ndisp`` the ``calib.txt`` bound when it has one. With ``layers``, a sample that has
    the :data:`LAYER_DECODED` files also gets the layer-2 keys
    (:func:`train.datasets.sample.add_layer2`); one rendered before layered ground truth
    gets none.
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
    if layers and all(f in files for f in LAYER_DECODED):
        disp_name, weight_name = LAYER_DECODED
        layer = decode_second_layer(files[disp_name], files[weight_name],
                                    f"{where}/{disp_name}")
        add_layer2(sample, layer.disparity, layer.valid, layer.weight)
    return sample


class OurCorpus(StereoDataset):
    """Every sample with an ``ok`` manifest line, in index order.

    Reads ``im0.png``, ``im1.png``, ``disp0.pfm``, ``masks0.png`` (uint16 bits; ``valid``
    is the VALID bit), ``calib.json`` (K0, K1, R, T as written) and ``calib.txt``
    (``ndisp``). Names are ``"ours/<dataset folder>/<sample id>"``. ``layers`` also reads
    layer 2 (:func:`decode_ours`).
    """

    def __init__(self, root: Path, transform: Transform | None = None, seed: int = 0,
                 layers: bool = False) -> None:
        ds = Dataset(Path(root))
        if not (ds.root / "dataset.json").is_file():
            raise SpecError(f"{root}: not a dataset folder (no dataset.json)")
        items = [(ds.sample_dir(i), f"ours/{ds.root.name}/{e['id']}")
                 for i, e in sorted(ds.finished().items())]
        super().__init__(items, transform, seed, where=f"{root}: manifest.jsonl")
        self.layers = layers

    def load(self, item: tuple[Path, str]) -> dict:
        folder, name = item
        wanted = DECODED_FILES + (LAYER_DECODED if self.layers else ())
        files = {f: (folder / f).read_bytes() for f in wanted if (folder / f).is_file()}
        return decode_ours(name, files, str(folder), self.layers)
