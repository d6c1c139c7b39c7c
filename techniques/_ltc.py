"""The linearly transformed cosines family (Heitz, Dupuy, Hill and Neubelt 2016, "Real-Time Polygonal-Light
Shading with Linearly Transformed Cosines", SIGGRAPH): the fitter and the polygon integral of ``ltc_area``.

**The distribution** (their §3). A clamped cosine D_o(w_o) = max(0, w_o,z) / pi, linearly transformed by a
3x3 matrix M: D(w) = D_o(w_o) |dw_o / dw| with w_o = M^-1 w / |M^-1 w| and the Jacobian
|dw_o / dw| = |det M^-1| / |M^-1 w|^3 (their Eq. 1-2). It integrates to 1 over the sphere for every
invertible M, and its integral over a polygon P is the clamped cosine's over the polygon M^-1 P
(Eq. 3), in closed form (Lambert's edge sum, their Eq. 11):

    I(P) = 1 / (2 pi) sum_edges acos(p_i . p_j) (p_i x p_j / |p_i x p_j|) . z

over the unit vertices p_i of the polygon clipped to the upper hemisphere z > 0 (0 to 5 vertices of a
quadrilateral), the sign set by the winding (here: the winding of a rect light seen from its emitting
side, corner, corner + u, corner + u + v, corner + v, gives -sum; :func:`polygon_form_factor`).

**The fit** (their §4 and the authors' ``fitLTC.cpp``, followed here). For a view v = (sin theta, 0,
cos theta) and roughness alpha the target is the lab's ``ggx`` specular lobe with F = 1 (f0 = 1, k_s = 1,
k_d = 0): f(v, l) (n.l) = D(h) G1(l) G1(v) / (4 n.v) with the separable exact Smith G1
(:func:`ggx_lobe`). Per cell, from Ns x Ns stratified samples ((i + 0.5)/Ns, :data:`SAMPLES` = 32) of the
lobe's visible-normal sampler (Heitz 2018):

- the magnitude n_D = integral of f (n.l) (the directional albedo of the F = 1 lobe), the Fresnel term
  f_D = integral of f (n.l) (1 - v.h)^5 (the authors' split: with Schlick's F the lobe's albedo is
  f0 n_D + (1 - f0) f_D), and the average direction of the lobe (its y component cleared);
- M = [X Y Z] [[m11, 0, m13], [0, m22, 0], [0, 0, 1]] with Z the average direction, X = (Z_z, 0, -Z_x),
  Y = (0, 1, 0): the authors' three free parameters (m11, m22, m13), so that M = [[a, 0, b], [0, c, 0],
  [d, 0, e]] has its four in-plane entries set by the three parameters and the lobe's direction; at
  normal incidence (the first column, theta = 0) the frame is the identity and the fit isotropic
  (m22 = m11, m13 = 0), as theirs;
- the error minimised is theirs: an L3 error with both lobes importance-sampled and combined by the
  balance heuristic, sum over LTC samples and BRDF samples of |f - n_D D|^3 / (D + pdf_brdf) / Ns^2;
- Nelder-Mead (their ``NelderMead<3>``: reflection 1, expansion 2, contraction 0.5, shrink 0.5, a first
  simplex of step 0.05 about the start, a relative tolerance of 1e-5 on the simplex's values, at most
  :data:`MAX_ITERATIONS` = 100 iterations).

The table is ``resolution`` x ``resolution`` over (alpha, theta) on the authors' axes: roughness r =
a / (R - 1) with alpha = max(r^2, :data:`MIN_ALPHA`) (alpha = 1e-4 at the least), and x = t / (R - 1)
uniform in sqrt(1 - cos theta) (cos theta = 1 - x^2, theta at most 1.57). The authors walk the table
cell by cell, from alpha = 1 down, each cell warm-started from its neighbour in theta; here every
alpha row is one *batched* Nelder-Mead over its R theta cells (each cell its own simplex, all
evaluated in one torch call), each cell warm-started from its neighbour at the previous (rougher)
alpha, the first row (alpha = 1) from M = I. Two departures, both for coarse tables: the warm start is
the neighbour's (m11, m22, m13) scaled by alpha / alpha_neighbour (the lobe shrinks with alpha), and
the first simplex's step is 0.05 m11 of the start instead of an absolute 0.05 (with the authors'
absolute step and 100 iterations the alpha = 1e-4 row of an 8^2 table, started from alpha = 0.02,
stayed unfitted: relative L1 errors up to 1.9 of at most 2; now below 3e-4 up to 80 degrees).
Restarting from six other points finds the same minima (to 1e-4 of the L3 error): the errors left are
the 3-parameter LTC's own. Stored per cell, as the authors' shader reads them: M^-1
divided by its (1, 1) entry, (m00, m02, m20, m22) of that inverse; n_D and f_D; the L3 error at the
optimum and the relative L1 error integral |f - n_D D| / n_D (0 for a perfect fit, 2 for disjoint
lobes; the number a test bounds), from the same samples.
"""

