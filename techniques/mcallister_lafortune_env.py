"""mcallister_lafortune_env: environment maps for the (anisotropic, shift-variant) Lafortune model
(survey §7.3.7, McAllister et al. [50]; Eq. 33-37).

The model (DESIGN.md's ``lafortune``, Eq. 33-35): f_r = k_d/pi + sum_i rho_i max(u_i . l, 0)^(n_i),
u_i = (c_x v_x, c_y v_y, c_z v_z) in the local frame (x the tangent, z the shading normal). Writing
u_i = s_i a_i (s_i = |u_i|, a_i unit, the "generalised mirror direction" r_w = o(v) of Eq. 35), lobe i
is rho_i s_i^(n_i) max(a_i . l, 0)^(n_i): a power-cosine lobe about a_i whose scale s_i^(n_i) comes
out of the integral exactly ("only k_s needs to be scaled to take the norm of o() into account") and
whose shape depends on n_i alone, so the maps are prefiltered per exponent only, whatever c.

Precompute (reads materials and lights): ``levels`` exponents geometric between the smallest and the
largest lobe exponent of the scene's materials (textured exponents: the texture's range; one level,
or equal ends: that one exponent, the geometric mean for one level and different ends), and for each
the normalised Phong-lobe map Q_N(a) = integral (N+1)/(2 pi) max(a.l, 0)^N L_in(l) dl over the lobe's
hemisphere; plus the irradiance map E(n) for k_d (Eq. 18). Maps in ``parameterization`` (default
``cube``) at ``resolution``, prefiltered by :mod:`techniques._envspec` (downsampled copy, sums
restricted to the lobe's support).

Per frame, per pixel (batched; the hemisphere rule's frame; all levels read by one bilinear lookup):

    L = k_d/pi E(n) + sum_i rho_i s_i^(n_i) max(n . a_i, 0) 2 pi/(n_i + 1) Q_(n_i)(a_i)     (Eq. 37)

with Q_(n_i) interpolated linearly in log N between the two bracketing levels (exponents outside the
levels clamp to the end maps; the 2 pi/(n_i + 1) uses the pixel's own n_i, so the interpolation acts
on the lobe's normalised shape only). This is how a spatially varying (textured) Lafortune exponent
is served. The (n . l) weight is moved out of the integral as (n . a_i), the cosine at the lobe's axis
(the survey's Eq. 36 writes (n . r_v); for off-specular lobes we take the lobe's own axis r_w = a_i,
where the lobe is centred): that is the approximation, and it over-estimates at normal view under
uniform light by (N+2)/(N+1) (+9 % at N = 10), and differs elsewhere as the cosine varies over the lobe
and the lobe is cut by the horizon. Point and directional lights beside the environment are added
exactly. No shadows.

Knob ``levels``: the number of prefiltered exponents. Nested refinements are 2, 3, 5, 9, 17 (each
halves the log-spacing, keeping the old levels); with a single constant exponent per lobe and
levels covering it exactly the interpolation error is 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.shading import front_facing
from shadelab.brdf.texture import value_range
from shadelab.schema import Integer

from . import _envphong as EL
from . import _envspec as PF
from ._chunk import block_size, chunked
from .common import (delta_lights, direct_delta, environment_of, environment_reason, models_of, object_groups,
                     pixel_frame)
from .registry import SHADING_CHANNELS, Technique, param, register

_LOG_MAX = 40.0          # the lafortune model caps s^n (a.l)^n at e^40; the same cap here


@dataclass(frozen=True)
class Params:
    levels: int = param(5, Integer(ge=1), "prefiltered exponents")
    resolution: int = param(32, Integer(ge=2), "map size per side")
    parameterization: str = param("cube", PF.PARAMETERIZATION, "map layout: latlong, cube, sphere, paraboloid")


def exponent_levels(lo: float, hi: float, levels: int) -> list[float]:
    """``levels`` exponents geometric from ``lo`` to ``hi`` (one: the geometric mean; lo == hi: [lo])."""
    if hi <= lo * (1 + 1e-12):
        return [float(lo)]
    if levels == 1:
        return [math.sqrt(lo * hi)]
    r = math.log(hi / lo)
    return [float(lo * math.exp(r * k / (levels - 1))) for k in range(levels)]


@register("mcallister_lafortune_env")
class McAllisterLafortuneEnv(Technique):
    """Lafortune-lobe environment maps: maps prefiltered for a set of exponents, lobe scale outside the integral,
    lookup along o(v), (n.l) moved out as (n.o); textured lobes interpolate between exponent levels"""
    survey = "§7.3.7 [50] (Eq. 33-37)"
    capabilities = frozenset({"certain_anisotropic", "shift_variant"})
    Params = Params
    knob = "levels"
    reads = frozenset({"materials", "lights"})
    needs = SHADING_CHANNELS + ("uv",)
    probes = ("lafortune_aniso_studio", "textured_lambert_sphere_studio")
    unsupported = ("phong_spheres_sky", "diffuse_corner")
    extremes = ({"levels": 1, "resolution": 2}, {"levels": 1, "resolution": 2, "parameterization": "latlong"},
                {"levels": 8, "resolution": 4, "parameterization": "paraboloid"})

    def supports(self, scene) -> str | None:
        reason = environment_reason(scene)
        if reason:
            return reason
        others = models_of(scene) - {"lafortune", "lambert"}
        if others:
            return f"needs lafortune (or lambert) materials; the scene has {', '.join(sorted(others))}"
        return None

    @staticmethod
    def exponent_range(scene) -> tuple[float, float] | None:
        lo, hi = math.inf, -math.inf
        for o in scene.objects:
            for lobe in o.material.lobes:
                a, b = value_range(lobe["n"])
                lo, hi = min(lo, a), max(hi, b)
        return None if lo > hi else (max(lo, 1e-3), max(hi, 1e-3))

    def precompute(self, scene) -> dict:
        """``{"parameterization", "resolution", "levels": [K] float64 exponents, "glossy": [*map, 3K]
        float64 (normalised lobe maps Q_N), "irradiance": [*map, 3] float64}`` (world frame)."""
        env = environment_of(scene)
        param = PF.canonical(self.params.parameterization)
        rng = self.exponent_range(scene)
        levels = exponent_levels(*rng, self.params.levels) if rng else []
        return {"parameterization": param, "resolution": self.params.resolution,
                "levels": torch.tensor(levels, dtype=torch.float64),
                "glossy": EL.phong_maps(env, levels, param, self.params.resolution) if levels else torch.zeros(0),
                "irradiance": EL.irradiance_map(env, param, self.params.resolution)}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background (world frame)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        param = state["parameterization"]
        frame = pixel_frame(px)
        v = px.view.to(dtype)
        wo = frame.to_local(v)                                                     # [N, 3] local
        irr = EL.lookup(param, state["irradiance"], frame.n, dtype)
        out = torch.zeros(px.count, 3, dtype=dtype)
        levels = state["levels"].to(dtype)
        K = int(levels.numel())
        log_lv = torch.log(levels) if K else None
        glossy = state["glossy"].to(dtype) if K else None
        for sel, model, P in object_groups(scene, px, dtype):
            idx = sel.nonzero().squeeze(1)
            lobed = model.key == "lafortune" and K
            L = P["lobes_n"].shape[1] if lobed else 0
            for s in chunked(idx.numel(), block_size(per_pixel=max(1, L))):
                ii = idx[s]
                acc = P["kd"][s] * (irr[ii] / math.pi)
                if lobed:
                    acc = acc + _lobes(param, glossy, log_lv, wo[ii], frame.t[ii], frame.b[ii], frame.n[ii],
                                       P["lobes_rho"][s], P["lobes_c"][s], P["lobes_n"][s])
                out[ii] = acc
        out = torch.where(front_facing(px.geometric_normal, v)[:, None], out, torch.zeros_like(out))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene).to(dtype)
        return px.scatter(out)


def _lobes(param: str, glossy: torch.Tensor, log_lv: torch.Tensor, wo: torch.Tensor, t: torch.Tensor,
           b: torch.Tensor, n: torch.Tensor, rho: torch.Tensor, c: torch.Tensor, ex: torch.Tensor) -> torch.Tensor:
    """The Lafortune lobes of one block of ``m`` pixels: ``[m, 3]`` = sum over lobes of
    |C_i wo|^(n_i) (2 pi / (n_i + 1)) (n . a_i) rho_i G(a_i; n_i), G the prefiltered glossy maps
    (``glossy`` ``[*map, 3 K]``, levels ``log_lv`` ``[K]``) read at the world lobe axis a_i and
    interpolated in log n between the two levels about n_i (:func:`techniques._envspec.lookup_slices`:
    only those two levels are read). ``wo``, ``t``, ``b``, ``n`` ``[m, 3]`` (local view; world frame),
    ``rho``, ``c`` ``[m, L, 3]``, ``ex`` ``[m, L, 1]`` or ``[m, L]``."""
    dtype = wo.dtype
    K = int(log_lv.numel())
    ex = ex[..., 0] if ex.dim() == 3 else ex                                       # [m, L]
    n_pix, L = ex.shape
    u = c * wo[:, None, :]                                                         # [m, L, 3]
    s = u.norm(dim=-1)
    tiny = torch.finfo(dtype).tiny
    a = u / s.clamp_min(tiny)[..., None]
    a_w = a[..., 0:1] * t[:, None] + a[..., 1:2] * b[:, None] + a[..., 2:3] * n[:, None]
    if K == 1:
        x = torch.zeros(n_pix * L, dtype=dtype)
    else:
        x = (torch.log(ex.clamp_min(tiny)) - log_lv[0]) / (log_lv[-1] - log_lv[0]) * (K - 1)
        x = x.clamp(0.0, K - 1.0).reshape(-1)
    q = PF.lookup_slices(param, glossy, a_w.reshape(-1, 3), x).reshape(n_pix, L, 3)
    scale = torch.exp((ex * torch.log(s.clamp_min(tiny))).clamp(max=_LOG_MAX))
    scale = torch.where(s > 0, scale, torch.zeros_like(scale))
    cos_out = a[..., 2].clamp(min=0.0)                                             # (n . a_i)
    lobe = (scale * cos_out * (2.0 * math.pi) / (ex + 1.0))[..., None] * q * rho
    return lobe.sum(dim=1)
