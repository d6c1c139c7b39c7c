"""Bump and normal mapping: the material's height or normal map perturbs the shading normal.

Height maps follow Blinn (1978), "Simulation of wrinkled surfaces": the surface displaced by
A h(u, v) along its normal has, to first order in A,

    n' ~ n + A [h_u (n x P_v) + h_v (P_u x n)] / |P_u x P_v|

with P_u, P_v the surface's derivatives with respect to the texture coordinates, here those of the
triangle (exact for the flat triangle, constant over it) and h_u, h_v the height map's derivatives
(central differences of the texel grid, looked up bilinearly, the filtering a normal map built from
the height map has; finite differences for procedural maps).

Normal maps are tangent-space: RGB in [0, 1] maps to (x, y, z) in [-1, 1] along (tangent, bitangent,
normal), renormalised; 8-bit normal maps are read as data (no sRGB decoding).

All vectors are world-frame, float64, ``[N, 3]``.
"""

from __future__ import annotations

import torch

from shadelab.geometry.frames import orthonormal_tangent, unit
from shadelab.brdf.texture import ImageTexture, Texture

__all__ = ["perturb_normal", "surface_derivatives", "uv_jacobian", "height_gradient"]


def uv_jacobian(corners: torch.Tensor, corner_uvs: torch.Tensor, min_det: float = 1e-300):
    """``(dP/du, dP/dv, det, inv)`` of triangles ``[N, 3, 3]`` (world) with texture coordinates
    ``[N, 3, 2]``: the derivatives ``[N, 3]`` (world), the determinant ``det`` ``[N]`` of the UV edges
    (twice the signed UV area) and ``inv`` ``[N, 1]``, 1/det, or 0 where ``|det| <= min_det`` (a
    degenerate UV map, whose derivatives are then 0)."""
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    d1, d2 = corner_uvs[:, 1] - corner_uvs[:, 0], corner_uvs[:, 2] - corner_uvs[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = det.abs() > min_det
    inv = torch.where(ok, 1.0 / torch.where(ok, det, torch.ones_like(det)), torch.zeros_like(det))[:, None]
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    dpdv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    return dpdu, dpdv, det, inv


def surface_derivatives(corners: torch.Tensor, corner_uvs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """dP/du and dP/dv ``[N, 3]`` of triangles ``[N, 3, 3]`` with texture coordinates ``[N, 3, 2]``.

    Triangles with a degenerate UV map get zero derivatives (:func:`uv_jacobian`).
    """
    dpdu, dpdv, _, _ = uv_jacobian(corners, corner_uvs)
    return dpdu, dpdv


def height_gradient(tex: Texture, uv: torch.Tensor, step: float = 1e-4) -> tuple[torch.Tensor, torch.Tensor]:
    """(dh/du, dh/dv) ``[N]`` of a scalar texture at ``uv`` ``[N, 2]``."""
    if isinstance(tex, ImageTexture):
        gu, gv = tex.texel_gradient()
        return gu.sample(uv)[:, 0], gv.sample(uv)[:, 0]
    du = torch.tensor([step, 0.0], dtype=uv.dtype)
    dv = torch.tensor([0.0, step], dtype=uv.dtype)
    hu = (tex.sample(uv + du) - tex.sample(uv - du))[:, 0] / (2 * step)
    hv = (tex.sample(uv + dv) - tex.sample(uv - dv))[:, 0] / (2 * step)
    return hu, hv


def perturb_normal(material, normal: torch.Tensor, tangent: torch.Tensor, uv: torch.Tensor,
                   corners: torch.Tensor, corner_uvs: torch.Tensor) -> torch.Tensor:
    """The shading normal ``[N, 3]`` after ``material``'s height or normal map (world frame).

    ``normal``: interpolated unit normals; ``tangent``: interpolated vertex tangents; ``uv`` ``[N, 2]``;
    ``corners``/``corner_uvs``: each pixel's triangle (``[N, 3, 3]``, ``[N, 3, 2]``).
    """
    if material.normal_map is not None:
        t = tangent - (tangent * normal).sum(-1, keepdim=True) * normal
        length = t.norm(dim=-1, keepdim=True)
        t = torch.where(length > 1e-9, t / length.clamp_min(1e-300), orthonormal_tangent(normal))
        b = torch.linalg.cross(normal, t)
        c = material.normal_map.sample(uv).to(normal.dtype) * 2.0 - 1.0
        return unit(c[:, 0:1] * t + c[:, 1:2] * b + c[:, 2:3] * normal)
    if material.height_map is not None:
        tex, amplitude = material.height_map
        pu, pv = surface_derivatives(corners, corner_uvs)
        hu, hv = height_gradient(tex, uv)
        area = torch.linalg.cross(pu, pv).norm(dim=-1, keepdim=True)
        ok = area > 1e-300
        offset = amplitude * (hu[:, None] * torch.linalg.cross(normal, pv) + hv[:, None] * torch.linalg.cross(pu, normal))
        return unit(normal + torch.where(ok, offset / area.clamp_min(1e-300), torch.zeros_like(offset)))
    return normal
