"""CPU benchmark of the MoCha-V2 network (mocha/).

For each backbone: parameter count (total and trainable), inference seconds and peak
memory per image size and iteration count, and one training step's seconds and peak
memory. Prints a table and writes JSON (``--out``, default
``bench/results/model.json``).

Method. Weights are random (``pretrained=False``; nothing is downloaded); inputs are
random images in [0, 255] with a rectified calibration, so REMP runs its camera-model
path. Each image size gets one untimed 1-iteration warm-up forward; every measurement
is one timed run (``time.perf_counter``), batch 1, float32, eval mode and
``torch.no_grad()`` for inference. Memory is the process' peak resident set size
(Linux ``VmHWM``), reset before each measurement by writing ``5`` to
``/proc/self/clear_refs``; ``peak_mb`` is that peak and ``delta_mb`` the peak minus
the resident size just before the run (weights and earlier allocations excluded).
Where the reset is not available the peak is the monotone ``ru_maxrss``
(``memory_method`` in the JSON says which).

Allocator. Unless ``--system-malloc`` is given, the script re-executes itself with
glibc's ``MALLOC_MMAP_THRESHOLD_=32 MiB`` and ``MALLOC_TRIM_THRESHOLD_=16 GiB``, so
large tensor buffers are reused instead of being returned to the OS and faulted in
again at every operation; on the 2-core VM this was measured to make CPU inference
about 3x faster (the effect jemalloc/tcmalloc have in CPU deployments). The heap is
trimmed (``malloc_trim``) before each measurement, so cached memory of an earlier run
does not inflate the next one's peak. The JSON records the allocator settings used.

Side by side with the authors' code. ``--v1 PATH`` (a copy of
github.com/ZYangChen/MoCha-Stereo, its root or its ``MoCha-Stereo/`` folder; never part
of this repository) times MoCha-Stereo V1 beside ours at the same sizes, iterations and
threads, batch 1, float32, random weights on both sides: every measurement runs the two
models alternately (``--repeat`` pairs, the order swapped every pair, in one process),
and the table gives the medians and the ratio ours / V1. V1 is built with its own
defaults (``train_stereo.py``: hidden 128 x 3, 3 LSTM levels, 2 lookup levels of radius
4, ``max_disp`` 192, no mixed precision); its feature network hard-codes
``tf_efficientnetv2_l`` with ``pretrained=True`` and a checkpoint file, so the bench builds
it with ``pretrained=False`` (timm's random initialisation, as ours). Its
``core/update.py`` imports ``opt_einsum.contract`` without using it; where
``opt_einsum`` is not installed a stand-in module (``contract = torch.einsum``) is put in
``sys.modules``. V1 runs unchanged on the CPU (its ``autocast`` is disabled with
``mixed_precision=False``) and needs H and W divisible by 32 (ours pads). The training
step is each code's own: V1 in train mode with its ``freeze_bn()`` (all 2D batch norm in
eval mode) and its six backbone stages frozen; ours with the backbone frozen as the
paper trains it (the state ``backbone_weights`` gives). Both use the loss of Eq. 11 on
their outputs and AdamW over their trainable parameters.

Usage: ``python bench/model.py`` (full run; several minutes on a small CPU),
``python bench/model.py --quick`` (tiny smoke run),
``python bench/model.py --v1 PATH --backbones tf_efficientnetv2_l --sizes 256x512
--iters 4,16,32 --threads 2`` (ours beside V1).
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import json
import os
import platform
import resource
import statistics
import sys
import time
import types
from pathlib import Path
from unittest import mock

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mocha import MoChaConfig, MoChaV2


def _status_kb(field: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _trim_heap() -> None:
    """Give the allocator's cached free memory back to the OS (glibc ``malloc_trim``)."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


