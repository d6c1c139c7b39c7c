"""banks_env: anisotropic prefiltered environment maps with the Banks model, Kautz et al. 2000
(survey §7.3.6, [39]; Eq. 30-32).

The survey's method. The Banks model (Eq. 30; DESIGN.md's ``banks``, :mod:`shadelab.brdf.banks`)
depends on l.t and v.t alone; inserting it into Eq. 10 gives Eq. 31, and dropping the self-shadowing
term (n.l) leaves a 3D environment map indexed by the tangent t and v.t (Eq. 32):

    M(t, v.t) = int max(sqrt(1 - (l.t)^2) sqrt(1 - (v.t)^2) - (l.t)(v.t), 0)^N L_in(l) dl     (whole sphere)

and the pixel's radiance is k_s c_N M(t, v.t) + k_d/pi D(t), D(t) = int sqrt(1 - (l.t)^2) L_in(l) dl,
the diffuse term treated the same way (the survey leaves the diffuse part open, "TODO"; dropping n.l
from it too is the choice consistent with Eq. 32). Both integrals are over the whole sphere: light from
behind the surface (n.l < 0) is reflected (the survey: "an object using this environment map does
reflect light from behind it"), and where n.l > 0 the cosine weight is missing, so the error is
everywhere; scripts/repro_banks_env_leak.py measures the leak apart.

Choices:

* For a fixed v.t = cos alpha_v the Eq. 32 kernel is a function of t.l alone, cos(alpha_l + alpha_v -
  pi)^N: a radially symmetric kernel about t (a cone at polar angle pi - alpha_v), so every slice is
  prefiltered by :mod:`techniques._envspec` (group envspec) as a radial kernel: its
  solid-angle-correct downsampled source with texels <= 1/4 of the cone's half width at half maximum
  acos(2^(-1/N)), its support cone about t. The slices are ``resolution + 1`` values of alpha_v
  uniform in [0, pi] (the 3D texture's third axis, refined with the map), read with linear
  interpolation between slices; each slice is a map in ``parameterization`` (default ``paraboloid``,
  the parabolic maps of [39]) at ``resolution``, read bilinearly.
* The lookup uses the G-buffer tangent after the hemisphere rule's Gram-Schmidt against the shading
  normal (:func:`techniques.common.pixel_frame`), the same t the reference's BRDF uses. It reads only
  the two slices about each pixel's v.t (:func:`techniques._envspec.lookup_slices`: 8 taps of 3
  channels, not 4 of 3 (R + 1)), in fixed-size blocks of pixels (:mod:`techniques._chunk`).
* One set of maps per object (its exponent; k_s, k_d multiply at shading); homogeneous ``banks``
  materials only; one environment light and no other light. The precompute reads materials and
  lights. Figure 11: certain anisotropic (this one model), no self-shadowing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf import banks_normalization
from shadelab.brdf.shading import front_facing
from shadelab.schema import Integer

from . import _envfit as EF
from . import _envspec as PF
from ._chunk import block_size, chunked
from .common import environment_of, environment_reason, models_of, pixel_frame
from .registry import FRAME_CHANNELS, Technique, param, register

F64 = torch.float64


@dataclass(frozen=True)
class Params:
    resolution: int = param(16, Integer(ge=4, le=512), "map resolution R (_envspec's), and R + 1 slices in v.t")
    parameterization: str = param("paraboloid", PF.PARAMETERIZATION, "map layout: latlong, cube, sphere, paraboloid")


def slice_angles(resolution: int) -> torch.Tensor:
    """``[R + 1]`` float64 angles alpha_v in [0, pi] between v and t (v.t = cos alpha_v)."""
    return torch.linspace(0.0, math.pi, resolution + 1, dtype=F64)


def eq32_kernel(vt: float, exponent: float):
    """The Eq. 32 kernel for one v.t: ``fn(x = l.t [...]) -> max(sqrt(1-x^2) sqrt(1-vt^2) - x vt, 0)^N``
    (float64, any shape)."""
    sv = math.sqrt(max(0.0, 1.0 - vt * vt))

    def fn(x: torch.Tensor) -> torch.Tensor:
        base = torch.sqrt((1.0 - x * x).clamp(min=0.0)) * sv - x * vt
        return base.clamp(min=0.0) ** exponent
    return fn


def diffuse_kernel(x: torch.Tensor) -> torch.Tensor:
    """sqrt(1 - (l.t)^2), the Banks diffuse factor without (n.l)."""
    return torch.sqrt((1.0 - x * x).clamp(min=0.0))


def banks_maps(env, param: str, resolution: int, exponent: float, tol: float = 1e-4) -> tuple[torch.Tensor, torch.Tensor]:
    """The Eq. 32 maps of one exponent: ``(M [..., (R+1)*3], D [..., 3])`` float64 world-frame images
    (``texel_directions(param, R)`` shape), M's slices in the order of :func:`slice_angles`."""
    n = float(exponent)
    half = math.acos(2.0 ** (-1.0 / n))                      # the cone's HWHM across its rim
    width = max(half, PF.texel_angle(param, resolution))
    dmax = math.acos(min(1.0, tol ** (1.0 / n)))             # beyond: base^N < tol
    sources: dict = {}
    dirs = PF.texel_directions(param, resolution)
    flat = dirs.reshape(-1, 3)
    src = EF.source_for(env, width, sources)
    slices = []
    for av in slice_angles(resolution).tolist():
        reach = min(math.pi, math.pi - av + dmax)
        support = -1.0 if reach >= math.pi else math.cos(reach)
        fn = eq32_kernel(math.cos(av), n)
        slices.append(PF.prefilter(env, flat, fn, support_cos=support, width=width, source=src, per_bin=48))
    M = torch.cat(slices, dim=-1).reshape(*dirs.shape[:-1], -1)
    dsrc = EF.source_for(env, max(math.pi / 3, width), sources)
    D = PF.prefilter(env, flat, diffuse_kernel, support_cos=-1.0, width=math.pi / 3, source=dsrc)
    return M, D.reshape(*dirs.shape[:-1], 3)


