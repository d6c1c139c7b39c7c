"""Spherical Gaussians (SGs): the lighting basis of ``sg_lighting`` (TECHNIQUES.md, "Beyond the survey";
issue 17), as :mod:`shadelab.lighting.sh` is the SH one.

An SG of axis ``mu`` (unit, world frame), sharpness ``lambda`` and amplitude ``a`` (per channel) is
``G(v; mu, lambda, a) = a exp(lambda (mu . v - 1))`` (Wang, Ren, Gong, Snyder, Guo 2009, "All-Frequency
Rendering of Dynamic, Spatially-Varying Reflectance", Eq. 4). Closed forms used here (ibid. Eq. 5-7):

* integral over the sphere: ``2 pi a (1 - exp(-2 lambda)) / lambda`` (:func:`sg_integral`);
* product of two SGs: one SG of axis ``(l1 mu1 + l2 mu2) / d``, sharpness ``d = |l1 mu1 + l2 mu2|``,
  amplitude ``a1 a2 exp(d - l1 - l2)`` (:func:`sg_product`); its integral is the inner product
  (:func:`sg_inner_product`). The exponent ``d - l1 - l2`` is formed as
  ``-l1 l2 |mu1 - mu2|^2 / (d + l1 + l2)`` (the same number, no cancellation: sharp lobes stay
  exact in float32).

Lobe layout (Probulator, kayru/Probulator, ``ExperimentSGBase::generateLobes``,
``Experiments.cpp``): K axes on Vogel's spherical Fibonacci spiral, ``sampleVogelsSphere(i, K)``:
``z_i = (1 - 1/K) + ((1/K - 1) - (1 - 1/K)) i / (K - 1)``, azimuth ``i pi (3 - sqrt 5)`` (the golden
angle), all K lobes of one sharpness; Probulator's rule ``lambda = K / 2`` ("0.5f * lobeCount",
12 lobes at sharpness 6 by default). Probulator's z axis is mapped to world +Y (the SH module's polar
axis): world axis ``(r cos phi_i, z_i, r sin phi_i)``, ``r = sqrt(1 - z_i^2)`` (:func:`fibonacci_axes`).

Fits of an environment to the K amplitudes ``[K, C]`` (the layout fixed), over the map's lat-long
nodes with the exact integration weights of its bilinear reading (:func:`envmap_samples`: the solid
angles that :meth:`EnvMap.integration_weights` gives, summing to 4 pi), ``L_j`` ``[N, C]``:

* ``naive``: Probulator's "projection" (``ExperimentSGNaive``): ``a_k = F / (4 pi) sum_j w_j L_j
  G_k(d_j)`` with its normalisation ``F = 4 lambda^2 / ((1 - exp(-2 lambda)) K)`` (Probulator's
  ``sgBasisNormalizationFactor``; a constant map is reproduced on average, not pointwise);
* ``least_squares``: the normal equations of ``min sum_j w_j |sum_k a_k G_k(d_j) - L_j|^2``,
  ``(Phi^T W Phi) a = Phi^T W L``, solved in float64 (Cholesky; least squares where the Gram matrix is
  singular);
* ``nnls``: the same objective with ``a >= 0``: scipy's ``optimize.nnls`` (Lawson-Hanson active set,
  exact termination, no step size to tune, unlike a projected gradient) on the K x K problem
  ``min |R a - R^-T Phi^T W L|`` with ``R^T R = Phi^T W Phi`` (Cholesky), one channel at a time: the
  same minimiser as on the N texels, at K x K cost.

Irradiance ``E(n) = sum_k integral G_k(w) max(n . w, 0) dw`` (the SG-cosine convolution), per lobe a
function of ``t = mu_k . n`` and ``lambda`` alone (:func:`irradiance`, ``method``):

* ``exact``: the convolution itself, ``E_1(t) = 2 pi int_0^{pi/2} exp(lambda (t cos th - 1))
  I_0(lambda s sin th) cos th sin th d th``, ``s = sqrt(1 - t^2)`` (the azimuth integrated in closed
  form, Bessel I_0 as ``i0e``; 64-node Gauss-Legendre in theta, within 1.3e-14 of 512 nodes for lambda 0.5 to 128, :func:`sg_cosine_exact`), tabulated
  over t at 2049 points and read linearly (:func:`cosine_table`);
* ``hill``: Stephen Hill's fitted approximation (Pettineo's "SG Series" part 3, BakingLab's
  ``SGIrradianceFitted``, what Probulator's SG experiments call ``sgBasisIrradianceFitted``), times the
  exact integral (BakingLab multiplies by the approximate ``2 pi a / lambda``; at lambda = 6 the two
  differ by 6e-6);
* ``sg``: the clamped cosine as one SG (amplitude 1.170, sharpness 2.133: Probulator's
  ``sgCosineLobe``), the inner product.

Measured errors against ``exact`` (the maximum over t in [-1, 1] of |E - E_exact| over the lobe's
integral; ``tests/shadelab/lighting/test_sg.py``): ``hill`` 4.1e-2, 9.3e-3, 2.3e-3, 1.24e-2, 1.6e-2,
1.4e-2 at lambda 1, 2, 3, 6, 12, 24; ``sg`` 3.2e-2, 3.7e-2, 4.2e-2, 5.4e-2, 7.7e-2, 1.2e-1; the
``exact`` table 7e-9 to 2.1e-7 over the same range (linear reading of 2049 entries). ``exact`` is
the technique's default: it costs a table read per lobe where ``hill`` costs a few operations.

Glossy GGX (Wang et al. 2009, §4.2, and Pettineo's ``SpecularTermSGWarp``): the Trowbridge-Reitz NDF as
one SG in the half vector, axis n, sharpness ``2 / alpha^2``, amplitude ``1 / (pi alpha^2)``
(:func:`ggx_ndf_sg`); the spherical warp to the reflected direction ``r = 2 (n.v) n - v`` with
sharpness ``lambda / (4 |n . v|)`` (the Jacobian of h -> l at the lobe's centre); then
``L_spec = k_s F G1(l) G1(v) / (4 n.v) x sum_k <warped lobe, G_k>``, the remaining factors evaluated
at the lobe's axis ``l = r`` (there ``h = n``: ``F = F_Schlick(n . v)``, ``G1(r) = G1(v)``; the
``n . l`` of the cosine cancels the ``1 / (n . l)`` of the BRDF) (:func:`ggx_specular`). The warped
lobe is integrated over the whole sphere (light below the horizon is not cut).

>>> import torch
>>> axes, lam = fibonacci_axes(12), probulator_sharpness(12)
>>> float(lam), tuple(axes.shape)
(6.0, (12, 3))
>>> round(float(sg_integral(torch.tensor(6.0))), 6)
1.047191
"""

