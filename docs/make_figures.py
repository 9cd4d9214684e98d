"""Regenerates the pictures in docs/images/ (run from the repository root):

    python docs/make_figures.py

* quickstart.png: the README example (docs/examples/two-objects.json) at 64 spp.
* stress_*.png, family_*.png: contact sheets for docs/scenes.md (small renders).
* layered_truth.png: image, layer 1, layer 2 and its weight of a reflective stress case
  (docs/layered-truth.md).
* environment_mirror.png: the same panels of docs/examples/envmap-mirror.json, a mirror
  that shows an HDR environment (docs/scene-format.md).
* miscalibration_flow.png: the flow field of a perturbed rig (docs/mis-rectification.md).
* focus_shares.png: per-class pixel shares of a flying corpus before and after
  ``generate --focus docs/examples/focus-metrics.json`` (docs/focus.md).

``python docs/make_figures.py NAME...`` makes only the named figures (quickstart,
scenes, layered, environment, miscalibration, focus).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from render.api import generate, render_file, render_sample, render_stress
from render.corpus.dataset import mask_shares
from render.corpus.preview import contact_sheet
from render.io import read_pfm, read_png
from render.options import RenderOptions
from render.truth.layers import read_second_layer
from scenes.families import FAMILIES, load_family_config, sample_scene
from scenes.spec import SceneSpec
from scenes.stress import SUITES, default_rig, reflective
from train.evaluate import colourise
from train.metrics import CLASSES

DOCS = Path(__file__).resolve().parent
IMAGES = DOCS / "images"
#: Dataset seed of the family sheets: its first three street and indoor samples include
#: two lit by an HDR environment map each (skies in the street's glass and puddles,
#: window views and mirrors indoors); chosen by their manifest parameters.
FAMILY_SEED = 34


def shrink(path: Path) -> None:
    """Re-save a sheet with a 96-colour palette: the docs keep small pictures."""
    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)


def quickstart() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        sample = Path(tmp) / "sample"
        render_file(DOCS / "examples" / "two-objects.json", sample, RenderOptions(spp=64))
        contact_sheet([sample], IMAGES / "quickstart.png", ["two-objects.json"])


def dataset_sheet(root: Path, out: Path, select=None) -> None:
    """Contact sheet of a dataset folder's samples (optionally a subset of its cases)."""
    lines = [json.loads(x) for x in (root / "manifest.jsonl").read_text().splitlines()]
    lines = [x for x in lines if select is None or select(x)]
    contact_sheet([root / "samples" / x["id"] for x in lines], out,
                  [x.get("case", x.get("family", x["id"])) for x in lines])


def scene_sheets(tmp: Path) -> None:
    """Contact sheets of every stress suite and three samples of each family (160x120,
    seed :data:`FAMILY_SEED`)."""
    render_stress("all", tmp / "stress", width=160, height=120, spp=16)
    for suite in SUITES:
        dataset_sheet(tmp / "stress", IMAGES / f"stress_{suite}.png",
                      lambda x, suite=suite: x["suite"] == suite)
    for family in FAMILIES:
        cfg = DOCS.parent / "configs" / "families" / f"{family}.yaml"
        generate(cfg, tmp / family, n=3, seed=FAMILY_SEED, spp=16, size=(160, 120))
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


def layer_panels(folder: Path, out: Path) -> None:
    """Left image, layer 1, layer 2 (layer 1 where there is none, grey where its path
    ends in the sky) and the layer-2 weight of a sample folder, one disparity colour
    scale, side by side into ``out``."""
    d1 = read_pfm(folder / "disp0.pfm")
    layer = read_second_layer(folder, 0)
    vmax = float(d1.max())
    second = colourise(np.where(layer.valid, layer.disparity, d1), vmax)
    second[(layer.weight > 0) & ~layer.valid] = 128
    weight = np.repeat((255 * layer.weight)[..., None], 3, axis=2).astype(np.uint8)
    labelled([read_png(folder / "im0.png"), colourise(d1, vmax), second, weight],
             ["im0.png", "disp0.pfm (layer 1)", "disp0_layer2.pfm", "layer2_weight0.exr W"]
             ).save(out)


def layered_figure(tmp: Path) -> None:
    """:func:`layer_panels` of ``reflective_1`` at 320x240."""
    case = reflective(default_rig(320, 240), 0)[1]
    folder = tmp / case.name
    render_sample(SceneSpec.from_dict(case.scene), folder, RenderOptions(spp=32))
    layer_panels(folder, IMAGES / "layered_truth.png")


def environment_figure(tmp: Path) -> None:
    """:func:`layer_panels` of docs/examples/envmap-mirror.json (a mirror and a metal
    ball under the built-in ``city`` map: the mirror shows the environment, whose
    pixels are sky in both layers) at its 64 spp."""
    render_file(DOCS / "examples" / "envmap-mirror.json", tmp / "envmap-mirror")
    layer_panels(tmp / "envmap-mirror", IMAGES / "environment_mirror.png")


