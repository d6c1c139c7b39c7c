"""sh_irradiance: irradiance environment maps in spherical harmonics (survey §7.4.1, Ramamoorthi-Hanrahan
[65]; Eq. 38-40).

A Lambertian surface under distant light reflects ``L_o(n) = k_d/pi E(n)`` with the irradiance
``E(n) = integral L_in(w) max(n . w, 0) dw`` (Eq. 18). [65] expands ``L_in`` in real SH (Eq. 38), projects
it (Eq. 39: ``L_lm = integral L_in Y_lm``) and convolves with the clamped cosine band by band
(Funk-Hecke): ``E(n) = sum_lm A^_l L_lm Y_lm(n)`` (Eq. 40) with ``A^_0 = pi``, ``A^_1 = 2 pi / 3``,
``A^_2 = pi / 4``, ``A^_odd>1 = 0`` and [65]'s general even-l formula beyond
(:func:`shadelab.lighting.sh.zonal_convolution_coeffs`). All SH here is :mod:`shadelab.lighting.sh`'s:
Sloan's real basis without the Condon-Shortley phase, polar axis world +Y, world-frame coefficients.

The technique's two steps (the registry's ``precompute`` / ``react``):

* precompute (``reads`` = nothing: no geometry or material enters the SH irradiance): the per-band
  cosine eigenvalues ``A^_l`` for ``bands`` (a function of the parameters only);
* react (``react_reads`` = lights, re-run when the environment changes): project the environment on
  ``bands`` bands (:func:`shadelab.lighting.sh.sh_project_envmap`, mode ``bilinear``: the exact integrals of
  the bilinear reading :meth:`EnvMap.lookup` that the reference integrates; the map's rotation and
  scale are in), multiply by the ``window`` ``h_l`` and by ``A^_l``: the irradiance coefficients
  ``e_lm = h_l A^_l L_lm`` ``[bands**2, 3]`` (world frame). For 3 bands it also builds [65]'s
  quadratic form ``E_c(n) = n^T M_c n`` (Eq. 11-12 of [65]), ``n = (x, y, z, 1)`` homogeneous world
  coordinates, ``M`` ``[3, 4, 4]`` symmetric: [65]'s matrix written for this module's axes (the SH
  frame is (world z, world x, world y): ``Y_1,-1 = c x``, ``Y_1,0 = c y``, ``Y_1,1 = c z``,
  ``Y_2,-2 = k z x``, ``Y_2,-1 = k x y``, ``Y_2,0 = k_0 (3 y^2 - 1)``, ``Y_2,1 = k y z``,
  ``Y_2,2 = k/2 (z^2 - x^2)``), so that it is not [65]'s z-up matrix copied;
* shade: per foreground pixel, the quadratic form (3 bands) or ``sh_eval(n) @ e`` (other band
  counts), times ``k_d(x)/pi`` (constant or textured k_d, per object: techniques.common.object_groups),
  plus the scene's point and directional lights evaluated exactly (techniques.common.direct_delta,
  unshadowed), ``n`` the hemisphere rule's frame normal; pixels whose geometric normal faces away
  from the eye are 0 (as env_diffuse).

Windows (``window``, the ringing of a truncated expansion; ``h_0 = 1`` always):

* ``none``: ``h_l = 1`` (the survey's and [65]'s method, what is scored by default);
* ``hann``: ``h_l = (1 + cos(pi l / bands)) / 2``;
* ``lanczos``: ``h_l = sinc(l / bands) = sin(pi l / bands) / (pi l / bands)``;
* ``sloan``: the variant of Sloan's "Deringing Spherical Harmonics" (2017) implemented here is the
  Laplacian-regularised window ``h_l = 1 / (1 + lambda (l (l + 1))^2)`` (the minimiser of
  ``||f_h - f||^2 + lambda ||Laplacian f_h||^2`` over band-limited ``f_h``; Sloan, "Stupid SH Tricks",
  2008) with the *smallest* ``lambda >= 0`` for which the windowed irradiance of every channel is
  non-negative (``lambda = 0``, no change, where it already is). The minimum is taken over a
  Gauss-Legendre x uniform grid of 48 x 96 directions refined around its 8 lowest points per
  channel (a 9 x 9 patch of a grid step each); lambda by bisection in log space (30 steps between
  1e-8 and 1e4, the upper end of the final bracket kept; :func:`sloan_lambda`). One lambda for the three channels (so the window does
  not tint). It is not a guarantee between the grid points (a band-4 function's dip between them is
  far below float32 rounding of E), and it is the irradiance, not the radiance, that is deringed.

Approximations, stated: the truncation to ``bands`` bands (l < bands; odd l > 1 contribute nothing,
so 4 bands equal 3); the window's blur where one is asked for; E is evaluated at the pixel's normal
with no self-shadowing and no interreflection (a convex-object technique); the hemisphere rule's
``n_g . l > 0`` condition is not applied inside the integral (E is a function of one normal).
Negative irradiance (ringing: a bright small source, e.g. the sun, makes the 9-term E negative on
the far side) is *not* clamped: the image carries it (negative radiance) and the score shows it;
:func:`negative_fraction` measures it.

Figure 11: ``diffuse``, ``dynamic_lighting`` (a new environment re-runs ``react`` alone: a projection
and nine multiplications), ``dynamic_objects`` (nothing depends on the geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from shadelab.brdf.shading import front_facing
from shadelab.lighting.sh import (
    band_of_index,
    sh_eval,
    sphere_quadrature,
    zonal_convolution_coeffs,
)
from shadelab.schema import Integer, String

from .common import diffuse_image, environment_reason, environment_sh, model_reason, pixel_frame
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = [
    "WINDOWS",
    "SHIrradiance",
    "irradiance",
    "irradiance_quadratic",
    "irradiance_zonal",
    "negative_fraction",
    "quadratic_form",
    "sloan_lambda",
    "window_coeffs",
]

F64 = torch.float64
WINDOWS = ("none", "hann", "lanczos", "sloan")


@dataclass(frozen=True)
class Params:
    bands: int = param(3, Integer(ge=1, le=5), "SH bands L (l < L; 3 bands = the survey's 9 coefficients)")
    window: str = param("none", String(WINDOWS), "SH windowing against ringing: none, hann, lanczos, sloan")


# ------------------------------------------------------------------------------------ windows

def window_coeffs(window: str, bands: int, lam: float = 0.0, dtype: torch.dtype = F64) -> torch.Tensor:
    """The per-band window ``h_l``, l = 0 .. bands - 1 (module docstring), ``[bands]``.

    ``lam`` is the Laplacian weight of ``sloan`` (see :func:`sloan_lambda`), ignored otherwise.
    """
    l = torch.arange(bands, dtype=F64)
    if window == "none":
        h = torch.ones(bands, dtype=F64)
    elif window == "hann":
        h = 0.5 * (1.0 + torch.cos(math.pi * l / bands))
    elif window == "lanczos":
        x = math.pi * l / bands
        h = torch.where(l == 0, torch.ones_like(x), torch.sin(x) / x.clamp(min=1e-300))
    elif window == "sloan":
        h = 1.0 / (1.0 + float(lam) * (l * (l + 1)) ** 2)
    else:
        raise ValueError(f"unknown window {window!r}; known: {', '.join(WINDOWS)}")
    return h.to(dtype)


_GRID: dict[str, torch.Tensor] = {}


def _check_grid() -> tuple[torch.Tensor, float]:
    """Where ``sloan`` looks for the minimum first: ``[K, 3]`` world directions (48 x 96 Gauss-Legendre
    x uniform) and the grid step (radians)."""
    if "dirs" not in _GRID:
        _GRID["dirs"] = sphere_quadrature(48, 96)[0]
    return _GRID["dirs"], math.pi / 48


def _band_values(e: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """``[L, K, C]``: band l's part ``sum_m e_lm Y_lm`` of ``e`` ``[L**2, C]`` at ``dirs`` ``[K, 3]``."""
    bands = math.isqrt(e.shape[0])
    y = sh_eval(dirs, bands)
    return torch.stack([y[:, l * l:(l + 1) ** 2] @ e[l * l:(l + 1) ** 2] for l in range(bands)])


