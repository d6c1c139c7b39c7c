"""Ray casting through Embree, for the reference renderer, the tests and the visibility techniques.

Embree comes through ``embreex`` (the binding trimesh's ``RayMeshIntersector`` wraps). The lab calls
``embreex`` directly rather than through trimesh's intersector for two things trimesh does not expose:
one Embree geometry per scene object (so a hit reports the object and its local triangle), and
occlusion queries with a maximum distance (shadow rays to a point light). Meshes are still read and
held by trimesh.

Embree works in float32; hit distances are recomputed in float64 against the hit triangle
(:meth:`RayScene.intersect`) so that positions are exact to float64 along the ray.
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.geometry.mesh import Mesh

__all__ = ["RayScene", "Hits", "moller_trumbore"]


class Hits:
    """First hits of a batch of rays (all ``[N]`` unless noted).

    ``hit`` bool; ``instance`` and ``triangle`` (local to the instance) int64, -1 on a miss; ``t`` the
    float64 distance along the unit direction (inf on a miss); ``barycentric`` ``[N, 3]`` float64.
    """

    def __init__(self, hit, instance, triangle, t, barycentric):
        self.hit, self.instance, self.triangle, self.t, self.barycentric = hit, instance, triangle, t, barycentric


def moller_trumbore(o: torch.Tensor, d: torch.Tensor, tri: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance ``[N]`` and barycentrics ``[N, 3]`` of rays (o, d) ``[N, 3]`` against the planes of
    triangles ``[N, 3, 3]``, in float64 (barycentrics may fall slightly outside [0, 1] at edges)."""
    v0, v1, v2 = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    p = torch.linalg.cross(d, e2)
    det = (e1 * p).sum(-1)
    tiny = 1e-300
    det = torch.where(det.abs() < tiny, torch.full_like(det, tiny), det)
    s = o - v0
    u = (s * p).sum(-1) / det
    q = torch.linalg.cross(s, e1)
    v = (d * q).sum(-1) / det
    t = (e2 * q).sum(-1) / det
    return t, torch.stack([1.0 - u - v, u, v], dim=-1)


class RayScene:
    """Embree scene over world-space meshes, one geometry per mesh."""

    def __init__(self, meshes: list[Mesh]):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.meshes = meshes
        self._scene = rtcore_scene.EmbreeScene()
        self._geoms = [TriangleMesh(scene=self._scene, vertices=m.vertices.numpy().astype(np.float32),
                                    indices=m.faces.numpy().astype(np.int32)) for m in meshes]
        lo = torch.stack([m.vertices.min(0).values for m in meshes]).min(0).values
        hi = torch.stack([m.vertices.max(0).values for m in meshes]).max(0).values
        self.extent = float((hi - lo).norm())

    @staticmethod
    def _np(x: torch.Tensor) -> np.ndarray:
        return np.ascontiguousarray(x.detach().cpu().numpy(), dtype=np.float32)

    def intersect(self, origins: torch.Tensor, directions: torch.Tensor, tnear: float = 0.0) -> Hits:
        """First hits of rays ``[N, 3]`` (world frame; directions unit). ``tnear`` offsets the origin."""
        o64 = origins.to(torch.float64)
        d64 = directions.to(torch.float64)
        start = o64 + tnear * d64 if tnear else o64
        res = self._scene.run(self._np(start), self._np(d64), output=1)
        geom = torch.from_numpy(res["geomID"].astype(np.int64))
        prim = torch.from_numpy(res["primID"].astype(np.int64))
        hit = geom >= 0
        n = origins.shape[0]
        t = torch.full((n,), float("inf"), dtype=torch.float64)
        bary = torch.zeros((n, 3), dtype=torch.float64)
        if hit.any():
            idx = hit.nonzero().squeeze(1)
            tri = torch.empty((idx.numel(), 3, 3), dtype=torch.float64)
            for k, m in enumerate(self.meshes):
                sel = geom[idx] == k
                if sel.any():
                    tri[sel] = m.vertices[m.faces[prim[idx[sel]]]]
            th, bh = moller_trumbore(o64[idx], d64[idx], tri)
            t[idx], bary[idx] = th, bh
        instance = torch.where(hit, geom, -1)
        triangle = torch.where(hit, prim, -1)
        return Hits(hit, instance, triangle, t, bary)

    def occluded(self, origins: torch.Tensor, directions: torch.Tensor, tmax: torch.Tensor | float,
                 tnear: float = 0.0) -> torch.Tensor:
        """Bool ``[N]``: is anything hit along the ray within (tnear, tmax)? (shadow rays)"""
        n = origins.shape[0]
        if n == 0:
            return torch.zeros(0, dtype=torch.bool)
        o = origins.to(torch.float64) + tnear * directions.to(torch.float64)
        dist = torch.as_tensor(tmax, dtype=torch.float64).expand(n) - tnear
        dist = torch.where(torch.isfinite(dist), dist, torch.full_like(dist, 1e30)).clamp_min(0.0)
        res = self._scene.run(self._np(o), self._np(directions), dists=self._np(dist), query="OCCLUDED")
        return torch.from_numpy(np.asarray(res) != -1)
