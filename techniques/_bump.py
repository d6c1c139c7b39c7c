"""Helpers of the "bump" family (configs/sweeps/local_bump.yaml: bump_blinn_phong, mcallister_sbrdf,
kautz_seidel_sv): texture grids, the SBRDF fit, the tangent-space bump matrices, and the normal maps
the techniques read their bumped normals from (§6.3.1-6.3.2: a normal map at the technique's own
resolution and texel format, filtered bilinearly and renormalised per pixel, as the hardware did, not
the G-buffer's exactly perturbed normal).

Texture grids follow :class:`shadelab.brdf.texture.ImageTexture`: ``[H, W, C]`` with row 0 at v = 1, texel
centres at ((i + 0.5)/W, (j + 0.5)/H), bilinear lookup with repeat.
"""

from __future__ import annotations

import math

import torch

from shadelab.brdf import texture
from shadelab.brdf.bump import height_gradient, uv_jacobian
from shadelab.brdf.shading import Frame, shading_frame
from shadelab.brdf.texture import ImageTexture, dequantize, quantize
from shadelab.geometry.frames import tangent_frame

from .common import pixel_frame

F64 = torch.float64


def texel_centres(width: int, height: int) -> torch.Tensor:
    """UVs ``[H * W, 2]`` float64 of a ``[H, W]`` texture's texel centres, row-major, row 0 at the top."""
    u = texture.texel_centres(width)
    v = 1.0 - texture.texel_centres(height)
    vv, uu = torch.meshgrid(v, u, indexing="ij")
    return torch.stack([uu.reshape(-1), vv.reshape(-1)], dim=-1)


# --------------------------------------------------------------------------------- SBRDF fitting

_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))
#: exponents and lobe axes tried when a lobe is added (the best per texel starts the refinement)
_INIT_N = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0)
_INIT_C = ((-1.0, -1.0, 1.0), (-1.3, -0.8, 1.0), (-0.8, -1.3, 1.0), (1.0, 1.0, 1.0), (0.0, 0.0, 1.0),
           (-1.0, -1.0, 0.6))
_LOGN = (math.log(0.5), math.log(2e4))
_WEIGHT_EPS = 0.01          # residual weight 1/sqrt(g^2 + eps): the image metric's relMSE, for unit irradiance