def _patches(centres: torch.Tensor, step: float, n: int = 9) -> torch.Tensor:
    """``[P * n * n, 3]``: an n x n patch of half width ``step`` in the tangent plane of each centre."""
    helper = torch.where(centres[:, 1:2].abs() < 0.9, torch.tensor([0.0, 1.0, 0.0], dtype=F64),
                         torch.tensor([1.0, 0.0, 0.0], dtype=F64))
    t = torch.linalg.cross(helper, centres)
    t = t / torch.linalg.vector_norm(t, dim=-1, keepdim=True)
    b = torch.linalg.cross(centres, t)
    off = torch.linspace(-step, step, n, dtype=F64)
    u, v = torch.meshgrid(off, off, indexing="ij")
    p = centres[:, None, :] + u.reshape(1, -1, 1) * t[:, None, :] + v.reshape(1, -1, 1) * b[:, None, :]
    return p.reshape(-1, 3)


def sloan_lambda(irradiance_coeffs: torch.Tensor, steps: int = 30) -> float:
    """The smallest Laplacian weight ``lambda`` (module docstring, ``sloan``) for which the windowed
    irradiance ``sum_lm h_l e_lm Y_lm`` of every channel is >= 0 at the check directions.

    The check directions: the 48 x 96 grid, then (a second round) also a 9 x 9 patch of one grid
    step about each of the 8 lowest grid points of every channel at the first round's lambda.

    Args:
        irradiance_coeffs: ``[L**2, C]`` unwindowed irradiance coefficients ``A^_l L_lm`` (world).
        steps: bisection steps in log lambda between 1e-8 and 1e4 (30: lambda to a factor 1 + 3e-8).

    Returns:
        lambda (0.0 when the unwindowed irradiance is already non-negative there).
    """
    e = irradiance_coeffs.to(F64)
    bands = math.isqrt(e.shape[0])
    if bands == 1:
        return 0.0
    grid, step = _check_grid()
    V = _band_values(e, grid)                                      # [L, K, C]

    def value(V, lam):
        return torch.einsum("l,lkc->kc", window_coeffs("sloan", bands, lam), V)

    def bisect(V) -> float:
        if bool((value(V, 0.0) >= 0).all()):
            return 0.0
        lo, hi = math.log(1e-8), math.log(1e4)
        if not bool((value(V, math.exp(hi)) >= 0).all()):      # a DC of zero: the strongest window
            return math.exp(hi)
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            if bool((value(V, math.exp(mid)) >= 0).all()):
                hi = mid
            else:
                lo = mid
        return math.exp(hi)

    lam = bisect(V)
    lowest = torch.topk(-value(V, lam), min(8, grid.shape[0]), dim=0).indices.reshape(-1).unique()
    fine = _patches(grid[lowest], step)
    return bisect(torch.cat([V, _band_values(e, fine)], dim=1))