class Meter:
    """Wall time and peak RSS of one block."""

    def __init__(self):
        self.method = "VmHWM reset via /proc/self/clear_refs" if _reset_peak() else "ru_maxrss"

    def __enter__(self):
        _trim_heap()
        _reset_peak()
        self.rss0 = _status_kb("VmRSS") or 0
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.t0
        peak = _status_kb("VmHWM") if self.method.startswith("VmHWM") else None
        if peak is None:
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        self.peak_mb = peak / 1024
        self.delta_mb = max(peak - self.rss0, 0) / 1024


def _size(text: str) -> tuple[int, int]:
    h, w = text.lower().split("x")
    return int(h), int(w)


def _inputs(h: int, w: int):
    gen = torch.Generator().manual_seed(0)
    left = torch.rand(1, 3, h, w, generator=gen) * 255
    right = torch.rand(1, 3, h, w, generator=gen) * 255
    f = 0.8 * w
    k = torch.tensor([[[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]]])
    calib = {"K0": k, "K1": k.clone(), "R": torch.eye(3)[None], "T": torch.tensor([[-0.1, 0, 0]])}
    return left, right, calib


def _loss(d0: torch.Tensor, preds: list[torch.Tensor], gt: torch.Tensor) -> torch.Tensor:
    """Eq. 11: smooth L1 on the initial disparity plus 0.9-weighted L1 of every iteration."""
    n = len(preds)
    loss = torch.nn.functional.smooth_l1_loss(d0, gt)
    return loss + sum(0.9 ** (n - k - 1) * (p - gt).abs().mean() for k, p in enumerate(preds))


class Ours:
    """MoCha-V2 of ``mocha/`` behind the interface the bench times."""

    label = "ours"

    def __init__(self, backbone: str, frozen: bool = False):
        self.name = backbone
        torch.manual_seed(0)
        self.model = MoChaV2(MoChaConfig(backbone=backbone))
        if frozen:  # the state backbone_weights gives, without a checkpoint file
            self.model.features.backbone.requires_grad_(False)
            self.model.features.frozen = True
        self.opt = None

    def params(self) -> tuple[int, int]:
        ps = list(self.model.parameters())
        return sum(p.numel() for p in ps), sum(p.numel() for p in ps if p.requires_grad)

    def infer(self, left, right, calib, iters: int) -> None:
        with torch.no_grad():
            self.model.eval()(left, right, calib=calib, iters=iters)

    def train_step(self, left, right, calib, gt, iters: int) -> None:
        self.model.train()
        if self.opt is None:
            self.opt = torch.optim.AdamW(
                [p for p in self.model.parameters() if p.requires_grad], lr=2e-4)
        self.opt.zero_grad()
        d0, preds = self.model(left, right, calib=calib, iters=iters)
        _loss(d0, preds, gt).backward()
        self.opt.step()


class V1:
    """The authors' MoCha-Stereo V1 (a copy given by path) behind the same interface."""

    label = "V1"
    name = "MoCha-Stereo V1"

    def __init__(self, path: str):
        root = Path(path).resolve()
        if (root / "MoCha-Stereo" / "core").is_dir():
            root = root / "MoCha-Stereo"
        if not (root / "core" / "mocha_stereo.py").is_file():
            raise SystemExit(f"--v1 {path}: no core/mocha_stereo.py (give the MoCha-Stereo "
                             "repository or its MoCha-Stereo/ folder)")
        if importlib.util.find_spec("opt_einsum") is None:
            stub = types.ModuleType("opt_einsum")  # imported, never called, by core/update.py
            stub.contract = torch.einsum
            sys.modules["opt_einsum"] = stub
        import timm

        create = timm.create_model

        def random_init(*args, **kwargs):  # V1 hard-codes pretrained=True and a file
            return create(*args, **{**kwargs, "pretrained": False})

        sys.path.insert(0, str(root))
        try:
            from core.mocha_stereo import Mocha

            args = argparse.Namespace(
                hidden_dims=[128] * 3, n_downsample=2, n_gru_layers=3, corr_levels=2,
                corr_radius=4, max_disp=192, mixed_precision=False,
                corr_implementation="reg", shared_backbone=False, slow_fast_gru=False)
            torch.manual_seed(0)
            with mock.patch.object(timm, "create_model", random_init):
                self.model = Mocha(args)
        finally:
            sys.path.remove(str(root))
        self.opt = None

    params = Ours.params

    def infer(self, left, right, calib, iters: int) -> None:
        with torch.no_grad():
            self.model.eval()(left, right, iters=iters, test_mode=True)

    def train_step(self, left, right, calib, gt, iters: int) -> None:
        self.model.train()
        self.model.freeze_bn()  # as its train_stereo.py
        if self.opt is None:
            self.opt = torch.optim.AdamW(
                [p for p in self.model.parameters() if p.requires_grad], lr=2e-4)
        self.opt.zero_grad()
        d0, preds = self.model(left, right, iters=iters)
        _loss(d0, preds, gt).backward()
        self.opt.step()