from __future__ import annotations

import functools
import math
import time

import torch

from shadelab.brdf.microfacet import (ggx_d, ggx_g1, ggx_g1_over_cos, ggx_visible_reflection_pdf,
                                      square_to_ggx_visible)
from shadelab.geometry import sampling as S

__all__ = ["MIN_ALPHA", "SAMPLES", "MAX_ITERATIONS", "ggx_lobe", "ltc_eval", "ltc_sample", "fit_table",
           "cached_table", "lookup", "inverse_from_table", "polygon_form_factor", "form_factor_components",
           "clip_to_horizon", "table_axes", "nelder_mead"]

MIN_ALPHA = 1e-4
SAMPLES = 32
MAX_ITERATIONS = 100
_DELTA = 0.05
_TOLERANCE = 1e-5
F64 = torch.float64


# ------------------------------------------------------------------------------------- the lobe

def ggx_lobe(wi: torch.Tensor, wo: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """The lab's ``ggx`` specular lobe with F = 1, f(wo, wi) (n.wi) = D(h) G1(wi) G1(wo) / (4 n.wo) ``[N]``,
    for local unit directions ``wi``, ``wo`` ``[N, 3]`` (tangent frame, z the normal), ``alpha`` ``[N]``;
    0 where wi_z <= 0 (wo_z > 0 assumed)."""
    hv = wi + wo
    h = hv / hv.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(wi.dtype).tiny)
    val = 0.25 * ggx_d(h, alpha) * ggx_g1(wi, alpha) * ggx_g1_over_cos(wo, alpha)
    return torch.where(wi[:, 2] > 0, val, torch.zeros_like(val))


def _brdf_samples(u: torch.Tensor, wo: torch.Tensor, alpha: torch.Tensor):
    """VNDF samples of the lobe: (l [N, 3], f cos [N], pdf [N], v.h [N]) from ``u`` [N, 2]."""
    h = square_to_ggx_visible(u, wo, alpha)
    vh = (wo * h).sum(-1)
    l = 2.0 * vh[:, None] * h - wo
    return l, ggx_lobe(l, wo, alpha), ggx_visible_reflection_pdf(l, wo, alpha), vh


# ----------------------------------------------------------------------------- the distribution