# ----------------------------------------------------------------------- the quadratic form

def _basis_quadratic_forms() -> torch.Tensor:
    """``[9, 4, 4]`` float64 symmetric Q_i with ``Y_i(n) = n_h^T Q_i n_h`` for unit world n,
    ``n_h = (x, y, z, 1)`` (module docstring's band-2 forms, this module's axes)."""
    c1 = math.sqrt(3.0 / (4 * math.pi))
    k = math.sqrt(15.0 / (4 * math.pi))
    k0 = math.sqrt(5.0 / (16 * math.pi))
    Q = np.zeros((9, 4, 4))
    X, Y, Z, W = 0, 1, 2, 3

    def sym(i, a, b, v):
        Q[i, a, b] += v / 2
        Q[i, b, a] += v / 2

    Q[0, W, W] = 0.5 / math.sqrt(math.pi)
    sym(1, X, W, c1)                       # Y_1,-1 = c x
    sym(2, Y, W, c1)                       # Y_1,0  = c y
    sym(3, Z, W, c1)                       # Y_1,1  = c z
    sym(4, Z, X, k)                        # Y_2,-2 = k z x
    sym(5, X, Y, k)                        # Y_2,-1 = k x y
    Q[6, Y, Y] = 3 * k0                    # Y_2,0  = k0 (3 y^2 - 1)
    Q[6, W, W] = -k0
    sym(7, Y, Z, k)                        # Y_2,1  = k y z
    Q[8, Z, Z] = k / 2                     # Y_2,2  = k/2 (z^2 - x^2)
    Q[8, X, X] = -k / 2
    return torch.as_tensor(Q, dtype=F64)


def quadratic_form(irradiance_coeffs: torch.Tensor) -> torch.Tensor:
    """[65]'s matrices ``M_c`` ``[C, 4, 4]`` (float64, symmetric) with ``E_c(n) = n_h^T M_c n_h``.

    Args:
        irradiance_coeffs: ``[9, C]`` world-frame irradiance coefficients ``e_lm = h_l A^_l L_lm``.
    """
    e = irradiance_coeffs.to(F64)
    if e.shape[0] != 9:
        raise ValueError(f"the quadratic form is for 3 bands (9 coefficients), got {e.shape[0]}")
    return torch.einsum("ic,ijk->cjk", e, _basis_quadratic_forms())


