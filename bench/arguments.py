"""Command-line values shared by the bench scripts (imported as ``bench.arguments`` once a
script has put the repository first on ``sys.path``)."""

from __future__ import annotations

from scenes.errors import SpecError


def parse_size(text: str, example: str = "320x240") -> tuple[int, int]:
    """``--size WxH`` -> (width, height), each at least 32 pixels; a :class:`SpecError`
    naming the value otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SpecError(f"--size {text}: expected WIDTHxHEIGHT, e.g. {example}") from None
    if w < 32 or h < 32:
        raise SpecError(f"--size {text}: width and height must be >= 32")
    return w, h


def fit_crop(crop: tuple[int, int], size: tuple[int, int]) -> tuple[int, int]:
    """The training crop ``(H, W)`` for samples of ``size`` ``(W, H)``: each side kept
    where the samples hold it, else reduced to the sample's side rounded down to a
    multiple of 32 (the network's coarsest stride), so that small samples are cropped,
    never upscaled to fit the crop."""
    w, h = size
    return tuple(c if c <= s else max(32, s // 32 * 32) for c, s in zip(crop, (h, w), strict=True))