def _frame_about(a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Two unit vectors ``[M, 3]`` completing the unit ``a`` ``[M, 3]`` to an orthonormal frame."""
    helper = torch.where(a[:, 2:3].abs() < 0.9, torch.tensor([0.0, 0.0, 1.0], dtype=a.dtype),
                         torch.tensor([1.0, 0.0, 0.0], dtype=a.dtype))
    x = torch.nn.functional.normalize(torch.linalg.cross(helper, a), dim=-1)
    return x, torch.linalg.cross(a, x)


def fit_directions(lights: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    """The (wi, wo) pairs ``[K, 3]`` (local frame, float64, both above the horizon) the fit samples.

    Views: the normal and theta_o = 25, 50, 70 degrees at phi_o = 0, 45, 90 degrees (every model here,
    and Lafortune's, is even under (x, y) -> (-x, -y) and under mirroring each axis, so a quadrant of
    azimuths sees everything). Lights per view: a Fibonacci hemisphere of ``lights`` directions, plus
    the view's mirror direction and rings of 6 around it at 1, 3, 6, 12 and 24 degrees, so that sharp
    lobes are sampled where they live.
    """
    views = [(0.0, 0.0)] + [(t, p) for t in (25.0, 50.0, 70.0) for p in (0.0, 45.0, 90.0)]
    th = torch.tensor([math.radians(t) for t, _ in views], dtype=F64)
    ph = torch.tensor([math.radians(p) for _, p in views], dtype=F64)
    wo = torch.stack([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()], -1)           # [V, 3]
    i = torch.arange(lights, dtype=F64)
    z = 1.0 - (i + 0.5) / lights
    r = (1.0 - z * z).clamp_min(0).sqrt()
    fib = torch.stack([r * torch.cos(i * _GOLDEN), r * torch.sin(i * _GOLDEN), z], -1)  # [M, 3]
    mirror = wo * torch.tensor([-1.0, -1.0, 1.0], dtype=F64)
    x, y = _frame_about(mirror)
    ring = [mirror]
    for deg in (1.0, 3.0, 6.0, 12.0, 24.0):
        a = math.radians(deg)
        for k in range(6):
            phi = 2.0 * math.pi * k / 6 + 0.5 * deg
            ring.append(math.cos(a) * mirror + math.sin(a) * (math.cos(phi) * x + math.sin(phi) * y))
    ring = torch.stack(ring, 1)                                                           # [V, 31, 3]
    wis, wos = [], []
    for v in range(wo.shape[0]):
        cand = torch.cat([fib, ring[v]])
        cand = cand[cand[:, 2] > 0.02]
        wis.append(cand)
        wos.append(wo[v].expand_as(cand))
    return torch.cat(wis), torch.cat(wos)


def _luminance(g: torch.Tensor) -> torch.Tensor:
    return 0.2126 * g[..., 0] + 0.7152 * g[..., 1] + 0.0722 * g[..., 2]


def _basis(c: torch.Tensor, logn: torch.Tensor, x: torch.Tensor, cos_i: torch.Tensor):
    """Lobe columns ``[T, L, K]`` = (u/u_max)^n cos(theta_i), u = c . (wo * wi), and u_max ``[T, L]``."""
    u = torch.einsum("tlj,kj->tlk", c, x)
    umax = u.amax(-1).clamp_min(1e-300)
    ratio = (u / umax[..., None]).clamp_min(0.0)
    val = torch.exp(logn.exp()[..., None] * torch.log(ratio.clamp_min(1e-300)))
    return torch.where(ratio > 0, val, torch.zeros_like(val)) * cos_i, umax


def _nnls(G: torch.Tensor, rhs: torch.Tensor, sweeps: int = 4):
    """Non-negative solutions x ``[..., M, 3]`` of the normal equations G x = rhs (``[..., M, M]``,
    ``[..., M, 3]``), per channel, by a few active-set sweeps (the three channels in one batched solve),
    Jacobi-scaled with a 1e-10 ridge. Also returns the last active-set system: the scaled matrices
    ``[..., 3, M, M]``, the scaling ``[..., M]`` and the free set ``[..., 3, M]`` (where x > 0)."""
    M = G.shape[-1]
    scale = torch.diagonal(G, dim1=-2, dim2=-1).clamp_min(1e-300)               # Jacobi scaling
    s = scale.rsqrt()
    eye = torch.eye(M, dtype=G.dtype)
    Gs = (G * s[..., :, None] * s[..., None, :] + 1e-10 * eye).unsqueeze(-3)   # [..., 1, M, M]
    rs = (rhs * s[..., :, None]).transpose(-1, -2)                              # [..., 3, M]
    free = torch.ones(rs.shape, dtype=torch.bool)
    for _ in range(sweeps):
        f = free.to(G.dtype)
        Gc = Gs * f[..., :, None] * f[..., None, :] + eye * (1.0 - f)[..., None, :]
        xsol = torch.linalg.solve(Gc, rs * f)                                   # [..., 3, M]
        neg = xsol < 0
        if not neg.any():
            break
        free = free & ~neg
    xsol = xsol.clamp_min(0.0) * s[..., None, :]                                # [..., 3, M]
    return xsol.transpose(-1, -2), (Gc, s, free & (xsol > 0))


def _solve_colours(A: torch.Tensor, g: torch.Tensor, w2: torch.Tensor, sweeps: int = 4, system: bool = False):
    """Non-negative weighted least squares per texel and channel (:func:`_nnls`).

    A ``[T, M, K]`` columns, g ``[T, K, 3]`` targets, w2 ``[T, K]`` weights -> (x ``[T, M, 3]``, loss ``[T]``
    = weighted squared residual over the weighted squared target); with ``system`` also the last
    active-set system of :func:`_nnls` and the residual A^T x - g ``[T, K, 3]``, from which
    :func:`_gauss_newton` differentiates the solution.
    """
    Aw = A * w2[:, None, :]
    G = Aw @ A.transpose(1, 2)                                                  # [T, M, M]
    rhs = Aw @ g                                                                # [T, M, 3]
    xsol, sys_ = _nnls(G, rhs, sweeps)
    res = torch.bmm(A.transpose(1, 2), xsol) - g
    loss = (w2[..., None] * res * res).sum((1, 2)) / (w2[..., None] * g * g).sum((1, 2)).clamp_min(1e-300)
    if system:
        return xsol, loss, sys_, res
    return xsol, loss


def _split(theta: torch.Tensor, L: int):
    """theta ``[T, 4L]`` -> lobe axes ``[T, L, 3]``, log exponents ``[T, L]`` (clamped to _LOGN)."""
    return theta[:, :3 * L].reshape(-1, L, 3), theta[:, 3 * L:].clamp(*_LOGN)


def _evaluate(theta, L, x, cos_i, diffuse, gt, w2):
    """The variable-projection fit at theta ``[T, 4L]``: the colours ``[T, L + 1, 3]`` and loss ``[T]``
    of the non-negative least-squares fit (:func:`_solve_colours`) of the columns [diffuse; lobes]
    (:func:`_basis`) to the targets gt ``[T, K, 3]``."""
    T = theta.shape[0]
    c, logn = _split(theta, L)
    return _solve_colours(torch.cat([diffuse.expand(T, 1, -1), _basis(c, logn, x, cos_i)[0]], 1), gt, w2)


#: Texels fitted together: the batch's [T, 4L + L + 1, K] float64 temporaries stay in cache (one
#: Gauss-Newton evaluation at lobes 3 took 2.2x the time per texel in batches of 256 as in batches of 64).
FIT_CHUNK = 64


def _columns(theta: torch.Tensor, L: int, x: torch.Tensor, cw: torch.Tensor) -> dict:
    """The lobe columns at theta ``[T, 4L]`` (axes c, then log exponents; :func:`_split`)
    for the local sample products x = wo * wi ``[K, 3]``, already multiplied by cw = cos(theta_i)
    sqrt(w2) ``[T, K]``: ``Bs`` ``[T, L, K]`` = (u/u_max)^n cos(theta_i) sqrt(w2), and what the Jacobian
    reuses (u, its peak sample k* and u_max ``[T, L]``, log(u/u_max) (-inf where u <= 0, so that Bs is
    exactly 0 there without a mask), n ``[T, L]``)."""
    c, logn = _split(theta, L)
    u = torch.einsum("tlj,kj->tlk", c, x)
    umax_raw, kstar = u.max(-1)
    umax = umax_raw.clamp_min(1e-300)
    logr = torch.div(u, umax[..., None]).clamp_min_(0.0).log_()
    n = logn.exp()
    Bs = torch.mul(logr, n[..., None]).exp_().mul_(cw[:, None, :])
    return {"u": u, "kstar": kstar, "umax": umax, "logr": logr, "n": n, "Bs": Bs}


#: Below this loss (relative to the target's weighted norm) the colours' loss is taken from the explicit
#: residual, not from the normal equations (whose rounding, ~1e-16 of the norm, would decide there).
_EXPLICIT_LOSS = 1e-6


def _colours(cols: dict, ds: torch.Tensor, gs: torch.Tensor, nrm2: torch.Tensor, gsT: torch.Tensor | None = None):
    """The colours by non-negative least squares (:func:`_nnls`) on the weighted columns
    As = [diffuse; lobes] sqrt(w2) ``[T, M, K]`` (ds ``[T, 1, K]`` the weighted diffuse column, gs ``[T,
    K, 3]`` the weighted targets, nrm2 ``[T]`` their squared norm; gsT: gs as a contiguous ``[T, 3, K]``,
    if at hand). The normal equations and the right-hand sides come from one product
    As [As; gs^T]^T; the loss from them, |A^T x - g|^2 = g.g -
    2 x.b + x.Gx (exact to ~1e-16 of g.g, for any x), and from the explicit residual where it is below
    _EXPLICIT_LOSS. Returns (x ``[T, M, 3]``, loss ``[T]``, the NNLS system, As)."""
    Bs = cols["Bs"]
    M = Bs.shape[1] + 1
    Ag = torch.cat([ds, Bs, gs.transpose(1, 2) if gsT is None else gsT], 1)        # [T, M + 3, K]
    As = Ag[:, :M]
    Gb = As @ Ag.transpose(1, 2)                                                  # [T, M, M + 3]
    G, rhs = Gb[..., :M], Gb[..., M:]
    xsol, system = _nnls(G, rhs)
    fit = (xsol * (2.0 * rhs - G @ xsol)).sum((1, 2))
    loss = (nrm2 - fit) / nrm2
    low = torch.nonzero(~(loss >= _EXPLICIT_LOSS)).squeeze(1)
    if low.numel():
        es = torch.bmm(As[low].transpose(1, 2), xsol[low]) - gs[low]
        loss[low] = (es * es).sum((1, 2)) / nrm2[low]
    return xsol, loss, system, As


def _gauss_newton(theta, L, x, cols, xs, system, As, gs, nrm2, gsT: torch.Tensor | None = None):
    """The Gauss-Newton system of the projected residual r = (A^T x - g) sqrt(w2) / norm at theta, with
    the colours x re-solved: J^T J ``[T, 4L, 4L]`` and J^T r ``[T, 4L]``, from the analytic Jacobian (the
    derivative of the non-negative least-squares solution on its active set, G dx = -dA W e - A W dA^T x),
    never formed: J = Z^T C with Z = [dA rows; A] sqrt(w2) ``[T, 4L + M, K]`` (the weights' square root
    folded into every row: one Gram matrix Z Z^T), so J^T J = sum_c C_c^T (Z Z^T) C_c / norm^2. From the
    quantities of :func:`_columns` and :func:`_colours` at theta (gs ``[T, K, 3]`` the weighted targets,
    gsT the same as a contiguous ``[T, 3, K]`` if at hand).

    Lobe l's column is B_lk = (u_lk / u_max)^n cos(theta_i) with u_lk = c_l . x_k, so
    dB/dc_j = n B (x_kj / u_lk - x_(k*)j / u_max) (k* the sample where u peaks) and dB/dlog n =
    n log(u / u_max) B; a log exponent clamped at the top of _LOGN (or below its bottom) has derivative 0,
    as a forward difference would see it. The second part of dB/dc_j is a multiple of B_l, a row of A:
    the Gram matrix is taken of Z' = [n B x_kj / u_lk; dB/dlog n; A; g^T] and Z = S Z' follows by the
    small [4L + M]^2 map S (no [T, L, 3, K] difference), with Z e = S (Z' A^T x - Z' g) from the same
    product.
    """
    T, K = As.shape[0], As.shape[2]
    P, M = 4 * L, L + 1
    Q = P + M
    Gc, s, free = system
    u, n, Bs, logr = cols["u"], cols["n"], cols["Bs"], cols["logr"]
    zero = Bs == 0
    Z = torch.empty(T, Q + 3, K, dtype=F64)                     # rows: n B x / u, dB/dlog n, A, g^T
    Y = torch.div(Bs, u).masked_fill_(zero, 0.0).mul_(n[..., None])                     # n B / u
    torch.mul(Y[:, :, None, :], x.T[None, None], out=Z[:, :3 * L].view(T, L, 3, K))
    raw = theta[:, 3 * L:]
    live = ((raw >= _LOGN[0]) & (raw < _LOGN[1])).to(F64)
    dBn = Z[:, 3 * L:P]
    torch.mul(Bs, logr, out=dBn).masked_fill_(zero, 0.0).mul_((n * live)[..., None])
    Z[:, P:Q] = As
    Z[:, Q:] = gs.transpose(1, 2) if gsT is None else gsT
    GZ2 = Z @ Z[:, :Q].transpose(1, 2)                                                  # [T, Q + 3, Q]
    GZp = GZ2[:, :Q]
    ze = GZp[:, :, P:] @ xs - GZ2[:, Q:].transpose(1, 2)                                # Z' (A^T x - g)
    S = torch.eye(Q, dtype=F64).repeat(T, 1, 1)
    corr = -(n / cols["umax"])[..., None] * x[cols["kstar"]]                            # [T, L, 3]
    li = torch.arange(L)
    for j in range(3):
        S[:, 3 * li + j, P + 1 + li] = corr[:, :, j]
    GZ = S @ GZp @ S.transpose(1, 2)                                                    # [T, Q, Q]
    ze = S @ ze                                                                         # [T, Q, 3]
    rows = torch.tensor([1 + p // 3 for p in range(3 * L)] + [1 + l for l in range(L)])
    q = GZ[:, P:, :P]
    se = ze[:, :P]
    xm = xs[:, rows, :].transpose(1, 2)
    f = free.to(F64)
    y = xm * f[:, :, rows]
    onehot = torch.nn.functional.one_hot(rows, M).to(F64).T
    rhs = -(onehot * se.transpose(1, 2)[:, :, None, :] + q[:, None] * y[:, :, None, :]) * f[..., None]
    dx = torch.linalg.solve(Gc, rhs * s[:, None, :, None]) * s[:, None, :, None]
    C = torch.cat([torch.diag_embed(y), dx], 2)
    inv2 = (1.0 / nrm2)[:, None, None]
    JtJ = (C.transpose(2, 3) @ GZ[:, None] @ C).sum(1) * inv2
    Jtr = (C.transpose(2, 3) @ ze.transpose(1, 2)[..., None])[..., 0].sum(1) * inv2[..., 0]
    return JtJ, Jtr


def _levenberg_marquardt(theta, L, x, cw, ds, gs, nrm2, iters: int, tol: float = 1e-12):
    """Batched Levenberg-Marquardt on theta ``[T, 4L]`` (lobe axes c, then log exponents) with the
    analytic Gauss-Newton system of :func:`_gauss_newton`; a step is taken per texel only where it lowers
    that texel's loss (monotone), and a texel leaves the batch once converged (an accepted step gained
    less than ``tol`` of the loss, or no step is accepted at the largest damping). A candidate is first
    evaluated without its Gauss-Newton system, which is then built only for the accepted candidates of
    texels still in the batch (the rejected ones and those that converge with this step never need it);
    while every texel is in the batch (or accepted), nothing is gathered."""
    T, P = theta.shape
    theta = theta.clone()
    gsT = gs.transpose(1, 2).contiguous()
    cols = _columns(theta, L, x, cw)
    xs, loss, system, As = _colours(cols, ds, gs, nrm2, gsT)
    JtJ, g = _gauss_newton(theta, L, x, cols, xs, system, As, gs, nrm2, gsT)
    lam = torch.full((T,), 1e-3, dtype=F64)
    done = torch.zeros(T, dtype=torch.bool)
    eye = torch.eye(P, dtype=F64)
    for _ in range(iters):
        act = torch.nonzero(~done).squeeze(1)
        if act.numel() == 0:
            break
        whole = act.numel() == T
        pick = (lambda t: t) if whole else (lambda t: t[act])                         # noqa: E731
        th, la, lo, H, gr = pick(theta), pick(lam), pick(loss), pick(JtJ), pick(g)
        cw_a, ds_a, gs_a, gsT_a, nrm2_a = pick(cw), pick(ds), pick(gs), pick(gsT), pick(nrm2)
        d = torch.diagonal(H, dim1=1, dim2=2).clamp_min(1e-12)
        step = torch.linalg.solve(H + (la[:, None] * d + 1e-12)[:, :, None] * eye, -gr[..., None])[..., 0]
        cand = th + step
        cand[:, 3 * L:] = cand[:, 3 * L:].clamp(*_LOGN)
        cols = _columns(cand, L, x, cw_a)
        xs, lc, system, As = _colours(cols, ds_a, gs_a, nrm2_a, gsT_a)
        ok = torch.isfinite(lc) & (lc < lo)
        fin = (ok & ((lo - lc) <= tol * lo + 1e-30)) | (~ok & (la >= 1e9))
        need = torch.nonzero(ok & ~fin).squeeze(1)
        if need.numel():
            if need.numel() == act.numel():
                Hc, gc = _gauss_newton(cand, L, x, cols, xs, system, As, gs_a, nrm2_a, gsT_a)
            else:
                Hc, gc = _gauss_newton(cand[need], L, x, {k: v[need] for k, v in cols.items()}, xs[need],
                                       tuple(v[need] for v in system), As[need], gs_a[need], nrm2_a[need],
                                       gsT_a[need])
            JtJ[act[need]] = Hc
            g[act[need]] = gc
        new_theta = torch.where(ok[:, None], cand, th)
        new_loss = torch.where(ok, lc, lo)
        new_lam = torch.where(ok, (la / 3.0).clamp_min(1e-9), (la * 4.0).clamp_max(1e9))
        if whole:
            done, theta, loss, lam = fin, new_theta, new_loss, new_lam
        else:
            done[act], theta[act], loss[act], lam[act] = fin, new_theta, new_loss, new_lam
    return theta


def _best_new_lobe(old, x, cos_i, diffuse, gt, w2, margin: float = 1e-10):
    """The grid start of a new lobe: for every texel, the axis of _INIT_C and exponent of _INIT_N whose
    lobe, added to the ``old`` columns ``[T, L - 1, K]``, gives the least loss (first in grid order on
    ties). The candidate columns are the same for every texel, so the normal equations are assembled
    from blocks (the old columns' Gram matrix once) and all 48 candidates solved in one batch; their
    losses are first taken from the normal equations (g'Wg - 2 x.b + x'Gx, exact to ~1e-15 of the
    target's weighted norm), and the explicit residuals computed only for the candidates within
    ``margin`` of each texel's least such loss (one or a few per texel, all of them on ties; ``margin``
    inf: every candidate), which decide. Returns (c ``[T, 3]``, log n ``[T]``)."""
    T = gt.shape[0]
    cs = torch.tensor(_INIT_C, dtype=F64)
    logs = torch.tensor([math.log(v) for v in _INIT_N], dtype=F64)
    nc, nn = cs.shape[0], logs.shape[0]
    ci = cs[:, None, None, :].expand(nc, nn, 1, 3).reshape(nc * nn, 1, 3)
    li = logs[None, :, None].expand(nc, nn, 1).reshape(nc * nn, 1)
    cand = _basis(ci, li, x, cos_i)[0][:, 0]                                # [Q, K] (grid order)
    Q = cand.shape[0]
    head = torch.cat([diffuse.expand(T, 1, -1), old], 1)                        # [T, H, K]
    H = head.shape[1]
    hw = head * w2[:, None, :]
    Ghh = hw @ head.transpose(1, 2)
    Ghc = hw @ cand.T
    Gcc = w2 @ (cand * cand).T
    wg = gt * w2[..., None]
    bh = head @ wg
    bc = cand @ wg
    G = torch.empty(T, Q, H + 1, H + 1, dtype=F64)
    G[:, :, :H, :H] = Ghh[:, None]
    G[:, :, :H, H] = Ghc.transpose(1, 2)
    G[:, :, H, :H] = Ghc.transpose(1, 2)
    G[:, :, H, H] = Gcc
    rhs = torch.cat([bh[:, None].expand(-1, Q, -1, -1), bc[:, :, None, :]], 2)   # [T, Q, H + 1, 3]
    xsol, _ = _nnls(G, rhs)
    gw = (w2[..., None] * gt * gt).sum((1, 2)).clamp_min(1e-300)
    approx = (gw[:, None] - 2.0 * (xsol * rhs).sum((2, 3)) + (xsol * (G @ xsol)).sum((2, 3))) / gw[:, None]
    approx = torch.where(torch.isnan(approx), torch.full_like(approx, math.inf), approx)
    short = approx <= approx.amin(1, keepdim=True) + margin
    loss = torch.full((T, Q), math.inf, dtype=F64)
    for j in range(Q):
        sel = torch.nonzero(short[:, j]).squeeze(1)
        if sel.numel() == 0:
            continue
        res = (torch.bmm(head[sel].transpose(1, 2), xsol[sel, j, :H])
               + cand[j][None, :, None] * xsol[sel, j, H][:, None, :] - gt[sel])
        loss[sel, j] = (w2[sel][..., None] * res * res).sum((1, 2)) / gw[sel]
    loss = torch.where(torch.isnan(loss), torch.full_like(loss, math.inf), loss)
    best = torch.argmin(loss, 1)
    found = torch.isfinite(loss.gather(1, best[:, None])[:, 0])
    best_c = torch.where(found[:, None], ci[best, 0], torch.zeros(T, 3, dtype=F64))
    best_n = torch.where(found, li[best, 0], torch.zeros(T, dtype=F64))
    return best_c, best_n


def fit_lafortune(g: torch.Tensor, wi: torch.Tensor, wo: torch.Tensor, lobes: int, iters: int = 40,
                  chunk: int = FIT_CHUNK) -> list[dict]:
    """Fit k_d plus 1..``lobes`` Lafortune lobes to the samples ``g`` ``[T, K, 3]`` of f_r cos(theta_i)
    at the local pairs (wi, wo) ``[K, 3]``, one independent fit per row (texel), in float64, batched
    over ``chunk`` texels at a time.

    Residuals are weighted by 1/sqrt(g^2 + 0.01) (the image's relMSE at unit irradiance, on the target's
    luminance). The colours (k_d and each rho) enter linearly and are solved exactly at every step by
    non-negative least squares (variable projection); the lobe axes c and log exponents are refined by
    batched Levenberg-Marquardt with the analytic Jacobian of the projected residual
    (:func:`_gauss_newton`). Each lobe count L starts from the (L - 1)-lobe solution plus the best new
    lobe of a small grid of axes and exponents; LM only takes steps that lower the loss, and the
    result is never allowed to be worse than the (L - 1)-lobe fit (the new lobe switched off), so adding
    a lobe is never worse. Returns, per L, ``{"kd": [T, 3], "rho": [T, L, 3], "c": [T, L, 3], "n": [T, L],
    "loss": [T]}`` (loss: weighted squared residual over weighted squared target), c scaled so that rho
    is the lobe's colour as :mod:`shadelab.brdf.lafortune` reads it.
    """
    out = [dict(kd=[], rho=[], c=[], n=[], loss=[]) for _ in range(lobes)]
    x = wo * wi
    cos_i = wi[:, 2]
    diffuse = (cos_i / math.pi)[None, None, :]
    for start in range(0, g.shape[0], chunk):
        gt = g[start:start + chunk].to(F64)
        T = gt.shape[0]
        w2 = 1.0 / (_luminance(gt) ** 2 + _WEIGHT_EPS)
        sw = w2.sqrt()
        gs = gt * sw[..., None]
        nrm2 = (w2[..., None] * gt * gt).sum((1, 2)).clamp_min(1e-300)
        cw = cos_i[None] * sw
        ds = diffuse * sw[:, None, :]                                                   # [T, 1, K]
        c = torch.zeros(T, 0, 3, dtype=F64)
        logn = torch.zeros(T, 0, dtype=F64)
        xs_prev, prev_loss = _solve_colours(diffuse.expand(T, 1, -1), gt, w2)
        for L in range(1, lobes + 1):
            old = _basis(c, logn, x, cos_i)[0] if L > 1 else torch.zeros(T, 0, x.shape[0], dtype=F64)
            best_c, best_n = _best_new_lobe(old, x, cos_i, diffuse, gt, w2)
            c0 = torch.cat([c, best_c[:, None]], 1)
            n0 = torch.cat([logn, best_n[:, None]], 1)
            theta = _levenberg_marquardt(torch.cat([c0.reshape(T, -1), n0], 1), L, x, cw, ds, gs, nrm2, iters)
            c_new, n_new = _split(theta, L)
            xs, loss = _evaluate(theta, L, x, cos_i, diffuse, gt, w2)
            # never worse than L - 1 lobes with the new one off (guards the solves' rounding)
            worse = ~(loss <= prev_loss)
            if L > 1 and worse.any():
                xs = xs.clone()
                xs[worse] = torch.cat([xs_prev[worse], torch.zeros(int(worse.sum()), 1, 3, dtype=F64)], 1)
                c_new, n_new = c_new.clone(), n_new.clone()
                c_new[worse, :L - 1], n_new[worse, :L - 1] = c[worse], logn[worse]
                loss = torch.where(worse, prev_loss, loss)
            c, logn, xs_prev, prev_loss = c_new, n_new, xs, loss
            umax = _basis(c, logn, x, cos_i)[1]
            o = out[L - 1]
            o["kd"].append(xs[:, 0])
            o["rho"].append(xs[:, 1:])
            o["c"].append(c / umax[..., None])
            o["n"].append(logn.exp())
            o["loss"].append(loss)
    return [{k: torch.cat(v) for k, v in o.items()} for o in out]


def texel_bump_matrices(mesh, resolution: int) -> torch.Tensor:
    """Per texel of a ``[R, R]`` texture (row-major, row 0 at v = 1), the 2x2 matrix ``[R*R, 2, 2]`` that
    takes the height gradient (h_u, h_v) to Blinn's offset of the normal in the tangent frame of the
    triangle covering the texel in UV (t = dP/du orthogonalised against the face normal n, b = n x t):
    offset = A [h_u (n x P_v) + h_v (P_u x n)] / |P_u x P_v| (:mod:`shadelab.brdf.bump`), in (t, b) components.

    Texels no triangle covers (outside the UV map) take the UV-area-weighted mean matrix; where the UV map
    covers a texel several times, one of its triangles (the largest index) is used.
    """
    R = resolution
    corners = mesh.vertices[mesh.faces].to(F64)                           # [F, 3, 3]
    cuv = mesh.uvs[mesh.faces].to(F64)                                     # [F, 3, 2]
    pu, pv, det, inv = uv_jacobian(corners, cuv, min_det=1e-14)           # 0 where the UV map is degenerate
    ok = det.abs() > 1e-14
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    d1, d2 = cuv[:, 1] - cuv[:, 0], cuv[:, 2] - cuv[:, 0]
    n = torch.nn.functional.normalize(torch.linalg.cross(e1, e2), dim=-1)
    cross = torch.linalg.cross(pu, pv)
    n = torch.where(((cross * n).sum(-1, keepdim=True) < 0), -n, n)       # on the side of P_u x P_v
    t = pu - (pu * n).sum(-1, keepdim=True) * n
    t = torch.nn.functional.normalize(t, dim=-1)
    b = torch.linalg.cross(n, t)
    area = cross.norm(dim=-1).clamp_min(1e-300)[:, None]
    ou, ov = torch.linalg.cross(n, pv) / area, torch.linalg.cross(pu, n) / area
    M = torch.stack([torch.stack([(ou * t).sum(-1), (ov * t).sum(-1)], -1),
                     torch.stack([(ou * b).sum(-1), (ov * b).sum(-1)], -1)], 1)   # [F, 2, 2]
    M = torch.where(ok[:, None, None], M, torch.zeros_like(M))
    w = det.abs()
    mean = (w[:, None, None] * M).sum(0) / w.sum().clamp_min(1e-300)
    out = mean.expand(R * R, 2, 2).clone()
    # texel (i, j) has its centre at x = (i + 0.5)/R, y = 1 - (j + 0.5)/R; UVs wrap, so take them mod 1
    u, v = cuv[..., 0], cuv[..., 1]
    i0 = torch.ceil(u.amin(1) * R - 0.5).long()
    i1 = torch.floor(u.amax(1) * R - 0.5).long()
    j0 = torch.ceil((1.0 - v.amax(1)) * R - 0.5).long()
    j1 = torch.floor((1.0 - v.amin(1)) * R - 0.5).long()
    ni, nj = (i1 - i0 + 1).clamp_min(0), (j1 - j0 + 1).clamp_min(0)
    ni, nj = torch.where(ok, ni, 0), torch.where(ok, nj, 0)
    count = ni * nj
    face = torch.repeat_interleave(torch.arange(len(count)), count)
    if face.numel() == 0:
        return out
    within = torch.arange(face.numel()) - torch.repeat_interleave(count.cumsum(0) - count, count)
    ii = i0[face] + within % ni[face]
    jj = j0[face] + within // ni[face]
    px = torch.stack([(ii.to(F64) + 0.5) / R, 1.0 - (jj.to(F64) + 0.5) / R], -1)
    rel = px - cuv[face, 0]
    s = (rel[:, 0] * d2[face, 1] - rel[:, 1] * d2[face, 0]) * inv[face, 0]
    r = (d1[face, 0] * rel[:, 1] - d1[face, 1] * rel[:, 0]) * inv[face, 0]
    inside = (s >= -1e-9) & (r >= -1e-9) & (s + r <= 1.0 + 1e-9)
    texel = (jj % R) * R + (ii % R)
    owner = torch.full((R * R,), -1, dtype=torch.long)
    owner.scatter_reduce_(0, texel[inside], face[inside], "amax")
    hit = owner >= 0
    out[hit] = M[owner[hit]]
    return out


# ------------------------------------------------------------------------------- normal maps

#: The normal map's texel formats, as storage precisions of shadelab.brdf.texture (8 bit: unorm over [-1, 1]).
ENCODINGS = {"rgb8": "8bit", "float": "fp32"}
def encode_normals(n: torch.Tensor, encoding: str) -> torch.Tensor:
    """Unit tangent-space normals ``[..., 3]`` as the texture stores them, decoded back to [-1, 1] (float32)."""
    precision = ENCODINGS[encoding]
    scale, offset = (2.0, -1.0) if precision == "8bit" else (1.0, 0.0)
    return dequantize(quantize(n, precision, scale, offset), n.dtype, scale, offset).to(torch.float32)


def normal_map(material, mesh, resolution: int, encoding: str) -> torch.Tensor:
    """The tangent-space normal map ``[R, R, 3]`` (float32 texels, decoded) of one object's material."""
    uv = texel_centres(resolution, resolution)                           # [R*R, 2] float64
    if material.normal_map is not None:
        n = material.normal_map.sample(uv) * 2.0 - 1.0
    else:
        tex, amplitude = material.height_map
        hu, hv = height_gradient(tex, uv)
        M = texel_bump_matrices(mesh, resolution)                       # [R*R, 2, 2]
        off = amplitude * (M @ torch.stack([hu, hv], -1)[..., None])[..., 0]
        n = torch.cat([off, torch.ones_like(hu)[:, None]], dim=-1)
    n = torch.nn.functional.normalize(n, dim=-1)
    return encode_normals(n, encoding).reshape(resolution, resolution, 3)



def normal_maps(scene, resolution: int, encoding: str) -> dict[str, torch.Tensor]:
    """``{object index (str): [R, R, 3]}`` (:func:`normal_map`) for every object with a height or normal map."""
    return {str(k): normal_map(o.material, o.mesh, resolution, encoding)
            for k, o in enumerate(scene.objects) if o.material.has_bump}


def mapped_normals(gbuffer, scene, maps: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(bumped normal, unperturbed normal, unperturbed tangent), world ``[N, 3]`` in gb's dtype: the
    tangent-space normal of ``maps`` (:func:`normal_maps`) looked up bilinearly (repeat) at the pixel's
    UV, renormalised, and taken to world space in the interpolated (t, b, n) frame; the interpolated
    normal where an object has no map."""
    px = gbuffer.pixels()
    dtype = gbuffer.dtype
    n = px.normal
    raw_t = gbuffer.interpolate_compact(torch.cat([o.mesh.tangents for o in scene.objects])).to(dtype)
    t, b = tangent_frame(n, raw_t)
    bumped = n.clone()
    for k, sel in px.objects():
        m = maps.get(str(k))
        if m is None:
            continue
        c = ImageTexture(m.to(dtype)).sample(px.uv[sel])                     # bilinear, repeat
        c = torch.nn.functional.normalize(c, dim=-1)                        # per-pixel normalise
        bumped[sel] = torch.nn.functional.normalize(
            c[:, 0:1] * t[sel] + c[:, 1:2] * b[sel] + c[:, 2:3] * n[sel], dim=-1)
    return bumped, n, t


def mapped_frame(gbuffer, scene, maps: dict) -> Frame:
    """The hemisphere rule's frame per foreground pixel ``[N, 3]`` each (world): on the pixels of objects
    with a map, built on the normal map's bumped normal (:func:`mapped_normals`); elsewhere the
    G-buffer's own (:func:`techniques.common.pixel_frame`)."""
    px = gbuffer.pixels()
    frame = pixel_frame(px)
    if not maps:
        return frame
    bumped, _n, t = mapped_normals(gbuffer, scene, maps)
    mapped = shading_frame(bumped, px.geometric_normal, t, px.view)
    on = torch.zeros(px.count, dtype=torch.bool)
    for k, sel in px.objects():
        if str(k) in maps:
            on |= sel
    pick = lambda a, b: torch.where(on[:, None], a, b)                        # noqa: E731
    return Frame(pick(mapped.t, frame.t), pick(mapped.b, frame.b), pick(mapped.n, frame.n))
