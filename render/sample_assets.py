"""What one sample's scene builds share: its stereo rig, texture images and triangle
meshes, each made once, and the folder relative paths are resolved from.

A sample may build several scenes (the images of each view, the geometry the ground
truth casts against, particles) in up to two backends; each takes the rig from here and
asks this cache for the texture of a material and the triangles of a mesh object instead
of generating or loading them again; the ground truth and the sample's writers take the
rig and ``base_dir`` from here too. One cache belongs to one sample (one
:class:`SceneSpec`) and is dropped with it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from render.rig import StereoRig
from scenes.meshes import TriangleMesh, box_projected, load_mesh
from scenes.spec import MaterialSpec, ObjectSpec, SceneSpec
from scenes.textures import texture_image


class SampleAssets:
    """Per-sample cache of the rig, texture images and mesh triangles.

    Args:
        spec: the sample's scene; its rig is built here, once
            (:meth:`render.rig.StereoRig.from_spec`, attribute ``rig``).
        base_dir: the folder relative mesh and image texture paths are resolved from.
    """

    def __init__(self, spec: SceneSpec, base_dir: Path | None = None):
        self.rig = StereoRig.from_spec(spec.rig)
        self.base_dir = base_dir
        self._textures: dict[str, np.ndarray] = {}
        self._meshes: dict[str, TriangleMesh] = {}

    @staticmethod
    def texture_key(m: MaterialSpec) -> str | None:
        """What a material's texture image depends on (None without a texture): the
        texture and the base colour, not the repeat (a lookup scale of the same image)."""
        if m.texture is None:
            return None
        return json.dumps([m.texture.model_dump(mode="json"), m.base_color])

    def texture(self, m: MaterialSpec, field: str = "material") -> np.ndarray | None:
        """(res, res, 3) float32 linear texture image of ``m`` (None without a texture),
        generated on first use (:func:`scenes.textures.texture_image`; ``field`` names
        ``m`` in errors). The array is shared: callers must not write to it."""
        key = self.texture_key(m)
        if key is None:
            return None
        if key not in self._textures:
            self._textures[key] = texture_image(m, self.base_dir, field)
        return self._textures[key]

    def mesh(self, obj: ObjectSpec, field: str) -> TriangleMesh:
        """Triangles of mesh object ``obj`` (field ``field``, e.g. ``objects[3]``, also the
        cache key) in its own frame, box-projected UVs added where it is textured and has
        none (:func:`scenes.meshes.box_projected`), as both backends texture it."""
        if field not in self._meshes:
            tri = load_mesh(obj.shape, self.base_dir, field=f"{field}.shape")
            if obj.material.texture is not None:
                tri = box_projected(tri)
            self._meshes[field] = tri
        return self._meshes[field]