@register("banks_env")
class BanksEnv(Technique):
    """Kautz et al.: the anisotropic Banks model with an environment, a 3D prefiltered map indexed by (t, v.t)
    without the self-shadowing term (Eq. 32)"""
    survey = "§7.3.6 [39]"
    # Figure 11: certain_anisotropic is not claimed: relMSE 2.97 on the Banks probe (certain_anisotropic/
    # environment_banks, `shadelab figure11 --compact`; bound 0.05): Eq. 32 drops the model's (n.l)
    # weight, so the error is everywhere, by the survey's own approximation (kept as it is).
    capabilities = frozenset()
    Params = Params
    knob = "resolution"
    reads = frozenset({"materials", "lights"})
    needs = FRAME_CHANNELS
    probes = ("banks_torus_studio",)
    unsupported = ("banks_torus", "glossy_teapot_sky", "lambert_sphere_studio_point")
    extremes = ({"resolution": 4, "parameterization": "latlong"}, {"resolution": 4, "parameterization": "cube"},
                {"resolution": 4, "parameterization": "sphere"}, {"resolution": 4, "parameterization": "paraboloid"})

    def supports(self, scene) -> str | None:
        reason = environment_reason(scene, alone=True)
        if reason:
            return reason
        others = models_of(scene) - {"banks"}
        if others:
            return f"needs banks materials; the scene has {', '.join(sorted(others))}"
        for obj in scene.objects:
            if obj.material.is_textured:
                return "needs untextured banks materials; the scene's is textured (shift-variant)"
        return None

    def precompute(self, scene) -> dict:
        """``{"objects": {str(k): {"M": [..., (R+1)*3], "D": [..., 3] float32 world-frame maps, "kd",
        "ks": [3], "cN": float}}, "param", "slices"}``."""
        p = self.params
        env = environment_of(scene)
        param = PF.canonical(p.parameterization)
        objects, done = {}, {}
        for k, obj in enumerate(scene.objects):
            mat = obj.material
            n = float(mat.params["exponent"].double().reshape(-1)[0])
            if n not in done:                  # the maps depend on the exponent alone
                M, D = banks_maps(env, param, p.resolution, n)
                done[n] = {"M": M.float(), "D": D.float()}
            cn = float(banks_normalization(torch.tensor([n], dtype=F64))[0])
            objects[str(k)] = {**done[n], "kd": mat.params["kd"].double().reshape(3).float(),
                               "ks": mat.params["ks"].double().reshape(3).float(), "cN": cn}
        return {"objects": objects, "param": param, "slices": p.resolution + 1}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: k_s c_N M(t, v.t) + k_d/pi D(t) with t the
        hemisphere rule frame's tangent (world ``[N, 3]``), 0 on the background and where the
        geometric normal faces away from the eye (a one-sided surface's back)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        t, v = frame.t, px.view
        vt = (t * v).sum(-1).clamp(-1.0, 1.0)
        x = (torch.acos(vt.to(F64)) / math.pi * (state["slices"] - 1)).to(dtype)
        param = state["param"]
        out = torch.zeros(px.count, 3, dtype=dtype)
        for k, sel in px.objects():
            st = state["objects"][str(k)]
            ks, kd = st["ks"].to(dtype) * st["cN"], st["kd"].to(dtype) / math.pi
            idx = sel.nonzero().squeeze(1)
            for s in chunked(idx.numel(), block_size()):
                ii = idx[s]
                ti = t[ii]
                spec = PF.lookup_slices(param, st["M"], ti, x[ii])             # the (t, v.t) 3D map, 2 slices
                D = PF.lookup(param, st["D"], ti, dtype).to(dtype)
                out[ii] = ks * spec + kd * D
        out = torch.where(front_facing(px.geometric_normal, v)[:, None], out, torch.zeros_like(out))
        return px.scatter(out)
