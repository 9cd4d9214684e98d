"""The scenes the ground truth casts rays against, built with Mitsuba once per sample.

One geometry-only scene (:func:`render.mitsuba.scene.build_scene` with
``geometry_only``: no BSDF parameters, textures, UVs or environment lights) holds every
solid object and area light; both views, the occlusion test, EDGE, layer 2 and the flow
cast against it. Where the Mitsuba image scene already holds exactly that geometry (no
particles, no per-view objects, no volumetric fog ball), it is used instead and nothing
more is built. Particles that a view sees get their own small geometry-only scene.
"""

from __future__ import annotations

from render.mitsuba.raycast import MitsubaCaster
from render.mitsuba.scene import build_scene, surface_keys
from render.sample_assets import SampleAssets
from render.truth.ground_truth import GroundTruth
from scenes.spec import SceneSpec


def solid_geometry_is_everything(spec: SceneSpec) -> bool:
    """Whether a scene of all of ``spec``'s objects and lights is exactly the geometry of
    the ground truth (so an image scene may serve as the truth's scene)."""
    volumetric = spec.fog is not None and spec.fog.mode == "volumetric"
    return not volumetric and not any(o.is_particle or not (o.in_view(0) and o.in_view(1))
                                      for o in spec.objects)


def mitsuba_ground_truth(spec: SceneSpec, assets: SampleAssets,
                         solid_scene=None) -> GroundTruth:
    """The :class:`GroundTruth` of ``spec`` from Mitsuba ray casters.

    Args:
        assets: the sample's rig and meshes (shared with its image scenes).
        solid_scene: a loaded Mitsuba scene that holds exactly the truth's geometry
            (see :func:`solid_geometry_is_everything`), or None to build one.
    """
    keys = surface_keys(spec)
    if solid_scene is None:
        solid_scene = build_scene(spec, assets, lambda o: not o.is_particle,
                                  geometry_only=True)
    particles: dict[int, MitsubaCaster | None] = {0: None, 1: None}
    for v in (0, 1):
        if any(o.is_particle and o.in_view(v) for o in spec.objects):
            scene = build_scene(spec, assets,
                                lambda o, v=v: o.is_particle and o.in_view(v),
                                lights=False, geometry_only=True)
            particles[v] = MitsubaCaster(scene, keys)
    return GroundTruth(spec, MitsubaCaster(solid_scene, keys), particles, assets)
