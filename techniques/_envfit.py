"""Private helpers of group "envfit" (kautz_mccool_iso, banks_env): lobe fits and tabulated kernels.

Prefiltering itself is :mod:`techniques._envspec`'s (group "envspec"): its solid-angle-correct
downsampled source, its support restriction and its four parameterisations are used as they are. What
is added here:

* :class:`TabKernel`-style kernels (:func:`table_kernel`): a radially symmetric lobe p(cos) given as a
  table on the angle nodes :func:`alpha_nodes` (``alpha_i = pi (i / (S - 1))^2``, dense near the lobe
  axis so that lobes as sharp as Blinn-Phong N = 10^3 are resolved), read with linear interpolation
  in alpha, wrapped as a :class:`techniques._envspec.Kernel` with its HWHM width, its support cone
  (where the tail beyond holds < ``tol`` of its power) and its integral by quadrature;
* :func:`prefilter_channels`: a map prefiltered with one kernel per colour channel (the prefilter of
  _envspec sums one scalar kernel over RGB; a coloured lobe, Cook-Torrance with a coloured f0, needs
  one sum per channel; equal channels are summed once);
* :func:`radial_fit` and :func:`separable_fit`: the numerical fit of Kautz and McCool [35] of a
  radially symmetric lobe about the mirrored view to an isotropic BRDF (module docstring of
  :mod:`techniques.kautz_mccool_iso`);

The scene's environment light and the supports() rule are :mod:`techniques.common`'s
(``environment_of``, ``environment_reason(scene, alone=True)``).

Frames: local BRDF frame z = n, x = t (shadelab.brdf's); maps are world-frame (_envspec's).
"""

from __future__ import annotations

import math

import torch

from . import _envspec as PF

F64 = torch.float64

__all__ = ["alpha_nodes", "interp_alpha", "table_kernel", "prefilter_channels", "radial_fit",
           "separable_fit", "lerp_nodes", "interp_cos", "node_coordinate",
           "source_for"]


# ---------------------------------------------------------------------------- kernel tables

def alpha_nodes(count: int) -> torch.Tensor:
    """``[S]`` float64 angles in [0, pi] from the lobe axis: ``sin(alpha_i / 2) = (i / (S - 1))^2``,
    dense near the axis (spacing ~ 2 / (S - 1)^2 there) so that sharp lobes are resolved."""
    i = torch.arange(count, dtype=F64) / (count - 1)
    return 2 * torch.asin((i * i).clamp(max=1.0))


def node_coordinate(cos: torch.Tensor, count: int) -> torch.Tensor:
    """The fractional node index ``((1 - cos) / 2)^(1/4) (S - 1)`` of :func:`alpha_nodes` (no acos)."""
    return torch.sqrt(torch.sqrt((0.5 * (1.0 - cos)).clamp(0.0, 1.0))) * (count - 1)