from __future__ import annotations

import math

import numpy as np
import torch

from shadelab.brdf.base import schlick
from shadelab.brdf.microfacet import ggx_g1, ggx_g1_over_cos
from shadelab.lighting.latlong import latlong_node_directions

__all__ = [
    "FITS", "IRRADIANCE_METHODS", "COSINE_SG", "probulator_sharpness", "fibonacci_axes", "sg_eval", "sg_basis",
    "sg_integral", "sg_product", "sg_inner_product", "envmap_samples", "naive_normalization", "fit_naive",
    "fit_least_squares", "fit_nnls", "fit", "fit_envmap", "sg_cosine_exact", "sg_cosine_hill", "sg_cosine_sg",
    "cosine_table", "irradiance", "ggx_ndf_sg", "ggx_specular", "ggx_warped_weight",
]

F64 = torch.float64
FITS = ("naive", "least_squares", "nnls")
IRRADIANCE_METHODS = ("exact", "hill", "sg")
#: The clamped cosine as one SG: (amplitude, sharpness) = (1.170, 2.133) (Probulator's ``sgCosineLobe``).
COSINE_SG = (1.170, 2.133)


# ------------------------------------------------------------------------------------- layout

def probulator_sharpness(lobes: int) -> float:
    """Probulator's sharpness rule ``lambda = K / 2`` (``Experiments.cpp``: 12 lobes at 6)."""
    return 0.5 * float(lobes)


