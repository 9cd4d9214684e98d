"""The per-pixel mask bitfield of ``masks0.png`` / ``masks1.png`` (uint16) and its helpers."""

from __future__ import annotations

from enum import IntFlag

import numpy as np


class Mask(IntFlag):
    """Bit meanings (docs/architecture.md, "Masks"); a pixel may carry several."""

    VALID = 1 << 0
    OCCLUDED = 1 << 1
    OUT_OF_VIEW = 1 << 2
    SPECULAR = 1 << 3
    TRANSPARENT = 1 << 4
    THIN = 1 << 5
    SKY = 1 << 6
    EDGE = 1 << 7
    PARTICLE = 1 << 8
    LOW_VISIBILITY = 1 << 9
    TEXTURELESS = 1 << 10


def has(masks: np.ndarray, bit: Mask) -> np.ndarray:
    """Boolean (H, W): pixels of a uint16 mask image with ``bit`` set."""
    return (masks & np.uint16(bit)) != 0


def nocc_from_masks(masks: np.ndarray) -> np.ndarray:
    """Middlebury ``mask0nocc`` (uint8): 255 non-occluded, 128 occluded or out of view,
    0 invalid (no ground truth)."""
    out = np.zeros(masks.shape, dtype=np.uint8)
    valid = has(masks, Mask.VALID)
    hidden = has(masks, Mask.OCCLUDED) | has(masks, Mask.OUT_OF_VIEW)
    out[valid & ~hidden] = 255
    out[valid & hidden] = 128
    return out
