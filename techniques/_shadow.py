"""Shared pieces of the visibility techniques ``shadow_map`` and ``shadow_volume`` (survey §6.4.1).

Both shade with the exact BRDF of each object's material (:func:`techniques.common.direct_delta`) times
their own visibility of each point or directional light; this module holds what they share: which
scenes they serve, the world-space triangles of the scene, and float64 segment/triangle tests.
All vectors are world frame; shapes are given per function.
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.lighting.lights import DirectionalLight, PointLight

from .common import delta_light_reason
from .registry import SHADING_CHANNELS, Technique

F64 = torch.float64

__all__ = ["ShadowTechnique", "shadow_support", "world_triangles", "world_meshes", "ray_triangle_hits", "segment_hits", "scene_extent",
           "light_kind"]


def shadow_support(scene) -> str | None:
    """None if a shadow technique can serve ``scene``, else the reason."""
    reason = delta_light_reason(scene)
    if reason:
        return reason
    if not scene.shadows:
        return "the scene asks for no shadows (shadows: false); a shadow technique is scored with them"
    return None


class ShadowTechnique(Technique):
    """What ``shadow_map`` and ``shadow_volume`` declare alike: the exact BRDF times their visibility of
    each point or directional light, built from the geometry and the lights (objects and lights that
    move rebuild it), on scenes that ask for shadows. Not registered; each technique adds its survey
    row, parameters, knob and kernel."""

    capabilities = frozenset({"self_shadowing"})
    reads = frozenset({"geometry", "lights"})
    needs = SHADING_CHANNELS
    probes = ("shadow_point", "shadow_sun", "textured_blinn_phong")
    unsupported = ("blinn_phong_teapot", "lambert_sphere_studio", "unlit_teapot")

    def supports(self, scene) -> str | None:
        return shadow_support(scene)


def world_meshes(scene) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices ``[V, 3]`` float64, faces ``[F, 3]`` int64) per object, world frame, as numpy."""
    return [(o.mesh.vertices.numpy(), o.mesh.faces.numpy()) for o in scene.objects]


def world_triangles(scene) -> torch.Tensor:
    """Every triangle of the scene, corners ``[F, 3, 3]`` float64 (objects in order)."""
    return torch.cat([o.mesh.triangles().to(F64) for o in scene.objects], dim=0)


def scene_extent(scene) -> float:
    """Diagonal of the scene's bounding box (world units)."""
    lo, hi = scene.bounds()
    return float((hi - lo).norm())


def ray_triangle_hits(o: torch.Tensor, d: torch.Tensor, tmax: torch.Tensor, tri: torch.Tensor) -> torch.Tensor:
    """Which triangles ``[F, 3, 3]`` each ray ``o + t d`` (``[m, 3]`` each) hits at 0 < t < ``tmax`` ``[m]``:
    ``[m, F]`` bool (float64 Moller-Trumbore; edge-on triangles, det = 0, are missed)."""
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]          # [F, 3]
    oo, dd, tm = o[:, None], d[:, None], tmax[:, None]                             # [m, 1, 3]
    p = torch.linalg.cross(dd.expand(-1, e2.shape[0], -1), e2[None].expand(dd.shape[0], -1, -1))
    det = (e1[None] * p).sum(-1)
    ok = det.abs() > 1e-300
    inv = 1.0 / torch.where(ok, det, torch.ones_like(det))
    sv = oo - v0[None]
    u = (sv * p).sum(-1) * inv
    q = torch.linalg.cross(sv, e1[None].expand_as(sv))
    v = (dd * q).sum(-1) * inv
    t = (e2[None] * q).sum(-1) * inv
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < tm)


def segment_hits(origins: torch.Tensor, targets_or_dirs: torch.Tensor, tri: torch.Tensor,
                 directional: bool) -> torch.Tensor:
    """How many triangles ``[F, 3, 3]`` each segment crosses, ``[M]`` int64 (float64 Moller-Trumbore).

    Segments start at ``origins`` ``[M, 3]``; they end at ``targets_or_dirs`` ``[M, 3]`` (a point light's
    position) or, with ``directional``, run to infinity along the unit ``targets_or_dirs``. Triangles
    that contain the segment's line (edge-on, det = 0) are not counted. This is Carmack's count of the
    shadow volumes that contain a point (a triangle's volume holds the point iff the segment from the
    point to the light crosses the triangle).
    """
    o = origins.to(F64)
    if directional:
        d = targets_or_dirs.to(F64)
        tmax = torch.full((o.shape[0],), float("inf"), dtype=F64)
    else:
        d = targets_or_dirs.to(F64) - o
        tmax = torch.ones(o.shape[0], dtype=F64)
    out = torch.zeros(o.shape[0], dtype=torch.int64)
    for s in range(0, o.shape[0], 64):
        out[s:s + 64] = ray_triangle_hits(o[s:s + 64], d[s:s + 64], tmax[s:s + 64], tri).sum(-1)
    return out


def light_kind(light) -> str:
    if isinstance(light, PointLight):
        return "point"
    if isinstance(light, DirectionalLight):
        return "directional"
    raise TypeError(f"not a delta light: {type(light).__name__}")
