"""split_sum: the split-sum approximation of image-based lighting (Karis 2013, "Real Shading in Unreal
Engine 4", SIGGRAPH course notes; Filament's IBL, Guy and Agopian, "Physically Based Rendering in
Filament", its image-based lights), for the lab's ``ggx`` material; TECHNIQUES.md, "Beyond the survey".

The model (DESIGN.md's ``ggx``): f_r = k_d/pi + k_s F(h.l) D(h) G1(l) G1(v) / (4 (n.l)(n.v)), Trowbridge-
Reitz D, the separable exact Smith G1, Schlick's F with ``f0``. Its specular radiance under an
environment L is split (Karis's "split sum") into two factors:

    integral L(l) f_s(l, v) (n.l) dl  ~=  LD(r_v, alpha) * integral f_s(l, v) (n.l) dl
                                       =  LD(r_v, alpha) * (f0 A(n.v, alpha) + B(n.v, alpha)),

with the Schlick split F = f0 (1 - Fc) + Fc, Fc = (1 - v.h)^5.

Precompute and reaction (the registry's two steps):

* precompute (``reads`` nothing: the DFG table depends on the parameters only): the DFG table
  ``[M, M, 2]`` (A, B), M = ``lut_resolution``, over (n.v, p) at texel centres ((i + 1/2)/M), p =
  sqrt(alpha) the perceptual roughness (Karis's and Filament's second axis: resolution where the
  table changes fastest). A = E[(1 - Fc) G1(l)], B = E[Fc G1(l)] over l = reflect(v, h) with h drawn
  from the lab's visible-normal sampler (:func:`shadelab.brdf.microfacet.square_to_ggx_visible`,
  Heitz 2018), whose reflected density D G1(v)/(4 n.v) turns f_s (n.l) / pdf into F G1(l) (lower
  variance than Karis's NDF sampling with its G_vis = G v.h/((n.h)(n.v))); l below the horizon adds
  0. ``samples`` Hammersley points per cell (deterministic quasi-Monte Carlo, Karis's choice). With
  the lab's own G the table is the exact directional albedo of the model: f0 A + B = albedo.
* react (``react_reads`` = lights: a new environment re-runs it alone, as the §7.4 techniques do):
  (1) the prefiltered chain: K cube maps of face sizes R, R/2, ... (R = ``resolution``, K =
  clamp(log2 R - 1, 2, 8): the coarsest face 4 texels for R >= 8). Level k holds

      LD_k(r) = integral L(l) D(h) (n.l)+ dl / integral D(h) (n.l)+ dl   with n = v = r,

  Karis's n = v = r assumption (the lobe is made radially symmetric about r), at alpha_k. The roughness
  of level k is Filament's mapping: lod / (K - 1) = p (2 - p) (``perceptualRoughnessToLod``), so
  alpha_k = p_k^2 with p_k = 1 - sqrt(1 - k/(K-1)): level 0 is alpha = 0, the map itself resampled
  solid-angle-correctly (:func:`techniques._envspec.resample`), level K-1 is alpha = 1. Each texel of
  levels >= 1 is importance-sampled with ``samples`` GGX normals (the VNDF sampler at v = n, which is
  the NDF sampler D(h)(n.h)), weighted by n.l as Karis's ``PrefilterEnvMap``, and read from the source
  as Filament's ``cmgen`` does: filtered importance sampling (Colbert and Krivanek 2007, GPU Gems 3
  ch. 20), each sample read trilinearly from a solid-angle-correct mip chain of a source cube map of
  the environment at level ``0.5 log2(Omega_s / Omega_p) + 1``, Omega_s = 1/(samples pdf(l)), pdf(l) =
  D(h)/4, Omega_p = 4 pi / (6 R_s^2). Filament's, not Karis's point-sampled sum, because at the default
  64 samples a small bright source (the sun of the sky probes) makes the point-sampled sum fireflies
  everywhere; the filtering trades that variance for a blur that shrinks as ``samples`` grows. Samples
  are Hammersley points shifted per texel by a seeded Cranley-Patterson rotation (float64, seed 0:
  deterministic). (2) the diffuse part, as Filament: 3-band SH of the environment
  (:func:`techniques.common.environment_sh`), irradiance E(n) by the clamped-cosine convolution
  (:func:`shadelab.lighting.sh.irradiance_from_sh`).

Shade, per foreground pixel (batched; n the hemisphere rule's normal, v the view, both world):
r_v = 2 (n.v) n - v, and

    L = k_d/pi E(n) + k_s LD(r_v, alpha) (f0 A(n.v, p) + B(n.v, p)),

LD read trilinearly (bilinear per cube face, linear in lod = (K-1) p (2 - p) between the two levels),
A, B bilinearly in the table (clamped to its texel centres); zero where the pixel sees a triangle's
back; point and directional lights beside the environment added exactly
(:func:`techniques.common.direct_delta`). ``lambert`` objects get the diffuse term alone. Every
parameter may be textured (alpha too: the chain is indexed by alpha per pixel).

``variant: multiscatter`` (Fdez-Agueera 2019, "A Multiple-Scattering Microfacet Model for Real-Time
Image-based Lighting", JCGT 8(1)): the specular term becomes
k_s [FssEss LD + Fms Ems E(n)/pi] with FssEss = f0 A + B, Ess = A + B, Ems = 1 - Ess, F_avg = f0 +
(1 - f0)/21, Fms = FssEss F_avg / (1 - Ems F_avg): the energy the single-scattering lobe loses is
returned, lit by the irradiance. Under a white furnace (L = 1, k_s = 1, f0 = 1, k_d = 0) it returns 1
where single scattering returns Ess (1 - ln 2 = 0.307 at alpha = 1 and normal view, 0.41 at n.v = 0.5;
0.69 at alpha = 0.5). The lab's reference is the single-scattering ``ggx`` model, so on scored scenes
this variant is brighter than the reference, by k_s Fms Ems E/pi: measured bias +6.2 % against -6.4 %
for the single variant on ggx_sphere_studio (relMSE 0.036 against 0.021), +2.4 % against -4.2 % on
ggx_spheres_sky (0.11 against 0.035) (scripts/repro_split_sum.py, 40x32, 512 spp).

Exactness and the two errors. Under a constant environment the split is exact (LD = L at every level,
f0 A + B the albedo): the image is the model's albedo times L up to the table's bilinear reading (worst
9e-4 of 2.4 at lut_resolution 32, 256 samples). In general two approximations add: the split itself (L
moved out of the integral as the lobe-weighted mean LD, with the D (n.l) weight instead of f_s (n.l))
and the n = v = r assumption (the lobe about r_v made radially symmetric, losing its stretching at
grazing view). :func:`two_error_values` separates them per pixel with slow oracles: (a) the exact
integral (:func:`oracle_exact`), (b) the split with a per-pixel exact prefilter, the pixel's true n
and v (:func:`oracle_split`), (b') the same with n = v = r (the chain's kernel, exact, without the
chain's discretisation), (c) split_sum itself. relMSE against the reference (noise subtracted; every
foreground pixel at 40x32, 512 spp, 2048 oracle samples per pixel; defaults resolution 32, samples 64,
lut_resolution 32; scripts/repro_split_sum.py):

=====================  ========  ==========  ===============  =============
scene                  (a)       (b) split   (b') n = v = r   (c) split_sum
=====================  ========  ==========  ===============  =============
ggx_sphere_studio      1.1e-5    0.0109      0.0204           0.0213
ggx_spheres_sky        5.3e-5    0.0052      0.0514           0.0345
=====================  ========  ==========  ===============  =============

(a) is the reference to its noise (the oracles are right); the split itself costs 0.005-0.011; the n =
v = r assumption is the larger error (as Karis's notes say), twice to ten times the split's; the
chain's blur (filtered sampling, trilinear reading) partly offsets it on the sky (c < b'). Precompute
(the DFG table) 0.03-0.06 s, reaction (chain and SH) 0.2-0.4 s at the defaults on these 64x32 maps
(one thread).

Knob: ``resolution`` (the level-0 face size; the level count grows with it). relMSE on
ggx_sphere_studio 0.058, 0.035, 0.021, 0.018 at R = 8, 16, 32, 64 and on ggx_spheres_sky 0.67, 0.11,
0.032, 0.029, then flat (0.018-0.019 and 0.029 at 128): the n = v = r floor. ``samples`` is not the
knob: its curve against the reference turns up at the end (sky: 0.029 at 256, 0.034 at 1024) because
the filtered sampling's blur, which shrinks as samples grow, offsets part of the n = v = r error; the
chain converges to its own kernel along ``samples`` (tested against the oracle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.base import schlick
from shadelab.brdf.microfacet import ggx_d, ggx_g1, square_to_ggx_visible
from shadelab.brdf.shading import front_facing
from shadelab.brdf.texture import sample_2d, texel_coordinate
from shadelab.geometry import sampling as S
from shadelab.lighting.parameterizations import cube_coords, cube_solid_angles, cube_texel_directions
from shadelab.lighting.sh import irradiance_from_sh
from shadelab.schema import Integer, String

from . import _envspec as PF
from .common import (
    delta_lights,
    direct_delta,
    environment_of,
    environment_reason,
    environment_sh,
    model_reason,
    object_groups,
    pixel_frame,
)
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["SplitSum", "VARIANTS", "dfg_table", "dfg_lookup", "chain_levels", "level_alphas",
           "lod_of_alpha", "source_mips", "source_lookup", "prefilter_level", "prefiltered_chain",
           "chain_lookup", "multiscatter_terms", "oracle_split", "oracle_exact", "two_error_values", "SEED"]

F64 = torch.float64
VARIANTS = ("single", "multiscatter")
#: The seed of the prefilter's per-texel Cranley-Patterson rotations.
SEED = 0
#: Samples held at once by the batched sums (memory bound, not a loop over texels).
_CHUNK = 1 << 19
#: The smallest alpha the samplers are run at (alpha = 0 is the mirror: level 0).
_ALPHA_MIN = 1e-4


@dataclass(frozen=True)
class Params:
    resolution: int = param(32, Integer(ge=2, le=512), "face size of the chain's level 0 (alpha = 0)")
    samples: int = param(64, Integer(ge=1, le=1 << 16), "GGX samples per prefiltered texel and per DFG cell")
    lut_resolution: int = param(32, Integer(ge=2, le=512), "DFG table size per side, over (n.v, sqrt(alpha))")
    variant: str = param("single", String(VARIANTS), "single (Karis) or multiscatter (Fdez-Aguera 2019)")


# ------------------------------------------------------------------------------------ samples

def _rotated(points: torch.Tensor, count: int, generator: torch.Generator) -> torch.Tensor:
    """``[count, n, 2]``: ``points`` shifted modulo 1 by one seeded random offset per row."""
    shift = torch.rand(count, 1, 2, dtype=F64, generator=generator)
    return torch.remainder(points[None] + shift, 1.0).clamp(max=1.0 - 1e-12)


# ------------------------------------------------------------------------------------ the DFG

def dfg_table(resolution: int, samples: int) -> torch.Tensor:
    """The DFG table ``[M, M, 2]`` float64: ``[j, i] = (A, B)`` at n.v = (i + 1/2)/M (columns) and
    p = sqrt(alpha) = (j + 1/2)/M (rows), A = E[(1 - Fc) G1(l)], B = E[Fc G1(l)] over ``samples``
    Hammersley visible normals (module docstring); local frame, v in the x-z plane."""
    m = int(resolution)
    c = (torch.arange(m, dtype=F64) + 0.5) / m
    p, mu = torch.meshgrid(c, c, indexing="ij")                       # rows: p, columns: n.v
    mu, alpha = mu.reshape(-1), (p * p).reshape(-1).clamp_min(_ALPHA_MIN)
    u = S.hammersley(int(samples))
    out = torch.zeros(mu.shape[0], 2, dtype=F64)
    step = max(1, _CHUNK // u.shape[0])
    for a in range(0, mu.shape[0], step):
        mc, ac = mu[a:a + step], alpha[a:a + step]
        k = mc.shape[0]
        wo = torch.stack([torch.sqrt(1 - mc * mc), torch.zeros_like(mc), mc], -1)
        wo_s = wo.repeat_interleave(u.shape[0], 0)
        al = ac.repeat_interleave(u.shape[0], 0)
        h = square_to_ggx_visible(u.repeat(k, 1), wo_s, al)
        vh = S.dot(wo_s, h).clamp_min(0.0)
        l = S.reflect(wo_s, h)
        ok = l[:, 2] > 0
        g = torch.where(ok, ggx_g1(torch.where(ok[:, None], l, wo_s), al), torch.zeros_like(vh))
        fc = (1.0 - vh) ** 5
        out[a:a + step] = torch.stack([(1 - fc) * g, fc * g], -1).reshape(k, -1, 2).mean(1)
    return out.reshape(m, m, 2)


def dfg_lookup(table: torch.Tensor, ndv: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """Bilinear (A, B) ``[N, 2]`` at ``ndv``, ``alpha`` ``[N]`` (clamped to the texel centres), in
    ``ndv``'s dtype."""
    m = table.shape[0]
    dtype = ndv.dtype
    x = texel_coordinate(ndv.clamp(0.0, 1.0), m)
    y = texel_coordinate(alpha.clamp(0.0, 1.0).sqrt(), m)
    return sample_2d(table.to(dtype), x, y).to(dtype)


