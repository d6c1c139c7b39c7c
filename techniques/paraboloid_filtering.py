"""paraboloid_filtering: Phong environment maps filtered with shift-invariant 2D kernels on dual
paraboloid maps (survey §7.4.2, Kautz, Vázquez, Heidrich, Seidel [39]; the prefiltered map of Eq. 22
with the Phong lobe of Eq. 19, the diffuse map of Eq. 18).

The Phong lobe is a radially symmetric kernel on the sphere, so the prefiltered map
Q_N(r) = integral (N+1)/(2 pi) max(r.l, 0)^N L_in(l) dl (Eq. 22, the lobe normalised) is a spherical
convolution. [39] does it with the imaging subset's shift-invariant 2D convolution on a dual
paraboloid map [28], which is conformal: a small circle on the sphere maps to a circle whose image
radius grows with the distance d from the map's centre by (1 + d^2) / 2 (the square root of the
Jacobian dw = 4 / (1 + d^2)^2 dx dy), from 1/2 at the centre to 1 at the rim: a ratio of 2. So each
face is filtered twice, with the lobe's footprint at the centre (kernel S) and at the rim (kernel L,
S stretched 2x), and the two results are blended per texel by d^2:
Q = (1 - d^2) Q_S + d^2 Q_L (0 % of L at the centre, 25 % at d = 0.5, 100 % at the rim), which is
exactly a linear interpolation of the kernel radius r_S (1 + d^2) that the Jacobian asks for.

Steps (protocol: ``reads = {materials}``, ``react_reads = {lights}``):

* precompute (materials only): for every distinct constant exponent N of the scene's ``phong``
  materials a *level*: the filtering resolution R_f (``resolution`` R halved until the
  large kernel's radius fits in ``kernel_radius`` texels; [39] filters a downsampled map for small
  exponents, i.e. wide kernels), the two normalised kernels ``[2 m + 1, 2 m + 1]`` (weights sum to 1:
  a constant map stays constant) and the blend weights d^2 of the R_f x R_f texels.
  Kernel S at image offset D (image units, the disc is [-1, 1]^2): the lobe at the angle theta with
  tan(theta / 2) = |D| (exact at the map's centre) times the Jacobian 4 / (1 + |D|^2)^2, averaged
  over 4 x 4 sub-samples of each texel, cut where the lobe leaves ``truncation`` of its power outside
  (cos theta < truncation^(1/(N+1))); kernel L(D) = S(D / 2).
* react (the environment): resample the environment into two extended paraboloid images (the R_f x
  R_f face plus a margin of m texels on each side, where the parabolic formula continues onto the
  other hemisphere, so the kernels near the rim read the true neighbours instead of a border rule;
  each texel the Jacobian-weighted mean of ``env.lookup`` over sub-samples), filter each face with
  both kernels by ``kornia.filters.filter2d`` (``padding='valid'``: the margin is real data),
  blend by d^2 (clamped to [0, 1]; texels outside the disc hold the continuation, read only by the
  bilinear lookup at the rim). World frame, float32 (the map's front face holds z >= 0). The diffuse
  part's irradiance E(n) (Eq. 18) is the 9-term SH irradiance of §7.4.1 [65]
  (:func:`shadelab.lighting.sh.sh_project_envmap`, :func:`~shadelab.lighting.sh.irradiance_from_sh`),
  the survey's dynamic-lighting diffuse method: the same filtering with the cosine (the N = 1 lobe,
  E = pi Q_1) is far from shift-invariant (measured relative RMS error 26 % on the studio map at the
  default parameters, against about 1 % for 9 SH terms).
* shade (per foreground pixel, the hemisphere rule's normal n, view v, r_v = 2 (n.v) n - v, world):
  L = k_d/pi E(n) + k_s Q_N(r_v) for ``phong``, k_d/pi E(n) for ``lambert``, bilinear lookups
  (:func:`shadelab.lighting.parameterizations.paraboloid_lookup`), plus point and directional lights
  exactly (:func:`techniques.common.direct_delta`).

Approximations, stated: (1) the shift-invariant kernel: exact only at the centre (S) and, to first
order in the kernel's size, at the rim (L); between them the d^2 blend of two images is not the
image of the interpolated kernel, and wide lobes are not circles of one radius on the map (the
rim's footprint is lopsided); the error grows with the lobe's width (small N) and toward the rim
(the tests and scripts/repro_paraboloid_filtering.py measure it); (2) the downsampled filtering
level and the bilinear lookup (the ``resolution`` knob); (3) the truncation (renormalised);
(4) the diffuse irradiance from 3 SH bands (§7.4.1's ~1 % error); (5) Eq. 22's lobe hemisphere r.l > 0 instead of the surface's n.l > 0 (env_phong's bias: k_s instead
of k_s A(theta_v) under uniform light), and no self-shadowing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import kornia.filters
import torch

from shadelab.lighting.parameterizations import paraboloid_lookup, paraboloid_unproject
from shadelab.lighting.sh import irradiance_from_sh, sh_project_envmap
from shadelab.schema import Integer, Number, String

from . import _envphong as EL
from . import _envspec as PF
from .common import (
    environment_of,
)
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["SH_BANDS", "VARIANTS", "ParaboloidFiltering", "filter_level", "level_plan", "resample_extended"]

F64 = torch.float64
F32 = torch.float32
#: ``blend``: the survey's d^2 blend of both kernels; ``small`` / ``large``: one kernel alone.
VARIANTS = ("blend", "small", "large")
#: SH bands of the diffuse part's irradiance (§7.4.1 [65]: 3 bands, 9 coefficients).
SH_BANDS = 3
#: Sub-samples per texel side in the kernel weights.
KERNEL_SUB = 4


@dataclass(frozen=True)
class Params:
    resolution: int = param(64, Integer(ge=4, le=1024), "R texels per side of each paraboloid face "
                            "(the finest filtering level)")
    kernel_radius: int = param(16, Integer(ge=2, le=128), "the largest kernel radius in texels (the 2D "
                               "filter's size limit): a wider lobe filters the map downsampled by 2^k")
    truncation: float = param(1e-4, Number(gt=0, le=0.1), "fraction of the lobe's power left outside "
                              "the kernels (then renormalised)")
    variant: str = param("blend", String(VARIANTS), "blend (d^2, the survey), small or large kernel alone")


def _support_tan_half(exponent: float, truncation: float) -> float:
    """tan(alpha / 2) of the lobe's support cone: the power outside it, cos^(N+1) alpha, is
    ``truncation``."""
    cos_s = float(truncation) ** (1.0 / (float(exponent) + 1.0))
    alpha = math.acos(max(-1.0, min(1.0, cos_s)))
    return math.tan(alpha / 2.0)


def _kernel(exponent: float, cos_s: float, radius: int, h: float, stretch: float) -> torch.Tensor:
    """``[2 radius + 1, 2 radius + 1]`` float64 kernel, normalised to sum 1: the Phong lobe's image
    at the paraboloid's centre, stretched by ``stretch`` (1: kernel S, 2: kernel L), on texels of
    size ``h`` (image units), each the mean of KERNEL_SUB^2 sub-samples."""
    n = float(exponent)
    k = (torch.arange(KERNEL_SUB, dtype=F64) + 0.5) / KERNEL_SUB - 0.5
    i = torch.arange(-radius, radius + 1, dtype=F64)
    off = (i[:, None] + k[None, :]).reshape(-1) * h / stretch                 # [(2r+1) * sub]
    dy, dx = torch.meshgrid(off, off, indexing="ij")
    r2 = dx * dx + dy * dy
    cos = (1.0 - r2) / (1.0 + r2)
    w = torch.where(cos >= cos_s, cos.clamp(min=0.0) ** n * 4.0 / (1.0 + r2) ** 2, torch.zeros_like(cos))
    s = 2 * radius + 1
    w = w.reshape(s, KERNEL_SUB, s, KERNEL_SUB).mean(dim=(1, 3))
    total = w.sum()
    if not total > 0:                                # a lobe far below a sub-sample: the identity
        w = torch.zeros(s, s, dtype=F64)
        w[radius, radius] = 1.0
        return w
    return w / total


def level_plan(exponent: float, resolution: int, kernel_radius: int = 16, truncation: float = 1e-4) -> dict:
    """The filtering level of one exponent (geometry of the map and kernels only; no environment).

    Returns ``{"exponent": N, "resolution": R_f, "margin": m, "small": [2 m_S + 1]^2, "large":
    [2 m + 1]^2 (float64 kernels, each summing to 1), "weight": [R_f, R_f] float64 d^2 clamped to
    [0, 1] (the share of L per texel)}``. R_f = R >> k for the least k with the large kernel's radius
    ``ceil(tan(alpha / 2) R_f) <= kernel_radius`` (but R_f >= min(R, 4)); radii above
    ``kernel_radius`` (only at that floor) are clipped (more truncation, renormalised).
    """
    n = float(exponent)
    t = _support_tan_half(n, truncation)
    cos_s = float(truncation) ** (1.0 / (n + 1.0))
    res = int(resolution)
    floor = min(res, 4)
    while res // 2 >= floor and math.ceil(t * res) + 1 > kernel_radius:
        res //= 2
    h = 2.0 / res
    m_large = min(int(kernel_radius), math.ceil(t * res) + 1)
    m_small = min(m_large, math.ceil(t * res / 2.0) + 1)
    c = (torch.arange(res, dtype=F64) + 0.5) * h - 1.0
    weight = (c[None, :] ** 2 + c[:, None] ** 2).clamp(max=1.0)
    return {"exponent": n, "resolution": res, "margin": m_large,
            "small": _kernel(n, cos_s, m_small, h, 1.0), "large": _kernel(n, cos_s, m_large, h, 2.0),
            "weight": weight}


def resample_extended(env, resolution: int, margin: int, supersample: int = 0) -> torch.Tensor:
    """The environment in two extended paraboloid images ``[2, 3, R + 2 m, R + 2 m]`` float32
    (front z >= 0, back z < 0; channels first, for the 2D filters), world frame.

    The central R x R texels are the faces of :func:`shadelab.lighting.parameterizations.paraboloid_direction`
    (x = 2 s - 1 to the right, y = 1 - 2 t up, texel centres at st = (col + 1/2) / R); the margin
    continues the parabolic formula (d^2 > 1: the other hemisphere). Each texel is the mean of
    ``env.lookup`` over ``supersample^2`` stratified sub-samples weighted by the Jacobian
    4 / (1 + rho^2)^2 (0: :func:`techniques._envspec.auto_supersample`).
    """
    r, m = int(resolution), int(margin)
    sub = PF.auto_supersample(env, "paraboloid", r) if int(supersample) == 0 else int(supersample)
    h = 2.0 / r
    p = r + 2 * m
    k = (torch.arange(sub, dtype=F64) + 0.5) / sub
    pos = (torch.arange(p, dtype=F64)[:, None] - m + k[None, :]).reshape(-1) * h     # [p * sub]
    x = (-1.0 + pos)[None, :]
    y = (1.0 - pos)[:, None]
    x, y = torch.broadcast_tensors(x, y)                                                # [p sub, p sub]
    r2 = x * x + y * y
    jac = (4.0 / (1.0 + r2) ** 2).reshape(p, sub, p, sub)
    wsum = jac.sum(dim=(1, 3))
    faces = []
    for sign in (1.0, -1.0):
        d = paraboloid_unproject(x, y, sign, r2)                                          # unit for every rho
        vals = env.lookup(d).to(F64).reshape(p, sub, p, sub, 3)
        faces.append((vals * jac[..., None]).sum(dim=(1, 3)) / wsum[..., None])
    return torch.stack(faces, 0).permute(0, 3, 1, 2).to(F32).contiguous()


def _filter(img: torch.Tensor, kernel: torch.Tensor, margin: int) -> torch.Tensor:
    """``img [2, 3, R + 2 margin, ...]`` correlated with a ``[2 k + 1]^2`` kernel (k <= margin), 'valid'
    padding: ``[2, 3, R, R]`` (the kernel is symmetric: correlation = convolution)."""
    k = (kernel.shape[-1] - 1) // 2
    cut = margin - k
    src = img[:, :, cut:img.shape[2] - cut, cut:img.shape[3] - cut] if cut else img
    return kornia.filters.filter2d(src, kernel.to(img.dtype)[None], padding="valid")


def filter_level(level: dict, extended: torch.Tensor, variant: str = "blend") -> torch.Tensor:
    """One exponent's filtered dual paraboloid ``[2, R_f, R_f, 3]`` float32 (world frame) from the
    environment resampled by :func:`resample_extended` at ``level["resolution"]`` with at least
    ``level["margin"]`` texels of margin (a larger margin is cropped)."""
    m = level["margin"]
    extra = (extended.shape[-1] - level["resolution"]) // 2 - m
    if extra:
        extended = extended[:, :, extra:extended.shape[2] - extra, extra:extended.shape[3] - extra]
    if variant == "small":
        out = _filter(extended, level["small"], m)
    elif variant == "large":
        out = _filter(extended, level["large"], m)
    else:
        w = level["weight"].to(extended.dtype)
        out = (1.0 - w) * _filter(extended, level["small"], m) + w * _filter(extended, level["large"], m)
    return out.permute(0, 2, 3, 1).contiguous()


@register("paraboloid_filtering")
class ParaboloidFiltering(Technique):
    """Phong environment maps by shift-invariant 2D filtering of dual paraboloid maps with the lobe's smallest and
    largest footprint, blended by d^2; redone per environment"""
    survey = "§7.4.2 [39] (Eq. 18, 19, 22)"
    capabilities = frozenset({"certain_isotropic", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"materials"})
    needs = SHADING_CHANNELS
    probes = ("phong_sphere_studio", "phong_spheres_sky", "textured_lambert_sphere_studio")
    unsupported = ("phong_textured_exponent_sky", "ward_sphere_sky", "blinn_phong_teapot", "mirror_sphere_sky")
    extremes = ({"resolution": 4}, {"resolution": 4, "kernel_radius": 2, "variant": "small"},
                {"resolution": 128, "kernel_radius": 32, "truncation": 1e-6, "variant": "large"})

    def supports(self, scene) -> str | None:
        return EL.lobe_reason(scene, "phong", "paraboloid_filtering")

    def precompute(self, scene) -> dict:
        """From the materials alone: ``{"exponents": [K] float64, "levels": [level_plan(N) for the K
        exponents]}`` (kernels and d^2 weights, image space)."""
        p = self.params
        exps = EL.constant_exponents(scene, "phong")
        levels = [level_plan(n, p.resolution, p.kernel_radius, p.truncation) for n in exps]
        return {"exponents": torch.tensor(exps, dtype=F64), "levels": levels}

    def react(self, scene, state: dict) -> dict:
        """From the environment: the state plus ``"maps"``, one ``[2, R_f, R_f, 3]`` float32 world-frame
        dual paraboloid per level (the environment resampled once per filtering resolution, with the
        largest margin its levels need), and ``"sh": [SH_BANDS^2, 3]`` float64 world-frame radiance
        coefficients (the diffuse part)."""
        env = environment_of(scene)
        levels = state["levels"]
        margins: dict[int, int] = {}
        for lv in levels:
            margins[lv["resolution"]] = max(margins.get(lv["resolution"], 0), lv["margin"])
        extended = {r: resample_extended(env, r, m) for r, m in margins.items()}
        maps = [filter_level(lv, extended[lv["resolution"]], self.params.variant) for lv in levels]
        return {**state, "maps": maps, "sh": sh_project_envmap(env, SH_BANDS).to(F64)}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background: per foreground pixel
        (``[N, 3]`` world normals, views, mirrored views) k_d/pi E(n) + k_s Q_N(r_v)."""
        dtype = gbuffer.dtype
        maps = state["maps"]
        return EL.shade_lobes(
            gbuffer, scene, lambda n: irradiance_from_sh(state["sh"].to(dtype), n),
            lambda k, r: paraboloid_lookup(maps[k].to(dtype), r),
            [float(e) for e in state["exponents"].tolist()])
