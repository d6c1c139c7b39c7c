"""Sampling warps on the sphere, each with its solid-angle pdf: the reusable pieces of importance sampling.

Every warp maps uniforms ``u`` ``[N, 2]`` in [0, 1)^2 to unit directions ``[N, 3]`` and has a pdf in
solid angle (sr^-1) ``[N]`` that is exactly the density of the directions the warp returns, evaluated
in the dtype of its input. Frames are right-handed: a local direction ``(x, y, z)`` about an axis ``a``
is ``x t + y b + z a`` with ``(t, b, a)`` from :func:`frame_from_axis`.

Warps (pbrt-v3 §13.6, Mitsuba 3's ``warp`` module, Walter 2005):

=============================== ===================================================== ====================
warp                            direction                                             pdf
=============================== ===================================================== ====================
uniform sphere                  z = 1 - 2 u0, phi = 2 pi u1                           1 / (4 pi)
uniform hemisphere (z >= 0)     z = u0, phi = 2 pi u1                                 1 / (2 pi)
cosine hemisphere               Malley: concentric disk, z = sqrt(1 - r^2)            cos(theta) / pi
power-cosine lobe, exponent n   cos(theta) = u0^(1/(n+1)), phi = 2 pi u1              (n+1)/(2 pi) cos^n
Beckmann half vector (m_x, m_y) Walter 2005, eq. 6-7 (Ward) / Walter et al. 2007      D(h) cos(theta_h)
truncated normal on [lo, hi]    x = sigma Phi^-1(Phi(lo/sigma) + u (Phi(hi/sigma) - ...)) 1D density
=============================== ===================================================== ====================

Precision: the power-cosine warp computes 1 - cos(theta) as ``-expm1(log(1 - u0)/(n+1))`` and
sin^2 = (1 - cos)(1 + cos), so exponents up to 1e4 and more keep their shape in float32; the pdfs of
lobes evaluate max(a.w, 0)^n as exp(n log1p(-|a - w|^2 / 2)), which does not lose the small angle to
the rounding of a dot product near 1 (for unit a, w: 1 - a.w = |a - w|^2 / 2 exactly).
"""

from __future__ import annotations

import math

import torch

from shadelab.geometry.frames import orthonormal_tangent

__all__ = [
    "dot", "normalize", "frame_from_axis", "to_local", "from_local", "spherical_direction",
    "spherical_coordinates", "reflect_z", "reflect",
    "square_to_uniform_sphere", "uniform_sphere_pdf",
    "square_to_uniform_hemisphere", "uniform_hemisphere_pdf",
    "square_to_cosine_hemisphere", "cosine_hemisphere_pdf",
    "square_to_power_cosine", "power_cosine_pdf", "pow_cos_between",
    "sample_power_cosine_lobe", "power_cosine_lobe_pdf",
    "square_to_beckmann", "beckmann_pdf", "tan2_theta",
    "sample_truncated_normal", "truncated_normal_pdf",
]

TWO_PI = 2.0 * math.pi
INV_PI = 1.0 / math.pi


def dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise dot product of ``[..., 3]`` tensors: ``[...]``."""
    return (a * b).sum(-1)


def normalize(v: torch.Tensor, eps: float | None = None) -> torch.Tensor:
    """``v / |v|`` row-wise ``[..., 3]``; a zero row stays zero (the norm is clamped at ``eps``)."""
    if eps is None:
        eps = torch.finfo(v.dtype).tiny
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


def frame_from_axis(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit ``(t, b)`` ``[..., 3]`` with ``(t, b, a)`` right-handed orthonormal, for unit axes ``a`` [..., 3].

    ``t`` is Duff et al.'s (JCGT 2017) :func:`shadelab.geometry.mesh.orthonormal_tangent`, ``b = a x t``.
    """
    t = orthonormal_tangent(a)
    b = torch.linalg.cross(a, t, dim=-1)
    return t, b