def irradiance_quadratic(M: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """``E_c(n) = n_h^T M_c n_h``: ``M`` ``[C, 4, 4]``, unit world ``normals`` ``[N, 3]`` -> ``[N, C]``
    in the normals' dtype."""
    n = normals
    nh = torch.cat([n, torch.ones_like(n[:, :1])], dim=-1)
    return torch.einsum("nj,cjk,nk->nc", nh, M.to(n.dtype), nh)


def irradiance_zonal(coeffs: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
    """``E(n) = sum_i e_i Y_i(n)``: ``coeffs`` ``[L**2, C]`` irradiance coefficients, world ``normals``
    ``[N, 3]`` -> ``[N, C]`` in the normals' dtype."""
    bands = math.isqrt(coeffs.shape[0])
    return sh_eval(normals, bands) @ coeffs.to(normals.dtype)


def irradiance(state: dict, normals: torch.Tensor) -> torch.Tensor:
    """The technique's E at world unit ``normals`` ``[N, 3]`` -> ``[N, 3]`` (normals' dtype): the quadratic
    form for 3 bands, the zonal evaluation otherwise. No clamping."""
    if state["bands"] == 3:
        return irradiance_quadratic(state["M"], normals)
    return irradiance_zonal(state["coeffs"], normals)


def negative_fraction(state: dict, gbuffer) -> float:
    """The fraction of the G-buffer's foreground pixels (front-facing ones, those the technique shades)
    whose irradiance E(n) is negative in at least one channel, n the hemisphere rule's normal
    (``[N, 3]`` world): the ringing the technique leaves in the image (nothing is clamped)."""
    px = gbuffer.pixels()
    ok = front_facing(px.geometric_normal, px.view)
    if int(ok.sum()) == 0:
        return 0.0
    E = irradiance(state, pixel_frame(px).n[ok])
    return float((E < 0).any(-1).double().mean())


# --------------------------------------------------------------------------------- technique

@register("sh_irradiance")
class SHIrradiance(Technique):
    """the environment projected onto SH, convolved with the clamped cosine (A^_l), evaluated per pixel at the
    normal (the 4x4 quadratic form for 9 terms), times k_d/pi"""
    survey = "§7.4.1 [65] (Eq. 38-40)"
    capabilities = frozenset({"diffuse", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "bands"
    needs = SHADING_CHANNELS
    probes = ("lambert_sphere_studio", "textured_lambert_sphere_studio", "lambert_sphere_studio_point",
              "lambert_sphere_sky", "lambert_sphere_sh_random")
    unsupported = ("phong_spheres_sky", "diffuse_corner")
    # (the first setting is the one the dynamic-scene checks use: 1 band would not see a turned map)
    extremes = ({"window": "none"}, {"bands": 1}, {"bands": 5}, {"bands": 3, "window": "hann"}, {"bands": 3, "window": "lanczos"},
                {"bands": 3, "window": "sloan"}, {"bands": 5, "window": "sloan"})
    invalid = ({"bands": 0}, {"bands": 6}, {"window": "gaussian"})

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"lambert"}) or environment_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"bands": L, "A": [L] float64}``: the clamped-cosine eigenvalues A^_l (parameters only)."""
        L = self.params.bands
        return {"bands": L, "A": zonal_convolution_coeffs(L)}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"L"`` ``[L**2, 3]`` (radiance SH, world), ``"window"`` ``[L]`` (h_l), ``"lambda"``
        (sloan's weight, else 0), ``"coeffs"`` ``[L**2, 3]`` (irradiance coefficients h_l A^_l L_lm) and,
        for 3 bands, ``"M"`` ``[3, 4, 4]`` (E_c = n_h^T M_c n_h, world); all float64."""
        L = state["bands"]
        radiance = environment_sh(scene, L)                                       # [L^2, 3] float64
        band = band_of_index(L)
        e = radiance * state["A"].to(F64)[band][:, None]
        lam = sloan_lambda(e) if self.params.window == "sloan" else 0.0
        h = window_coeffs(self.params.window, L, lam)
        coeffs = e * h[band][:, None]
        out = {**state, "L": radiance, "window": h, "lambda": float(lam), "coeffs": coeffs}
        if L == 3:
            out["M"] = quadratic_form(coeffs)
        return out

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_d/pi E(n)`` (+ exact delta lights) per
        foreground pixel (normals ``[N, 3]`` world); E unclamped."""
        n = pixel_frame(gbuffer.pixels()).n
        return diffuse_image(gbuffer, scene, irradiance(state, n))
