"""Directional albedo by deterministic quadrature, independent of ``sample`` and ``pdf``.

``directional_albedo(brdf, params, wo) -> [N, 3]`` = the integral over the hemisphere of
``eval(wi, wo)`` (= f_r cos theta_i) d omega_i, for each of N view directions ``wo`` ``[N, 3]`` in the local
frame. It is what a white furnace (constant environment of radiance 1, no occlusion) returns, and the
energy tests bound it by 1.

Method. ``eval`` is the sum of the model's terms (:meth:`BRDF.eval_terms`); each term is integrated on
its own product grid, graded towards where the term concentrates (the model's :class:`LobeHint`),
always over the upper hemisphere exactly, so that a lobe cut by the horizon (Phong's, which jumps to 0
there) is integrated to the boundary without a discontinuity inside a cell:

- "hemi" (a lobe about an axis a, or a diffuse term about n; the Phong family, Lafortune, Minnaert):
  theta in [0, pi/2], phi in [phi_0 - pi, phi_0 + pi] about n. theta = theta_0 + w sinh(t) with
  Gauss-Legendre nodes in t (theta_0 the polar angle of a, lifted to the horizon if a lies below it,
  w the lobe's polar width), so that the nodes are dense within a few w of the lobe, spread
  logarithmically beyond (a width that is too small costs little, one too large loses the lobe), and
  the horizon is an end point; phi = phi_0 + w_phi sinh(t') likewise. A kink along a circle
  theta = const is a panel boundary.
- "half" (half-vector lobes: Blinn-Phong, Cook-Torrance, Ward, Ashikhmin-Shirley): the integral over l
  becomes one over the half vector h, l = 2 (v.h) h - v, d omega_l = 4 (v.h) d omega_h, on which the
  lobe is an ellipse about n whatever the view and the Jacobian cancels the 1/(h.v) and 1/(n.v) of the
  models. For each azimuth phi of h, l is above the horizon exactly for
  theta_h < theta_max(phi) = atan2(cos theta_o, -sin theta_o cos(phi - phi_o)) / 2 (the horizon's
  image, a smooth curve), so theta_h runs over [0, theta_max] graded about 0 with the lobe's width
  along phi; Ashikhmin-Shirley's kink n.l = n.v (tan theta_h = tan theta_o cos(phi - phi_o)) is a panel
  boundary. phi is split into panels between four foci, phi_o +- pi/2 (where theta_max swings from
  ~cos(theta_o)/2 to ~pi/2 at grazing view) and the lobe's long axis (where an anisotropic lobe is
  widest), each half-panel graded towards its focus.
- "cone" (Banks' lobe, a cone about the tangent x at polar angle gamma): polar axis x, alpha in [0, pi]
  graded about gamma in the same way, and the azimuth beta about x in [0, pi] (the upper hemisphere
  exactly, n.l = sin alpha sin beta) by Gauss-Legendre.

The sum is computed in float64 and returned in ``wo``'s dtype. The mirror returns k_s analytically.

Accuracy (``tests/shadelab/brdf/test_albedo.py``: against grids twice as fine, an independent brute-force
grid, and closed forms: Lambert k_d, Minnaert k_d (n.v)^(k-1), the Phong lobe's share above the horizon
as a 1D integral, Blinn-Phong's and modified Phong's 1 at normal view, Banks' Gamma ratio). With the
default resolution (96, 128), for exponents 1 to 1e4, roughness and alpha 0.01 to 1 (anisotropy up to
1000:1 in Ashikhmin-Shirley's exponents, 100:1 in Ward's alphas) and view angles up to 89.9 degrees,
measured against (192, 256): the absolute error is below 2e-5 for every half-vector model, the Phong
family at N >= 3, Banks and Lafortune at n >= 3; below 1.5e-4 for lobes with exponent ~1 (Phong's
max(r.l, 0) and Lafortune's max(., 0) kink across the grid); Minnaert with k < 1 is accurate to 1e-5
relative near grazing, where its albedo k_d (n.v)^(k-1) is large. (The brief's target: 1e-3 for
exponents to 1e3 and roughness to 0.05.) Lafortune lobes whose s^n exceeds e^40 are capped there.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .base import BRDF, LobeHint, _sanitize_wo, get

__all__ = ["directional_albedo", "hemisphere_quadrature", "DEFAULT_RESOLUTION"]

DEFAULT_RESOLUTION = (96, 128)
_ROWS_PER_CHUNK = 1 << 18        # quadrature rows (pixels x nodes) evaluated at once


def _gauss_legendre(n: int, dtype, device) -> tuple[torch.Tensor, torch.Tensor]:
    x, w = np.polynomial.legendre.leggauss(n)
    return (torch.as_tensor(x, dtype=dtype, device=device), torch.as_tensor(w, dtype=dtype, device=device))


def _graded(centre: torch.Tensor, width: torch.Tensor, lo, hi, n: int):
    """Nodes ``[N, n]`` and weights on [lo, hi] (floats or [N]), dense about ``centre`` [N] within ``width`` [N].

    theta = c + w sinh(t), Gauss-Legendre in t over [asinh((lo - c)/w), asinh((hi - c)/w)].
    """
    x, wx = _gauss_legendre(n, centre.dtype, centre.device)
    lo = torch.as_tensor(lo, dtype=centre.dtype, device=centre.device).expand_as(centre)[:, None]
    hi = torch.as_tensor(hi, dtype=centre.dtype, device=centre.device).expand_as(centre)[:, None]
    w = width[:, None]
    c = torch.minimum(torch.maximum(centre[:, None], lo), hi)
    t_lo = torch.asinh((lo - c) / w)
    t_hi = torch.asinh((hi - c) / w)
    half = 0.5 * (t_hi - t_lo)
    t = half * x + 0.5 * (t_hi + t_lo)
    nodes = torch.minimum(torch.maximum(c + w * torch.sinh(t), lo), hi)
    weights = w * torch.cosh(t) * half * wx
    return nodes, weights


def _polar_nodes(theta0, width, breaks, n):
    """Polar nodes on [0, pi/2], in two graded panels split at ``breaks`` (or at pi/4 where there is none)."""
    if breaks is None:
        return _graded(theta0, width, 0.0, 0.5 * math.pi, n)
    inside = (breaks > 1e-3) & (breaks < 0.5 * math.pi - 1e-3)
    b = torch.where(inside, breaks, torch.full_like(breaks, 0.25 * math.pi))
    n1 = n // 2
    t1, w1 = _graded(theta0, width, 0.0, b, n1)
    t2, w2 = _graded(theta0, width, b, 0.5 * math.pi, n - n1)
    return torch.cat([t1, t2], dim=1), torch.cat([w1, w2], dim=1)


def _periodic_panels(foci: torch.Tensor, widths: torch.Tensor, n: int):
    """Nodes ``[N, n]`` and weights covering one turn, graded towards each of the K angles ``foci`` [N, K].

    Between consecutive foci (cyclically) a panel is split at its midpoint, and each half is graded
    (sinh map + Gauss-Legendre) towards its focus with that focus's ``widths`` [N, K]; n must be a
    multiple of 2K.
    """
    N, K = foci.shape
    order = torch.argsort(torch.remainder(foci, 2.0 * math.pi), dim=1)
    f = torch.gather(torch.remainder(foci, 2.0 * math.pi), 1, order)
    w = torch.gather(widths, 1, order)
    f_next = torch.cat([f[:, 1:], f[:, :1] + 2.0 * math.pi], dim=1)
    w_next = torch.cat([w[:, 1:], w[:, :1]], dim=1)
    mid = 0.5 * (f + f_next)
    m = n // (2 * K)
    flat = lambda x: x.reshape(-1)  # noqa: E731
    x1, w1 = _graded(flat(f), flat(w), flat(f), flat(mid), m)              # towards the left focus
    x2, w2 = _graded(flat(f_next), flat(w_next), flat(mid), flat(f_next), m)  # towards the right one
    x = torch.cat([x1.reshape(N, K, m), x2.reshape(N, K, m)], dim=2).reshape(N, -1)
    wt = torch.cat([w1.reshape(N, K, m), w2.reshape(N, K, m)], dim=2).reshape(N, -1)
    return x, wt


def _half_vector_nodes(hint: LobeHint, n_t: int, n_p: int):
    """l-directions ``[N, n_t n_p, 3]`` and weights from a grid over half vectors (see the module docstring)."""
    v = hint.view
    dt = v.dtype
    sv = torch.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
    cv = v[:, 2].clamp_min(1e-300)
    phi_v = torch.atan2(v[:, 1], v[:, 0])
    wx = hint.width.clamp(1e-5, 2.0)
    wy = hint.width_y.clamp(1e-5, 2.0)
    w_min, w_max = torch.minimum(wx, wy), torch.maximum(wx, wy)
    # azimuth phi of h. Foci: phi_v +- pi/2, where the horizon's image theta_max swings from ~cos(theta_o)/2
    # to ~pi/2 within ~cos(theta_o)/(2 w) at grazing view; and the lobe's long axis (+-), where an
    # anisotropic lobe's width along phi peaks within ~w_min/w_max
    long_axis = torch.where(wx >= wy, torch.zeros_like(wx), torch.full_like(wx, 0.5 * math.pi))
    foci = torch.stack([phi_v + 0.5 * math.pi, phi_v - 0.5 * math.pi, long_axis, long_axis + math.pi], dim=1)
    d_h = (cv / (2.0 * w_min)).clamp(1e-6, 1.0)
    d_a = (w_min / w_max).clamp(1e-6, 1.0)
    widths = torch.stack([d_h, d_h, d_a, d_a], dim=1)
    n_p = max(8, (n_p // 8) * 8)
    phi, wphi = _periodic_panels(foci, widths, n_p)                                   # [N, n_p]
    psi = phi - phi_v[:, None]
    # the lobe's width along this azimuth (the ellipse's radius)
    width = 1.0 / torch.sqrt((torch.cos(phi) / wx[:, None]) ** 2 + (torch.sin(phi) / wy[:, None]) ** 2)
    svc = sv[:, None] * torch.cos(psi)
    # l_z = sv cos(psi) sin(2 theta) + cv cos(2 theta) > 0  <=>  theta < theta_max
    theta_max = 0.5 * torch.atan2(cv[:, None].expand_as(svc), -svc)
    if hint.kink_nl_nv:               # n.l = n.v  <=>  tan(theta) = sv cos(psi) / cv (only where cos(psi) > 0)
        tb = torch.atan(svc / cv[:, None])
        brk = torch.where((svc > 0) & (tb < theta_max), tb, 0.5 * theta_max)
    else:
        brk = 0.5 * theta_max
    N = v.shape[0]
    flat = lambda x: x.reshape(-1)  # noqa: E731
    n1 = n_t // 2
    c0 = torch.zeros(N * n_p, dtype=dt, device=v.device)
    t1, w1 = _graded(c0, flat(width), 0.0, flat(brk), n1)
    t2, w2 = _graded(c0, flat(width), flat(brk), flat(theta_max), n_t - n1)
    theta = torch.cat([t1, t2], dim=1).reshape(N, n_p, n_t)
    wt = torch.cat([w1, w2], dim=1).reshape(N, n_p, n_t)
    st, ct = torch.sin(theta), torch.cos(theta)
    h = torch.stack([st * torch.cos(phi)[:, :, None], st * torch.sin(phi)[:, :, None], ct], dim=-1)
    vh = (h * v[:, None, None, :]).sum(-1)
    l = 2.0 * vh[..., None] * h - v[:, None, None, :]
    weights = 4.0 * vh.clamp_min(0.0) * st * wt * wphi[:, :, None]
    return l.reshape(N, -1, 3), weights.reshape(N, -1)


def hemisphere_quadrature(hint: LobeHint, resolution: tuple[int, int] = DEFAULT_RESOLUTION
                          ) -> tuple[torch.Tensor, torch.Tensor]:
    """Quadrature of the upper hemisphere graded towards ``hint``: directions ``[N, K, 3]``, weights ``[N, K]`` (sr).

    ``resolution`` = (nodes along the polar angle, nodes along the azimuth), K their product; the
    weights of one row sum to 2 pi (to rounding; over the cone's support only, for a "cone" hint with
    ``support``). See the module docstring for the two grid kinds.
    """
    n_t, n_p = resolution
    width = hint.width.clamp(1e-5, 2.0)
    if hint.kind == "hemi":
        a = hint.axis
        rho = torch.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2)
        theta0 = torch.atan2(rho, a[:, 2]).clamp(max=0.5 * math.pi)
        phi0 = torch.atan2(a[:, 1], a[:, 0])
        theta, wt = _polar_nodes(theta0, width, hint.breaks, n_t)               # [N, n_t]
        if hint.width_phi is None:
            wphi = width / torch.sin(torch.maximum(theta0, width).clamp(max=0.5 * math.pi))
        else:
            wphi = hint.width_phi
        wphi = wphi.clamp(1e-6, 2.0 * math.pi)
        phi, wp = _graded(phi0, wphi, phi0 - math.pi, phi0 + math.pi, n_p)     # [N, n_p]
        st, ct = torch.sin(theta)[:, :, None], torch.cos(theta)[:, :, None]
        dirs = torch.stack([st * torch.cos(phi)[:, None, :], st * torch.sin(phi)[:, None, :],
                            ct.expand(-1, -1, n_p)], dim=-1)
        weights = (wt * torch.sin(theta))[:, :, None] * wp[:, None, :]
    elif hint.kind == "half":
        dirs, weights = _half_vector_nodes(hint, n_t, n_p)
        return dirs, weights
    elif hint.kind == "cone":
        gamma = hint.gamma
        lo, hi = torch.zeros_like(gamma), torch.full_like(gamma, math.pi)
        if hint.support is not None:
            lo, hi = (gamma - hint.support).clamp_min(0.0), (gamma + hint.support).clamp(max=math.pi)
        alpha, wa = _graded(gamma, width, lo, hi, n_t)
        xb, wb = _gauss_legendre(n_p, gamma.dtype, gamma.device)
        beta = 0.5 * math.pi * (xb + 1.0)
        wb = 0.5 * math.pi * wb
        sa, ca = torch.sin(alpha)[:, :, None], torch.cos(alpha)[:, :, None]
        dirs = torch.stack([ca.expand(-1, -1, n_p), sa * torch.cos(beta), sa * torch.sin(beta)], dim=-1)
        weights = (wa * torch.sin(alpha))[:, :, None] * wb[None, None, :]
    else:
        raise ValueError(f"unknown quadrature kind {hint.kind!r}")
    N = dirs.shape[0]
    return dirs.reshape(N, -1, 3), weights.reshape(N, -1)


def _take_rows(P: dict, idx: torch.Tensor, reps: int) -> dict:
    return {k: v[idx].repeat_interleave(reps, dim=0) for k, v in P.items()}


def directional_albedo(brdf_or_key: BRDF | str, params: dict, wo: torch.Tensor,
                       resolution: tuple[int, int] = DEFAULT_RESOLUTION) -> torch.Tensor:
    """The integral of ``eval(wi, wo)`` over the hemisphere ``[N, 3]`` for ``wo`` [N, 3] (0 where wo_z <= 0).

    Deterministic quadrature (module docstring), computed in float64, returned in ``wo``'s dtype;
    never calls ``sample`` or ``pdf``. ``resolution`` = (polar, azimuthal) nodes per term.
    """
    brdf = get(brdf_or_key) if isinstance(brdf_or_key, str) else brdf_or_key
    out_dtype = wo.dtype
    wo = wo.to(torch.float64)
    P = brdf.prepare(params, wo)
    valid, wo_s = _sanitize_wo(wo)
    N = wo.shape[0]
    if brdf.is_delta:
        return torch.where(valid[:, None], P["ks"], torch.zeros_like(P["ks"])).to(out_dtype)
    total = torch.zeros(N, 3, dtype=torch.float64, device=wo.device)
    K = resolution[0] * resolution[1]
    step = max(1, _ROWS_PER_CHUNK // K)
    for start in range(0, N, step):                    # chunks bound the memory, not a loop over pixels
        idx = torch.arange(start, min(N, start + step), device=wo.device)
        n = idx.shape[0]
        wo_c = wo_s[idx]
        P_c = {k: v[idx] for k, v in P.items()}
        hints = brdf._hints(wo_c, P_c)
        for j, hint in enumerate(hints):
            dirs, wts = hemisphere_quadrature(hint, resolution)       # [n, K, 3], [n, K]
            wi = dirs.reshape(n * K, 3)
            ok = wi[:, 2] > 0
            wi = torch.where(ok[:, None], wi, torch.tensor([0.0, 0.0, 1.0], dtype=wi.dtype))
            terms = brdf._terms(wi, wo_c.repeat_interleave(K, dim=0), _take_rows(P_c, torch.arange(n), K))
            term = torch.where(ok[:, None], terms[j], torch.zeros_like(terms[j])).reshape(n, K, 3)
            total[idx] += (term * wts[:, :, None]).sum(dim=1)
    return torch.where(valid[:, None], total, torch.zeros_like(total)).to(out_dtype)
