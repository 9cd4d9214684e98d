"""Regenerates the pictures in docs/images/ (run from the repository root):

    python docs/make_figures.py

* quickstart.png: the README example (docs/examples/two-objects.json) at 64 spp.
* stress_*.png, family_*.png: contact sheets for docs/scenes.md (small renders).
* layered_truth.png: image, layer 1, layer 2 and its weight of a reflective stress case
  (docs/layered-truth.md).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from render.api import generate, render_file, render_sample, render_stress
from render.io import read_pfm, read_png
from render.layers import read_second_layer
from render.preview import contact_sheet
from scenes.families import FAMILIES
from scenes.spec import SceneSpec
from scenes.stress import SUITES, default_rig, reflective
from train.evaluate import colourise

DOCS = Path(__file__).resolve().parent
IMAGES = DOCS / "images"


def shrink(path: Path) -> None:
    """Re-save a sheet with a 96-colour palette: the docs keep small pictures."""
    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)


def quickstart() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        sample = Path(tmp) / "sample"
        render_file(DOCS / "examples" / "two-objects.json", sample, spp=64)
        contact_sheet([sample], IMAGES / "quickstart.png", ["two-objects.json"])


def dataset_sheet(root: Path, out: Path, select=None) -> None:
    """Contact sheet of a dataset folder's samples (optionally a subset of its cases)."""
    lines = [json.loads(x) for x in (root / "manifest.jsonl").read_text().splitlines()]
    lines = [x for x in lines if select is None or select(x)]
    contact_sheet([root / "samples" / x["id"] for x in lines], out,
                  [x.get("case", x.get("family", x["id"])) for x in lines])


def scene_sheets(tmp: Path) -> None:
    """Contact sheets of every stress suite and two samples of each family (160x120)."""
    render_stress("all", tmp / "stress", width=160, height=120, spp=16)
    for suite in SUITES:
        dataset_sheet(tmp / "stress", IMAGES / f"stress_{suite}.png",
                      lambda x, suite=suite: x["suite"] == suite)
    for family in FAMILIES:
        cfg = DOCS.parent / "configs" / "families" / f"{family}.yaml"
        generate(cfg, tmp / family, n=3, seed=1, spp=16, size=(160, 120))
        dataset_sheet(tmp / family, IMAGES / f"family_{family}.png")


def labelled(panels: list[np.ndarray], labels: list[str]) -> Image.Image:
    """(H, W, 3) uint8 panels side by side, each under a one-line label."""
    h, w = panels[0].shape[:2]
    sheet = Image.new("RGB", (w * len(panels), h + 14), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (panel, label) in enumerate(zip(panels, labels, strict=True)):
        sheet.paste(Image.fromarray(panel), (k * w, 14))
        draw.text((k * w + 3, 1), label, fill="black")
    return sheet


def layered_figure(tmp: Path) -> None:
    """Left image, layer 1, layer 2 (layer 1 where there is none, grey where its path
    ends in the sky) and the layer-2 weight of ``reflective_1`` at 320x240, one
    disparity colour scale."""
    case = reflective(default_rig(320, 240), 0)[1]
    folder = tmp / case.name
    render_sample(SceneSpec.from_dict(case.scene), folder, spp=32)
    d1 = read_pfm(folder / "disp0.pfm")
    layer = read_second_layer(folder, 0)
    vmax = float(d1.max())
    second = colourise(np.where(layer.valid, layer.disparity, d1), vmax)
    second[(layer.weight > 0) & ~layer.valid] = 128
    weight = np.repeat((255 * layer.weight)[..., None], 3, axis=2).astype(np.uint8)
    labelled([read_png(folder / "im0.png"), colourise(d1, vmax), second, weight],
             ["im0.png", "disp0.pfm (layer 1)", "disp0_layer2.pfm", "layer2_weight0.exr W"]
             ).save(IMAGES / "layered_truth.png")


if __name__ == "__main__":
    quickstart()
    with tempfile.TemporaryDirectory() as tmp:
        scene_sheets(Path(tmp))
        layered_figure(Path(tmp))
    for png in IMAGES.glob("*.png"):
        shrink(png)
    print(f"wrote {IMAGES}")