def _measure(meter: Meter, fn) -> dict:
    with meter as m:
        fn()
    return {"seconds": m.seconds, "peak_mb": m.peak_mb, "delta_mb": m.delta_mb}


def _median(runs: list[dict]) -> dict:
    out = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    out["runs_s"] = [r["seconds"] for r in runs]
    return out


def bench_models(models: list, sizes, iters, train_size, train_iters, meter: Meter,
                 repeat: int) -> list[dict]:
    """Time every model on every measurement; with several models the runs alternate
    (the order swapped every repeat). Returns one result dict per model."""
    results = []
    for model in models:
        total, trainable = model.params()
        results.append({"backbone": model.name, "model": model.label,
                        "params_total": total, "params_trainable": trainable,
                        "inference": [], "train_step": None})

    def alternate(fn) -> list[dict]:
        runs = [[] for _ in models]
        for rep in range(repeat):
            order = range(len(models)) if rep % 2 == 0 else reversed(range(len(models)))
            for i in order:
                runs[i].append(_measure(meter, lambda i=i: fn(models[i])))
        return [_median(r) for r in runs]

    for h, w in sizes:
        left, right, calib = _inputs(h, w)
        for model in models:
            model.infer(left, right, calib, 1)  # warm-up
        for n in iters:
            run = alternate(lambda mdl, a=(left, right, calib, n): mdl.infer(*a))
            for res, m in zip(results, run, strict=True):
                res["inference"].append({"height": h, "width": w, "iters": n, **m})
                print(f"  {res['backbone']} {h}x{w} iters={n}: {m['seconds']:.2f} s", flush=True)
    h, w = train_size
    left, right, calib = _inputs(h, w)
    gt = torch.full((1, 1, h, w), 10.0)
    for model in models:
        model.train_step(left, right, calib, gt, 1)  # warm-up
    run = alternate(lambda mdl: mdl.train_step(left, right, calib, gt, train_iters))
    for res, m in zip(results, run, strict=True):
        res["train_step"] = {"height": h, "width": w, "iters": train_iters, **m}
        print(f"  {res['backbone']} train step {h}x{w} iters={train_iters}: "
              f"{m['seconds']:.2f} s", flush=True)
    return results


def ratio_table(ours: dict, v1: dict) -> str:
    """Ours beside V1: seconds (medians) and ours / V1."""
    lines = [f"params: ours {ours['params_total'] / 1e6:.1f} M "
             f"(trainable {ours['params_trainable'] / 1e6:.1f} M), "
             f"V1 {v1['params_total'] / 1e6:.1f} M "
             f"(trainable {v1['params_trainable'] / 1e6:.1f} M)",
             "| config | ours s | V1 s | ratio |", "|---|---|---|---|"]
    rows = [(f"inference {a['height']}x{a['width']}, {a['iters']} iterations", a, b)
            for a, b in zip(ours["inference"], v1["inference"], strict=True)]
    t, u = ours["train_step"], v1["train_step"]
    rows.append((f"train step {t['height']}x{t['width']}, {t['iters']} iterations", t, u))
    for name, a, b in rows:
        lines.append(f"| {name} | {a['seconds']:.2f} | {b['seconds']:.2f} | "
                     f"{a['seconds'] / b['seconds']:.2f} |")
    return "\n".join(lines)


