"""``mocha-synth evaluate`` and ``predict``: a trained MoCha-V2 (or OpenCV SGBM, the
classical baseline, through the same code) on a data set, and on one image pair.

Metrics come from :mod:`train.metrics` over every region the data set supports. Each
benchmark also gets its own headline number (:data:`BENCHMARK_RULE`): KITTI D1-all,
Middlebury bad 2.0 on non-occluded pixels, ETH3D bad 1.0 on non-occluded pixels,
SceneFlow EPE, ours EPE (and every mask class), the built-in Motorcycle pair (format
``builtin``, no occlusion mask ships) bad 2.0 on all valid pixels. Our corpora with
layer-2 ground truth also get ``layers``: the errors against both layers on their
SPECULAR and TRANSPARENT pixels, and which one the method follows
(:class:`train.metrics.LayerAccumulator`). A corpus of ours with miscalibrated samples
also gets ``robustness``: metrics binned by vertical misalignment (:mod:`train.robustness`).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch
from matplotlib import colormaps

from mocha import MoChaConfig, MoChaV2
from render.io import write_pfm, write_png_rgb
from render.rig import StereoRig, read_calib_txt
from scenes.errors import SpecError
from train import checkpoint
from train.datasets import KITTI, LOADERS, BuiltinMotorcycle, MiddEval3
from train.datasets.sample import read_rgb
from train.metrics import LayerAccumulator, MetricAccumulator
from train.robustness import RobustnessAccumulator, vertical_misalignment
from train.robustness import markdown_table as robustness_table

#: format -> (region, metric) of the benchmark's own ranking rule.
BENCHMARK_RULE = {"kitti": ("all", "d1"), "middlebury": ("nocc", "bad_2"),
                  "eth3d": ("nocc", "bad_1"), "sceneflow": ("all", "epe"),
                  "ours": ("all", "epe"), "builtin": ("all", "bad_2")}


def load_model(path: Path, device: torch.device | str = "cpu") -> MoChaV2:
    """A MoCha-V2 in eval mode from a training checkpoint (its config travels with it).

    The backbone is built without its pretrained weights (``backbone_weights`` dropped):
    the checkpoint holds every trained value, so evaluating needs neither timm's hub nor
    the weights file the training run read, which may be gone or on another machine."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: checkpoint not found")
    state = checkpoint.load(path, map_location=device)
    model = MoChaV2(MoChaConfig.model_validate({**state["config"]["model"],
                                                "backbone_weights": None}))
    model.load_state_dict(state["model"])
    return model.to(device).eval()


class ModelMethod:
    """Callable ``(sample) -> (H, W) disparity`` with a trained network."""

    def __init__(self, model: MoChaV2, iters: int | None = None):
        self.model, self.iters = model, iters
        self.device = next(model.parameters()).device

    @torch.no_grad()
    def __call__(self, sample: dict) -> torch.Tensor:
        left = sample["left"][None].to(self.device)
        right = sample["right"][None].to(self.device)
        calib = {k: v[None].to(self.device) for k, v in sample["calib"].items()}
        return self.model(left, right, calib=calib, iters=self.iters)[0, 0].float().cpu()


