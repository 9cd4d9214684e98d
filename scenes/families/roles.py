"""Materials for the builders' part roles (scenes/builders/parts.py ROLES)."""

from __future__ import annotations

import numpy as np

from scenes import material_library as lib
from scenes.spec import MaterialSpec


def role_material(role: str, rng: np.random.Generator, wet: bool = False,
                  snow: bool = False) -> MaterialSpec:
    """A material for a builder part role; ``wet`` / ``snow`` change ground surfaces."""
    grey = float(rng.uniform(0.35, 0.6))
    if role == "asphalt":
        return lib.snow(rng) if snow else lib.asphalt(rng, wet=wet)
    if role in ("concrete", "kerb"):
        if snow:
            return lib.snow(rng)
        return MaterialSpec(base_color=[grey] * 3, roughness=0.3 if wet else 0.85,
                            texture={"type": "noise", "scale": 0.05, "seed": int(rng.integers(1e6)),
                                     "amplitude": 0.4})
    if role == "plaster":  # painted render in a pale colour
        return MaterialSpec(base_color=[float(c) for c in rng.uniform(0.55, 0.9, 3)],
                            roughness=0.9, texture={"type": "noise", "scale": 0.03,
                                                    "seed": int(rng.integers(1e6)),
                                                    "amplitude": 0.2})
    if role == "brick":
        return MaterialSpec(base_color=[float(rng.uniform(0.4, 0.7)), 0.25, 0.18], roughness=0.8,
                            texture={"type": "tiles", "scale": 0.02, "aspect": 2.0,
                                     "offset": 0.5, "color2": [0.7, 0.7, 0.68]})
    if role in ("wood", "bark"):
        return MaterialSpec(base_color=[0.45, 0.3, 0.18], roughness=0.8,
                            texture={"type": "wood", "scale": 0.03,
                                     "seed": int(rng.integers(1e6))})
    if role == "leaf":
        return MaterialSpec(base_color=[0.15, float(rng.uniform(0.3, 0.5)), 0.1], roughness=0.7,
                            texture={"type": "noise", "scale": 0.05,
                                     "seed": int(rng.integers(1e6)), "amplitude": 0.6})
    table = {"wire": lambda: MaterialSpec(base_color=[0.08] * 3, roughness=0.4, metallic=1.0),
             "metal": lambda: lib.brushed_metal(rng), "paint": lambda: lib.car_paint(rng),
             "glass": lib.glass_pane, "plastic": lambda: lib.glossy_plastic(rng),
             "rubber": lambda: MaterialSpec(base_color=[0.03] * 3, roughness=0.9),
             "frame": lambda: MaterialSpec(base_color=[0.85] * 3, roughness=0.3),
             "fabric": lambda: lib.matte_plastic(rng, True), "mirror": lib.mirror}
    return table[role]()
