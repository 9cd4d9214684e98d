"""Exact ray casting against a Mitsuba scene: first hit distance, surface index, normal
(the :class:`render.truth.caster.RayCaster` of the pipeline).

Rays come in as float64 numpy arrays; Mitsuba traces in float32 (its RGB variants),
which keeps depth to ~1e-7 relative. JIT variants trace in chunks of
:data:`CHUNK` rays; ``scalar_rgb`` loops in Python (slow but identical in meaning).
"""

from __future__ import annotations

import numpy as np

from render.mitsuba.env import is_vectorised, mitsuba
from render.mitsuba.scene import SurfaceKeys
from render.truth.caster import Hits

#: Rays per JIT launch (bounds memory at ~100 bytes a ray).
CHUNK = 1 << 21


class MitsubaCaster:
    """Casts rays against one loaded Mitsuba scene."""

    def __init__(self, scene, keys: SurfaceKeys):
        self.scene = scene
        shapes = scene.shapes()
        self._index_of_key = {s.id(): keys.index(s.id()) for s in shapes}
        if is_vectorised():
            mi = mitsuba()
            import drjit as dr

            reg = np.asarray(dr.reinterpret_array(mi.UInt32, scene.shapes_dr()), np.int64)
            table = np.full(int(reg.max(initial=0)) + 1, -1, dtype=np.int32)
            for rid, shape in zip(reg, shapes, strict=True):
                table[rid] = self._index_of_key[shape.id()]
            self._table = table

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> Hits:
        """Trace rays. origins (N, 3) or (3,), directions (N, 3) unit, world frame."""
        directions = np.asarray(directions, dtype=np.float64)
        origins = np.broadcast_to(np.asarray(origins, dtype=np.float64), directions.shape)
        n = len(directions)
        hits = Hits(np.full(n, np.inf), np.full(n, -1, dtype=np.int32), np.zeros((n, 3)))
        trace = self._trace_jit if is_vectorised() else self._trace_scalar
        for start in range(0, n, CHUNK):
            sl = slice(start, min(n, start + CHUNK))
            trace(origins[sl], directions[sl], hits, sl, full=True)
        return hits

    def distances(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(N,) first-hit distances only (+inf for no hit): cheaper than :meth:`cast`."""
        directions = np.asarray(directions, dtype=np.float64)
        origins = np.broadcast_to(np.asarray(origins, dtype=np.float64), directions.shape)
        hits = Hits(np.full(len(directions), np.inf), np.empty(0, np.int32), np.empty((0, 3)))
        trace = self._trace_jit if is_vectorised() else self._trace_scalar
        for start in range(0, len(directions), CHUNK):
            sl = slice(start, min(len(directions), start + CHUNK))
            trace(origins[sl], directions[sl], hits, sl, full=False)
        return hits.t

    def _trace_jit(self, o, d, out: Hits, sl: slice, full: bool) -> None:
        mi = mitsuba()
        import drjit as dr

        o32, d32 = o.astype(np.float32), d.astype(np.float32)
        ray = mi.Ray3f(mi.Point3f(*(mi.Float(np.ascontiguousarray(o32[:, k])) for k in range(3))),
                       mi.Vector3f(*(mi.Float(np.ascontiguousarray(d32[:, k])) for k in range(3))))
        if not full:
            pi = self.scene.ray_intersect_preliminary(ray)
            t = pi.t
            dr.eval(t)
            out.t[sl] = np.where(np.isfinite(t := np.asarray(t, np.float64)), t, np.inf)
            return
        # Minimal: position and geometric normal only (no UVs, shading frames, derivatives)
        si = self.scene.ray_intersect(ray, ray_flags=mi.RayFlags.Minimal, coherent=True)
        dr.eval(si.t, si.shape, si.n)  # one kernel launch for all outputs
        t = np.asarray(si.t, dtype=np.float64)
        valid = np.isfinite(t)
        rid = np.asarray(dr.reinterpret_array(mi.UInt32, si.shape), dtype=np.int64)
        out.t[sl] = np.where(valid, t, np.inf)
        out.index[sl] = np.where(valid, self._table[np.where(valid, rid, 0)], -1)
        out.normal[sl] = np.where(valid[:, None], np.asarray(si.n, dtype=np.float64).T, 0.0)

    def _trace_scalar(self, o, d, out: Hits, sl: slice, full: bool) -> None:
        mi = mitsuba()
        base = sl.start
        for k in range(len(d)):
            si = self.scene.ray_intersect(mi.Ray3f(o[k].tolist(), d[k].tolist()))
            if si.is_valid():
                out.t[base + k] = si.t
                if full:
                    out.index[base + k] = self._index_of_key[si.shape.id()]
                    out.normal[base + k] = np.asarray(si.n, dtype=np.float64)
