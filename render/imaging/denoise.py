"""Denoising of rendered linear radiance (``render.denoise: oidn``), before the sensor model.

:func:`denoise` runs Intel Open Image Denoise (OIDN, the ``pyoidn`` binding) on the CPU:
its ``RT`` filter in HDR mode at ``high`` quality, guided by the first-hit albedo and
shading normal of the same pixels (Mitsuba's ``aov`` integrator, rendered with the same
sensor, box pixel filter, spp and seed as the radiance: see
:meth:`render.mitsuba.renderer.MitsubaRenderer.render_aovs`). The auxiliary images are
treated as noisy (OIDN prefilters them), since at low spp their edges are.

Each view is denoised alone, with its own AOVs and the same settings; the result is a
pure function of its inputs (OIDN on the CPU is deterministic). Ground truth never passes
through here. Measurements and the recommended settings: docs/realism.md, "Denoising".
"""

from __future__ import annotations

import sys

import numpy as np

#: OIDN quality: ``high`` (``balanced`` is the same network on the CPU) or ``fast``
#: (about twice as fast, slightly blurrier).
QUALITY = "high"


def _image(x: np.ndarray, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    x = np.asarray(x, dtype=np.float32)
    if x.ndim != 3 or x.shape[2] != 3 or (shape is not None and x.shape != shape):
        want = "(H, W, 3)" if shape is None else str(shape)
        raise ValueError(f"denoise: {name} must have shape {want}, got {x.shape}")
    return np.ascontiguousarray(np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0))


def _pyoidn():
    """The ``pyoidn`` module, imported without torch when torch is not loaded yet.

    pyoidn imports torch at its own import if it can (about 3 s of a render worker's
    start, for its optional torch-tensor inputs, which we never pass: we hand it numpy
    arrays). While it is imported, ``sys.modules["torch"] = None`` makes that import
    fail, so pyoidn takes its numpy-only path; the entry is removed afterwards, and a
    process that has torch already (training) imports pyoidn as it is.
    """
    if "pyoidn" in sys.modules or "torch" in sys.modules:
        import pyoidn

        return pyoidn
    sys.modules["torch"] = None  # type: ignore[assignment]
    try:
        import pyoidn
    finally:
        if sys.modules.get("torch", 0) is None:
            del sys.modules["torch"]
    return pyoidn


def denoise(radiance: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Denoised copy of one view's linear RGB radiance.

    Args:
        radiance: (H, W, 3) linear radiance, HDR (values above 1 are kept); negative
            and non-finite values are taken as 0.
        albedo: (H, W, 3) first-hit diffuse reflectance in [0, 1] (0 on the sky and on
            purely specular surfaces), clipped to that range.
        normal: (H, W, 3) pixel-averaged first-hit shading normal, components in
            [-1, 1] (world space; 0 on the sky), clipped to that range.

    Returns:
        (H, W, 3) float32 denoised linear radiance, non-negative.
    """
    pyoidn = _pyoidn()  # optional at import time: only scenes with render.denoise: oidn need it
    color = np.maximum(_image(radiance, "radiance"), 0.0)
    albedo = np.clip(_image(albedo, "albedo", color.shape), 0.0, 1.0)
    normal = np.clip(_image(normal, "normal", color.shape), -1.0, 1.0)
    out = pyoidn.denoise(color, albedo, normal, hdr=True, clean_aux=False, quality=QUALITY)
    return np.maximum(np.asarray(out, dtype=np.float32), 0.0)
