"""Unit vectors and orthonormal frames, world frame, float32 or float64 alike.

``unit`` normalises ``[..., 3]`` vectors; ``orthonormal_tangent`` builds a tangent from a normal alone
(Duff et al. 2017); ``tangent_frame`` orthonormalises a tangent against a normal (Gram-Schmidt, Duff's
basis where it degenerates) and returns (tangent, bitangent = n x tangent), right-handed with n.
"""

from __future__ import annotations

import torch

__all__ = ["F64", "unit", "orthonormal_tangent", "tangent_frame"]

F64 = torch.float64


def unit(v: torch.Tensor, eps: float = 1e-300) -> torch.Tensor:
    """``v / |v|`` along the last axis ``[..., 3]`` (a zero vector stays zero)."""
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


def orthonormal_tangent(n: torch.Tensor) -> torch.Tensor:
    """A unit tangent ``[..., 3]`` orthogonal to the unit normal ``n`` [..., 3], from the normal alone.

    Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin: "Building an Orthonormal Basis,
    Revisited" (JCGT 2017), continuous everywhere but on the meridian where n_z changes sign.
    """
    sign = torch.where(n[..., 2] >= 0, 1.0, -1.0).to(n.dtype)
    a = -1.0 / (sign + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    return torch.stack([1.0 + sign * n[..., 0] ** 2 * a, sign * b, -sign * n[..., 0]], dim=-1)


def tangent_frame(n: torch.Tensor, tangent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(tangent, bitangent) ``[M, 3]`` orthonormal to the unit ``n``: Gram-Schmidt, Duff et al. where
    the tangent is (nearly) parallel to n; bitangent = n x tangent."""
    t = tangent - (tangent * n).sum(-1, keepdim=True) * n
    length = t.norm(dim=-1, keepdim=True)
    t = torch.where(length > 1e-9, t / length.clamp_min(1e-300), orthonormal_tangent(n))
    return t, torch.linalg.cross(n, t)
