"""The one hemisphere rule, and local shading frames, shared by techniques and the reference.

DESIGN.md: light contributes only where n_s . l > 0 and n_g . l > 0 (n_s the shading normal, n_g the
geometric one); where n_s . v <= 0 (an interpolated or bumped normal facing away from the eye) the
point is shaded with n_g. A point whose geometric normal faces away from the eye (n_g . v <= 0, the
back of a one-sided surface) reflects nothing, as Mitsuba's one-sided BSDFs.

Local frame (pbrt's and the BRDF module's): z the shading normal, x the tangent, y the bitangent.
All vectors world-frame ``[M, 3]`` unless named local.

:func:`light_contributes` is the whole rule for a point or directional light, in one function: the
reference's delta-light term and the one light loop of the techniques (``techniques.common.light_loop``)
call it, so that no technique decides the hemisphere its own way.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.geometry.frames import orthonormal_tangent

__all__ = ["Frame", "shading_frame", "lit_side", "front_facing", "light_contributes", "contributes", "dot", "rule_normal"]


def dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise dot product ``[M]`` of ``[M, 3]`` vectors, as a_x b_x + a_y b_y + a_z b_z over the columns.

    The same sum as ``(a * b).sum(-1)`` up to rounding, without its reduction over a last dimension
    of 3, which eager torch runs about six times slower on the CPU (issue 14)."""
    out = a[..., 0] * b[..., 0]
    out.addcmul_(a[..., 1], b[..., 1])
    return out.addcmul_(a[..., 2], b[..., 2])


@dataclass(frozen=True, eq=False)
class Frame:
    """An orthonormal right-handed frame per point: ``t``, ``b``, ``n`` ``[M, 3]`` (world)."""

    t: torch.Tensor
    b: torch.Tensor
    n: torch.Tensor

    def to_local(self, v: torch.Tensor) -> torch.Tensor:
        """World ``[M, 3]`` -> local (x along t, y along b, z along n): three dot products (:func:`dot`),
        written into the columns of one ``[M, 3]``."""
        shape = torch.broadcast_shapes(v.shape, self.n.shape)
        out = torch.empty(shape, dtype=torch.promote_types(v.dtype, self.n.dtype), device=v.device)
        v = v.expand(shape)
        for k, axis in enumerate((self.t, self.b, self.n)):
            col = out[..., k]
            torch.mul(v[..., 0], axis[..., 0], out=col)
            col.addcmul_(v[..., 1], axis[..., 1]).addcmul_(v[..., 2], axis[..., 2])
        return out

    def to_world(self, v: torch.Tensor) -> torch.Tensor:
        return v[:, 0:1] * self.t + v[:, 1:2] * self.b + v[:, 2:3] * self.n

    def subset(self, sel: torch.Tensor) -> "Frame":
        return Frame(self.t[sel], self.b[sel], self.n[sel])


def shading_frame(shading_normal: torch.Tensor, geometric_normal: torch.Tensor, tangent: torch.Tensor,
                  wo: torch.Tensor) -> Frame:
    """The frame the BRDF is evaluated in: on ``shading_normal``, or on ``geometric_normal`` where the
    shading normal faces away from the viewer ``wo`` (unit, towards the eye); world ``[M, 3]`` each."""
    n = rule_normal(shading_normal, geometric_normal, wo)
    t, b = _tangent_frame(n, tangent)
    return Frame(t, b, n)


def rule_normal(shading_normal: torch.Tensor, geometric_normal: torch.Tensor, wo: torch.Tensor) -> torch.Tensor:
    """:func:`shading_frame`'s normal alone, world ``[M, 3]``: ``shading_normal``, or ``geometric_normal``
    where the shading normal faces away from ``wo`` (``shading_normal`` itself, uncopied, where none does)."""
    away = dot(shading_normal, wo) <= 0
    if shading_normal.shape != away.shape + (3,):
        return torch.where(away[..., None], geometric_normal, shading_normal)
    if not bool(away.any()):
        return shading_normal
    n = shading_normal.clone()               # torch.where's values, written at the few pixels that need them
    n[away] = geometric_normal.expand_as(n)[away]
    return n