def ltc_eval(minv: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """D(w) of the LTC with inverse matrix ``minv`` ``[K, 3, 3]`` at unit directions ``w`` ``[K, S, 3]``
    (the lobe's frame) -> ``[K, S]``: max(0, w_o,z) / pi |det M^-1| / |M^-1 w|^3."""
    lo = torch.einsum("kij,ksj->ksi", minv, w)
    r = lo.norm(dim=-1).clamp_min(torch.finfo(w.dtype).tiny)
    det = torch.linalg.det(minv).abs()[:, None]
    return (lo[..., 2] / r).clamp_min(0.0) / math.pi * det / (r * r * r)


def ltc_sample(m: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Directions ``[K, S, 3]`` distributed as the LTC of matrix ``m`` ``[K, 3, 3]``: cosine samples of
    ``u`` ``[S, 2]`` (cos theta = sqrt(u0), phi = 2 pi u1, the authors' warp) transformed by M, normalised."""
    ct = torch.sqrt(u[:, 0])
    st = torch.sqrt((1.0 - u[:, 0]).clamp_min(0.0))
    phi = 2.0 * math.pi * u[:, 1]
    wo = torch.stack([st * torch.cos(phi), st * torch.sin(phi), ct], dim=-1)
    w = torch.einsum("kij,sj->ksi", m, wo)
    return w / w.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(w.dtype).tiny)


# ------------------------------------------------------------------------------------ Nelder-Mead

def nelder_mead(objective, start: torch.Tensor, delta: float | torch.Tensor = _DELTA, tolerance: float = _TOLERANCE,
                max_iterations: int = MAX_ITERATIONS) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Batched Nelder-Mead: ``K`` independent minimisations of ``objective(x [k, D], idx [k]) -> [k]``
    (``idx`` the problems' indices in the batch) from ``start`` ``[K, D]``; the authors' constants
    (reflection 1, expansion 2, contraction 0.5, shrink 0.5, first simplex ``start + delta e_i``, ``delta`` a
    float or one per problem ``[K]``; stop
    when 2 |f_lo - f_hi| < (|f_lo| + |f_hi|) ``tolerance``). Returns (best x ``[K, D]``, its value ``[K]``,
    iterations per problem ``[K]``)."""
    k, d = start.shape
    idx_all = torch.arange(k)
    simplex = start[:, None, :].repeat(1, d + 1, 1)
    step = torch.as_tensor(delta, dtype=start.dtype).expand(k)
    simplex[:, 1:, :] += step[:, None, None] * torch.eye(d, dtype=start.dtype)
    values = torch.stack([objective(simplex[:, i], idx_all) for i in range(d + 1)], dim=1)
    iterations = torch.zeros(k, dtype=torch.long)
    active = torch.ones(k, dtype=torch.bool)
    for _ in range(max_iterations):
        order = values.argsort(dim=1)
        values = values.gather(1, order)
        simplex = simplex.gather(1, order[..., None].expand(-1, -1, d))
        lo, hi = values[:, 0], values[:, -1]
        active &= ~(2.0 * (lo.abs() - hi.abs()).abs() < (lo.abs() + hi.abs()) * tolerance)
        if not bool(active.any()):
            break
        ids = idx_all[active]
        iterations[ids] += 1
        s, f = simplex[ids], values[ids]
        worst = s[:, -1]
        centroid = s[:, :-1].mean(dim=1)
        r = centroid + (centroid - worst)
        fr = objective(r, ids)
        new_x, new_f = worst.clone(), f[:, -1].clone()
        take_r = fr < f[:, -2]
        expand = take_r & (fr < f[:, 0])
        new_x[take_r], new_f[take_r] = r[take_r], fr[take_r]
        if bool(expand.any()):
            e = centroid[expand] + 2.0 * (centroid[expand] - worst[expand])
            fe = objective(e, ids[expand])
            better = fe < fr[expand]
            sel = expand.nonzero()[:, 0][better]
            new_x[sel], new_f[sel] = e[better], fe[better]
        contract = ~take_r
        shrink = torch.zeros_like(contract)
        if bool(contract.any()):
            c = centroid[contract] - 0.5 * (centroid[contract] - worst[contract])
            fc = objective(c, ids[contract])
            ok = fc < f[contract, -1]
            sel = contract.nonzero()[:, 0]
            new_x[sel[ok]], new_f[sel[ok]] = c[ok], fc[ok]
            shrink[sel[~ok]] = True
        s[:, -1], f[:, -1] = new_x, new_f
        if bool(shrink.any()):
            sh = s[shrink]
            sh = sh[:, :1] + 0.5 * (sh - sh[:, :1])
            sid = ids[shrink]
            fs = torch.stack([objective(sh[:, i], sid) for i in range(1, d + 1)], dim=1)
            s[shrink] = sh
            f[shrink] = torch.cat([f[shrink][:, :1], fs], dim=1)
        simplex[ids], values[ids] = s, f
    best = values.argmin(dim=1)
    return simplex[idx_all, best], values[idx_all, best], iterations


# ------------------------------------------------------------------------------------------ the fit

def table_axes(resolution: int, dtype=F64) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The authors' axes: (alpha ``[R]`` = max((a/(R-1))^2, 1e-4), cos theta ``[R]`` = 1 - (t/(R-1))^2,
    theta ``[R]`` = min(acos(cos theta), 1.57))."""
    x = torch.arange(resolution, dtype=dtype) / (resolution - 1)
    alpha = (x * x).clamp_min(MIN_ALPHA)
    theta = torch.acos(1.0 - x * x).clamp_max(1.57)
    return alpha, torch.cos(theta), theta


class _Row:
    """One alpha row of the table: the per-cell samples and the objective of the batched fit.

    The objective is written on components (``[k, S]`` tensors, the matrices' zeros used): it is the
    fit's inner loop. :func:`_lobe_xyz` is :func:`ggx_lobe` and the visible-normal pdf of
    :func:`shadelab.brdf.microfacet.ggx_visible_reflection_pdf` in that form (a test checks both)."""

    def __init__(self, alpha: float, theta: torch.Tensor, samples: int):
        r = theta.shape[0]
        self.v = torch.stack([torch.sin(theta), torch.zeros_like(theta), torch.cos(theta)], dim=-1)   # [R, 3]
        self.alpha = torch.full((r,), alpha, dtype=F64)
        self.u = S.stratified_square(samples, F64)                                  # [S, 2]
        s = self.u.shape[0]
        vv = self.v[:, None].expand(r, s, 3).reshape(-1, 3)
        aa = self.alpha[:, None].expand(r, s).reshape(-1)
        l, f, pdf, vh = _brdf_samples(self.u.repeat(r, 1), vv, aa)
        self.l_b = l.reshape(r, s, 3)
        self.f_b = f.reshape(r, s)
        self.pdf_b = pdf.reshape(r, s)
        weight = torch.where(pdf > 0, f / pdf.clamp_min(1e-300), torch.zeros_like(f)).reshape(r, s)
        self.magnitude = weight.mean(1)
        self.fresnel = (weight * (1.0 - vh.clamp(0.0, 1.0)).reshape(r, s) ** 5).mean(1)
        avg = (weight[..., None] * self.l_b).sum(1)
        avg[:, 1] = 0.0
        avg[theta == 0] = torch.tensor([0.0, 0.0, 1.0], dtype=F64)      # normal incidence: the lobe is about z
        self.z = avg / avg.norm(dim=-1, keepdim=True)
        self.isotropic = theta == 0
        # the cosine samples of the LTC (the authors' warp), as components [S]
        ct = torch.sqrt(self.u[:, 0])
        st = torch.sqrt((1.0 - self.u[:, 0]).clamp_min(0.0))
        phi = 2.0 * math.pi * self.u[:, 1]
        self.c = (st * torch.cos(phi), st * torch.sin(phi), ct)
        self.g1v = 2.0 / (self.v[:, 2] + torch.sqrt(self.v[:, 2] ** 2 + alpha * alpha * self.v[:, 0] ** 2))

    def entries(self, p: torch.Tensor, idx: torch.Tensor) -> tuple:
        """The in-plane entries (a, b, d, e) and m22 = c of M = [[a, 0, b], [0, c, 0], [d, 0, e]] ``[k]`` for
        the parameters ``p`` ``[k, 3]`` = (m11, m22, m13) of the cells ``idx``: M = [X Y Z] diag-form."""
        iso = self.isotropic[idx]
        m11 = p[:, 0].clamp_min(1e-7)
        m22 = torch.where(iso, m11, p[:, 1].clamp_min(1e-7))
        m13 = torch.where(iso, torch.zeros_like(m11), p[:, 2])
        zx, zz = self.z[idx, 0], self.z[idx, 2]
        # X = (zz, 0, -zx), Z = (zx, 0, zz): M = [X Y Z] [[m11, 0, m13], [0, m22, 0], [0, 0, 1]]
        return zz * m11, zz * m13 + zx, -zx * m11, -zx * m13 + zz, m22

    def matrix(self, p: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """M ``[k, 3, 3]`` of the parameters ``p`` ``[k, 3]`` of the cells ``idx``."""
        a, b, d, e, c = self.entries(p, idx)
        zero = torch.zeros_like(a)
        return torch.stack([torch.stack([a, zero, b], -1), torch.stack([zero, c, zero], -1),
                            torch.stack([d, zero, e], -1)], dim=-2)

    def errors(self, p: torch.Tensor, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the authors' L3 error ``[k]``, the relative L1 error ``[k]``) of the cells ``idx`` at ``p``."""
        a, b, d, e, c = (t[:, None] for t in self.entries(p, idx))
        det2 = a * e - b * d
        inv_det = 1.0 / (c * det2).abs()
        mag = self.magnitude[idx][:, None]
        alpha = self.alpha[idx][:, None]
        vx, vz = self.v[idx, 0][:, None], self.v[idx, 2][:, None]
        g1v = self.g1v[idx][:, None]
        s = self.u.shape[0]

        def ltc(wx, wy, wz):
            ox, oy, oz = (e * wx - b * wz) / det2, wy / c, (a * wz - d * wx) / det2
            r2 = ox * ox + oy * oy + oz * oz
            r = torch.sqrt(r2)
            return (oz / r).clamp_min(0.0) * inv_det / (math.pi * r2 * r)

        # the LTC's samples: w = M w_o / |M w_o|, the lobe and its pdf there
        sx, sy, sz = self.c
        wx, wy, wz = a * sx + b * sz, c * sy, d * sx + e * sz
        n = torch.sqrt(wx * wx + wy * wy + wz * wz)
        wx, wy, wz = wx / n, wy / n, wz / n
        f_l, pdf_bl = _lobe_xyz(wx, wy, wz, vx, vz, alpha, g1v)
        d_l = ltc(wx, wy, wz)
        lb = self.l_b[idx]
        d_b = ltc(lb[..., 0], lb[..., 1], lb[..., 2])
        f_b, pdf_b = self.f_b[idx], self.pdf_b[idx]
        den_l = (d_l + pdf_bl).clamp_min(1e-300)
        den_b = (d_b + pdf_b).clamp_min(1e-300)
        diff_l = (f_l - mag * d_l).abs()
        diff_b = (f_b - mag * d_b).abs()
        l3 = ((diff_l ** 3 / den_l).sum(1) + (diff_b ** 3 / den_b).sum(1)) / s
        l1 = ((diff_l / den_l).sum(1) + (diff_b / den_b).sum(1)) / s / mag[:, 0].clamp_min(1e-300)
        return l3, l1


def _lobe_xyz(lx, ly, lz, vx, vz, alpha, g1v):
    """(f cos, the visible-normal reflection pdf) of the F = 1 GGX lobe at l = (lx, ly, lz) for the view
    (vx, 0, vz), componentwise ``[k, S]``; ``g1v`` = G1(v) / (n.v). D from the unnormalised h = l + v
    (its formula is scale-invariant, as :func:`shadelab.brdf.microfacet.ggx_d`)."""
    hx, hy, hz = lx + vx, ly, lz + vz
    rho2 = hx * hx + hy * hy
    hz2 = hz * hz
    q = alpha * (rho2 + hz2) / (alpha * alpha * hz2 + rho2).clamp_min(1e-300)
    dh = q * q / math.pi
    pdf = torch.where((hz > 0) & (vx * hx + vz * hz > 0), 0.25 * dh * g1v, torch.zeros_like(dh))
    g1l = 2.0 * lz / (lz + torch.sqrt(lz * lz + alpha * alpha * (lx * lx + ly * ly))).clamp_min(1e-300)
    f = torch.where(lz > 0, pdf * g1l, torch.zeros_like(pdf))
    return f, pdf


def fit_table(resolution: int, samples: int = SAMPLES, max_iterations: int = MAX_ITERATIONS) -> dict:
    """The LTC table of the lab's GGX lobe (F = 1), ``resolution`` x ``resolution`` over (alpha, theta) on
    :func:`table_axes` (float64, the lobe's local frame: x the view's tangential direction, z the normal).

    Returns ``{"inv": [R_alpha, R_theta, 4]`` (m00, m02, m20, m22 of M^-1 / (M^-1)_11), ``"matrix"``
    ``[R, R, 3, 3]`` (M), ``"magnitude"``, ``"fresnel"``, ``"error"`` (L3), ``"l1"`` (relative L1),
    ``"iterations"`` ``[R, R]``, ``"fit_s"`` (seconds)}``."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)            # [R, Ns^2] tensors: threads only contend (50x slower on a loaded machine)
    try:
        return _fit_table(resolution, samples, max_iterations)
    finally:
        torch.set_num_threads(threads)


def _fit_table(resolution: int, samples: int, max_iterations: int) -> dict:
    t0 = time.perf_counter()
    alphas, _, theta = table_axes(resolution)
    r = resolution
    out = {name: torch.zeros(r, r, dtype=F64) for name in ("magnitude", "fresnel", "error", "l1")}
    out["matrix"] = torch.zeros(r, r, 3, 3, dtype=F64)
    out["iterations"] = torch.zeros(r, r, dtype=torch.long)
    start = torch.tensor([1.0, 1.0, 0.0], dtype=F64).repeat(r, 1)
    idx = torch.arange(r)
    for a in range(r - 1, -1, -1):
        row = _Row(float(alphas[a]), theta, samples)
        if a < r - 1:                       # the rougher neighbour's fit, shrunk with the lobe
            start = start * float(alphas[a] / alphas[a + 1])
        step = _DELTA * start[:, 0].clamp_min(1e-7)
        best, l3, iters = nelder_mead(lambda p, i: row.errors(p, i)[0], start, delta=step,
                                      max_iterations=max_iterations)
        m = row.matrix(best, idx)
        out["matrix"][a] = m
        out["magnitude"][a], out["fresnel"][a] = row.magnitude, row.fresnel
        out["error"][a], out["l1"][a] = l3, row.errors(best, idx)[1]
        out["iterations"][a] = iters
        start = best
    inv = torch.linalg.inv(out["matrix"])
    inv = inv / inv[..., 1:2, 1:2]
    out["inv"] = torch.stack([inv[..., 0, 0], inv[..., 0, 2], inv[..., 2, 0], inv[..., 2, 2]], dim=-1)
    out["fit_s"] = time.perf_counter() - t0
    return out


@functools.lru_cache(maxsize=8)
def cached_table(resolution: int) -> dict:
    """:func:`fit_table` at ``resolution``, kept for the process (the runner caches it on disk too:
    the table reads no scene part, so one entry serves every scene)."""
    return fit_table(resolution)


# ------------------------------------------------------------------------------------------ lookups

def lookup(table: dict, cos_theta: torch.Tensor, alpha: torch.Tensor) -> dict:
    """Bilinear lookups at ``cos_theta``, ``alpha`` ``[N]`` on the table's axes (roughness sqrt(alpha) and
    sqrt(1 - cos theta), node-centred as the authors' LUT_SCALE/LUT_BIAS): ``{"inv": [N, 4],
    "magnitude": [N], "fresnel": [N]}`` in ``cos_theta``'s dtype; outside the table clamped to its edges.
    The four corners are rows of the flattened ``[R^2, 6]`` grid (one ``index_select`` each)."""
    dtype = cos_theta.dtype
    r = table["magnitude"].shape[0]
    fa = (alpha.clamp_min(0.0).sqrt() * (r - 1)).clamp(0.0, r - 1)
    ft = ((1.0 - cos_theta).clamp(0.0, 1.0).sqrt() * (r - 1)).clamp(0.0, r - 1)
    a0 = fa.floor().long().clamp_max(r - 2)
    t0 = ft.floor().long().clamp_max(r - 2)
    wa, wt = (fa - a0.to(dtype))[:, None], (ft - t0.to(dtype))[:, None]
    grid = torch.cat([table["inv"], table["magnitude"][..., None], table["fresnel"][..., None]], dim=-1).to(dtype)
    flat = grid.reshape(r * r, 6)
    i00 = a0 * r + t0
    v = ((1 - wa) * (1 - wt) * flat.index_select(0, i00) + (1 - wa) * wt * flat.index_select(0, i00 + 1)
         + wa * (1 - wt) * flat.index_select(0, i00 + r) + wa * wt * flat.index_select(0, i00 + r + 1))
    return {"inv": v[:, :4], "magnitude": v[:, 4], "fresnel": v[:, 5]}


def inverse_from_table(inv4: torch.Tensor) -> torch.Tensor:
    """M^-1 ``[N, 3, 3]`` from the stored (m00, m02, m20, m22) ``[N, 4]`` (m11 = 1, the rest 0)."""
    zero, one = torch.zeros_like(inv4[:, 0]), torch.ones_like(inv4[:, 0])
    return torch.stack([torch.stack([inv4[:, 0], zero, inv4[:, 1]], -1), torch.stack([zero, one, zero], -1),
                        torch.stack([inv4[:, 2], zero, inv4[:, 3]], -1)], dim=-2)


# --------------------------------------------------------------------------------- the polygon integral

def clip_to_horizon(p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The polygon ``p`` ``[N, V, 3]`` (any lengths, cyclic order) clipped to z >= 0 (Sutherland-Hodgman
    against the plane z = 0 through the origin): (vertices ``[N, 2V, 3]`` compacted to the front, in
    order, zeros after them, and their count ``[N]``: 0 to V + 1).

    The compaction writes each kept candidate to its rank among the kept ones (one ``index_put`` of
    rows, no per-row sort or ``[N, 2V, 3]`` gather)."""
    n, nv, _ = p.shape
    q = torch.roll(p, -1, dims=1)
    zp, zq = p[..., 2], q[..., 2]
    keep = zp >= 0
    cross = keep != (zq >= 0)
    t = zp / torch.where(cross, zp - zq, torch.ones_like(zp))
    hit = p + t[..., None] * (q - p)
    hit = torch.cat([hit[..., :2], torch.zeros_like(hit[..., 2:])], dim=-1)     # exactly on the horizon
    m = 2 * nv
    cand = torch.stack([p, hit], dim=2).reshape(n, m, 3)
    valid = torch.stack([keep, cross], dim=2).reshape(n, m)
    slot = torch.where(valid, valid.cumsum(1) - 1, m)                           # the rejected: a spare column
    flat = (torch.arange(n)[:, None] * (m + 1) + slot).reshape(-1)
    out = cand.new_zeros(n * (m + 1), 3)
    out[flat] = cand.reshape(-1, 3)
    return out.reshape(n, m + 1, 3)[:, :m], valid.sum(1)


def _compacted_form_factor(p: torch.Tensor) -> torch.Tensor:
    """:func:`polygon_form_factor` through :func:`clip_to_horizon`'s compacted vertices ``[N]``: every
    clipped polygon, whatever its corners' sides (the fallback of the component-wise form for polygons
    that leave the upper hemisphere more than once)."""
    cand, count = clip_to_horizon(p)
    tiny = torch.finfo(p.dtype).tiny
    unit = cand / cand.norm(dim=-1, keepdim=True).clamp_min(tiny)
    m = unit.shape[1]
    j = torch.arange(m)
    closing = (j[None] + 1 >= count[:, None])[..., None]                      # the edge back to vertex 0
    b = torch.where(closing, unit[:, :1], torch.roll(unit, -1, dims=1))
    ax, ay, az = unit.unbind(-1)
    bx, by, bz = b.unbind(-1)
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    s = torch.sqrt(cx * cx + cy * cy + cz * cz)
    theta = torch.atan2(s, ax * bx + ay * by + az * bz)
    term = theta * cz / s.clamp_min(tiny)
    term = torch.where((j[None] < count[:, None]) & (s > 0), term, torch.zeros_like(term))
    total = term.sum(1).abs() / (2.0 * math.pi)
    return torch.where(count >= 3, total, torch.zeros_like(total))


def _roll(a: torch.Tensor) -> torch.Tensor:
    """``a`` ``[V, M]`` with its rows moved up by one (row j holds vertex j + 1, cyclic)."""
    return torch.cat([a[1:], a[:1]], dim=0)


def _edge_terms(ax, ay, az, bx, by, bz) -> torch.Tensor:
    """Lambert's edge term atan2(|a x b|, a . b) (a x b)_z / |a x b| ``[V, M]`` of the edges a -> b
    (components ``[V, M]``, any lengths: the angle and the direction of a x b are scale-free, so the
    vertices need no normalising); 0 for a degenerate edge (a x b = 0). Fresh tensors, in place after
    the first products."""
    tiny = torch.finfo(ax.dtype).tiny
    cx = torch.mul(ay, bz).sub_(az * by)
    cy = torch.mul(az, bx).sub_(ax * bz)
    cz = torch.mul(ax, by).sub_(ay * bx)
    d = torch.mul(ax, bx).add_(ay * by).add_(az * bz)
    s = torch.mul(cx, cx).add_(cy * cy).add_(cz * cz).sqrt_()
    theta = torch.atan2(s, d)
    return theta.mul_(cz).div_(s.clamp_min_(tiny))


def _clipped_form_factor(x, y, z) -> torch.Tensor:
    """The form factor ``[M]`` of polygons with corners on both sides of the horizon (or all below),
    components ``[V, M]`` (vertex-major), clipped without compaction. Each edge a -> b is clipped on
    its own: its end below the horizon moves to the edge's crossing (z = 0 exactly); the clipped
    polygon's other edge is the horizon arc from the exit crossing to the entry crossing, one of each
    for a convex polygon (a linear function changes sign at most twice along its boundary). Rows that
    leave the hemisphere more than once (not convex; rounding at a corner on the horizon) take
    :func:`_compacted_form_factor`. Masks are multiplications by 0/1: every lane is finite (the
    crossing parameter is clamped to [0, 1], exact on the edges that cross)."""
    dtype = x.dtype
    xb, yb, zb = _roll(x), _roll(y), _roll(z)
    kf = (z >= 0).to(dtype)                                      # the start is kept
    kb = _roll(kf)                                               # the end is kept
    nk, nkb = 1.0 - kf, 1.0 - kb
    t = torch.div(z, z - zb).clamp_(0.0, 1.0).nan_to_num_(0.0)    # the crossing's parameter along a -> b
    dx, dy = xb - x, yb - y
    ta = t * nk                                                  # a kept: 0, else the crossing
    sb = (t - 1.0).mul_(nkb)                                     # b kept: 0, else the crossing (from b)
    ax, ay = torch.addcmul(x, ta, dx), torch.addcmul(y, ta, dy)
    bx, by = torch.addcmul(xb, sb, dx), torch.addcmul(yb, sb, dy)
    az, bz = z.clamp_min(0.0), zb.clamp_min(0.0)
    term = _edge_terms(ax, ay, az, bx, by, bz).mul_(1.0 - nk * nkb)       # both ends below: no edge
    leave, enter = kf * nkb, nk * kb
    ex, ey = (bx * leave).sum(0), (by * leave).sum(0)             # the exit crossing
    nx, ny = (ax * enter).sum(0), (ay * enter).sum(0)             # the entry crossing
    hz = ex * ny - ey * nx
    horizon = torch.atan2(hz.abs(), ex * nx + ey * ny).mul_(hz.sign())
    total = term.sum(0).add_(horizon).abs_().div_(2.0 * math.pi)
    exits = leave.sum(0)
    if float(exits.max()) > 1.5:
        idx = (exits > 1.5).nonzero()[:, 0]
        total[idx] = _compacted_form_factor(torch.stack([x[:, idx].T, y[:, idx].T, z[:, idx].T], dim=-1))
    return total


def form_factor_components(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """:func:`polygon_form_factor` ``[M]`` of the polygons whose vertices have the components ``x``,
    ``y``, ``z`` ``[V, M]`` (vertex-major: row j is every polygon's vertex j; the frame's z the normal;
    cyclic order, any lengths): Lambert's edge sum over the V edges where every corner is above the
    horizon (z >= 0), and :func:`_clipped_form_factor` for the polygons that are not."""
    x, y, z = x.contiguous(), y.contiguous(), z.contiguous()
    total = _edge_terms(x, y, z, _roll(x), _roll(y), _roll(z)).sum(0).abs_().div_(2.0 * math.pi)
    lowest = z.amin(0)
    if z.shape[1] and float(lowest.min()) < 0:
        idx = (lowest < 0).nonzero()[:, 0]
        total[idx] = _clipped_form_factor(x[:, idx], y[:, idx], z[:, idx])
    return total


def polygon_form_factor(p: torch.Tensor) -> torch.Tensor:
    """The clamped cosine's integral 1/pi integral_P max(0, w_z) dw ``[N]`` over the spherical polygon of
    the vertices ``p`` ``[N, V, 3]`` (the frame's z the normal; any lengths), after clipping to the
    upper hemisphere: |sum_edges acos(p_i . p_j) normalize(p_i x p_j) . z| / (2 pi) (Lambert's edge sum,
    the angle as atan2(|p_i x p_j|, p_i . p_j)). The absolute value makes it two-sided: the caller
    decides which side emits. 0 for a polygon wholly below the horizon. Component-wise
    (:func:`form_factor_components`: no clipping where every corner is above the horizon, and no
    compaction of the clipped vertices where some are not)."""
    return form_factor_components(p[..., 0].T, p[..., 1].T, p[..., 2].T)