def interp_alpha(table: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """Piecewise-linear reading (linear in the node coordinate) of ``table [S]`` on
    :func:`alpha_nodes` at angles ``alpha [...]``."""
    return interp_cos(table, torch.cos(alpha))


def interp_cos(table: torch.Tensor, cos: torch.Tensor) -> torch.Tensor:
    """As :func:`interp_alpha`, at ``cos [...]`` = cos(alpha)."""
    s = table.shape[-1]
    x = node_coordinate(cos, s)
    i0 = torch.floor(x).long().clamp(0, s - 2)
    t = (x - i0).clamp(0.0, 1.0)
    return torch.lerp(table[i0], table[i0 + 1], t)


def _alpha_quadrature(count: int) -> torch.Tensor:
    """Weights ``[S]`` of the trapezoid rule of ``2 pi int p(alpha) sin(alpha) d alpha`` on the nodes."""
    a = alpha_nodes(count)
    f = 2 * math.pi * torch.sin(a)
    da = a[1:] - a[:-1]
    w = torch.zeros(count, dtype=F64)
    w[:-1] += 0.5 * da * f[:-1]
    w[1:] += 0.5 * da * f[1:]
    return w


def table_kernel(table: torch.Tensor, name: str = "table", tol: float = 1e-4, signed: bool = False) -> PF.Kernel:
    """A :class:`_envspec.Kernel` from a lobe tabulated on :func:`alpha_nodes` (``[S]``; clamped
    at >= 0 unless ``signed``: the second and later lobes of a rank-K fit change sign).

    ``width``: the angle (radians) at which the lobe falls to half its maximum (beyond its peak);
    ``support_cos``: the cos of the angle beyond which the lobe holds < ``tol`` of its power
    (-1: whole sphere); ``integral``: 2 pi int p sin alpha d alpha by the trapezoid rule.
    """
    tab = table.to(F64) if signed else table.to(F64).clamp(min=0.0)
    s = tab.shape[0]
    a = alpha_nodes(s)
    q = _alpha_quadrature(s)
    mag = tab.abs()
    power = mag * q
    total = float(power.sum())
    peak = int(torch.argmax(mag))
    pmax = float(mag[peak])
    if pmax <= 0 or total <= 0:
        return PF.Kernel(lambda cos: torch.zeros_like(cos), 1.0, math.pi / 3, 0.0, name)
    below = torch.nonzero(mag[peak:] < 0.5 * pmax)
    width = float(a[peak + int(below[0])]) - float(a[peak]) if below.numel() else math.pi / 3
    width = max(width, float(a[min(peak + 1, s - 1)]) - float(a[peak]), 1e-4)
    tail = torch.flip(torch.cumsum(torch.flip(power, [0]), 0), [0])          # power beyond node i
    inside = torch.nonzero(tail >= tol * total)
    last = int(inside[-1]) if inside.numel() else s - 1
    sup_alpha = float(a[min(last + 1, s - 1)])
    support = -1.0 if sup_alpha >= math.pi - 1e-12 else math.cos(sup_alpha)

    tab32 = tab.float()

    def fn(cos: torch.Tensor) -> torch.Tensor:          # float32 reading (the table is a fit anyway)
        return interp_cos(tab32, cos.float()).to(cos.dtype)

    return PF.Kernel(fn, support, width, float((tab * q).sum()), name)


def source_for(env, width: float, sources: dict, max_source: int = 256):
    """_envspec's source for a kernel of angular ``width``, shared through ``sources`` (one per
    cube resolution), so that the slices and channels of one precompute reuse it."""
    rs = int(math.ceil((math.pi / 2) / max(width / 4.0, 1e-9)))
    rs = max(8, min(int(max_source), rs))
    if rs not in sources:
        sources[rs] = PF.make_source(env, width, max_source=max_source)
    return sources[rs]


def prefilter_channels(env, param: str, resolution: int, kernels: list, sources: dict | None = None,
                       width_floor: float = 0.0) -> torch.Tensor:
    """A world-frame map prefiltered with one kernel per colour channel.

    Args:
        env: the EnvMap.
        param, resolution: the output parameterisation (see :mod:`techniques._envspec`).
        kernels: three :class:`_envspec.Kernel` (or one, shared by the channels); the same object
            in several channels is summed once.
        sources: a dict that caches _envspec sources across calls (see :func:`source_for`).
        width_floor: the source resolution is chosen for ``max(kernel.width, width_floor)`` (a lobe
            sharper than the output map's texels gains nothing from a finer source; pass the output
            texel angle).

    Returns:
        The image (``texel_directions(param, resolution)`` shape plus 3) in float64.
    """
    sources = {} if sources is None else sources
    dirs = PF.texel_directions(param, resolution)
    flat = dirs.reshape(-1, 3)
    if len(kernels) == 1:
        kernels = kernels * 3
    out = torch.zeros(flat.shape[0], 3, dtype=F64)
    done: dict[int, torch.Tensor] = {}
    for c, k in enumerate(kernels):
        if id(k) not in done:
            w = max(k.width, width_floor)
            done[id(k)] = PF.prefilter(env, flat, k, width=w, source=source_for(env, w, sources), per_bin=48)
        out[:, c] = done[id(k)][:, c]
    return out.reshape(*dirs.shape[:-1], 3)


def lerp_nodes(values: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Linear interpolation along the LAST-but-one axis of ``values [N, K, C]`` at fractional node
    coordinates ``x [N]`` in [0, K - 1] -> ``[N, C]``."""
    k = values.shape[1]
    i0 = torch.floor(x).long().clamp(0, max(k - 2, 0))
    t = (x - i0).clamp(0.0, 1.0)[:, None]
    i1 = (i0 + 1).clamp(max=k - 1)
    ar = torch.arange(values.shape[0])
    return values[ar, i0] * (1 - t) + values[ar, i1] * t


# ------------------------------------------------------------------------------------ the fit

def _view_local(theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Local v, its mirror r about n = z, and an orthonormal pair (e1, e2) perpendicular to r:
    each ``[C, 3]`` for view polar angles ``theta [C]`` (azimuth 0)."""
    st, ct = torch.sin(theta), torch.cos(theta)
    z = torch.zeros_like(theta)
    v = torch.stack([st, z, ct], -1)
    r = torch.stack([-st, z, ct], -1)
    e1 = torch.stack([ct, z, st], -1)
    e2 = torch.stack([z, torch.ones_like(z), z], -1)
    return v, r, e1, e2


def brdf_f(model, params: dict, wi: torch.Tensor, wo: torch.Tensor) -> torch.Tensor:
    """f_r ``[M, 3]`` of ``model`` (shadelab.brdf) at local ``wi``, ``wo`` ``[M, 3]`` float64; the
    parameters ``{name: [C]}`` broadcast over M."""
    p = {k: v.to(F64).reshape(1, -1).expand(wi.shape[0], -1) for k, v in params.items()
         if not k.startswith("lobes_")}
    for k, v in params.items():
        if k.startswith("lobes_"):
            p[k] = v.to(F64).reshape(1, *v.shape[-2:]).expand(wi.shape[0], *v.shape[-2:])
    return model.f(wi, wo, p).to(F64)


def radial_fit(model, params: dict, thetas: torch.Tensor, nodes: int = 257, azimuths: int = 64,
               cosine: bool = False) -> dict:
    """The least-squares radially symmetric lobe about r per view angle (Eq. 24, 26).

    For each view polar angle theta_v (``thetas [C]``; n . r = cos theta_v) and each angle alpha from
    r (:func:`alpha_nodes`), f_r (``cosine``: f_r (n.l)) is sampled on ``azimuths`` directions of the ring r . l = cos alpha;
    the least-squares radially symmetric p over the upper hemisphere (n . l > 0, where f_r is defined)
    is the mean of f_r over the ring's upper part (0 where the ring lies wholly below the horizon).

    Returns:
        ``{"table": [C, 3, S] p(theta_v, alpha), "weight": [C, S] solid-angle weight of the ring's
        upper part, "sse": [3] the residual sum of squares of the radial symmetry (weighted),
        "norm": [3] the weighted sum of f_r^2}``, float64.
    """
    c, s, m = thetas.shape[0], nodes, azimuths
    v, r, e1, e2 = _view_local(thetas.to(F64))
    a = alpha_nodes(s)
    phi = (torch.arange(m, dtype=F64) + 0.5) * (2 * math.pi / m)
    ca, sa = torch.cos(a), torch.sin(a)
    cp, sp = torch.cos(phi), torch.sin(phi)
    l = (ca[None, :, None, None] * r[:, None, None, :]
         + sa[None, :, None, None] * (cp[None, None, :, None] * e1[:, None, None, :]
                                      + sp[None, None, :, None] * e2[:, None, None, :]))   # [C, S, M, 3]
    wo = v[:, None, None, :].expand(c, s, m, 3)
    f = brdf_f(model, params, l.reshape(-1, 3), wo.reshape(-1, 3)).reshape(c, s, m, 3)
    if cosine:        # fit f_r (n.l): the cosine stays inside the fitted lobe (no (n.r) at shading)
        f = f * l[..., 2].clamp(min=0.0)[..., None]
    up = (l[..., 2] > 0).to(F64)                                                           # [C, S, M]
    cnt = up.sum(-1)
    mean = (f * up[..., None]).sum(2) / cnt.clamp(min=1)[..., None]                        # [C, S, 3]
    q = _alpha_quadrature(s)
    # the error as it reaches the image: (n.r)(f - p), or (f (n.l) - p) for ``cosine``
    vw = torch.ones_like(thetas.to(F64))[:, None] if cosine else torch.cos(thetas.to(F64))[:, None] ** 2
    ring_w = vw * q[None, :] * cnt / m                                                     # [C, S]
    sample_w = vw[..., None] * (q[None, :, None] / m) * up                                 # [C, S, M]
    sse = (((f - mean[:, :, None, :]) ** 2) * sample_w[..., None]).sum((0, 1, 2))
    norm = ((f ** 2) * sample_w[..., None]).sum((0, 1, 2))
    return {"table": mean.permute(0, 2, 1).contiguous(), "weight": ring_w, "sse": sse, "norm": norm}


def separable_fit(table: torch.Tensor, weight: torch.Tensor, lobes: int, iters: int = 60) -> dict:
    """Weighted rank-K fit ``p(theta_v, alpha) ~ sum_k F_k(theta_v) p_k(alpha)`` (Eq. 27, K lobes).

    Args:
        table: ``[C, 3, S]`` the radial lobes of :func:`radial_fit`; weight: ``[C, S]``.
        lobes: K.

    Returns:
        ``{"F": [K, 3, C], "p": [K, 3, S], "sse": [3]}`` (weighted residual against ``table``); p_k
        and F_k >= 0 are not imposed (alternating weighted least squares from the weighted SVD),
        but the products are clamped at 0 when shaded.
    """
    c, _, s = table.shape
    F = torch.zeros(lobes, 3, c, dtype=F64)
    P = torch.zeros(lobes, 3, s, dtype=F64)
    sse = torch.zeros(3, dtype=F64)
    w = weight.to(F64)
    sw = torch.sqrt(w)
    for ch in range(3):
        T = table[:, ch, :].to(F64)                                      # [C, S]
        scale = float(T.abs().max())
        if scale <= 0:
            continue
        Tn = T / scale
        U, S_, Vh = torch.linalg.svd(sw * Tn, full_matrices=False)
        k = min(lobes, S_.shape[0])
        A = U[:, :k] * S_[:k]                                             # [C, k] (in weighted space)
        B = Vh[:k].T                                                      # [S, k]
        # start: A from the weighted SVD, undo the weights approximately, then alternate exactly
        A = A / sw.mean(1, keepdim=True).clamp(min=1e-12)
        for _ in range(iters):
            # B rows: minimise sum_c w[c,s] (T[c,s] - A[c] . B[s])^2 for each s
            G = torch.einsum("cs,ck,cl->skl", w, A, A) + 1e-12 * torch.eye(k, dtype=F64)
            rhs = torch.einsum("cs,cs,ck->sk", w, Tn, A)
            B = torch.linalg.solve(G, rhs.unsqueeze(-1)).squeeze(-1)
            G = torch.einsum("cs,sk,sl->ckl", w, B, B) + 1e-12 * torch.eye(k, dtype=F64)
            rhs = torch.einsum("cs,cs,sk->ck", w, Tn, B)
            A = torch.linalg.solve(G, rhs.unsqueeze(-1)).squeeze(-1)
        # sign convention: each lobe's p has a positive peak
        sgn = torch.sign(B[torch.argmax(B.abs(), 0), torch.arange(k)])
        sgn[sgn == 0] = 1
        A, B = A * sgn, B * sgn
        F[:k, ch] = A.T * scale
        P[:k, ch] = B.T
        sse[ch] = float((w * (Tn - A @ B.T) ** 2).sum()) * scale * scale
    return {"F": F, "p": P, "sse": sse}


# ------------------------------------------------------------------ Eq. 32 oracle (banks_env)

def banks_eq32_split(env, t: torch.Tensor, v: torch.Tensor, n: torch.Tensor, exponent: float,
                     kd: torch.Tensor, ks: torch.Tensor, chunk: int = 64) -> dict:
    """Per-pixel quadrature of Eq. 32's integrand split by the sign of n.l (an oracle for tests and
    scripts/repro_banks_env_leak.py; no map, no interpolation).

    Args:
        env: the EnvMap; t, v, n: world ``[N, 3]`` unit tangent, view, normal; exponent: N;
        kd, ks: ``[3]`` colours.

    Returns:
        ``{"front": [N, 3], "behind": [N, 3], "front_cos": [N, 3]}`` float64: the integral of the
        Banks radiance k_s c_N base^N + k_d/pi sqrt(1-(l.t)^2) times L_in over n.l > 0, over n.l < 0
        (the leak), and over n.l > 0 with the (n.l) weight (Eq. 31, the unshadowed truth). The sum over
        the environment's own lat-long nodes with its exact bilinear integration weights.
    """
    from shadelab.brdf import banks_normalization
    src = PF.make_source(env, 0.0, cube_resolution=0)
    d, L, w = src.dirs, src.radiance, src.weights
    cn = float(banks_normalization(torch.tensor([float(exponent)], dtype=F64))[0])
    t, v, n = (a.to(F64) for a in (t, v, n))
    kd, ks = kd.to(F64).reshape(3), ks.to(F64).reshape(3)
    out = {k: torch.zeros(t.shape[0], 3, dtype=F64) for k in ("front", "behind", "front_cos")}
    for a in range(0, t.shape[0], chunk):
        tt, vv, nn = t[a:a + chunk], v[a:a + chunk], n[a:a + chunk]
        x = tt @ d.T                                                      # [c, S] l.t
        vt = (tt * vv).sum(-1, keepdim=True)
        sx = torch.sqrt((1 - x * x).clamp(min=0.0))
        base = (sx * torch.sqrt((1 - vt * vt).clamp(min=0.0)) - x * vt).clamp(min=0.0)
        spec = (base ** float(exponent)) * w
        diff = sx * w
        nl = nn @ d.T
        for key, m in (("front", (nl > 0).to(F64)), ("behind", (nl < 0).to(F64)),
                       ("front_cos", nl.clamp(min=0.0))):
            out[key][a:a + chunk] = ks * cn * ((spec * m) @ L) + kd / math.pi * ((diff * m) @ L)
    return out
