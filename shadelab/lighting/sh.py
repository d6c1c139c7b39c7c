"""Real spherical harmonics: evaluation, projection, zonal convolution and rotation.

Convention (DESIGN.md, "Lighting conventions"): real SH in Sloan's orthonormal form *without* the
Condon-Shortley phase, polar axis world +Y, coefficient index ``i = l (l + 1) + m``
(``-l <= m <= l``), ``bands`` = L means degrees ``l = 0 .. L - 1`` and ``L**2`` coefficients.

The SH frame is the world frame relabelled cyclically, (x', y', z') = (world z, world x, world y),
which keeps it right-handed: the polar angle is measured from world +Y (cos theta = d.y) and the
azimuth phi = atan2(d.x, d.z) from world +Z towards world +X (the same azimuth the ``sky`` map uses).
So::

    Y_lm(d) = sqrt(2) K_lm P_l^m(cos theta) cos(m phi)        m > 0
    Y_l0(d) =         K_l0 P_l^0(cos theta)
    Y_lm(d) = sqrt(2) K_l|m| P_l^|m|(cos theta) sin(|m| phi)  m < 0
    K_lm = sqrt((2l + 1) / (4 pi) * (l - m)! / (l + m)!),   P_l^m without the (-1)^m phase,

and band 1 is simply ``Y_1,-1 = c x``, ``Y_1,0 = c y``, ``Y_1,1 = c z`` (world coordinates,
``c = sqrt(3 / (4 pi))``).

Evaluation uses the standard stable recurrences: the fully normalised associated Legendre functions
``Pbar_l^m = K_lm P_l^m / sin^m theta`` (polynomials in cos theta), started from
``Pbar_m^m = sqrt((2m+1)/(4 pi) prod_{k<=m} (2k-1)/(2k))`` and raised in l with
``Pbar_l^m = a_l^m (z Pbar_{l-1}^m - Pbar_{l-2}^m / a_{l-1}^m)``, ``a_l^m = sqrt((4l^2-1)/(l^2-m^2))``
(Holmes and Featherstone 2002, Eq. 11-12), times ``Re / Im (x' + i y')^m = sin^m theta cos / sin(m
phi)`` by the complex-power recurrence: no trigonometric call, no overflow up to high degrees.

Zonal convolution (Funk-Hecke; Ramamoorthi and Hanrahan 2001, "An Efficient Representation for
Irradiance Environment Maps", Eq. 7-9): a kernel k(n . w) that is rotationally symmetric about n acts
on SH coefficients band by band, ``(k * L)_lm = Lambda_l L_lm`` with ``Lambda_l = sqrt(4 pi / (2l+1))
k_l``, ``k_l`` the kernel's zonal SH coefficient about +Y. For the clamped cosine these eigenvalues are
Ramamoorthi-Hanrahan's ``A^_l``: ``A^_0 = pi``, ``A^_1 = 2 pi / 3``, odd ``l > 1``: 0, even ``l``:
``A^_l = 2 pi (-1)^(l/2 - 1) / ((l + 2)(l - 1)) * l! / (2^l ((l/2)!)^2)`` (``A^_2 = pi / 4``), so the
irradiance is ``E(n) = sum_lm A^_l L_lm Y_lm(n)``.

Rotation: ``sh_rotation(R, bands)`` is the block-diagonal matrix ``M`` with
``M_ij = integral Y_i(d) Y_j(R^-1 d) dw``, so that ``M @ c`` are the coefficients of the rotated
function ``g(d) = f(R^-1 d)``. It is computed by an exact quadrature (Gauss-Legendre in cos theta times
a uniform rule in phi, exact for the degree-2(L-1) products it integrates), which makes it exact to
rounding for any rotation, proper or not. ``sh_rotation_blocks(R, bands)`` gives the same blocks for
many proper rotations at once by Ivanic and Ruedenberg's recurrence (band l from band l - 1 and R),
5-10x faster than the quadrature at 3-5 bands.

Per-pixel rotation of vectors (the kernels of ``kautz_sh_brdf``, ``prt_glossy``, ``cpca_prt``; issue 14):
:func:`rotate_pairs` applies ``M(R)`` to one vector per rotation without building it, by the zxzxz
factorisation of Kautz, Sloan and Snyder 2002 (the survey's [38], §4), ``M(R) = M(Ry(alpha)) M(Q)
M(Ry(beta)) M(Q)^T M(Ry(gamma))``: Q a constant quarter turn (world +Y to +X), so each factor is either
a turn about the pole (cos / sin(m angle) mixing the (m, -m) pairs) or one constant block per band;
O(L^3) a vector against the O(L^4) of building the blocks. The Euler angles come from R's entries
without a trigonometric call (:func:`euler_trig`, exact at pole-aligned frames). The vectors are stored
coefficient-major, ``[L^2, C, N]``, in the *pair layout* of :func:`pair_order` (each band as m = 0,
1..l, -1..-l), so that every step is a few long elementwise passes or a small matrix product.
:func:`sh_eval_rows` is :func:`sh_eval` coefficient-major, ``[L^2, N]``, its recurrences run on rows
(``shrm``'s 18-band evaluation).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch

from shadelab.lighting.latlong import rotation_y

__all__ = ["sh_eval", "sh_reconstruct", "sh_project", "sh_project_envmap", "sphere_quadrature",
           "zonal_convolution_coeffs", "zonal_kernel_coeffs", "convolve_zonal", "sh_rotation",
           "rotate", "irradiance_from_sh", "sh_index", "sh_bands", "band_of_index", "sh_rotation_blocks",
           "sh_eval_rows", "pair_order", "euler_trig", "rotate_pairs", "rotate_shared", "shared_basis"]

F64 = torch.float64


# ------------------------------------------------------------------------------------- indexing

def sh_index(l: int, m: int) -> int:
    """Flat index ``l (l + 1) + m`` of coefficient (l, m)."""
    if not -l <= m <= l:
        raise ValueError(f"m = {m} outside [-{l}, {l}]")
    return l * (l + 1) + m


def sh_bands(num_coeffs: int) -> int:
    """Bands L of a coefficient vector of length ``L**2`` (an error if it is not a square)."""
    b = math.isqrt(int(num_coeffs))
    if b * b != num_coeffs or b < 1:
        raise ValueError(f"{num_coeffs} SH coefficients is not a square number of bands")
    return b


def band_of_index(bands: int) -> torch.Tensor:
    """``[bands**2]`` long: the degree l of every flat index."""
    return torch.cat([torch.full((2 * l + 1,), l, dtype=torch.long) for l in range(bands)])


# ----------------------------------------------------------------------------------- evaluation

def _pbar(z: torch.Tensor, bands: int) -> list[list[torch.Tensor]]:
    """Fully normalised ``Pbar_l^m(z) = K_lm P_l^m(z) / (1 - z^2)^(m/2)`` as ``out[m][l - m]``."""
    out: list[list[torch.Tensor]] = []
    pmm = 1.0 / math.sqrt(4.0 * math.pi)                        # Pbar_0^0 (without the sqrt(2m+1))
    for m in range(bands):
        if m > 0:
            pmm *= math.sqrt((2 * m - 1) / (2 * m))
        col = [torch.full_like(z, pmm * math.sqrt(2 * m + 1))]
        if m + 1 < bands:
            col.append(z * (math.sqrt(2 * m + 3) * pmm * math.sqrt(2 * m + 1)))
        a_prev = math.sqrt(2 * m + 3) if m + 1 < bands else 0.0
        for l in range(m + 2, bands):
            a = math.sqrt((4 * l * l - 1) / (l * l - m * m))
            col.append(a * (z * col[-1] - col[-2] / a_prev))
            a_prev = a
        out.append(col)
    return out


def _assemble(pbar: list[list[torch.Tensor]], cos_m: list[torch.Tensor], sin_m: list[torch.Tensor],
              bands: int) -> torch.Tensor:
    terms: list[torch.Tensor | None] = [None] * (bands * bands)
    root2 = math.sqrt(2.0)
    for m in range(bands):
        for l in range(m, bands):
            p = pbar[m][l - m]
            if m == 0:
                terms[l * l + l] = p
            else:
                terms[l * l + l + m] = root2 * p * cos_m[m]
                terms[l * l + l - m] = root2 * p * sin_m[m]
    return torch.stack(terms, dim=-1)


def sh_eval(dirs: torch.Tensor, bands: int) -> torch.Tensor:
    """All real SH of degree < ``bands`` at world directions.

    Args:
        dirs: ``[..., 3]`` world-frame directions (normalised here; float32 or float64).
        bands: number of bands L >= 1 (any L; accurate to rounding well beyond L = 30 in float64).

    Returns:
        ``[..., L**2]`` in the dtype of ``dirs``, index ``l (l + 1) + m``.
    """
    if bands < 1:
        raise ValueError(f"bands must be >= 1, got {bands}")
    if not torch.is_floating_point(dirs):
        dirs = dirs.to(torch.get_default_dtype())
    d = dirs / torch.linalg.vector_norm(dirs, dim=-1, keepdim=True)
    xs, ys, zs = d[..., 2], d[..., 0], d[..., 1]                # SH frame: (world z, world x, world y)
    cos_m, sin_m = [torch.ones_like(xs)], [torch.zeros_like(xs)]
    for _ in range(1, bands):                                   # (x' + i y')^m = sin^m(theta) e^(i m phi)
        c, s = cos_m[-1], sin_m[-1]
        cos_m.append(xs * c - ys * s)
        sin_m.append(xs * s + ys * c)
    return _assemble(_pbar(zs, bands), cos_m, sin_m, bands)


_ROWS: dict[tuple[int, torch.dtype], list[tuple[float, torch.Tensor, torch.Tensor, float]]] = {}


def _row_constants(bands: int, dtype: torch.dtype) -> list[tuple[float, torch.Tensor, torch.Tensor, float]]:
    """Per band l of :func:`sh_eval_rows`' recurrence (cached per dtype): ``Pbar_l^l`` (the constant
    diagonal), the ``[l - 1, 1]`` factors ``a_l^m`` and ``a_l^m / a_(l-1)^m`` (m <= l - 2) and the factor of
    ``Pbar_l^(l-1) = z sqrt(2l + 1) Pbar_(l-1)^(l-1)``."""
    if (bands, dtype) not in _ROWS:
        out = []
        pmm = 1.0 / math.sqrt(4.0 * math.pi)
        diag = []
        for m in range(bands):
            if m > 0:
                pmm *= math.sqrt((2 * m - 1) / (2 * m))
            diag.append(pmm * math.sqrt(2 * m + 1))
        a = lambda l, m: math.sqrt((4 * l * l - 1) / (l * l - m * m))     # noqa: E731
        for l in range(bands):
            ms = range(max(l - 1, 0))
            a1 = torch.tensor([a(l, m) for m in ms], dtype=F64)[:, None].to(dtype)
            a2 = torch.tensor([a(l, m) / a(l - 1, m) for m in ms], dtype=F64)[:, None].to(dtype)
            out.append((diag[l], a1, a2, math.sqrt(2 * l + 1) * diag[l - 1] if l > 0 else 0.0))
        _ROWS[(bands, dtype)] = out
    return _ROWS[(bands, dtype)]


def sh_eval_rows(dirs: torch.Tensor, bands: int, out: torch.Tensor | None = None, pairs: bool = False) -> torch.Tensor:
    """:func:`sh_eval` coefficient-major: ``[L**2, N]`` for world directions ``[N, 3]`` (normalised here).

    The same recurrences (Holmes and Featherstone's ``Pbar_l^m`` raised in l, the complex power for
    ``sin^m theta cos / sin(m phi)``), run for all m of a band at once on ``[m, N]`` rows and written
    straight into the rows of ``out`` (preallocated ``[L**2, N]`` when given, in dirs' dtype): about ten
    row operations a band, no stack of L^2 columns, so a high-band evaluation (``shrm``'s 18 bands of
    the reflected direction, issue 14) costs a few passes over its output. Equal to ``sh_eval(dirs).T``
    to rounding (the recurrence's products are grouped differently: a few ulps). ``pairs``: the rows in
    the pair layout of :func:`pair_order` instead of the flat order (``sh_eval(dirs)[:, pair_order(L)].T``),
    which writes every band as two contiguous runs with no reversal.
    """
    if bands < 1:
        raise ValueError(f"bands must be >= 1, got {bands}")
    if not torch.is_floating_point(dirs):
        dirs = dirs.to(torch.get_default_dtype())
    dtype, n = dirs.dtype, dirs.shape[0]
    d = (dirs / torch.linalg.vector_norm(dirs, dim=-1, keepdim=True)).T                  # [3, N]
    xs, ys, zs = d[2], d[0], d[1]                                   # SH frame: (world z, world x, world y)
    y = torch.empty(bands * bands, n, dtype=dtype) if out is None else out
    cos_m = torch.empty(bands, n, dtype=dtype)                     # sqrt(2) Re (x' + i y')^m, row 0: 1
    sin_m = torch.empty(bands, n, dtype=dtype)                     # sqrt(2) Im (x' + i y')^m, row 0: 0
    cos_m[0], sin_m[0] = 1.0, 0.0
    if bands > 1:
        cos_m[1], sin_m[1] = xs, ys
        for m in range(2, bands):
            c, s = cos_m[m - 1], sin_m[m - 1]
            torch.mul(xs, c, out=cos_m[m]).addcmul_(ys, s, value=-1.0)
            torch.mul(xs, s, out=sin_m[m]).addcmul_(ys, c)
        cos_m[1:] *= math.sqrt(2.0)
        sin_m[1:] *= math.sqrt(2.0)
    consts = _row_constants(bands, dtype)
    prev2 = prev1 = None
    for l in range(bands):
        diag, a1, a2, off = consts[l]
        p = torch.empty(l + 1, n, dtype=dtype)                      # Pbar_l^m, m = 0 .. l
        if l >= 2:
            q = p[:l - 1]
            torch.mul(prev1[:l - 1], zs, out=q).mul_(a1)
            q.addcmul_(prev2[:l - 1], a2, value=-1.0)
        if l >= 1:
            torch.mul(zs, off, out=p[l - 1])
        p[l] = diag
        if pairs:                                                   # m = 0 .. l, then -1 .. -l
            c = l * l
            torch.mul(p, cos_m[:l + 1], out=y[c:c + l + 1])
            if l >= 1:
                torch.mul(p[1:], sin_m[1:l + 1], out=y[c + l + 1:c + 2 * l + 1])
        else:
            c = l * (l + 1)
            torch.mul(p, cos_m[:l + 1], out=y[c:c + l + 1])          # m = 0 .. l
            if l >= 1:
                y[c - l:c] = (p[1:] * sin_m[1:l + 1]).flip(0)        # m = -l .. -1
        prev2, prev1 = prev1, p
    return y


def _theta_factors(cos_theta: torch.Tensor, sin_theta: torch.Tensor, bands: int) -> torch.Tensor:
    """The polar factor of every Y_i: ``Y_i(theta, phi) = Theta_i(theta) * Phi_i(phi)`` with
    ``Phi_i`` = cos(m phi), 1, sin(|m| phi). Shape ``[..., L**2]``."""
    pbar = _pbar(cos_theta, bands)
    sin_pow = [torch.ones_like(sin_theta)]
    for _ in range(1, bands):
        sin_pow.append(sin_pow[-1] * sin_theta)
    return _assemble(pbar, sin_pow, sin_pow, bands)


def _phi_factors(cos_mphi: torch.Tensor, sin_mphi: torch.Tensor, bands: int) -> torch.Tensor:
    """``[..., L**2]`` azimuthal factors from ``cos(m phi)``, ``sin(m phi)`` given as ``[..., L]``."""
    cols = []
    for l in range(bands):
        for m in range(-l, l + 1):
            cols.append(sin_mphi[..., -m] if m < 0 else cos_mphi[..., m])
    return torch.stack(cols, dim=-1)


def sh_reconstruct(coeffs: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """The function ``f(d) = sum_i c_i Y_i(d)``.

    Args:
        coeffs: ``[L**2]`` or ``[L**2, C]`` (world frame).
        dirs: ``[..., 3]`` world directions.

    Returns:
        ``[...]`` or ``[..., C]``.
    """
    y = sh_eval(dirs.to(coeffs.dtype), sh_bands(coeffs.shape[0]))
    return y @ coeffs


# ----------------------------------------------------------------------------------- projection

def sphere_quadrature(n_theta: int, n_phi: int | None = None,
                      dtype: torch.dtype = F64) -> tuple[torch.Tensor, torch.Tensor]:
    """Gauss-Legendre in cos(theta) = d.y times the uniform rule in phi.

    Exact for spherical polynomials of degree <= 2 n_theta - 1 whose azimuthal frequency is
    < n_phi (default ``2 * n_theta``); e.g. the product of two functions of L bands needs
    ``n_theta >= L`` and ``n_phi >= 2L - 1``.

    Returns:
        ``(dirs [n_theta * n_phi, 3] world, weights [n_theta * n_phi])``, weights summing to 4 pi.
    """
    n_phi = 2 * n_theta if n_phi is None else n_phi
    z, wz = np.polynomial.legendre.leggauss(n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(np.maximum(0.0, 1.0 - zz ** 2))
    dirs = np.stack([s * np.sin(pp), zz, s * np.cos(pp)], axis=-1).reshape(-1, 3)
    w = np.repeat(wz * (2 * np.pi / n_phi), n_phi)
    return torch.as_tensor(dirs, dtype=dtype), torch.as_tensor(w, dtype=dtype)


def sh_project(fn_or_values: Callable[[torch.Tensor], torch.Tensor] | torch.Tensor, dirs: torch.Tensor,
               weights: torch.Tensor, bands: int) -> torch.Tensor:
    """Project a function on the sphere by quadrature: ``c_i = sum_n w_n f(d_n) Y_i(d_n)``.

    Args:
        fn_or_values: a callable ``[N, 3] -> [N]`` or ``[N, C]``, or its values ``[N]`` / ``[N, C]``.
        dirs: ``[N, 3]`` world-frame quadrature directions.
        weights: ``[N]`` quadrature weights (solid angle, summing to 4 pi for the full sphere).
        bands: L.

    Returns:
        ``[L**2]`` or ``[L**2, C]`` coefficients (world frame), in the dtype of ``weights``.
    """
    values = fn_or_values(dirs) if callable(fn_or_values) else fn_or_values
    values = torch.as_tensor(values).to(weights.dtype)
    y = sh_eval(dirs.to(weights.dtype), bands)                   # [N, L^2]
    wv = values * (weights if values.ndim == 1 else weights[:, None])
    return y.transpose(0, 1) @ wv


def _clenshaw_curtis(n: int) -> np.ndarray:
    """Clenshaw-Curtis weights on the nodes x_j = cos(j pi / n), j = 0..n, for integrals over
    [-1, 1]: exact for polynomials of degree <= n (Waldvogel 2006)."""
    if n == 0:
        return np.array([2.0])
    j = np.arange(n + 1)
    w = np.ones(n + 1)
    for k in range(1, n // 2 + 1):
        b = 1.0 if 2 * k == n else 2.0
        w -= b / (4 * k * k - 1) * np.cos(2 * k * j * np.pi / n)
    c = np.full(n + 1, 2.0)
    c[0] = c[-1] = 1.0
    return c * w / n


def sh_project_envmap(envmap, bands: int, mode: str = "bilinear") -> torch.Tensor:
    """SH coefficients of an environment map's radiance, in the world frame (rotation and scale in).

    The integrals are separable over the lat-long grid (polar factor times azimuthal factor), and
    each mode integrates its own reading of the texels exactly:

    * ``"bilinear"`` (default): the function :meth:`EnvMap.lookup` returns, i.e. Mitsuba 3's bilinear
      interpolation of the texel values between the grid nodes. Along phi each texel's tent of width
      2 dphi integrates against cos/sin(m phi) in closed form (``dphi sinc^2(m dphi / 2)``); along
      theta, piecewise Gauss-Legendre on each node interval. This is what a renderer lit by the
      map sees, so ``c_00 sqrt(4 pi)`` is the exact integral of ``lookup``.
    * ``"texel"``: piecewise-constant texels over their cells (``EnvMap.texel_solid_angles``' cells),
      the classic solid-angle-weighted texel sum with exact cell integrals of Y_i.
    * ``"nodes"``: the texel values as point samples of a band-limited field at the node directions,
      integrated by Clenshaw-Curtis in cos(theta) (the rows are its nodes, x_j = cos(j pi / (H - 1)))
      times the trapezoid rule in phi: the degree-l coefficients of a field of degree p are exact
      when p + l <= H - 1 and p + l < W (``sh_random`` maps are recovered to rounding).

    Args:
        envmap: a :class:`shadelab.lighting.envmap.EnvMap` (or an ``[H, W, 3]`` lat-long tensor).
        bands: L.
        mode: ``"bilinear"``, ``"texel"`` or ``"nodes"``.

    Returns:
        ``[L**2, 3]`` world-frame coefficients, in the map's dtype.
    """
    latlong = envmap.latlong if hasattr(envmap, "latlong") else torch.as_tensor(envmap)
    rotate_deg = float(getattr(envmap, "rotate_deg", 0.0))
    lat = latlong.to(F64)
    h, w = lat.shape[:2]
    dphi = 2 * math.pi / w
    dth = math.pi / (h - 1)
    # Node azimuths in the map frame, phi_map = 2 pi u; the SH azimuth is phi_sh = pi - phi_map
    # (map direction (sin phi sin theta, cos theta, -cos phi sin theta)).
    phi_sh = math.pi - (torch.arange(w, dtype=F64) + 0.5) * dphi
    m = torch.arange(bands, dtype=F64)
    mphi = phi_sh[:, None] * m
    half = m * dphi / 2
    sinc = torch.where(half == 0, torch.ones_like(half), torch.sin(half) / half.clamp(min=1e-300))
    if mode == "bilinear":          # a tent of half-width dphi: dphi sinc^2(m dphi / 2)
        damp = dphi * sinc ** 2
    elif mode == "texel":           # a box of width dphi: dphi sinc(m dphi / 2)
        damp = dphi * sinc
    elif mode == "nodes":
        damp = torch.full_like(m, dphi)
    else:
        raise ValueError(f"unknown mode {mode!r}; known: bilinear, texel, nodes")
    phi_tab = _phi_factors(torch.cos(mphi) * damp, torch.sin(mphi) * damp, bands)      # [W, L^2]

    if mode == "nodes":
        wts = torch.as_tensor(_clenshaw_curtis(h - 1), dtype=F64)                     # [H]
        th = torch.arange(h, dtype=F64) * dth
        theta_tab = _theta_factors(torch.cos(th), torch.sin(th), bands) * wts[:, None]
    else:
        # Piecewise Gauss-Legendre on [theta_k, theta_k+1]: exact to rounding for these smooth factors.
        n = 16 + math.ceil(2 * bands * dth)
        x, wx = np.polynomial.legendre.leggauss(n)
        t = torch.as_tensor((x + 1) / 2, dtype=F64)                                   # [n] in [0, 1]
        wt = torch.as_tensor(wx / 2, dtype=F64)
        k = torch.arange(h - 1, dtype=F64)[:, None]
        theta_tab = torch.zeros(h, bands * bands, dtype=F64)
        if mode == "bilinear":      # node k's tent falls from 1 at theta_k to 0 at theta_k+1
            th = (k + t) * dth                                                        # [H-1, n]
            f = _theta_factors(torch.cos(th), torch.sin(th), bands) * (torch.sin(th) * wt * dth)[..., None]
            theta_tab[:-1] += ((1 - t)[:, None] * f).sum(1)
            theta_tab[1:] += (t[:, None] * f).sum(1)
        else:                       # cell of node k: [theta_k - dth/2, theta_k + dth/2], clipped:
            # integrate each half interval on its own (the cell boundary is a kink)
            for a, rows in ((0.0, slice(None, -1)), (0.5, slice(1, None))):
                th2 = (k + a + 0.5 * t) * dth
                f2 = _theta_factors(torch.cos(th2), torch.sin(th2), bands) * \
                    (torch.sin(th2) * wt * 0.5 * dth)[..., None]
                theta_tab[rows] += f2.sum(1)
    per_column = torch.einsum("hi,hwc->iwc", theta_tab, lat)                         # [L^2, W, 3]
    coeffs = torch.einsum("iwc,wi->ic", per_column, phi_tab)
    if rotate_deg % 360.0 != 0.0:
        coeffs = rotate(coeffs, rotation_y(rotate_deg))
    return coeffs.to(latlong.dtype)


# ---------------------------------------------------------------------------- zonal convolution

def zonal_convolution_coeffs(bands: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """Ramamoorthi-Hanrahan's clamped-cosine eigenvalues ``A^_l``, l = 0 .. bands - 1.

    ``A^_l = 2 pi integral_0^1 t P_l(t) dt``: pi, 2 pi / 3, pi / 4, 0, -pi / 24, 0, pi / 64, ...

    Returns:
        ``[bands]``, to multiply ``L_lm`` so that ``E(n) = sum A^_l L_lm Y_lm(n)``.
    """
    out = []
    for l in range(bands):
        if l == 0:
            a = math.pi
        elif l == 1:
            a = 2 * math.pi / 3
        elif l % 2:
            a = 0.0
        else:
            h = l // 2
            a = (2 * math.pi * (-1) ** (h - 1) / ((l + 2) * (l - 1))
                 * math.exp(math.lgamma(l + 1) - l * math.log(2) - 2 * math.lgamma(h + 1)))
        out.append(a)
    return torch.tensor(out, dtype=dtype)


def zonal_kernel_coeffs(kernel: Callable[[torch.Tensor], torch.Tensor], bands: int, n: int = 256,
                        interval: tuple[float, float] = (-1.0, 1.0), dtype: torch.dtype = F64) -> torch.Tensor:
    """Zonal SH coefficients ``k_l = 2 pi integral k(t) Y_l0(t) dt`` of a kernel about +Y.

    Args:
        kernel: ``k(t)`` of ``t = cos`` (angle to the axis), ``[n] -> [n]``.
        bands: L.
        n: Gauss-Legendre points (exact for kernels polynomial on ``interval`` of degree < 2n - L).
        interval: ``(a, b)`` within [-1, 1] outside which the kernel is zero: give its support, so
            that a kink at its edge (the clamped cosine's at t = 0) does not spoil the quadrature.

    Returns:
        ``[bands]``; ``convolve_zonal(c, k_l, kind="sh")`` applies the kernel.
    """
    a, b = (float(v) for v in interval)
    if not -1.0 <= a < b <= 1.0:
        raise ValueError(f"interval {interval} is not inside [-1, 1]")
    x, wx = np.polynomial.legendre.leggauss(n)
    t = torch.as_tensor(a + (b - a) * (x + 1) / 2, dtype=F64)
    wt = torch.as_tensor(wx * (b - a) / 2, dtype=F64)
    y0 = torch.stack(_pbar(t, bands)[0], dim=-1)                # Y_l0 along the axis: [n, L]
    k = torch.as_tensor(kernel(t), dtype=F64)
    return (2 * math.pi * (wt * k) @ y0).to(dtype)


def convolve_zonal(coeffs: torch.Tensor, zonal_per_band: torch.Tensor, kind: str = "eigenvalue") -> torch.Tensor:
    """Convolve an SH function with a zonal kernel, band by band.

    Args:
        coeffs: ``[L**2]`` or ``[L**2, ...]`` world-frame coefficients.
        zonal_per_band: ``[L]``. With ``kind="eigenvalue"`` (default) the Funk-Hecke eigenvalues
            ``Lambda_l`` that already include ``sqrt(4 pi / (2l + 1))`` (e.g.
            :func:`zonal_convolution_coeffs`); with ``kind="sh"`` the kernel's own zonal SH
            coefficients ``k_l`` (e.g. :func:`zonal_kernel_coeffs`), multiplied here by
            ``sqrt(4 pi / (2l + 1))``.

    Returns:
        ``coeffs`` times ``Lambda_l`` per index, same shape.
    """
    bands = sh_bands(coeffs.shape[0])
    z = torch.as_tensor(zonal_per_band, dtype=coeffs.dtype)
    if z.shape[0] < bands:
        raise ValueError(f"{z.shape[0]} zonal values for {bands} bands")
    z = z[:bands]
    if kind == "sh":
        z = z * torch.sqrt(4 * math.pi / (2 * torch.arange(bands, dtype=coeffs.dtype) + 1))
    elif kind != "eigenvalue":
        raise ValueError(f"unknown kind {kind!r}; known: eigenvalue, sh")
    per_index = z[band_of_index(bands)]
    return coeffs * per_index.reshape((-1,) + (1,) * (coeffs.ndim - 1))


def irradiance_from_sh(coeffs: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """Irradiance ``E(n) = sum_lm A^_l L_lm Y_lm(n)`` from radiance coefficients.

    Args:
        coeffs: ``[L**2, C]`` (or ``[L**2]``) world-frame radiance coefficients (L = 3 is the classic
            nine-term form; higher bands use the general ``A^_l``).
        normals: ``[..., 3]`` world-frame normals (normalised here).

    Returns:
        ``[..., C]`` (or ``[...]``) irradiance, in the dtype of ``coeffs``.
    """
    bands = sh_bands(coeffs.shape[0])
    e = convolve_zonal(coeffs, zonal_convolution_coeffs(bands, coeffs.dtype))
    return sh_eval(normals.to(coeffs.dtype), bands) @ e


# ------------------------------------------------------------------------------------- rotation

def sh_rotation(R: torch.Tensor, bands: int) -> torch.Tensor:
    """Block-diagonal SH rotation matrix.

    Args:
        R: ``[..., 3, 3]`` world-frame rotation (orthogonal; improper ones work too).
        bands: L.

    Returns:
        ``[..., L**2, L**2]`` (dtype of R, float64 for integer input) with
        ``M_ij = integral Y_i(d) Y_j(R^-1 d) dw``: ``M @ c`` are the coefficients of
        ``g(d) = f(R^-1 d)``, the function rotated by R. Exact to rounding (the quadrature is exact
        for these degree-2(L-1) integrands); entries between different bands are exactly zero.
    """
    R = torch.as_tensor(R)
    dtype = R.dtype if torch.is_floating_point(R) else F64
    Rd = R.to(F64)
    dirs, w = sphere_quadrature(max(bands, 1), max(2 * bands, 2))
    y = sh_eval(dirs, bands)                                     # [K, L^2]
    rotated = dirs @ Rd                                          # rows R^T d = R^-1 d: [..., K, 3]
    y_rot = sh_eval(rotated, bands)                              # [..., K, L^2]
    M = torch.einsum("ki,...kj->...ij", y * w[:, None], y_rot)
    band = band_of_index(bands)
    M = M * (band[:, None] == band[None, :])
    return M.to(dtype)


def rotate(coeffs: torch.Tensor, R: torch.Tensor) -> torch.Tensor:
    """Coefficients of ``g(d) = f(R^-1 d)`` from those of f.

    Args:
        coeffs: ``[L**2]`` or ``[L**2, C]`` world-frame coefficients.
        R: ``[3, 3]`` world-frame rotation.

    Returns:
        Same shape and dtype as ``coeffs``.
    """
    M = sh_rotation(torch.as_tensor(R).to(F64), sh_bands(coeffs.shape[0])).to(coeffs.dtype)
    return M @ coeffs


# ------------------------------------------------------------- fast batched rotation (per point)

def _ivanic_tables(l: int) -> list[tuple[torch.Tensor, int, torch.Tensor]]:
    """Ivanic-Ruedenberg's recurrence for band l as five gathered terms: (coefficient ``[2l+1, 2l+1]``
    over (m, n), which P (-1, 0, +1), row index ``[2l+1]`` into P's rows a = -(l-1) .. l-1)."""
    if l in _IVANIC:
        return _IVANIC[l]
    size = 2 * l + 1
    coef = [np.zeros((size, size)) for _ in range(5)]
    rows = [np.zeros(size, dtype=np.int64) for _ in range(5)]
    which = (0, 1, -1, 1, -1)

    def clamp(a: int) -> int:                                   # row a of P, clamped (its coefficient is 0 there)
        return min(max(a, -(l - 1)), l - 1) + (l - 1)

    for m in range(-l, l + 1):
        d = 1.0 if m == 0 else 0.0
        am = abs(m)
        if m == 0:
            v_terms = ((1, 1.0), (-1, 1.0))                           # P(1, 1, n) + P(-1, -1, n)
            w_terms = ((0, 0.0), (0, 0.0))
        elif m > 0:
            d1 = 1.0 if m == 1 else 0.0
            v_terms = ((m - 1, math.sqrt(1.0 + d1)), (-m + 1, -(1.0 - d1)))
            w_terms = ((m + 1, 1.0), (-m - 1, 1.0))
        else:
            d1 = 1.0 if m == -1 else 0.0
            v_terms = ((m + 1, 1.0 - d1), (-m - 1, math.sqrt(1.0 + d1)))
            w_terms = ((m - 1, 1.0), (-m + 1, -1.0))
        for n in range(-l, l + 1):
            denom = (2 * l) * (2 * l - 1) if abs(n) == l else (l + n) * (l - n)
            u = math.sqrt((l + m) * (l - m) / denom)
            v = 0.5 * math.sqrt((1 + d) * (l + am - 1) * (l + am) / denom) * (1 - 2 * d)
            w = -0.5 * math.sqrt(max(0, (l - am - 1) * (l - am)) / denom) * (1 - d)
            coef[0][m + l, n + l] = u
            coef[1][m + l, n + l] = v * v_terms[0][1]
            coef[2][m + l, n + l] = v * v_terms[1][1]
            coef[3][m + l, n + l] = w * w_terms[0][1]
            coef[4][m + l, n + l] = w * w_terms[1][1]
        rows[0][m + l] = clamp(m)
        rows[1][m + l], rows[2][m + l] = clamp(v_terms[0][0]), clamp(v_terms[1][0])
        rows[3][m + l], rows[4][m + l] = clamp(w_terms[0][0]), clamp(w_terms[1][0])
    _IVANIC[l] = [(torch.as_tensor(c), k, torch.as_tensor(r)) for c, k, r in zip(coef, which, rows)
                  if np.any(c != 0.0)]
    return _IVANIC[l]


_IVANIC: dict[int, list[tuple[torch.Tensor, int, torch.Tensor]]] = {}


def sh_rotation_blocks(R: torch.Tensor, bands: int) -> list[torch.Tensor]:
    """The diagonal blocks of :func:`sh_rotation`, fast, batched over many rotations.

    Ivanic and Ruedenberg's recurrence (J. Phys. Chem. 1996, 100, 6342, with the 1998 erratum):
    block l from block l - 1 and block 1 by three tensors ``P_i(a, b)`` (i = -1, 0, 1) and the
    coefficients u, v, w of (m, n), so it costs a few dozen multiply-adds per entry, against the
    2 L^2-direction quadrature of :func:`sh_rotation`. In this module's basis block 1 is R itself
    (index order x, y, z = m -1, 0, 1; the SH frame (z, x, y) relabels the world so that the real
    SH without Condon-Shortley phase meet Ivanic's (y, z, x) ordering). Agrees with
    :func:`sh_rotation` to rounding for proper rotations (``tests/shadelab/lighting/test_sh.py``);
    improper ones (det -1) are not supported here: use :func:`sh_rotation`.

    Args:
        R: ``[..., 3, 3]`` world-frame proper rotations.
        bands: L.

    Returns:
        L tensors ``[..., 2l+1, 2l+1]`` in R's dtype (float64 for integer input): block l of
        ``sh_rotation(R, bands)``, so that ``blocks[l] @ c[l*l:(l+1)**2]`` rotates band l.
    """
    R = torch.as_tensor(R)
    dtype = R.dtype if torch.is_floating_point(R) else F64
    R = R.to(dtype)
    blocks = [torch.ones(R.shape[:-2] + (1, 1), dtype=dtype, device=R.device)]
    if bands > 1:
        blocks.append(R)
    r1 = {i: R[..., i + 1, :] for i in (-1, 0, 1)}              # r1(i, j) = R[i + 1, j + 1]
    for l in range(2, bands):
        r = blocks[-1]                                          # [..., 2l-1, 2l-1]
        P = {}
        for i in (-1, 0, 1):
            a = r1[i]
            inner = a[..., 1, None, None] * r                   # |b| < l: r1(i, 0) r(a, b)
            plus = a[..., 2, None] * r[..., :, -1] - a[..., 0, None] * r[..., :, 0]     # b = l
            minus = a[..., 2, None] * r[..., :, 0] + a[..., 0, None] * r[..., :, -1]    # b = -l
            P[i] = torch.cat([minus[..., None], inner, plus[..., None]], dim=-1)      # [..., 2l-1, 2l+1]
        out = None
        for c, k, rows in _ivanic_tables(l):
            term = c.to(dtype=dtype, device=R.device) * P[k][..., rows.to(R.device), :]
            out = term if out is None else out + term
        blocks.append(out)
    return blocks[:bands]


# ------------------------------------------- per-point rotation by Euler angles (zxzxz, no matrices)

def pair_order(bands: int) -> torch.Tensor:
    """``[bands**2]`` long: the flat indices ``l (l + 1) + m`` in the *pair layout* of the zxzxz rotation.

    Band by band (band l keeps its place, indices ``l^2 .. (l+1)^2 - 1``), each band reordered as
    ``m = 0, 1, .., l, -1, .., -l``, so that the (m, -m) pairs a turn about the pole mixes are two
    contiguous runs of the same length: ``x[..., pair_order(L)]`` goes from the flat order to the pair
    layout, ``y[..., inverse]`` back (``inverse = torch.argsort(pair_order(L))``)."""
    out = []
    for l in range(bands):
        c = l * (l + 1)
        out += [c] + [c + m for m in range(1, l + 1)] + [c - m for m in range(1, l + 1)]
    return torch.tensor(out, dtype=torch.long)


#: ``M(Q)`` per band (pair layout) for ``Q`` the quarter turn about world -Z (world +Y to world +X),
#: cached per (bands, dtype): the constant of the zxzxz factorisation.
_QUARTER: dict[tuple[int, torch.dtype], list[torch.Tensor]] = {}


def _quarter_blocks(bands: int, dtype: torch.dtype) -> list[torch.Tensor]:
    """The blocks of ``M(Q)`` in the pair layout, band by band (``[2l+1, 2l+1]`` each)."""
    key = (bands, dtype)
    if key not in _QUARTER:
        Q = torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=F64)   # y -> x, x -> -y
        M = sh_rotation(Q, bands)
        perm = pair_order(bands)
        Mp = M[perm][:, perm]
        _QUARTER[key] = [Mp[l * l:(l + 1) ** 2, l * l:(l + 1) ** 2].contiguous().to(dtype) for l in range(bands)]
    return _QUARTER[key]


def euler_trig(R: torch.Tensor, bands: int) -> tuple[torch.Tensor, ...]:
    """The Euler angles of proper rotations about the SH pole, as the cos and sin of their multiples.

    ``R = Ry(alpha) Rx(beta) Ry(gamma)`` (world axes, right-handed; in the SH frame (z, x, y) of the
    module docstring the classic z-y-z angles), beta in [0, pi]. alpha is the azimuth of R's third
    column in the SH frame (``sin beta e^(i alpha)``); gamma comes from the sum alpha + gamma, read from
    ``(1 + cos beta) e^(i(alpha+gamma))`` where cos beta >= 0, or from the difference alpha - gamma, read
    from ``(1 - cos beta) e^(i(alpha-gamma))`` where cos beta < 0. So near a pole-aligned frame (beta near
    0 or pi, where the split of alpha and gamma is arbitrary and alpha's error grows like 1 / sin beta)
    the combination the rotation depends on is exact, and the rotation built from the angles is
    accurate to rounding everywhere (the ground plane's normal is the pole itself).

    Args:
        R: ``[N, 3, 3]`` world-frame proper rotations.
        bands: L.

    Returns:
        ``(cos_a, sin_a, cos_b, sin_b, cos_c, sin_c)``, each ``[L - 1, N]`` in R's dtype (computed in
        float64 from R's entries, so a float32 rotation carries no angle error): row m - 1 holds
        cos / sin of m times alpha, beta, gamma, m = 1 .. L - 1 (coefficient-major, as
        :func:`rotate_pairs` reads them).
    """
    # R' = P R P^T in the SH frame (x', y', z') = (world z, world x, world y): R'[i, j] = R[p(i), p(j)].
    # No trigonometric call: every angle is kept as its unit complex number (cos, sin), in float64.
    dtype = R.dtype
    Rt = R.to(F64).permute(1, 2, 0).contiguous()                    # [3, 3, N]: entries as rows
    r = lambda i, j: Rt[(2, 0, 1)[i], (2, 0, 1)[j]]                 # noqa: E731
    ax, ay = r(0, 2), r(1, 2)                                       # sin beta e^(i alpha)
    sb = torch.sqrt(ax * ax + ay * ay)
    pole = sb <= 1e-300
    inv = 1.0 / torch.where(pole, 1.0, sb)
    ca, sa = torch.where(pole, 1.0, ax * inv), ay * inv             # alpha = 0 where the pole is the axis
    cb = r(2, 2)
    norm = 1.0 / torch.sqrt(cb * cb + sb * sb)
    cb, sb = cb * norm, sb * norm
    tx, ty = r(0, 0) + r(1, 1), r(1, 0) - r(0, 1)                   # (1 + cos beta) e^(i(alpha + gamma))
    dx, dy = r(1, 1) - r(0, 0), -(r(0, 1) + r(1, 0))                # (1 - cos beta) e^(i(alpha - gamma))
    upper = cb >= 0
    ux, uy = torch.where(upper, tx, dx), torch.where(upper, ty, -dy)      # e^(i(a+g)) or e^(-i(a-g)), scaled
    un = 1.0 / torch.sqrt(ux * ux + uy * uy)
    ux, uy = ux * un, uy * un
    # gamma = (alpha + gamma) - alpha, or alpha - (alpha - gamma): both are u e^(-i alpha) or u e^(+i alpha)
    cg = torch.where(upper, ux * ca + uy * sa, ux * ca - uy * sa)
    sg = torch.where(upper, uy * ca - ux * sa, uy * ca + ux * sa)
    out = []
    for c1, s1 in ((ca, sa), (cb, sb), (cg, sg)):
        cos_m = torch.empty(max(bands - 1, 0), c1.shape[0], dtype=F64, device=R.device)
        sin_m = torch.empty_like(cos_m)
        c, s = c1, s1
        for m in range(bands - 1):                                  # e^(i (m+1) a) = e^(i m a) e^(i a)
            cos_m[m], sin_m[m] = c, s
            c, s = c * c1 - s * s1, s * c1 + c * s1
        out += [cos_m.to(dtype), sin_m.to(dtype)]
    return tuple(out)


def _turn(x: torch.Tensor, cos_m: torch.Tensor, sin_m: torch.Tensor, bands: int) -> torch.Tensor:
    """x turned about the SH pole, in place (pair layout, coefficient-major ``[L^2, C, N]``; cos / sin
    ``[L - 1, N]`` of m times the angle): ``y_m = cos(m a) x_m - sin(m a) x_-m``,
    ``y_-m = sin(m a) x_m + cos(m a) x_-m``, ``y_0 = x_0`` (untouched)."""
    for l in range(1, bands):
        a, b = l * l + 1, l * l + 1 + l
        p, n = x[a:b], x[b:b + l]
        c, s = cos_m[:l, None, :], sin_m[:l, None, :]
        ps = p * s
        p.mul_(c).addcmul_(n, s, value=-1.0)
        n.mul_(c).add_(ps)
    return x


def _quarter(x: torch.Tensor, blocks: list[torch.Tensor], transpose: bool, out: torch.Tensor) -> torch.Tensor:
    """``out`` = M(Q)^T x (``transpose``) or M(Q) x, band by band (pair layout, ``[L^2, C, N]``): one
    ``[2l+1, 2l+1] @ [2l+1, C N]`` product a band."""
    for l, blk in enumerate(blocks):
        s = slice(l * l, (l + 1) ** 2)
        torch.mm(blk.T if transpose else blk, x[s].reshape(2 * l + 1, -1), out=out[s].view(2 * l + 1, -1))
    return out


def rotate_pairs(trig: tuple[torch.Tensor, ...], x: torch.Tensor, bands: int, first: int = 0) -> torch.Tensor:
    """Coefficients of ``f(R^-1 d)`` for many rotations, by the zxzxz factorisation (Kautz, Sloan and
    Snyder 2002, "Fast, arbitrary BRDF shading for low-frequency lighting using spherical harmonics", §4;
    the survey's [38]): ``M(R) = M(Ry(alpha)) M(Q) M(Ry(beta)) M(Q)^T M(Ry(gamma))`` with Q the constant
    quarter turn taking world +Y to +X (so ``Q Ry(beta) Q^T = Rx(beta)``). A turn about the pole mixes
    each (m, -m) pair by cos / sin(m angle), O(L^2) a vector; ``M(Q)`` is one constant block per band,
    O(L^3); no per-point matrix is built (against the O(L^4) blocks of :func:`sh_rotation_blocks`).

    Args:
        trig: :func:`euler_trig` of the rotations ``[N, 3, 3]`` (world frame).
        x: ``[L^2, C, N]`` world-frame coefficients in the pair layout (:func:`pair_order`),
            coefficient-major (every elementwise step runs along N), any C.
        bands: L.
        first: the factors already applied to x (0: none; 2: x is ``M(Q)^T M(Ry(gamma))`` of the
            coefficients already, as :func:`rotate_shared` makes it, and is overwritten).

    Returns:
        ``[L^2, C, N]`` in the pair layout, x's dtype: ``M(R_p) x_p`` per point, equal to
        ``sh_rotation(R_p, L) @ x_p`` to rounding.
    """
    ca, sa, cb, sb, cc, sc = trig
    blocks = _quarter_blocks(bands, x.dtype)
    y = torch.empty(x.shape, dtype=x.dtype, device=x.device)
    if first == 0:
        x = _turn(x.clone(memory_format=torch.contiguous_format), cc, sc, bands)
        z = torch.empty_like(y)
        _quarter(x, blocks, True, z)
    else:
        z = x.contiguous()
    _quarter(_turn(z, cb, sb, bands), blocks, False, y)
    return _turn(y, ca, sa, bands)


def shared_basis(coeffs: torch.Tensor, bands: int) -> torch.Tensor:
    """The constant vectors of :func:`rotate_shared`: ``M(Q)^T M(Ry(gamma)) c = sum_t B_t w_t(gamma)`` with
    ``w = (1, cos(m gamma), sin(m gamma))``, m = 1 .. L - 1, as ``[L^2 C, 2L - 1]`` (rows: pair layout
    coefficient, then channel) for world-frame ``coeffs`` ``[L^2, C]`` (flat order)."""
    dtype = coeffs.dtype
    k, C = coeffs.shape
    c = coeffs[pair_order(bands)]                                   # [K, C] pair layout
    basis = torch.zeros(2 * bands - 1, k, C, dtype=dtype)          # the turned vector per trig term
    for l in range(bands):
        a, b = l * l + 1, l * l + 1 + l
        basis[0, a - 1] = c[a - 1]
        for m in range(1, l + 1):
            p, n = a + m - 1, b + m - 1
            basis[m, p], basis[m, n] = c[p], c[n]                   # cos(m g): (x_m, x_-m)
            basis[bands - 1 + m, p], basis[bands - 1 + m, n] = -c[n], c[p]   # sin(m g): (-x_-m, x_m)
    A = torch.empty_like(basis)
    for l, blk in enumerate(_quarter_blocks(bands, dtype)):        # M(Q)^T per term
        s = slice(l * l, (l + 1) ** 2)
        A[:, s] = torch.einsum("ji,tjc->tic", blk, basis[:, s])
    return A.reshape(2 * bands - 1, k * C).T.contiguous()


def rotate_shared(trig: tuple[torch.Tensor, ...], coeffs: torch.Tensor, bands: int,
                  basis: torch.Tensor | None = None) -> torch.Tensor:
    """:func:`rotate_pairs` of one coefficient vector shared by every rotation (the lighting of
    ``kautz_sh_brdf``): ``M(Q)^T M(Ry(gamma)) c`` is a combination of 2L - 1 constant vectors weighted by
    ``1, cos(m gamma), sin(m gamma)`` (:func:`shared_basis`), so the first two factors are one
    ``[L^2 C, 2L - 1] @ [2L - 1, N]`` product.

    Args:
        trig: :func:`euler_trig` of the rotations ``[N, 3, 3]``.
        coeffs: ``[L^2, C]`` world-frame coefficients, flat order (index ``l (l + 1) + m``).
        bands: L.
        basis: ``shared_basis(coeffs, bands)`` when the caller keeps it (one per lighting).

    Returns:
        ``[L^2, C, N]`` in the pair layout, coeffs' dtype: ``M(R_p) c`` per point.
    """
    cc, sc = trig[4], trig[5]
    k, C = coeffs.shape
    A = shared_basis(coeffs, bands) if basis is None else basis
    n = cc.shape[1]
    terms = torch.empty(2 * bands - 1, n, dtype=coeffs.dtype, device=cc.device)           # [2L - 1, N]
    terms[0] = 1.0
    terms[1:bands], terms[bands:] = cc, sc
    x = (A @ terms).view(k, C, n)
    return rotate_pairs(trig, x, bands, first=2)