class SGBMMethod:
    """OpenCV semi-global block matching on the colour images; invalid output -> 0.

    Each sample is searched over its own range ``[0, ndisp)`` where the source states one
    (``sample["ndisp"]``: Middlebury / ETH3D ``calib.txt``, our samples' ``calib.txt``
    bound, the built-in pair's ground-truth bound), else over ``[0, max_disp)`` (KITTI,
    SceneFlow: 192, the usual KITTI range), rounded up to a multiple of 16 as OpenCV
    requires. The parameters are fixed and stated by :meth:`describe`.
    """

    def __init__(self, max_disp: int = 192, block: int = 5):
        self.max_disp, self.block = max_disp, block
        self._matchers: dict[int, cv2.StereoSGBM] = {}

    def search_range(self, sample: dict) -> int:
        """Number of disparities searched for ``sample``: a multiple of 16, at most the
        largest one that leaves a block's width of the image (OpenCV refuses more)."""
        width = sample["left"].shape[-1]
        widest = max(16, (width - self.block) // 16 * 16)
        return min(int(np.ceil(sample.get("ndisp", self.max_disp) / 16) * 16), widest)

    def describe(self) -> str:
        b = self.block
        return (f"OpenCV {cv2.__version__} StereoSGBM, MODE_SGBM_3WAY on the RGB images, "
                f"block {b}, P1 = {8 * 3 * b * b}, P2 = {32 * 3 * b * b}, uniqueness 10, "
                f"speckle window 100 / range 2, disp12MaxDiff 1; search [0, ndisp) with the "
                f"sample's own ndisp where its format states one, else [0, {self.max_disp})")

    def _matcher(self, num: int) -> cv2.StereoSGBM:
        if num not in self._matchers:
            b = self.block
            self._matchers[num] = cv2.StereoSGBM_create(
                minDisparity=0, numDisparities=num, blockSize=b, P1=8 * 3 * b * b,
                P2=32 * 3 * b * b, uniquenessRatio=10, speckleWindowSize=100,
                speckleRange=2, disp12MaxDiff=1, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
        return self._matchers[num]

    def __call__(self, sample: dict) -> torch.Tensor:
        def rgb(t: torch.Tensor) -> np.ndarray:
            return np.ascontiguousarray(t.permute(1, 2, 0).numpy().clip(0, 255).astype(np.uint8))

        matcher = self._matcher(self.search_range(sample))
        d = matcher.compute(rgb(sample["left"]), rgb(sample["right"]))
        return torch.from_numpy(np.maximum(d.astype(np.float32) / 16.0, 0.0))


def guess_format(data: Path) -> str | None:
    """The layout of a real benchmark folder, from the folders it holds (or None)."""
    data = Path(data)
    if any((data / f"training{r}").is_dir() for r in "FHQ"):
        return "middlebury"
    if (data / "training" / "colored_0").is_dir() or (data / "training" / "image_2").is_dir():
        return "kitti"
    if (data / "two_view_training").is_dir():
        return "eth3d"
    if (data / "dataset.json").is_file():
        return "ours"
    return None


def parse_real(text: str) -> tuple[Path, str]:
    """``DIR[:FORMAT]`` (``--real``) -> (absolute folder, format); the format is guessed
    from the folder when not given."""
    folder, _, fmt = text.rpartition(":")
    if not folder or fmt not in LOADERS:
        folder, fmt = text, ""
    path = Path(folder).absolute()
    fmt = fmt or guess_format(path) or ""
    if not path.is_dir():
        raise SpecError(f"--real {text}: folder not found")
    if fmt not in LOADERS:
        raise SpecError(f"--real {text}: cannot tell the layout; add :FORMAT "
                        f"({', '.join(LOADERS)})")
    return path, fmt


def open_dataset(fmt: str, data: Path | None):
    """The loader of ``data`` in layout ``fmt`` (MiddEval3 resolution and KITTI year are
    read off the folder: the first of trainingF/H/Q; colored_0 means 2012). ``builtin``
    needs no folder."""
    if fmt not in LOADERS:
        raise SpecError(f"--format: unknown format '{fmt}' ({', '.join(LOADERS)})")
    if fmt == "builtin":
        return BuiltinMotorcycle()
    if data is None:
        raise SpecError(f"--data: required with --format {fmt}")
    data = Path(data)
    if not data.is_dir():
        raise SpecError(f"{data}: data folder not found")
    if fmt == "middlebury":
        found = [r for r in "FHQ" if (data / f"training{r}").is_dir()]
        if not found:
            raise SpecError(f"{data}: no trainingF, trainingH or trainingQ folder (MiddEval3)")
        return MiddEval3(data, resolution=found[0])
    if fmt == "kitti":
        return KITTI(data, year=2012 if (data / "training" / "colored_0").is_dir() else 2015)
    if fmt == "ours":
        return LOADERS[fmt](data, layers=True)
    return LOADERS[fmt](data)


def evaluate(method, data: Path | None, fmt: str, limit: int | None = None) -> dict:
    """Metrics of ``method`` over the samples of ``data`` in layout ``fmt``."""
    dataset = open_dataset(fmt, data)
    acc, layers = MetricAccumulator(), LayerAccumulator()
    count = len(dataset) if limit is None else min(limit, len(dataset))
    # ours: the robustness to mis-rectification, when some sample is miscalibrated
    sizes = ([vertical_misalignment(dataset.items[i][0]) for i in range(count)]
             if fmt == "ours" else [])
    robust = RobustnessAccumulator() if any(sizes) else None
    for i in range(count):
        s = dataset[i]
        pred = method(s)[None]
        acc.add(pred, s["disparity"], s["valid"], s.get("masks"))
        if "disparity_layer2" in s:
            layers.add(pred, s)
        if robust is not None:
            robust.add(sizes[i], pred, s["disparity"], s["valid"], s.get("masks"))
    result = acc.result()
    region, metric = BENCHMARK_RULE[fmt]
    out = {"format": fmt, "data": "scikit-image" if data is None else str(data),
           "samples": count, "regions": result,
           "benchmark": {"region": region, "metric": metric,
                         "value": result.get(region, {}).get(metric)}}
    if layers.sums:
        out["layers"] = layers.result()
    if robust is not None:
        out["robustness"] = robust.result()
    return out


def markdown_table(results: dict[str, dict]) -> str:
    """Rows: method x region; columns: EPE, D1 and bad-t in % (``-`` for empty regions)."""
    cols = ("epe", "d1", "bad_0.5", "bad_1", "bad_2", "bad_3")
    lines = ["| method | region | pixels | EPE | D1 % | bad 0.5 % | bad 1 % | bad 2 % | bad 3 % |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, res in results.items():
        for region, m in res["regions"].items():
            if not m["n"]:
                continue
            cells = [f"{m['epe']:.3f}"] + [f"{100 * m[c]:.2f}" for c in cols[1:]]
            lines.append(f"| {name} | {region} | {m['n']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" + layer_table(results)


def layer_table(results: dict[str, dict]) -> str:
    """Rows: method x class with both layers; errors against layer 1 and layer 2 on the
    same pixels, and the share that follows layer 2 (empty string when no result has
    layers)."""
    rows = [(name, cls, m) for name, res in results.items()
            for cls, m in res.get("layers", {}).items() if m["n"]]
    if not rows:
        return ""
    lines = ["", "Mirrors and glass: errors against layer 1 (the surface) and layer 2 (the "
             "virtual surface seen in it) on the same pixels.", "",
             "| method | class | pixels | EPE L1 | EPE L2 | bad 2 % L1 | bad 2 % L2 | "
             "follows L2 % (of separated) |", "|---|---|---|---|---|---|---|---|"]
    for name, cls, m in rows:
        follows = "-" if m["follows_layer2"] is None else (
            f"{100 * m['follows_layer2']:.1f} ({m['separated']})")
        lines.append(f"| {name} | {cls} | {m['n']} | {m['layer1']['epe']:.3f} | "
                     f"{m['layer2']['epe']:.3f} | {100 * m['layer1']['bad_2']:.2f} | "
                     f"{100 * m['layer2']['bad_2']:.2f} | {follows} |")
    return "\n".join(lines) + "\n"


def write_report(results: dict[str, dict], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(results, indent=2) + "\n")
    robust = robustness_table(results)
    (out / "metrics.md").write_text(markdown_table(results) + (
        "\nBy vertical misalignment (flow0):\n\n" + robust if robust else ""))


def predict_pair(model: MoChaV2, left: Path, right: Path, calib: Path | None, out: Path,
                 iters: int | None = None) -> dict[str, str]:
    """``mocha-synth predict``: disparity PFM, coloured PNG and (with calibration) depth.

    ``calib`` is a ``calib.json`` (ours) or a Middlebury ``calib.txt``; depth is
    Z = fx * B / (d + doffs) in metres (``depth.pfm``, +inf where d + doffs <= 0).
    """
    rig = None
    if calib is not None:
        calib = Path(calib)
        rig = (read_calib_txt(calib)[0] if calib.suffix == ".txt"
               else StereoRig.read_calib_json(calib).nominal())  # the believed calibration
    im0, im1 = read_rgb(Path(left)), read_rgb(Path(right))
    if im0.shape != im1.shape:
        raise SpecError(f"{right}: size {im1.shape[1]}x{im1.shape[0]} differs from "
                        f"{left} ({im0.shape[1]}x{im0.shape[0]})")
    sample = {"left": torch.from_numpy(im0).permute(2, 0, 1).float(),
              "right": torch.from_numpy(im1).permute(2, 0, 1).float(), "calib": {}}
    if rig is not None:
        sample["calib"] = {k: torch.as_tensor(getattr(rig, k), dtype=torch.float32)
                           for k in ("K0", "K1", "R", "T")}
    device = next(model.parameters()).device
    with torch.no_grad():
        calib_t = {k: v[None].to(device) for k, v in sample["calib"].items()} or None
        disp = model(sample["left"][None].to(device), sample["right"][None].to(device),
                     calib=calib_t, iters=iters)[0, 0].float().cpu().numpy()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_pfm(out / "disparity.pfm", disp)
    write_png_rgb(out / "disparity.png", colourise(disp))
    files = {"disparity": "disparity.pfm", "picture": "disparity.png"}
    if rig is not None:
        with np.errstate(divide="ignore"):
            depth = np.where(disp + rig.doffs > 0, rig.depth_from_disparity(disp), np.inf)
        write_pfm(out / "depth.pfm", depth.astype(np.float32))
        files["depth"] = "depth.pfm"
    return files


def colourise(disp: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """(H, W, 3) uint8 turbo colouring of a disparity map (0 .. vmax)."""
    vmax = float(np.nanmax(disp)) if vmax is None else vmax
    rgb = colormaps["turbo"](np.clip(disp / max(vmax, 1e-6), 0, 1))[..., :3]
    return (rgb * 255).astype(np.uint8)
