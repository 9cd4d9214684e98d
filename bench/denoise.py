"""Benchmark: image error against a high-spp reference and seconds per pair, raw vs denoised.

For each family scene (``--scenes family:index``, sampled through
:func:`scenes.families.sample_scene` with dataset seed ``--seed``, at the config's own image
size unless ``--size``), renders a ``--ref-spp`` reference of both views (linear radiance,
``render.denoise: off``) and then, for each ``--spp``, one full pair through
:func:`render.pipeline.render_sample` (images, exact ground truth, writing; ``linear_exr``)
with ``render.denoise`` ``off`` and ``oidn``. Every image is measured as the camera would
expose it: both views times the pair's exposure metered on the *reference* left view
(:func:`render.imaging.exposure.pair_exposure`, the scene's own sensor settings), clipped, sRGB
encoded and rounded to 8 bits (no sensor noise). Per row:

* ``s/pair``: the pair's seconds (build + images incl. AOVs and OIDN + truth + write);
* ``PSNR``: both views against the reference, peak 255;
* ``LR``: :func:`train.stats.photometric_residual`, the median over VALID, non-occluded
  (neither OCCLUDED nor OUT_OF_VIEW) left pixels of the mean over RGB of
  |I0 - I1(x - disp0)| (GT disparity, bilinear warp), 8-bit levels; ``LR ref``: the
  reference pair's own;
* ``grad``: the median gradient magnitude of :func:`train.stats.gradient_statistics`
  (luma after a 1 px Gaussian blur), divided by the reference's, mean of the views;
  ``grad 1px``: the same without the blur (finest texture; noise inflates it above 1,
  blur lowers it below 1; the reference's own noise counts in the denominator).

Ground-truth files (disparity, depth, masks) of all pairs of a scene must be
byte-identical; the script stops otherwise. Scenes with fog are refused (the EXR holds
radiance after fog). Before each spp an untimed pair warms the JIT kernel cache. The
references are cached under ``bench/results/denoise_cache``; the JSON holds each scene's
full spec (the samplers change; the spec reproduces the scene).

    python bench/denoise.py --ref-spp 512 --out bench/results/denoise.json
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import hashlib
import json
import os
import tempfile
import time

import numpy as np

from render.imaging.exposure import pair_exposure
from render.io import read_exr, read_pfm, read_png
from render.masks import Mask
from render.mitsuba.renderer import MitsubaRenderer
from render.options import RenderOptions
from render.pipeline import render_sample
from scenes.colour import linear_to_srgb
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec
from train.stats import gradient_statistics, photometric_residual

REPO = Path(__file__).resolve().parents[1]
TRUTH_FILES = ("disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr", "masks0.png",
               "masks1.png", "mask0nocc.png")


def scene_of(name: str, seed: int, size: tuple[int, int] | None) -> SceneSpec:
    family, index = name.split(":")
    cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
    if size is not None:
        cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(
            update={"width": size[0], "height": size[1]})})
    spec, _ = sample_scene(cfg, seed, int(index))
    if spec.fog is not None:
        raise SystemExit(f"{name}: has fog, pick another index (im*.exr holds fogged radiance)")
    return spec.model_copy(update={"render": spec.render.model_copy(update={"denoise": "off"})})


def reference(spec: SceneSpec, spp: int) -> tuple[list[np.ndarray], float]:
    key = hashlib.sha256(spec.to_json().encode()).hexdigest()[:16]
    cache = REPO / "bench" / "results" / "denoise_cache" / f"{key}_{spp}.npz"
    if cache.is_file():
        data = np.load(cache)
        return [data["v0"], data["v1"]], float(data["seconds"])
    t0 = time.perf_counter()
    renderer = MitsubaRenderer(spec)
    views = [renderer.render_view(v, spp=spp) for v in (0, 1)]
    seconds = time.perf_counter() - t0
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(cache, v0=views[0], v1=views[1], seconds=seconds)
    return views, seconds


def gradients(image: np.ndarray) -> tuple[float, float]:
    """Median gradient magnitude of an 8-bit image: after train.stats' 1 px blur, and
    without it (the same luma, central differences)."""
    luma = image @ np.array([0.299, 0.587, 0.114])
    return gradient_statistics(image)[0], float(np.median(np.hypot(*np.gradient(luma))))


def run_pair(spec: SceneSpec, mode: str, spp: int, folder: Path) -> tuple[dict, list]:
    spec = spec.model_copy(update={"render": spec.render.model_copy(update={"denoise": mode})})
    stats = render_sample(spec, folder, RenderOptions(spp=spp, linear_exr=True))
    views = []
    for v in (0, 1):
        ch = read_exr(folder / f"im{v}.exr")
        views.append(np.stack([ch[c] for c in "RGB"], -1))
    return stats.__dict__, views


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["flying:2", "indoor:2"],
                    help="family:index, sampled from configs/families/<family>.yaml")
    ap.add_argument("--seed", type=int, default=0, help="dataset seed of the samplers")
    ap.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), default=None,
                    help="image size (default: the family config's)")
    ap.add_argument("--spp", type=int, nargs="+", default=[4, 8, 16, 32])
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "denoise.json")
    args = ap.parse_args()

    rows, scenes = [], {}
    for name in args.scenes:
        spec = scene_of(name, args.seed, tuple(args.size) if args.size else None)
        ref, ref_s = reference(spec, args.ref_spp)
        exposure = pair_exposure(ref[0], spec.sensor)

        def camera(views, exposure=exposure):
            return [np.round(linear_to_srgb(v * e) * 255.0) for v, e in zip(views, exposure,
                                                                            strict=True)]

        scenes[name] = {"ref_spp": args.ref_spp, "ref_seconds": ref_s, "exposure": exposure,
                        "spec": spec.to_dict()}
        print(f"  reference {name} {spec.rig.width}x{spec.rig.height} at {args.ref_spp} spp: "
              f"{ref_s:.0f} s", flush=True)
        ref8 = camera(ref)
        ref_grad = [gradients(r) for r in ref8]
        with tempfile.TemporaryDirectory() as tmp:
            first = Path(tmp) / "truth"  # ground truth does not depend on spp or denoise
            run_pair(spec, "off", 1, first)
            d0 = read_pfm(first / "disp0.pfm")
            m0 = read_png(first / "masks0.png")
            region = ((m0 & Mask.VALID) != 0) & ((m0 & (Mask.OCCLUDED | Mask.OUT_OF_VIEW)) == 0)
            lr_ref = photometric_residual(ref8[0], ref8[1], d0, region)
            for spp in args.spp:
                # JIT warm-up: Dr.Jit compiles kernels per spp (path and AOV integrators)
                # and OIDN loads its weights once; a corpus worker runs warm.
                run_pair(spec, "oidn", spp, Path(tmp) / f"warm_{spp}")
                for mode in ("off", "oidn"):
                    folder = Path(tmp) / f"{mode}_{spp}"
                    st, views = run_pair(spec, mode, spp, folder)
                    for f in TRUTH_FILES:
                        if (folder / f).read_bytes() != (first / f).read_bytes():
                            raise SystemExit(f"{name} spp={spp} {mode}: {f} differs")
                    img8 = camera(views)
                    grad = [gradients(x) for x in img8]
                    mse = np.mean([np.mean((x - r) ** 2) for x, r in zip(img8, ref8,
                                                                         strict=True)])
                    rows.append({
                        "scene": name, "spp": spp, "denoise": mode,
                        "width": spec.rig.width, "height": spec.rig.height,
                        "seconds_per_pair": sum(st[k] for k in ("build_s", "images_s",
                                                                "truth_s", "write_s")),
                        **st,
                        "psnr_db": float(10.0 * np.log10(255.0**2 / max(mse, 1e-12))),
                        "lr_median": photometric_residual(img8[0], img8[1], d0, region),
                        "lr_median_ref": lr_ref,
                        "grad_ratio": float(np.mean([g[0] / r[0] for g, r in zip(
                            grad, ref_grad, strict=True)])),
                        "grad_1px_ratio": float(np.mean([g[1] / r[1] for g, r in zip(
                            grad, ref_grad, strict=True)])),
                    })
                    r = rows[-1]
                    print(f"  done {name} spp={spp} {mode}: {r['seconds_per_pair']:.2f} s/pair, "
                          f"{r['psnr_db']:.2f} dB", flush=True)

    header = (f"{'scene':<9} {'size':>8} {'spp':>4} {'denoise':>7} {'s/pair':>7} "
              f"{'images s':>8} {'PSNR dB':>8} {'LR':>5} {'LR ref':>6} {'grad':>5} "
              f"{'grad 1px':>8}")
    print(f"PSNR: 8-bit sRGB (reference-metered exposure) vs a {args.ref_spp}-spp reference, "
          f"both views")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['scene']:<9} {str(r['width']) + 'x' + str(r['height']):>8} {r['spp']:>4} "
              f"{r['denoise']:>7} {r['seconds_per_pair']:>7.2f} {r['images_s']:>8.2f} "
              f"{r['psnr_db']:>8.2f} {r['lr_median']:>5.2f} {r['lr_median_ref']:>6.2f} "
              f"{r['grad_ratio']:>5.2f} {r['grad_1px_ratio']:>8.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": os.uname().machine, "cpus": os.cpu_count(), "seed": args.seed,
            "psnr": "8-bit sRGB after the reference-metered exposure, both views",
            "scenes": scenes}
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