#: A tangent whose part orthogonal to n is shorter than this fraction of it is parallel to n (its
#: direction about n is lost to rounding): the frame then takes Duff's tangent of n alone.
PARALLEL = 1e-3


def _tangent_frame(n: torch.Tensor, tangent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(t, b = n x t) ``[M, 3]``, orthonormal with the unit ``n`` in float32 as in float64.

    Gram-Schmidt twice (the first pass leaves t.n at eps / (relative length of the orthogonal part),
    the second at eps), and Duff et al.'s tangent of n where the tangent is parallel to n within
    :data:`PARALLEL`, the same threshold in every dtype (so that float32 and float64 choose alike).
    ``shadelab.geometry.frames.tangent_frame`` switches at an absolute 1e-9 instead: in float32 a
    tangent equal to n leaves a residual (1 - n.n) n of 1e-7, along n, and its "orthonormal" frame had
    t = n and |b| ~ 0.

    Duff's tangent is evaluated only at the pixels that take it (and shading_frame's torch.where only
    where a shading normal faces away): the same values, bit for bit, as evaluating both everywhere and
    selecting (issue 14; shading_frame is shared by the reference and most techniques, so its numerics
    stay those of before)."""
    tiny = torch.finfo(n.dtype).tiny
    t = tangent - dot(tangent, n)[..., None] * n
    length = t.norm(dim=-1, keepdim=True)
    ok = length > PARALLEL * tangent.norm(dim=-1, keepdim=True)
    t = t / length.clamp_min(tiny)
    t = t - dot(t, n)[..., None] * n
    t = t / t.norm(dim=-1, keepdim=True).clamp_min(tiny)
    ok = ok[..., 0]
    if not bool(ok.all()):
        bad = ~ok
        t[bad] = orthonormal_tangent(n.expand_as(t)[bad])
    return t, torch.linalg.cross(n, t, dim=-1)


def lit_side(frame: Frame, geometric_normal: torch.Tensor, wi: torch.Tensor) -> torch.Tensor:
    """Bool ``[M]``: may light from ``wi`` contribute? (n . wi > 0 and n_g . wi > 0)"""
    return (dot(frame.n, wi) > 0) & (dot(geometric_normal, wi) > 0)


def front_facing(geometric_normal: torch.Tensor, wo: torch.Tensor) -> torch.Tensor:
    """Bool ``[M]``: is the geometric front of the surface towards ``wo``?"""
    return dot(geometric_normal, wo) > 0


def light_contributes(frame: Frame, geometric_normal: torch.Tensor, wo: torch.Tensor,
                      wi: torch.Tensor) -> torch.Tensor:
    """Bool ``[M]``: does light arriving from ``wi`` reflect towards ``wo`` at these points?

    The hemisphere rule whole: the point shows its geometric front to the eye (:func:`front_facing`
    with ``wo``) and the light is above both the shading normal of ``frame`` (built by
    :func:`shading_frame` with the same ``wo``) and the geometric normal (:func:`lit_side`).
    """
    return front_facing(geometric_normal, wo) & lit_side(frame, geometric_normal, wi)


def contributes(front: torch.Tensor, cos_n: torch.Tensor, cos_g: torch.Tensor) -> torch.Tensor:
    """:func:`light_contributes` from its parts, for a loop that has them already: bool ``[M]``,
    ``front`` (:func:`front_facing` with the view) and n . wi > 0 and n_g . wi > 0 (``cos_n`` = n . wi
    in the BRDF's frame, ``cos_g`` = n_g . wi, ``[M]``, both world dot products)."""
    return front & (cos_n > 0) & (cos_g > 0)