def table(results: list[dict]) -> str:
    lines = []
    for r in results:
        lines.append(f"{r['backbone']}: params total {r['params_total'] / 1e6:.2f} M, "
                     f"trainable {r['params_trainable'] / 1e6:.2f} M")
        lines.append(f"  {'size':>9} {'iters':>5} {'seconds':>8} {'peak MB':>8} {'delta MB':>8}")
        rows = [(f"{x['height']}x{x['width']}", str(x["iters"]), x) for x in r["inference"]]
        t = r["train_step"]
        rows.append((f"{t['height']}x{t['width']}", f"{t['iters']}T", t))
        for size, it, x in rows:
            lines.append(f"  {size:>9} {it:>5} {x['seconds']:8.2f} {x['peak_mb']:8.0f} "
                         f"{x['delta_mb']:8.0f}")
    lines.append("(T = one training step: forward, Eq. 11 loss, backward, AdamW step)")
    return "\n".join(lines)


MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": str(32 << 20), "MALLOC_TRIM_THRESHOLD_": str(16 << 30)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench/results/model.json", help="JSON output path")
    ap.add_argument("--backbones", default="tf_efficientnetv2_l,mobilenetv2_100")
    ap.add_argument("--sizes", default="256x512,540x960", help="HxW list")
    ap.add_argument("--iters", default="1,4,16,32")
    ap.add_argument("--train-size", default="256x512")
    ap.add_argument("--train-iters", type=int, default=22, help="paper: 22")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    ap.add_argument("--system-malloc", action="store_true",
                    help="keep glibc's default allocator thresholds")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: test_efficientnet, 64x128, 1 and 2 iterations")
    ap.add_argument("--v1", metavar="PATH",
                    help="a copy of the authors' MoCha-Stereo code: time it beside ours "
                         "(first of --backbones), alternating runs")
    ap.add_argument("--repeat", type=int, default=None,
                    help="timed runs per measurement, median reported (default 1; 3 with --v1)")
    args = ap.parse_args(argv)
    if not args.system_malloc and argv is None and any(
            os.environ.get(k) != v for k, v in MALLOC_ENV.items()):
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, **MALLOC_ENV})
    if args.quick:
        args.backbones, args.sizes, args.iters = "test_efficientnet", "64x128", "1,2"
        args.train_size, args.train_iters = "64x128", 2
    try:
        sizes = [_size(s) for s in args.sizes.split(",")]
        train_size = _size(args.train_size)
        iters = [int(i) for i in args.iters.split(",")]
    except ValueError:
        print("bench/model.py: --sizes/--train-size need HxW, --iters integers", file=sys.stderr)
        return 2
    repeat = args.repeat or (3 if args.v1 else 1)
    if args.threads:
        torch.set_num_threads(args.threads)
    meter = Meter()
    names = args.backbones.split(",")
    if args.v1:
        if any(h % 32 or w % 32 for h, w in [*sizes, train_size]):
            print("bench/model.py: V1 needs sizes divisible by 32", file=sys.stderr)
            return 2
        results = bench_models([Ours(names[0], frozen=True), V1(args.v1)], sizes, iters, train_size,
                               args.train_iters, meter, repeat)
    else:
        results = []
        for name in names:
            results += bench_models([Ours(name)], sizes, iters, train_size, args.train_iters,
                                    meter, repeat)
    report = {
        "results": results,
        "memory_method": meter.method,
        "timing": f"median of {repeat} timed run(s) per entry (alternating between models) "
                  "after one 1-iteration warm-up per size; batch 1; float32; random weights "
                  "and images; rectified calib (camera REMP)",
        "v1": str(Path(args.v1).resolve()) if args.v1 else None,
        "malloc_env": {k: os.environ.get(k) for k in MALLOC_ENV},
        "torch": torch.__version__, "threads": torch.get_num_threads(),
        "cpu_count": os.cpu_count(), "machine": platform.platform(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(out)
    print(table(results))
    if args.v1:
        print(ratio_table(results[0], results[1]))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