def miscalibration_flow(tmp: Path) -> None:
    """A flying sample whose right camera is off (pitch 1, roll 1 degree, focal +1 %,
    cy + 1 px): left, true right image, flow0 dy, and flow0 - (-disp0, 0) as arrows."""
    cfg = load_family_config(DOCS.parent / "configs" / "families" / "flying.yaml")
    cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"width": 160,
                                                                     "height": 120})})
    scene = sample_scene(cfg, 1, 0)[0].to_dict()
    scene["rig"]["miscalibration"] = {"pitch": 1.0, "roll": 1.0, "focal_scale": 0.01,
                                      "cy_offset": 1.0}
    sample = tmp / "miscalibrated"
    render_sample(SceneSpec.from_dict(scene), sample, RenderOptions(spp=16))
    flow, disp = read_pfm(sample / "flow0.pfm"), read_pfm(sample / "disp0.pfm")
    valid = flow[..., 2] > 0
    fig = Figure(figsize=(10.4, 2.3), dpi=90)
    axes = fig.subplots(1, 4)
    for ax, name, title in ((axes[0], "im0.png", "left"),
                            (axes[1], "im1.png", "right (true camera)")):
        ax.imshow(read_png(sample / name))
        ax.set_title(title, fontsize=9)
    dy = np.where(valid, flow[..., 1], np.nan)
    cmap = colormaps["viridis"].with_extremes(bad="0.85")
    shown = axes[2].imshow(dy, cmap=cmap)
    axes[2].set_title("flow0 dy (px; grey: not valid)", fontsize=9)
    fig.colorbar(shown, ax=axes[2], fraction=0.046, pad=0.02)
    axes[3].imshow(read_png(sample / "im0.png"), alpha=0.5)
    v, u = np.mgrid[6:120:12, 6:160:12]
    keep = valid[v, u]
    ex, ey = flow[..., 0] + disp, flow[..., 1]
    axes[3].quiver(u[keep], v[keep], ex[v, u][keep], ey[v, u][keep], color="red",
                   angles="xy", scale_units="xy", scale=1 / 2, width=0.006)
    axes[3].set_title("flow0 - (-disp0, 0), drawn 2x", fontsize=9)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(IMAGES / "miscalibration_flow.png")


def focus_shares(tmp: Path, n: int = 10) -> None:
    """Per-class pixel shares of ``n`` flying pairs (96x72) before and after focusing on
    the example metrics file, with the factor of each class."""
    cfg = DOCS.parent / "configs" / "families" / "flying.yaml"
    metrics = DOCS / "examples" / "focus-metrics.json"
    generate(cfg, tmp / "base", n, seed=4, spp=4, size=(96, 72))
    generate(cfg, tmp / "focused", n, seed=4, spp=4, size=(96, 72), focus=metrics)
    factors = json.loads((tmp / "focused" / "dataset.json").read_text())["focus"]["factors"]
    before, after = (mask_shares([tmp / name], CLASSES) for name in ("base", "focused"))
    names = list(CLASSES)
    x = np.arange(len(names))
    fig = Figure(figsize=(7.5, 2.8), dpi=90)
    ax = fig.subplots()
    ax.bar(x - 0.2, [100 * before[k] for k in names], 0.4, label="flying.yaml")
    ax.bar(x + 0.2, [100 * after[k] for k in names], 0.4, label="--focus (example metrics)")
    ax.set_xticks(x, [f"{k}\nx{factors[k]:.2f}" for k in names], fontsize=8)
    ax.set_ylabel("% of pixels")
    ax.legend(fontsize=8)
    ax.set_title(f"mask classes of {n} flying pairs, before and after focusing "
                 "(factor per class)", fontsize=9)
    fig.tight_layout()
    fig.savefig(IMAGES / "focus_shares.png")
    print({k: (round(100 * before[k], 3), round(100 * after[k], 3)) for k in names})


if __name__ == "__main__":
    chosen = set(sys.argv[1:]) or {"quickstart", "scenes", "layered", "environment",
                                   "miscalibration", "focus"}
    before = {png: png.stat().st_mtime_ns for png in IMAGES.glob("*.png")}
    if "quickstart" in chosen:
        quickstart()
    with tempfile.TemporaryDirectory() as tmp:
        if "scenes" in chosen:
            scene_sheets(Path(tmp))
        if "layered" in chosen:
            layered_figure(Path(tmp))
        if "environment" in chosen:
            environment_figure(Path(tmp))
        if "miscalibration" in chosen:
            miscalibration_flow(Path(tmp))
        if "focus" in chosen:
            focus_shares(Path(tmp))
    for png in IMAGES.glob("*.png"):
        if before.get(png) != png.stat().st_mtime_ns:  # only what this run wrote
            shrink(png)
    print(f"wrote {IMAGES}")
