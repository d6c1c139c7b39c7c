"""sg_lighting: the environment as K spherical Gaussians (TECHNIQUES.md, "Beyond the survey"; issue 17):
Probulator's fits for the lighting, the SG-cosine convolution for irradiance, and Wang et al. 2009's
SG warp for the glossy GGX lobe. The SG algebra is :mod:`shadelab.lighting.sg`'s (its docstring cites
the sources and states every formula); this module wires it into the technique protocol.

The technique's two steps, as ``sh_irradiance`` does (the registry's ``precompute`` / ``react``):

* precompute (``reads`` = nothing): the lobe layout, a function of the parameters only: K = ``lobes``
  world axes on Probulator's spherical Fibonacci (Vogel) spiral, polar axis world +Y, one sharpness
  for all (``sharpness``; 0 means Probulator's rule lambda = K / 2, so 12 lobes at 6), and for
  ``cosine: exact`` the table of the exact SG-cosine convolution over t = mu . n (2049 entries);
* react (``react_reads`` = lights; re-run alone when the environment changes): the K x 3 amplitudes
  of the environment (its lat-long nodes with the exact integration weights of its bilinear
  reading, rotation and scale in), by ``fit``: ``naive`` (Probulator's projection), ``least_squares``
  (normal equations, solid-angle weighted) or ``nnls`` (non-negative least squares, scipy's
  Lawson-Hanson);
* shade, per foreground pixel, ``n`` the hemisphere rule's normal (world): ``k_d/pi E(n)`` with
  ``E(n) = sum_k a_k E_1(mu_k . n)`` (``cosine``: ``exact``, ``hill`` or ``sg``; :func:`shadelab.
  lighting.sg.irradiance`) for ``lambert`` and the diffuse part of ``ggx``; for ``ggx`` plus the glossy
  term ``k_s F(n.v) G1(v)^2 / (4 n.v) sum_k <warped NDF SG, G_k>`` (:func:`shadelab.lighting.sg.
  ggx_specular`); plus the scene's point and directional lights evaluated exactly
  (techniques.common.direct_delta, unshadowed). Pixels that see a triangle's back are 0. The kernel
  runs in blocks of pixels (:mod:`techniques._chunk`) through :func:`irradiance_block` (the ``exact``
  table read as one gather, the bits of :func:`shadelab.lighting.sg.irradiance`) and :func:`ggx_block`
  (:func:`shadelab.lighting.sg.ggx_specular`'s inner products from ``r . mu_k`` as ``[b, K]`` terms instead
  of ``[b, K, 3]`` products; float64 within 1e-12 of it, float32 within its rounding; issue 14).

Storage a shader needs per environment: K x 3 amplitudes. The axes and the sharpness are fixed by
``lobes`` (constants of the shader, shared by every environment), so at equal storage K lobes stand
against n^2 SH coefficients (``scripts/repro_sg_lighting.py``).

Approximations, stated: the lighting is the K-lobe fit (a smooth environment: a small sun is spread
over a lobe's width); ``hill`` and ``sg`` approximate the convolution (``exact`` is exact to its table,
1e-7 of a lobe's integral); the glossy lobe is Wang's one-SG NDF (2 / alpha^2, 1 / (pi alpha^2)),
warped about the reflected direction, with Fresnel, G1 and 1 / (4 n.v) taken at its axis and the lobe
integrated over the whole sphere (no horizon clipping); no shadows, no interreflections; the
hemisphere rule's ``n_g . l > 0`` condition is not applied inside the integrals. Irradiance is not
clamped (a least-squares fit may go negative; ``nnls`` cannot).

Figure 11: ``diffuse``, ``certain_isotropic`` (ggx), ``dynamic_lighting`` (a new environment re-runs
``react`` alone: one K x K solve), ``dynamic_objects`` (nothing depends on the geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.base import scalar
from shadelab.brdf.shading import front_facing
from shadelab.lighting import sg as SG
from shadelab.schema import Integer, Number, String

from ._chunk import block_size, chunked

from .common import (
    area_light_reason,
    delta_lights,
    direct_delta,
    environment_of,
    environment_reason,
    model_reason,
    object_groups,
    pixel_frame,
)
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["SGLighting", "MODELS", "irradiance", "irradiance_block", "ggx_block", "sharpness_of"]

F64 = torch.float64
MODELS = ("lambert", "ggx")


@dataclass(frozen=True)
class Params:
    lobes: int = param(12, Integer(ge=1, le=256), "K spherical Gaussian lobes (Probulator's default 12)")
    sharpness: float = param(0.0, Number(ge=0.0, le=1e4),
                             "lobe sharpness lambda; 0: Probulator's rule lambda = K / 2 (6 at 12 lobes)")
    fit: str = param("least_squares", String(SG.FITS), "the fit of the environment: naive, least_squares, nnls")
    cosine: str = param("exact", String(SG.IRRADIANCE_METHODS),
                        "the SG-cosine convolution: exact (tabulated), hill (Hill's fit), sg (cosine as one SG)")


def sharpness_of(params) -> float:
    """The lobes' sharpness: ``params.sharpness``, or Probulator's ``K / 2`` where it is 0."""
    return float(params.sharpness) if params.sharpness > 0 else SG.probulator_sharpness(params.lobes)


def irradiance(state: dict, normals: torch.Tensor) -> torch.Tensor:
    """The technique's E at unit world ``normals`` ``[N, 3]`` -> ``[N, 3]`` (normals' dtype), unclamped."""
    return SG.irradiance(normals, state["axes"], state["sharpness"], state["amplitudes"], state["cosine"],
                         state.get("table"))


def irradiance_block(state: dict, normals: torch.Tensor) -> torch.Tensor:
    """:func:`irradiance` for one block of pixels (``[b, 3]`` world normals -> ``[b, 3]``, their dtype),
    the ``exact`` table read as one gather of (entry, next entry) pairs instead of two advanced-indexing
    reads: the same arithmetic as :func:`shadelab.lighting.sg.irradiance` (the same bits); ``hill`` and
    ``sg`` are that function itself."""
    table = state.get("table")
    if state["cosine"] != "exact" or table is None:
        return irradiance(state, normals)
    dt = normals.dtype
    t = normals @ state["axes"].to(dt).T                                      # [b, K]
    size = table.shape[0]
    tab = table.to(dt)
    pairs = torch.stack([tab[:-1], tab[1:]], dim=1)                          # [size - 1, 2]
    u = t.clamp_(-1.0, 1.0).add_(1.0).mul_(0.5 * (size - 1))
    i0 = u.floor().clamp_(0, size - 2)
    f = u.sub_(i0)
    g = pairs.index_select(0, i0.long().reshape(-1)).view(*f.shape, 2)
    e1 = g[..., 0] * (1.0 - f) + g[..., 1] * f                               # SG._read_table's lerp
    return e1 @ state["amplitudes"].to(dt)


def ggx_block(normals: torch.Tensor, views: torch.Tensor, alpha: torch.Tensor, ks: torch.Tensor,
              f0: torch.Tensor, axes: torch.Tensor, sharpness: float, amplitudes: torch.Tensor) -> torch.Tensor:
    """:func:`shadelab.lighting.sg.ggx_specular` (the same arguments: ``[b, 3]`` world normals and views,
    ``alpha`` ``[b]``, ``ks``, ``f0`` ``[b, 3]``, the layout ``axes`` ``[K, 3]``, ``sharpness``, ``amplitudes``
    ``[K, 3]``; ``[b, 3]`` in the normals' dtype) without its ``[b, K, 3]`` temporaries: for unit mu_k the
    inner product's terms are functions of ``c = r . mu_k`` and ``|r|^2``, ``d^2 = lw^2 |r|^2 + ll^2 + 2 lw ll c``
    and ``|r - mu_k|^2 = |r|^2 + 1 - 2c`` (Wang et al. 2009, Eq. 6-7 as :func:`shadelab.lighting.sg.
    sg_inner_product` writes them), with c, d^2 and |r - mu_k|^2 formed in float64 from one ``[b, 3] @ [3, K]``
    product (so that the difference keeps its digits at the lobe's peak, and |r|^2 the rounding of the
    normalised r) and the rest in the normals' dtype, ``[b, K]``."""
    dt = normals.dtype
    nv = (normals * views).sum(-1).clamp(1e-6, 1.0)                           # [b]
    r = 2.0 * nv[:, None] * normals - views
    r = r / torch.linalg.vector_norm(r, dim=-1, keepdim=True)
    lam_h, amp = SG.ggx_ndf_sg(alpha.to(dt))
    lam_w = lam_h / (4.0 * nv)                                               # [b]
    ll = float(sharpness)
    r64, mu = r.to(F64), axes.to(F64)
    c = r64 @ mu.T                                                           # [b, K] float64
    rr = (r64 * r64).sum(-1, keepdim=True)                                   # |r|^2: 1 up to r's rounding
    lw = lam_w.to(F64)[:, None]
    d = (c * (2.0 * ll) * lw).add_(lw * lw * rr + ll * ll).clamp_min_(0.0).sqrt_().to(dt)
    diff2 = (rr + 1.0 - 2.0 * c).clamp_min_(0.0).to(dt)
    lw = lam_w[:, None]
    expo = diff2.mul_(-(lw * ll)).div_(d + lw + ll)                          # d - lw - ll, no cancellation
    small = d < 1e-8
    val = torch.where(small, torch.full_like(d, 2.0), torch.expm1(-2.0 * d).neg_().div_(torch.where(small, 1.0, d)))
    inner = expo.exp_().mul_(val).mul_((2.0 * math.pi) * amp[:, None])         # [b, K] <warped lobe, G_k>
    return SG.ggx_warped_weight(nv, alpha.to(dt), ks, f0, inner @ amplitudes.to(dt))


@register("sg_lighting")
class SGLighting(Technique):
    """the environment fitted by K spherical Gaussians (naive, least squares, NNLS); irradiance by the SG-cosine
    convolution, glossy GGX by Wang 2009's warped SG lobe"""
    survey = "beyond the survey: spherical Gaussians (Probulator; Wang et al. 2009)"
    # Figure 11: certain_isotropic (its GGX lobe) is not claimed at the defaults: relMSE 0.109 on
    # certain_isotropic/environment_ggx (`shadelab figure11 --compact`; bound 0.05) with 12 lobes; 48 lobes
    # reach 0.038 on the GGX spheres under the sky (configs/ci.yaml).
    capabilities = frozenset({"diffuse", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "lobes"
    needs = SHADING_CHANNELS
    probes = ("lambert_sphere_studio", "lambert_sphere_sky", "ggx_sphere_studio", "ggx_spheres_sky",
              "textured_lambert_sphere_studio", "lambert_sphere_studio_point")
    unsupported = ("rect_ground", "glossy_teapot_sky", "phong_spheres_sky", "ggx_sphere_rect")
    extremes = ({"fit": "least_squares"}, {"lobes": 1}, {"lobes": 48}, {"fit": "naive"}, {"fit": "nnls"},
                {"cosine": "hill"}, {"cosine": "sg"}, {"lobes": 6, "sharpness": 200.0})
    invalid = ({"lobes": 0}, {"fit": "genetic"}, {"cosine": "punctual"}, {"sharpness": -1.0})

    def supports(self, scene) -> str | None:
        return (area_light_reason(scene) and f"environment, point and directional lights only; "
                f"{area_light_reason(scene)}") or model_reason(scene, set(MODELS)) or environment_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"lobes", "sharpness", "cosine", "axes" [K, 3] float64 world, "table" [2049] float64 (exact)}``:
        the layout (parameters only)."""
        K, lam = self.params.lobes, sharpness_of(self.params)
        state = {"lobes": K, "sharpness": lam, "cosine": self.params.cosine, "axes": SG.fibonacci_axes(K)}
        if self.params.cosine == "exact":
            state["table"] = SG.cosine_table(lam)
        return state

    def react(self, scene, state: dict) -> dict:
        """Adds ``"amplitudes"`` ``[K, 3]`` float64: the environment's fit by ``fit`` (world frame)."""
        env = environment_of(scene)
        amps = SG.fit_envmap(env, state["axes"], state["sharpness"], self.params.fit)
        return {**state, "amplitudes": amps}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_d/pi E(n)`` (+ the warped GGX lobe for ggx, +
        exact delta lights) per foreground pixel (normals, views ``[N, 3]`` world)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n, v = frame.n.to(dtype), px.view.to(dtype)
        out = torch.zeros(px.count, 3, dtype=dtype)
        for sel, model, params in object_groups(scene, px, dtype):
            idx = sel.nonzero().squeeze(1)
            k = idx.numel()
            kd = params["kd"].to(dtype).expand(k, 3)
            if model.key == "ggx":
                alpha = scalar(params, "alpha").to(dtype).expand(k)
                ks, f0 = params["ks"].to(dtype).expand(k, 3), params["f0"].to(dtype).expand(k, 3)
            for s in chunked(k, block_size()):                   # [b, K] lobe terms a block
                ii = idx[s]
                ni = n[ii]
                value = kd[s] * irradiance_block(state, ni) / torch.pi
                if model.key == "ggx":
                    value = value + ggx_block(ni, v[ii], alpha[s], ks[s], f0[s], state["axes"], state["sharpness"],
                                              state["amplitudes"])
                out[ii] = value
        ok = front_facing(px.geometric_normal, px.view)
        out = torch.where(ok[:, None], out, torch.zeros((), dtype=dtype))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene)
        return px.scatter(out)