def from_local(local: torch.Tensor, t: torch.Tensor, b: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """``local_x t + local_y b + local_z a`` ``[..., 3]``: from the frame (t, b, a) to its parent frame."""
    return local[..., 0:1] * t + local[..., 1:2] * b + local[..., 2:3] * a


def to_local(w: torch.Tensor, t: torch.Tensor, b: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """``(w.t, w.b, w.a)`` ``[..., 3]``: the inverse of :func:`from_local` for an orthonormal frame."""
    return torch.stack([dot(w, t), dot(w, b), dot(w, a)], dim=-1)


def spherical_direction(cos_theta: torch.Tensor, phi: torch.Tensor,
                        sin_theta: torch.Tensor | None = None) -> torch.Tensor:
    """``(sin th cos phi, sin th sin phi, cos th)`` ``[..., 3]``; z is the polar axis, phi from +x to +y."""
    if sin_theta is None:
        sin_theta = (1.0 - cos_theta * cos_theta).clamp_min(0.0).sqrt()
    return torch.stack([sin_theta * torch.cos(phi), sin_theta * torch.sin(phi), cos_theta], dim=-1)


def spherical_coordinates(w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(theta in [0, pi], phi in (-pi, pi])`` ``[...]`` of directions ``[..., 3]`` (atan2: exact near the poles)."""
    rho = torch.sqrt(w[..., 0] ** 2 + w[..., 1] ** 2)
    return torch.atan2(rho, w[..., 2]), torch.atan2(w[..., 1], w[..., 0])


def reflect_z(w: torch.Tensor) -> torch.Tensor:
    """The mirror direction about the local normal z: ``(-w_x, -w_y, w_z)`` ``[..., 3]`` (r = 2(n.w)n - w)."""
    return torch.stack([-w[..., 0], -w[..., 1], w[..., 2]], dim=-1)


def reflect(w: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """``2 (w.h) h - w`` ``[..., 3]``: ``w`` mirrored about the unit vector ``h``."""
    return 2.0 * dot(w, h)[..., None] * h - w


# -- uniform -------------------------------------------------------------------------------------------

def square_to_uniform_sphere(u: torch.Tensor) -> torch.Tensor:
    """Uniform directions on the sphere ``[N, 3]`` from ``u`` ``[N, 2]``: z = 1 - 2 u0, phi = 2 pi u1."""
    z = 1.0 - 2.0 * u[..., 0]
    return spherical_direction(z, TWO_PI * u[..., 1])


def uniform_sphere_pdf(w: torch.Tensor) -> torch.Tensor:
    """``1 / (4 pi)`` ``[N]`` for any direction ``w`` [N, 3]."""
    return torch.full(w.shape[:-1], 0.25 * INV_PI, dtype=w.dtype, device=w.device)


def square_to_uniform_hemisphere(u: torch.Tensor) -> torch.Tensor:
    """Uniform directions on the hemisphere z >= 0 ``[N, 3]``: z = u0, phi = 2 pi u1."""
    return spherical_direction(u[..., 0], TWO_PI * u[..., 1])


def uniform_hemisphere_pdf(w: torch.Tensor) -> torch.Tensor:
    """``1 / (2 pi)`` where w_z >= 0, else 0 ``[N]``."""
    return torch.where(w[..., 2] >= 0, 0.5 * INV_PI, 0.0).to(w.dtype)


# -- cosine ---------------------------------------------------------------------------------------------

def square_to_cosine_hemisphere(u: torch.Tensor) -> torch.Tensor:
    """Cosine-weighted directions on z >= 0 ``[N, 3]`` (Malley's method over Shirley-Chiu's concentric disk).

    The disk point (x, y) is lifted to z = sqrt(1 - x^2 - y^2); pdf cos(theta)/pi.
    """
    a = 2.0 * u[..., 0] - 1.0
    b = 2.0 * u[..., 1] - 1.0
    first = a.abs() > b.abs()
    safe_a = torch.where(a == 0, torch.ones_like(a), a)
    safe_b = torch.where(b == 0, torch.ones_like(b), b)
    r = torch.where(first, a, b)
    phi = torch.where(first, (math.pi / 4) * (b / safe_a), math.pi / 2 - (math.pi / 4) * (a / safe_b))
    x, y = r * torch.cos(phi), r * torch.sin(phi)
    z = (1.0 - x * x - y * y).clamp_min(0.0).sqrt()
    return torch.stack([x, y, z], dim=-1)


def cosine_hemisphere_pdf(w: torch.Tensor) -> torch.Tensor:
    """``max(w_z, 0) / pi`` ``[N]``."""
    return w[..., 2].clamp_min(0.0) * INV_PI


# -- power cosine ---------------------------------------------------------------------------------------

def _as_rows(x: torch.Tensor | float, like: torch.Tensor) -> torch.Tensor:
    """A per-row scalar parameter as ``[N]`` (from a float, ``[N]`` or ``[N, 1]``), in ``like``'s dtype."""
    x = torch.as_tensor(x, dtype=like.dtype, device=like.device)
    return x[..., 0] if x.dim() == like.dim() and x.shape[-1] == 1 else x


def square_to_power_cosine(u: torch.Tensor, exponent: torch.Tensor | float) -> torch.Tensor:
    """Directions about +z ``[N, 3]`` with density (n+1)/(2 pi) cos^n(theta) on z > 0 (``exponent`` n > 0, [N] or [N, 1]).

    cos(theta) = (1 - u0)^(1/(n+1)) (so u0 in [0, 1) never gives the horizon), phi = 2 pi u1.
    """
    n = _as_rows(exponent, u)
    lg = torch.log1p(-u[..., 0]) / (n + 1.0)              # log cos(theta), <= 0
    one_minus_c = -torch.expm1(lg)
    c = 1.0 - one_minus_c
    s = (one_minus_c * (1.0 + c)).clamp_min(0.0).sqrt()
    return spherical_direction(c, TWO_PI * u[..., 1], sin_theta=s)


def pow_cos_between(a: torch.Tensor, w: torch.Tensor, exponent: torch.Tensor | float) -> torch.Tensor:
    """``max(a.w, 0)^n`` ``[N]`` for unit ``a``, ``w`` [N, 3], as exp(n log1p(-|a - w|^2 / 2)) (accurate near a.w = 1)."""
    n = _as_rows(exponent, w)
    d2 = ((a - w) ** 2).sum(-1)
    half = (0.5 * d2).clamp(max=1.0)
    val = torch.exp(n * torch.log1p(-half))
    return torch.where(d2 < 2.0, val, torch.zeros_like(val))


def power_cosine_pdf(cos_theta: torch.Tensor, exponent: torch.Tensor | float) -> torch.Tensor:
    """``(n+1)/(2 pi) max(cos theta, 0)^n`` ``[N]``: the density of :func:`square_to_power_cosine`."""
    n = _as_rows(exponent, cos_theta[..., None])
    c = cos_theta.clamp_min(torch.finfo(cos_theta.dtype).tiny)
    val = (n + 1.0) / TWO_PI * torch.exp(n * torch.log(c))
    return torch.where(cos_theta > 0, val, torch.zeros_like(val))


def sample_power_cosine_lobe(u: torch.Tensor, axis: torch.Tensor,
                             exponent: torch.Tensor | float) -> torch.Tensor:
    """Directions ``[N, 3]`` with density (n+1)/(2 pi) max(axis.w, 0)^n about unit ``axis`` [N, 3]."""
    t, b = frame_from_axis(axis)
    return from_local(square_to_power_cosine(u, exponent), t, b, axis)


def power_cosine_lobe_pdf(w: torch.Tensor, axis: torch.Tensor,
                          exponent: torch.Tensor | float) -> torch.Tensor:
    """``(n+1)/(2 pi) max(axis.w, 0)^n`` ``[N]``: the density of :func:`sample_power_cosine_lobe`."""
    n = _as_rows(exponent, w)
    return (n + 1.0) / TWO_PI * pow_cos_between(axis, w, n)


# -- Beckmann half vectors ------------------------------------------------------------------------------

def tan2_theta(h: torch.Tensor) -> torch.Tensor:
    """``(h_x^2 + h_y^2) / h_z^2`` ``[N]`` for any (not necessarily unit) ``h`` [N, 3] with h_z > 0.

    Scale-invariant, so it may be given the unnormalised half vector wi + wo; accurate near the pole
    (no 1 - cos^2). Clamped to [0, 1e30] so that exp(-tan^2/m^2) and (1 + tan^2)^2 never make 0 * inf.
    """
    hz2 = (h[..., 2] ** 2).clamp_min(torch.finfo(h.dtype).tiny)
    return ((h[..., 0] ** 2 + h[..., 1] ** 2) / hz2).clamp(max=1e30)


def square_to_beckmann(u: torch.Tensor, alpha_x, alpha_y=None) -> torch.Tensor:
    """Unit half vectors ``[N, 3]`` (h_z > 0) with density D(h) cos(theta_h), D the (anisotropic) Beckmann NDF.

    Walter 2005 ("Notes on the Ward BRDF", eq. 6-7): phi_h = atan2(a_y sin 2 pi u1, a_x cos 2 pi u1),
    tan^2 theta_h = -log(1 - u0) / (cos^2 phi_h / a_x^2 + sin^2 phi_h / a_y^2). ``alpha_*`` [N] or [N, 1]
    (the RMS slopes; isotropic when ``alpha_y`` is None).
    """
    ax = _as_rows(alpha_x, u)
    ay = ax if alpha_y is None else _as_rows(alpha_y, u)
    ang = TWO_PI * u[..., 1]
    phi = torch.atan2(ay * torch.sin(ang), ax * torch.cos(ang))
    cphi, sphi = torch.cos(phi), torch.sin(phi)
    t2 = -torch.log1p(-u[..., 0]) / (cphi ** 2 / ax ** 2 + sphi ** 2 / ay ** 2)
    c = torch.rsqrt(1.0 + t2)
    s = torch.sqrt(t2) * c
    return torch.stack([s * cphi, s * sphi, c], dim=-1)


def beckmann_pdf(h: torch.Tensor, alpha_x, alpha_y=None) -> torch.Tensor:
    """``D(h) cos(theta_h)`` ``[N]`` for unit ``h`` [N, 3]: the density of :func:`square_to_beckmann`; 0 where h_z <= 0.

    D(h) = exp(-tan^2 theta_h (cos^2 phi_h / a_x^2 + sin^2 phi_h / a_y^2)) / (pi a_x a_y cos^4 theta_h),
    with 1/cos^4 = (1 + tan^2)^2 and the exponent from the components (h_x^2/a_x^2 + h_y^2/a_y^2)/h_z^2.
    """
    ax = _as_rows(alpha_x, h)
    ay = ax if alpha_y is None else _as_rows(alpha_y, h)
    hz2 = (h[..., 2] ** 2).clamp_min(torch.finfo(h.dtype).tiny)
    e = ((h[..., 0] ** 2 / ax ** 2 + h[..., 1] ** 2 / ay ** 2) / hz2).clamp(max=1e30)
    t2 = tan2_theta(h)
    # D cos = exp(-e) (1 + t2)^(3/2) / (pi ax ay)
    val = torch.exp(-e + 1.5 * torch.log1p(t2)) / (math.pi * ax * ay)
    return torch.where(h[..., 2] > 0, val, torch.zeros_like(val))


# -- truncated normal (Banks' cone lobe) ----------------------------------------------------------------

def sample_truncated_normal(u: torch.Tensor, sigma: torch.Tensor, lo: torch.Tensor,
                            hi: torch.Tensor) -> torch.Tensor:
    """``x`` ``[N]`` with density exp(-x^2/(2 sigma^2)) on [lo, hi] (lo <= 0 <= hi), by inverting Phi.

    x = sigma Phi^-1(Phi(lo/sigma) + u (Phi(hi/sigma) - Phi(lo/sigma))), clamped to [lo, hi]. In float32
    the far tail beyond ~5.3 sigma is not reached (Phi^-1 of the largest float below 1); its mass is < 1e-7.
    """
    pa = torch.special.ndtr(lo / sigma)
    pb = torch.special.ndtr(hi / sigma)
    p = (pa + u * (pb - pa)).clamp(0.0, 1.0)
    x = sigma * torch.special.ndtri(p)
    return torch.maximum(torch.minimum(x, hi), lo)


def truncated_normal_pdf(x: torch.Tensor, sigma: torch.Tensor, lo: torch.Tensor,
                         hi: torch.Tensor) -> torch.Tensor:
    """The density ``[N]`` of :func:`sample_truncated_normal` at ``x`` [N]; 0 outside [lo, hi]."""
    z = torch.special.ndtr(hi / sigma) - torch.special.ndtr(lo / sigma)
    z = z.clamp_min(torch.finfo(x.dtype).tiny)
    val = torch.exp(-0.5 * (x / sigma) ** 2) / (math.sqrt(2.0 * math.pi) * sigma * z)
    return torch.where((x >= lo) & (x <= hi), val, torch.zeros_like(val))