def fibonacci_axes(lobes: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[K, 3]`` unit world axes on Probulator's Vogel spiral (module docstring), its z on world +Y."""
    K = int(lobes)
    if K < 1:
        raise ValueError(f"expected at least 1 lobe, got {K}")
    i = np.arange(K, dtype=np.float64)
    golden = math.pi * (3.0 - math.sqrt(5.0))
    t = i / (K - 1) if K > 1 else np.full(K, 0.5)
    z = (1.0 - 1.0 / K) + ((1.0 / K - 1.0) - (1.0 - 1.0 / K)) * t
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = golden * i
    axes = np.stack([r * np.cos(phi), z, r * np.sin(phi)], axis=-1)
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    return torch.as_tensor(axes, dtype=dtype)


# ------------------------------------------------------------------------------ closed forms

def sg_basis(dirs: torch.Tensor, axes: torch.Tensor, sharpness) -> torch.Tensor:
    """``[N, K]``: ``exp(lambda_k (mu_k . d - 1))`` (unit amplitudes) at world ``dirs`` ``[N, 3]``,
    ``axes`` ``[K, 3]``, ``sharpness`` a number or ``[K]``; in ``dirs``' dtype."""
    lam = torch.as_tensor(sharpness, dtype=dirs.dtype)
    return torch.exp(lam * (dirs @ axes.to(dirs.dtype).T - 1.0))


def sg_eval(dirs: torch.Tensor, axes: torch.Tensor, sharpness, amplitudes: torch.Tensor) -> torch.Tensor:
    """``[N, C]``: the sum of K SGs at world ``dirs`` ``[N, 3]`` (``amplitudes`` ``[K, C]``)."""
    return sg_basis(dirs, axes, sharpness) @ amplitudes.to(dirs.dtype)


def sg_integral(sharpness: torch.Tensor, amplitude=1.0) -> torch.Tensor:
    """``2 pi a (1 - exp(-2 lambda)) / lambda`` (the integral over the sphere; ``4 pi a`` at lambda -> 0).

    ``sharpness`` ``[...]``, ``amplitude`` broadcastable (e.g. ``[..., C]`` with ``sharpness[..., None]``).
    """
    lam = torch.as_tensor(sharpness)
    small = lam < 1e-8
    safe = torch.where(small, torch.ones_like(lam), lam)
    val = torch.where(small, torch.full_like(lam, 2.0), -torch.expm1(-2.0 * safe) / safe)
    return 2.0 * math.pi * amplitude * val


def _product_terms(mu1, l1, mu2, l2):
    """(d = |l1 mu1 + l2 mu2|, axis, exponent d - l1 - l2) for broadcastable axes ``[..., 3]`` and
    sharpnesses ``[...]``; the exponent as ``-l1 l2 |mu1 - mu2|^2 / (d + l1 + l2)``."""
    s = l1[..., None] * mu1 + l2[..., None] * mu2
    d = torch.linalg.vector_norm(s, dim=-1)
    diff2 = ((mu1 - mu2) ** 2).sum(-1)
    expo = -(l1 * l2 * diff2) / (d + l1 + l2).clamp_min(torch.finfo(s.dtype).tiny)
    axis = s / d.clamp_min(torch.finfo(s.dtype).tiny)[..., None]
    return d, axis, expo


def sg_product(mu1: torch.Tensor, l1: torch.Tensor, a1: torch.Tensor, mu2: torch.Tensor, l2: torch.Tensor,
               a2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The SG equal to the product of two: ``(axis [..., 3], sharpness [...], amplitude [...])``.

    Axes ``[..., 3]`` unit world, sharpnesses ``[...]``, amplitudes ``[...]`` (broadcast together).
    """
    l1, l2 = torch.as_tensor(l1, dtype=mu1.dtype), torch.as_tensor(l2, dtype=mu1.dtype)
    d, axis, expo = _product_terms(mu1, l1, mu2, l2)
    return axis, d, a1 * a2 * torch.exp(expo)


def sg_inner_product(mu1: torch.Tensor, l1, a1, mu2: torch.Tensor, l2, a2) -> torch.Tensor:
    """``integral G1 G2`` over the sphere ``[...]`` = ``2 pi a1 a2 exp(d - l1 - l2) (1 - exp(-2 d)) / d``,
    ``d = |l1 mu1 + l2 mu2|`` (arguments as :func:`sg_product`)."""
    l1, l2 = torch.as_tensor(l1, dtype=mu1.dtype), torch.as_tensor(l2, dtype=mu1.dtype)
    d, _, expo = _product_terms(mu1, l1, mu2, l2)
    return torch.exp(expo) * sg_integral(d, a1 * a2)


# ----------------------------------------------------------------------------------------- fits

def envmap_samples(env) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(dirs [N, 3] world, radiance [N, 3], weights [N])`` float64: the map's lat-long nodes (its
    rotation applied), their texels (scale applied) and the exact integration weights of its bilinear
    reading (solid angles summing to 4 pi), ``N = W H``."""
    dirs = env.to_world(_node_dirs(env)).reshape(-1, 3)
    rad = env.latlong.to(F64).reshape(-1, 3)
    w = env.integration_weights().to(F64).reshape(-1)
    return dirs, rad, w


def _node_dirs(env) -> torch.Tensor:
    return latlong_node_directions(env.width, env.height).to(F64)


def naive_normalization(sharpness: float, lobes: int) -> float:
    """Probulator's ``sgBasisNormalizationFactor``: ``4 lambda^2 / ((1 - exp(-2 lambda)) K)``."""
    lam = float(sharpness)
    return 4.0 * lam * lam / (-math.expm1(-2.0 * lam) * int(lobes))


def fit_naive(dirs, radiance, weights, axes, sharpness) -> torch.Tensor:
    """Probulator's projection: ``a_k = F / (4 pi) sum_j w_j L_j G_k(d_j)`` ``[K, C]`` float64
    (``dirs`` ``[N, 3]`` world, ``radiance`` ``[N, C]``, ``weights`` ``[N]``, ``axes`` ``[K, 3]``)."""
    phi = sg_basis(dirs.to(F64), axes, float(sharpness))
    proj = phi.T @ (weights.to(F64)[:, None] * radiance.to(F64))
    return proj * (naive_normalization(sharpness, axes.shape[0]) / (4.0 * math.pi))


def _normal_equations(dirs, radiance, weights, axes, sharpness):
    phi = sg_basis(dirs.to(F64), axes, float(sharpness))
    w = weights.to(F64)
    gram = phi.T @ (w[:, None] * phi)
    rhs = phi.T @ (w[:, None] * radiance.to(F64))
    return gram, rhs


def fit_least_squares(dirs, radiance, weights, axes, sharpness) -> torch.Tensor:
    """``[K, C]`` float64: the solid-angle-weighted least-squares amplitudes (normal equations,
    Cholesky; ``lstsq`` where the Gram matrix is not positive definite). Arguments as :func:`fit_naive`."""
    gram, rhs = _normal_equations(dirs, radiance, weights, axes, sharpness)
    L, info = torch.linalg.cholesky_ex(gram)
    if int(info) == 0:
        return torch.cholesky_solve(rhs, L)
    return torch.linalg.lstsq(gram, rhs, driver="gelsd").solution


def fit_nnls(dirs, radiance, weights, axes, sharpness) -> torch.Tensor:
    """``[K, C]`` float64, every amplitude >= 0: the least-squares objective of
    :func:`fit_least_squares` under ``a >= 0`` (scipy's Lawson-Hanson ``nnls`` on the K x K Cholesky
    form, module docstring; an eigen-decomposition square root where Cholesky fails)."""
    from scipy.optimize import nnls

    gram, rhs = _normal_equations(dirs, radiance, weights, axes, sharpness)
    L, info = torch.linalg.cholesky_ex(gram)
    if int(info) == 0:
        R = L.T                                                    # gram = R^T R
        d = torch.linalg.solve_triangular(L, rhs, upper=False)    # R^-T rhs
    else:
        ev, V = torch.linalg.eigh(gram)
        keep = ev > ev.max() * 1e-14
        R = (V[:, keep] * ev[keep].sqrt()).T                       # gram = R^T R
        d = (V[:, keep] / ev[keep].sqrt()).T @ rhs
    A, D = R.numpy(), d.numpy()
    out = np.stack([nnls(A, D[:, c], maxiter=50 * A.shape[1])[0] for c in range(D.shape[1])], axis=1)
    return torch.as_tensor(out, dtype=F64)


def fit(method: str, dirs, radiance, weights, axes, sharpness) -> torch.Tensor:
    """``[K, C]`` float64 amplitudes by ``method`` (one of :data:`FITS`)."""
    fns = {"naive": fit_naive, "least_squares": fit_least_squares, "nnls": fit_nnls}
    if method not in fns:
        raise ValueError(f"unknown SG fit {method!r}; known: {', '.join(FITS)}")
    return fns[method](dirs, radiance, weights, axes, sharpness)


def fit_envmap(env, axes: torch.Tensor, sharpness: float, method: str = "least_squares") -> torch.Tensor:
    """``[K, 3]`` float64 amplitudes of an :class:`EnvMap` (world frame: its rotation and scale in) on
    the layout ``axes`` ``[K, 3]``, ``sharpness``, by ``method`` (:data:`FITS`)."""
    return fit(method, *envmap_samples(env), axes.to(F64), sharpness)


# ------------------------------------------------------------------------------- irradiance

def sg_cosine_exact(t: torch.Tensor, sharpness: float, nodes: int = 64) -> torch.Tensor:
    """``[...]`` float64: ``integral exp(lambda (mu . w - 1)) max(n . w, 0) dw`` for a unit-amplitude SG,
    ``t = mu . n`` ``[...]`` (the azimuth in closed form with I_0, Gauss-Legendre in theta; module docstring)."""
    t = torch.as_tensor(t, dtype=F64).clamp(-1.0, 1.0)
    lam = float(sharpness)
    x, w = np.polynomial.legendre.leggauss(nodes)
    th = torch.as_tensor((x + 1.0) * (math.pi / 4.0), dtype=F64)          # [0, pi/2]
    wt = torch.as_tensor(w * (math.pi / 4.0), dtype=F64)
    c, s_th = torch.cos(th), torch.sin(th)
    s = torch.sqrt((1.0 - t * t).clamp_min(0.0))[..., None]
    tt = t[..., None]
    arg = lam * s * s_th
    f = torch.exp(lam * (tt * c + s * s_th - 1.0)) * torch.special.i0e(arg) * c * s_th
    return 2.0 * math.pi * (f * wt).sum(-1)


def sg_cosine_hill(t: torch.Tensor, sharpness: float) -> torch.Tensor:
    """``[...]``: Hill's fitted clamped-cosine convolution of a unit-amplitude SG (module docstring),
    ``t = mu . n`` ``[...]``, times the exact integral; in ``t``'s dtype."""
    lam = float(sharpness)
    c0 = 0.36
    c1 = 1.0 / (4.0 * c0)
    eml = math.exp(-lam)
    em2l = eml * eml
    rl = 1.0 / lam
    scale = 1.0 + 2.0 * em2l - rl
    bias = (eml - em2l) * rl - em2l
    x = math.sqrt(max(1.0 - scale, 0.0))
    x0 = c0 * t
    x1 = c1 * x
    y = torch.where(x0.abs() <= x1, (x0 + x1) ** 2 / max(x, 1e-300), t.clamp(0.0, 1.0))
    return (scale * y + bias) * float(sg_integral(torch.tensor(lam, dtype=F64)))


def sg_cosine_sg(t: torch.Tensor, sharpness: float) -> torch.Tensor:
    """``[...]``: the inner product of a unit-amplitude SG with the cosine SG (:data:`COSINE_SG`) at
    ``t = mu . n`` ``[...]``, in ``t``'s dtype."""
    a_c, l_c = COSINE_SG
    lam = float(sharpness)
    # d = |lam mu + l_c n| = sqrt(lam^2 + l_c^2 + 2 lam l_c t); exponent -lam l_c (2 - 2t) / (d + lam + l_c)
    d = torch.sqrt((lam * lam + l_c * l_c + 2.0 * lam * l_c * t).clamp_min(0.0))
    expo = -(lam * l_c * (2.0 - 2.0 * t)) / (d + lam + l_c)
    return torch.exp(expo) * sg_integral(d, a_c)


_TABLES: dict[tuple[float, int], torch.Tensor] = {}


def cosine_table(sharpness: float, size: int = 2049) -> torch.Tensor:
    """``[size]`` float64: :func:`sg_cosine_exact` at ``t = -1 .. 1`` evenly (what ``exact`` reads);
    memoised per (sharpness, size) (a clone is returned)."""
    key = (float(sharpness), int(size))
    if key not in _TABLES:
        if len(_TABLES) > 64:
            _TABLES.clear()
        _TABLES[key] = sg_cosine_exact(torch.linspace(-1.0, 1.0, size, dtype=F64), sharpness)
    return _TABLES[key].clone()


def _read_table(table: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    size = table.shape[0]
    u = ((t.clamp(-1.0, 1.0) + 1.0) * (0.5 * (size - 1)))
    i0 = u.floor().clamp(0, size - 2)
    f = u - i0
    i0 = i0.long()
    tab = table.to(t.dtype)
    return tab[i0] * (1.0 - f) + tab[i0 + 1] * f


def irradiance(normals: torch.Tensor, axes: torch.Tensor, sharpness: float, amplitudes: torch.Tensor,
               method: str = "exact", table: torch.Tensor | None = None) -> torch.Tensor:
    """``E(n)`` ``[N, C]`` (normals' dtype) of K SGs at unit world ``normals`` ``[N, 3]``: ``sum_k a_k
    E_1(mu_k . n)`` with ``E_1`` by ``method`` (:data:`IRRADIANCE_METHODS`); ``exact`` reads ``table``
    (:func:`cosine_table` of ``sharpness``; built here if None). ``axes`` ``[K, 3]``, ``amplitudes``
    ``[K, C]``."""
    t = normals @ axes.to(normals.dtype).T                                   # [N, K]
    if method == "exact":
        e1 = _read_table(cosine_table(sharpness) if table is None else table, t)
    elif method == "hill":
        e1 = sg_cosine_hill(t, sharpness)
    elif method == "sg":
        e1 = sg_cosine_sg(t, sharpness)
    else:
        raise ValueError(f"unknown irradiance method {method!r}; known: {', '.join(IRRADIANCE_METHODS)}")
    return e1 @ amplitudes.to(normals.dtype)


# ------------------------------------------------------------------------------------ glossy

def ggx_ndf_sg(alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The GGX NDF as one SG in h about n (Wang et al. 2009): ``(sharpness 2 / alpha^2, amplitude
    1 / (pi alpha^2))``, each ``[...]`` like ``alpha``."""
    a2 = alpha * alpha
    return 2.0 / a2, 1.0 / (math.pi * a2)


def ggx_specular(normals: torch.Tensor, views: torch.Tensor, alpha: torch.Tensor, ks: torch.Tensor,
                 f0: torch.Tensor, axes: torch.Tensor, sharpness: float, amplitudes: torch.Tensor) -> torch.Tensor:
    """The glossy GGX term under K lighting SGs by Wang et al.'s warp (module docstring): ``[N, 3]``.

    Args:
        normals: ``[N, 3]`` unit world shading normals; views: ``[N, 3]`` unit world, surface to eye
            (``n . v`` is clamped to >= 1e-6: the hemisphere rule's frame gives n . v > 0).
        alpha: ``[N]`` GGX roughness; ks, f0: ``[N, 3]``.
        axes: ``[K, 3]`` world lighting axes; sharpness: theirs; amplitudes: ``[K, 3]``.

    Returns:
        ``[N, 3]`` outgoing radiance, the normals' dtype: ``k_s F(n.v) G1(v)^2 / (4 n.v) sum_k
        <SG_warp, G_k>``.
    """
    dt = normals.dtype
    nv = (normals * views).sum(-1).clamp(1e-6, 1.0)                           # [N]
    r = 2.0 * nv[:, None] * normals - views
    r = r / torch.linalg.vector_norm(r, dim=-1, keepdim=True)
    lam_h, amp = ggx_ndf_sg(alpha.to(dt))
    lam_w = lam_h / (4.0 * nv)                                               # [N]
    lam_l = torch.as_tensor(float(sharpness), dtype=dt)
    inner = sg_inner_product(r[:, None, :], lam_w[:, None], amp[:, None],
                             axes.to(dt)[None, :, :], lam_l, torch.ones((), dtype=dt))   # [N, K]
    return ggx_warped_weight(nv, alpha.to(dt), ks, f0, inner @ amplitudes.to(dt))


def ggx_warped_weight(nv: torch.Tensor, alpha: torch.Tensor, ks: torch.Tensor, f0: torch.Tensor,
                      light: torch.Tensor) -> torch.Tensor:
    """``[N, 3]``: ``k_s F(n.v) G1(r) G1(v) / (4 n.v)`` times ``light`` ``[N, 3]`` (the warped lobe's
    inner product with the lighting, summed over the SGs), in ``nv``'s dtype; ``nv``, ``alpha``: ``[N]``
    (``n . v`` > 0; the local view with r on the same cone, Wang et al.'s isotropic simplification);
    ``ks``, ``f0``: ``[N, 3]``."""
    dt = nv.dtype
    s = torch.sqrt((1.0 - nv * nv).clamp_min(0.0))
    local_v = torch.stack([s, torch.zeros_like(s), nv], dim=-1)              # v (and r) in the local frame
    g = ggx_g1(local_v, alpha) * ggx_g1_over_cos(local_v, alpha)             # G1(r) G1(v) / (n.v)
    F = schlick(f0.to(dt), nv)
    return ks.to(dt) * F * (0.25 * g)[:, None] * light