# ------------------------------------------------------------------------------ the chain

def chain_levels(resolution: int) -> list[int]:
    """Face sizes of the chain: R, ceil(R/2), ... for K = clamp(floor(log2 R) - 1, 2, 8) levels."""
    r = int(resolution)
    k = min(8, max(2, int(math.floor(math.log2(r))) - 1))
    return [max(1, -(-r // (1 << i))) for i in range(k)]


def level_alphas(levels: int) -> torch.Tensor:
    """``[K]`` alpha_k = p_k^2, p_k = 1 - sqrt(1 - k/(K-1)) (Filament's lod = (K-1) p (2 - p) inverted)."""
    t = torch.arange(levels, dtype=F64) / max(levels - 1, 1)
    return (1.0 - torch.sqrt((1.0 - t).clamp_min(0.0))) ** 2


def lod_of_alpha(alpha: torch.Tensor, levels: int) -> torch.Tensor:
    """The chain's continuous level of ``alpha`` ``[N]``: (K-1) p (2 - p), p = sqrt(alpha), in [0, K-1]."""
    p = alpha.clamp(0.0, 1.0).sqrt()
    return ((levels - 1) * p * (2.0 - p)).clamp(0.0, levels - 1)


def source_mips(env, resolution: int) -> list[torch.Tensor]:
    """The source of the filtered importance sampling: the environment as a world-frame cube of face
    ``resolution`` (a power of two; solid-angle-correct, :func:`techniques._envspec.resample` with
    its automatic supersampling) and its mips down to 1 texel per face, each texel the solid-angle
    weighted mean of its 2 x 2 children. ``[[6, R_j, R_j, 3]]`` float64."""
    faces = PF.resample(env, "cube", int(resolution), 0).to(F64)
    mips = [faces]
    while mips[-1].shape[1] > 1:
        f = mips[-1]
        r = f.shape[1]
        w = cube_solid_angles(r)[..., None]
        fw = (f * w).reshape(6, r // 2, 2, r // 2, 2, 3).sum((2, 4))
        ws = w.reshape(6, r // 2, 2, r // 2, 2, 1).sum((2, 4))
        mips.append(fw / ws)
    return mips


def _face_read(faces: torch.Tensor, face: torch.Tensor, st: torch.Tensor) -> torch.Tensor:
    """Bilinear read (clamped to the face's edge texels) of ``faces`` ``[6, R, R, C]`` at cube
    coordinates ``(face [N], st [N, 2])`` (:func:`shadelab.lighting.parameterizations.cube_coords`),
    in ``st``'s dtype: :func:`cube_lookup` with the coordinates computed once for several levels."""
    r = faces.shape[1]
    x, y = texel_coordinate(st[:, 0], r), texel_coordinate(st[:, 1], r)
    return sample_2d(faces.to(st.dtype), x, y, layer=face)


def source_lookup(mips: list[torch.Tensor], dirs: torch.Tensor, lod: torch.Tensor) -> torch.Tensor:
    """Trilinear read of :func:`source_mips` at world ``dirs`` ``[N, 3]`` and continuous levels ``lod``
    ``[N]`` (clamped to the chain): ``[N, 3]`` float64."""
    return _trilinear(mips, dirs, lod, F64)


def _trilinear(levels: list[torch.Tensor], dirs: torch.Tensor, lod: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``[N, 3]`` in ``dtype``: bilinear per cube face in the two of ``levels`` (``[6, R_j, R_j, 3]``,
    finest first) around ``lod`` ``[N]`` (clamped to the chain), linear between them."""
    top = len(levels) - 1
    lod = lod.clamp(0.0, float(top))
    j0 = lod.floor().long().clamp(max=max(top - 1, 0))
    t = (lod - j0.to(lod.dtype)).clamp(0.0, 1.0)[:, None]
    face, st = cube_coords(dirs)
    st = st.to(dtype)
    out = torch.zeros(dirs.shape[0], 3, dtype=dtype)
    for j in range(max(top, 1)):
        sel = torch.nonzero(j0 == j).squeeze(1)
        if sel.numel() == 0:
            continue
        f, c = face[sel], st[sel]
        out[sel] = (1.0 - t[sel]) * _face_read(levels[j], f, c) + t[sel] * _face_read(levels[min(j + 1, top)], f, c)
    return out


def _source_resolution(env, resolution: int) -> int:
    """The source cube's face: a power of two near the environment's own texels (pi/(H-1) per row,
    a face of 90 degrees), at least ``resolution``'s, capped at 512."""
    want = max(int(resolution), int(math.ceil((env.height - 1) / 2)))
    return int(min(512, 1 << max(0, math.ceil(math.log2(max(want, 1))))))


def prefilter_level(mips: list[torch.Tensor], dirs: torch.Tensor, alpha: float, samples: int,
                    generator: torch.Generator) -> torch.Tensor:
    """Karis's ``PrefilterEnvMap`` with Filament's filtered reads: ``LD(r)`` ``[N, 3]`` float64 at world
    ``dirs`` ``[N, 3]`` (n = v = r), ``samples`` rotated Hammersley GGX normals per direction."""
    n = dirs.shape[0]
    u0 = S.hammersley(int(samples))
    s = u0.shape[0]
    omega_p = 4.0 * math.pi / (6.0 * mips[0].shape[1] ** 2)
    a = max(float(alpha), _ALPHA_MIN)
    out = torch.zeros(n, 3, dtype=F64)
    step = max(1, _CHUNK // s)
    for c in range(0, n, step):
        r = dirs[c:c + step]
        k = r.shape[0]
        u = _rotated(u0, k, generator).reshape(-1, 2)
        al = torch.full((k * s,), a, dtype=F64)
        z = torch.tensor([0.0, 0.0, 1.0], dtype=F64).expand(k * s, 3)
        h = square_to_ggx_visible(u, z, al)
        l = S.reflect(z, h)
        nl = l[:, 2].clamp_min(0.0)
        pdf = 0.25 * ggx_d(h, al)
        lod = 0.5 * torch.log2((1.0 / (s * pdf.clamp_min(1e-300))) / omega_p) + 1.0
        t, b = S.frame_from_axis(r)
        lw = S.from_local(l.reshape(k, s, 3), t[:, None], b[:, None], r[:, None]).reshape(-1, 3)
        ok = torch.nonzero(nl > 0).squeeze(1)
        rad = torch.zeros(k * s, 3, dtype=F64)
        rad[ok] = source_lookup(mips, lw[ok], lod[ok])
        w = nl.reshape(k, s, 1)
        out[c:c + step] = (rad.reshape(k, s, 3) * w).sum(1) / w.sum(1).clamp_min(1e-300)
    return out


def prefiltered_chain(env, resolution: int, samples: int, seed: int = SEED) -> dict:
    """``{"levels": [[6, R_k, R_k, 3]] float64, "alphas": [K] float64, "source": R_s}``: the chain of
    the module docstring (level 0 the map itself)."""
    sizes = chain_levels(resolution)
    alphas = level_alphas(len(sizes))
    rs = _source_resolution(env, sizes[0])
    mips = source_mips(env, rs)
    gen = torch.Generator().manual_seed(int(seed))
    levels = [PF.resample(env, "cube", sizes[0], 0).to(F64)]
    for k in range(1, len(sizes)):
        dirs = cube_texel_directions(sizes[k]).reshape(-1, 3)
        levels.append(prefilter_level(mips, dirs, float(alphas[k]), samples, gen).reshape(6, sizes[k], sizes[k], 3))
    return {"levels": levels, "alphas": alphas, "source": rs}


def chain_lookup(levels: list[torch.Tensor], dirs: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """``LD(dirs, alpha)`` ``[N, 3]`` in ``dirs``' dtype: bilinear per face in the two levels around
    :func:`lod_of_alpha`, linear between them."""
    return _trilinear(levels, dirs, lod_of_alpha(alpha, len(levels)), dirs.dtype)


def multiscatter_terms(f0: torch.Tensor, ab: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Fdez-Agueera 2019: ``(FssEss, Fms Ems)`` ``[N, 3]`` from ``f0`` ``[N, 3]`` and (A, B) ``[N, 2]``."""
    fss = f0 * ab[:, 0:1] + ab[:, 1:2]
    ess = (ab[:, 0:1] + ab[:, 1:2]).clamp(0.0, 1.0)
    ems = 1.0 - ess
    favg = f0 + (1.0 - f0) / 21.0
    fms = fss * favg / (1.0 - ems * favg).clamp_min(1e-6)
    return fss, fms * ems


# ------------------------------------------------------------------------------ the technique

@register("split_sum")
class SplitSum(Technique):
    """split-sum IBL: the environment prefiltered with the GGX lobe (n = v = r) into a roughness-indexed cube mip
    chain, times the DFG table over (n.v, alpha); SH diffuse"""
    survey = "beyond the survey: Karis 2013; Filament's IBL (Fdez-Aguera 2019 for multiscatter)"
    capabilities = frozenset({"certain_isotropic", "shift_variant", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "resolution"
    needs = SHADING_CHANNELS
    probes = ("ggx_sphere_studio", "ggx_spheres_sky")
    unsupported = ("rect_ground", "glossy_teapot_sky", "ward_sphere_sky")
    extremes = ({"resolution": 2, "samples": 1, "lut_resolution": 2},
                {"resolution": 8, "samples": 4, "lut_resolution": 4, "variant": "multiscatter"})

    def supports(self, scene) -> str | None:
        return environment_reason(scene) or model_reason(scene, ("ggx", "lambert"), "ggx (or lambert)")

    def precompute(self, scene) -> dict:
        """``{"dfg": [M, M, 2] float64}`` (parameters only)."""
        return {"dfg": dfg_table(self.params.lut_resolution, self.params.samples)}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"levels"`` (the chain, world cube maps float64), ``"alphas"`` ``[K]`` and ``"sh"``
        ``[9, 3]`` (the environment's radiance SH, world, float64)."""
        chain = prefiltered_chain(environment_of(scene), self.params.resolution, self.params.samples)
        return {**state, "levels": chain["levels"], "alphas": chain["alphas"], "sh": environment_sh(scene, 3)}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background (world frame)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n, v = frame.n.to(dtype), px.view.to(dtype)
        ndv = (n * v).sum(-1).clamp(0.0, 1.0)
        irr = irradiance_from_sh(state["sh"].to(dtype), n)
        out = torch.zeros(px.count, 3, dtype=dtype)
        multi = self.params.variant == "multiscatter"
        for sel, model, P in object_groups(scene, px, dtype):
            diffuse = P["kd"] * irr[sel] / math.pi
            if model.key == "lambert":
                out[sel] = diffuse
                continue
            alpha = P["alpha"][:, 0]
            r = S.reflect(v[sel], n[sel])
            ld = chain_lookup(state["levels"], r, alpha)
            ab = dfg_lookup(state["dfg"], ndv[sel], alpha)
            fss, fms_ems = multiscatter_terms(P["f0"], ab)
            spec = fss * ld
            if multi:
                spec = spec + fms_ems * irr[sel] / math.pi
            out[sel] = diffuse + P["ks"] * spec
        out = torch.where(front_facing(px.geometric_normal, v)[:, None], out, torch.zeros_like(out))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene).to(dtype)
        return px.scatter(out)


# ------------------------------------------------------------------------------ the oracles

def _pixel_lobe_samples(n, v, alpha, samples, generator):
    """Visible-normal samples about each pixel's (n, v): world ``l`` ``[P, S, 3]``, local ``l``,
    local ``wo`` ``[P, 3]``, the half vectors ``[P, S, 3]`` (local)."""
    p = n.shape[0]
    t, b = S.frame_from_axis(n)
    wo = S.to_local(v, t, b, n)
    wo = torch.cat([wo[:, :2], wo[:, 2:].clamp_min(1e-6)], -1)
    wo = wo / wo.norm(dim=-1, keepdim=True)
    u = _rotated(S.hammersley(samples), p, generator).reshape(-1, 2)
    wo_s = wo.repeat_interleave(samples, 0)
    al = alpha.repeat_interleave(samples, 0).clamp_min(_ALPHA_MIN)
    h = square_to_ggx_visible(u, wo_s, al)
    l = S.reflect(wo_s, h)
    lw = S.from_local(l.reshape(p, samples, 3), t[:, None], b[:, None], n[:, None])
    return lw, l.reshape(p, samples, 3), wo, h.reshape(p, samples, 3)


def oracle_split(env, n: torch.Tensor, v: torch.Tensor, alpha: torch.Tensor, samples: int = 4096,
                 nvr: bool = False, seed: int = 1) -> torch.Tensor:
    """The split's first factor computed per pixel, exactly (a slow oracle, quasi-Monte Carlo with
    ``samples`` rotated Hammersley visible normals): ``LD`` ``[P, 3]`` float64 for world ``n``, ``v``
    ``[P, 3]`` and ``alpha`` ``[P]``, the weight D(h) (n.l)+ of the chain's texels but with the pixel's
    true n and v (``nvr=False``: no n = v = r assumption; the VNDF's density is D(h) G1(v)/(4 n.v),
    proportional to D(h) for one pixel, so the weight is n.l), or with n = v = r_v (``nvr=True``: the
    chain's kernel itself, at the pixel's exact r_v and alpha, without the chain's discretisation)."""
    n, v = n.to(F64), v.to(F64)
    gen = torch.Generator().manual_seed(int(seed))
    if nvr:
        r = S.reflect(v, n)
        n, v = r, r
    lw, l, _, _ = _pixel_lobe_samples(n, v, alpha.to(F64), int(samples), gen)
    w = l[..., 2].clamp_min(0.0)
    rad = env.lookup(lw.reshape(-1, 3)).to(F64).reshape(lw.shape)
    return (rad * w[..., None]).sum(1) / w.sum(1, keepdim=True).clamp_min(1e-300)


def oracle_exact(env, n: torch.Tensor, v: torch.Tensor, params: dict, samples: int = 4096,
                 seed: int = 2) -> torch.Tensor:
    """The model's own specular integral ``integral L f_s (n.l) dl`` ``[P, 3]`` float64 per pixel (ggx,
    ``params`` ``{"alpha": [P], "f0": [P, 3]}``, k_s = 1), by ``samples`` visible normals: F(v.h) G1(l)
    L(l) averaged (l above the shading horizon). The reference of the two-error split."""
    gen = torch.Generator().manual_seed(int(seed))
    alpha = params["alpha"].to(F64)
    lw, l, wo, h = _pixel_lobe_samples(n.to(F64), v.to(F64), alpha, int(samples), gen)
    ok = l[..., 2] > 0
    al = alpha.clamp_min(_ALPHA_MIN).repeat_interleave(samples, 0)
    g = ggx_g1(torch.where(ok[..., None], l, h).reshape(-1, 3), al).reshape(ok.shape)
    vh = (wo[:, None, :] * h).sum(-1).clamp(0.0, 1.0)
    F = schlick(params["f0"].to(F64)[:, None, :].expand(-1, samples, 3).reshape(-1, 3), vh.reshape(-1))
    rad = env.lookup(lw.reshape(-1, 3)).to(F64)
    val = torch.where(ok.reshape(-1, 1), F * g.reshape(-1, 1) * rad, torch.zeros_like(rad))
    return val.reshape(-1, samples, 3).mean(1)


def two_error_values(scene, gb, image: torch.Tensor, pixels: int = 48, samples: int = 2048) -> dict:
    """The two-error split on ``pixels`` foreground pixels of ``gb`` (evenly spaced in the compacted
    order; a slow per-pixel oracle): ``{"index": [P] long (into ``gb.pixels()``), "exact", "split",
    "split_nvr", "split_sum": [P, 3] float64}`` with, per pixel, k_d/pi E(n) + k_s times

    - ``exact``: the model's specular integral (:func:`oracle_exact`), the reference's value;
    - ``split``: the split with a per-pixel exact prefilter, no n = v = r (:func:`oracle_split`), times
      the exact directional albedo (deterministic quadrature, :func:`shadelab.brdf.albedo.directional_albedo`);
    - ``split_nvr``: the same with n = v = r (the chain's kernel, exact, without its discretisation);

    E(n) exact (the clamped cosine summed over the environment, :func:`techniques._envspec.prefilter`),
    and ``split_sum``: ``image`` (the technique's ``[B, H, W, 3]``) at those pixels (its SH diffuse, chain
    and table). Only ``ggx`` and ``lambert`` objects; delta lights are not added (environment alone)."""
    from shadelab.brdf.albedo import directional_albedo

    px = gb.pixels()
    env = environment_of(scene)
    frame = pixel_frame(px)
    idx = torch.linspace(0, px.count - 1, min(int(pixels), px.count)).round().long().unique()
    m = idx.shape[0]
    n, v = frame.n[idx].to(F64), px.view[idx].to(F64)
    kd, ks = torch.zeros(px.count, 3, dtype=F64), torch.zeros(px.count, 3, dtype=F64)
    f0, alpha = torch.zeros(px.count, 3, dtype=F64), torch.full((px.count,), 0.5, dtype=F64)
    for sel, model, P in object_groups(scene, px, F64):
        kd[sel] = P["kd"].expand(int(sel.sum()), 3)
        if model.key == "ggx":
            ks[sel], f0[sel], alpha[sel] = P["ks"].expand(-1, 3), P["f0"].expand(-1, 3), P["alpha"][:, 0]
    kd, ks, f0, alpha = kd[idx], ks[idx], f0[idx], alpha[idx]
    diffuse = kd / math.pi * PF.prefilter(env, n, PF.cosine_kernel())
    wo = frame.to_local(px.view)[idx].to(F64)
    lobe = {"kd": torch.zeros(m, 3, dtype=F64), "ks": torch.ones(m, 3, dtype=F64), "alpha": alpha[:, None], "f0": f0}
    albedo = directional_albedo("ggx", lobe, wo)
    ok = front_facing(px.geometric_normal[idx].to(F64), v)[:, None]
    out = {"index": idx,
           "exact": diffuse + ks * oracle_exact(env, n, v, {"alpha": alpha, "f0": f0}, samples),
           "split": diffuse + ks * albedo * oracle_split(env, n, v, alpha, samples),
           "split_nvr": diffuse + ks * albedo * oracle_split(env, n, v, alpha, samples, nvr=True),
           "split_sum": image.reshape(-1, 3)[px.index][idx].to(F64)}
    return {k: (torch.where(ok, val, torch.zeros_like(val)) if k != "index" else val) for k, val in out.items()}
