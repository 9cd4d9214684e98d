"""The ground truth of one sample: both views, the true-geometry flow, fog as imaged.

:class:`GroundTruth` holds the ray casters of one scene (the solid geometry, and the
particles each view sees) and answers for the nominal rig (:func:`render.truth.views.
view_truth`) and, where the rig is miscalibrated, for the true one. It knows nothing of
the renderer behind the casters (:class:`render.truth.caster.RayCaster`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from render.sample_assets import SampleAssets
from render.truth.caster import RayCaster
from render.truth.edges import RiskyGeometry
from render.truth.views import (
    SurfaceTable,
    ViewTruth,
    correspondence_flow,
    view_transmittance,
    view_truth,
)
from scenes.spec import SceneSpec


class GroundTruth:
    """Exact ground truth of ``spec`` from its casters.

    Args:
        spec: the scene.
        solid: casts against every object except ``particle``-tagged ones (and never the
            fog ball), area lights included: particles and fog never change depth or
            disparity.
        particles: per view (0, 1), a caster against the particles that view sees, or
            None where it sees none (they only set PARTICLE bits).
        assets: the sample's rig (``rig``) and meshes (for the thin and small pieces of
            the EDGE test).
    """

    def __init__(self, spec: SceneSpec, solid: RayCaster,
                 particles: dict[int, RayCaster | None], assets: SampleAssets):
        self.spec = spec
        self.rig = assets.rig
        self.caster = solid
        self.particles = particles
        self.table = SurfaceTable.from_spec(spec)
        self.risky = RiskyGeometry.from_spec(spec, assets)  # for the adaptive EDGE test

    def truth(self, view: int) -> ViewTruth:
        """Ground truth of ``view`` for the nominal rig (what a perfect rig would give;
        the rig itself when it is not miscalibrated)."""
        return view_truth(self.caster, self.rig.nominal(), view, self.table,
                          self.particles[view], self.spec.fog, self.risky)

    def flow(self) -> np.ndarray | None:
        """``flow0`` (H, W, 3) float32 under the true geometry
        (:func:`render.truth.views.correspondence_flow`), or None for a perfect rig."""
        if self.rig.miscalibration is None:
            return None
        return correspondence_flow(self.caster, self.rig)

    def imaged(self, truths: tuple[ViewTruth, ViewTruth]) -> tuple[ViewTruth, ViewTruth]:
        """``truths`` as the images see them, for developing (fog compositing): for a
        miscalibrated rig with fog, the right view's transmittance along the true right
        camera's rays; otherwise ``truths`` unchanged."""
        if self.rig.miscalibration is None or self.spec.fog is None:
            return truths
        t1 = view_transmittance(self.caster, self.rig, 1, self.spec.fog)
        return truths[0], replace(truths[1], transmittance=t1)
