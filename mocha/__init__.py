"""MoCha-V2 stereo network (paper: "Motif Channel Opened in a White-Box").

Depends on torch, timm, numpy and pydantic only. ``MoChaV2(MoChaConfig(...))`` is the model;
see :mod:`mocha.model` for the forward contract and ``docs/model.md`` for the choices
made where the paper is ambiguous.
"""

from mocha.config import MoChaConfig
from mocha.model import MoChaV2

__all__ = ["MoChaConfig", "MoChaV2"]
