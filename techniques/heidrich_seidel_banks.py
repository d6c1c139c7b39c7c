"""heidrich_seidel_banks: Banks' anisotropic model from one 2D table, Heidrich and Seidel 1998 (§6.2.2, [27]).

§6.2.2, Eq. 30: the Banks model for fibres along the tangent t depends on l.t and v.t alone (besides
the n.l of the cosine), so Heidrich and Seidel [27] tabulate it in one 2D texture indexed by (l.t, v.t),
computed per pixel (per vertex in [27], by the texture matrix) from the tangent, and multiply by the
clamped n.l. The model is DESIGN.md's ``banks`` exactly (:mod:`shadelab.brdf.banks`):

    f_r cos(theta_i) = [k_d/pi sqrt(1 - (l.t)^2) + k_s c_N max(sqrt(1-(l.t)^2) sqrt(1-(v.t)^2) - (l.t)(v.t), 0)^N] max(n.l, 0)

with c_N = Gamma(N/2 + 3/2)/(2 sqrt(pi) Gamma(N/2 + 1)) (``banks_normalization``). The table has two
channels on (l.t, v.t) in [-1, 1]^2: sqrt(1 - (l.t)^2)/pi and c_N max(...)^N; k_d and k_s multiply them
per pixel (they are colours of the homogeneous material), and (n.l) is clamped per pixel with the
hemisphere rule of :mod:`shadelab.brdf.shading`. The tangent is the G-buffer's (Gram-Schmidt against the
shading normal, the BRDF module's local x), so the lookup coordinates are the exact model's.

Choices: texel centres at the ends of [-1, 1] (the texture matrix maps +-1 onto the outer texel
centres), bilinear with clamp to edge; ``precision`` (fp32 by default; fp16 and 8bit range-scaled
by the table's maximum, c_N ~ sqrt(N / 8 pi)) as in :mod:`techniques._tables`. One table per object
(its exponent); homogeneous ``banks`` materials only; point and directional lights, no shadows. The
precompute reads materials only: moving a light reuses it (dynamic lighting).

The kernel (issue 14): l.t, v.t and n.l are world dot products with the frame's tangent and normal
(:func:`techniques.common.world_light_sum`; the same sums as the local coordinates), every object's table
is one stack read by one gather per tap at the pixel's object (:func:`techniques.common.lookup_layers`),
in passes of :data:`BLOCKS_PER_PASS` default blocks; :meth:`HeidrichSeidelBanks.shade_loop` is the
per-object light loop it replaced, kept as its oracle (tests/techniques/test_heidrich_seidel_banks.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf import banks_normalization
from shadelab.brdf.shading import dot
from shadelab.schema import Integer

from . import _tables as T
from ._chunk import block_size, chunked
from .common import (delta_light_reason, layered_tables, lookup_layers, model_reason, object_groups, pixel_frame,
                     shade_delta, world_light_sum)

#: Default blocks (:data:`techniques._chunk.DEFAULT_BLOCK`) per pass of the kernel, as ``_fused``'s.
BLOCKS_PER_PASS = 4
from .registry import param, register


def banks_terms(lt: torch.Tensor, vt: torch.Tensor, exponent: float) -> torch.Tensor:
    """The two Banks factors ``[..., 2]`` at (l.t, v.t) (float64, any shape): sqrt(1-lt^2)/pi and the lobe."""
    sl = torch.sqrt((1.0 - lt * lt).clamp_min(0.0))
    sv = torch.sqrt((1.0 - vt * vt).clamp_min(0.0))
    base = (sl * sv - lt * vt).clamp(0.0, 1.0)
    n = torch.as_tensor(float(exponent), dtype=torch.float64)
    lobe = banks_normalization(n) * torch.where(base > 0, base ** n, torch.zeros_like(base))
    return torch.stack([sl / math.pi, lobe], dim=-1)


@dataclass(frozen=True)
class Params:
    resolution: int = param(64, Integer(ge=2, le=1 << 14), "texels per axis of the (l.t, v.t) table")
    precision: str = T.precision_param()


@register("heidrich_seidel_banks")
class HeidrichSeidelBanks(T.TableTechnique):
    """Banks' anisotropic model from one 2D table indexed by (l.t, v.t), times the clamped n.l"""
    survey = "§6.2.2 [27]"
    capabilities = frozenset({"certain_anisotropic", "dynamic_lighting"})
    probes = ("banks_torus",)
    unsupported = ("banks_torus_studio", "banks_textured", "cook_torrance_spheres")
    extremes = ({"resolution": 2, "precision": "8bit"}, {"resolution": 2, "precision": "fp16"},
                {"resolution": 256, "precision": "fp32"})

    Params = Params

    def supports(self, scene) -> str | None:
        reason = model_reason(scene, {"banks"})
        if reason:
            return reason
        for o in scene.objects:
            if o.material.is_textured:
                return f"needs homogeneous materials (one table per exponent); object {o.name!r} is textured"
        return delta_light_reason(scene)

    def precompute(self, scene) -> dict:
        """Per object: ``{"table": [R, R, 2] on (l.t, v.t) in [-1, 1]^2}``."""
        p = self.params
        objects = []
        for o in scene.objects:
            n = float(o.material.params_at(None, 1, torch.float64)["exponent"][0, 0])
            objects.append({"table": T.build_2d(lambda a, b: banks_terms(a, b, n), p.resolution,
                                                [-1.0, -1.0], [1.0, 1.0], p.precision, ends=True)})
        return {"objects": objects}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """Radiance ``[B, H, W, 3]`` (G-buffer dtype); world directions ``[N, 3]``, tangent from the G-buffer
        (the hemisphere rule's frame), as world dot products (module docstring)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        objects = state["objects"]
        stack = layered_tables([o["table"] for o in objects], dtype)
        params = [o.material.params_at(None, 1, dtype) for o in scene.objects]
        kd = torch.cat([P["kd"].to(dtype).expand(1, 3) for P in params])             # [K, 3]
        ks = torch.cat([P["ks"].to(dtype).expand(1, 3) for P in params])
        frame = pixel_frame(px)
        out = torch.empty(px.count, 3, dtype=dtype)
        for s in chunked(px.count, BLOCKS_PER_PASS * block_size()):
            layer = px.instance[s] if len(objects) > 1 else None
            n, t, wo = frame.n[s], frame.t[s], px.view[s]
            kd_s = kd if layer is None else kd.index_select(0, layer)
            ks_s = ks if layer is None else ks.index_select(0, layer)
            vt = dot(wo, t).clamp_(-1, 1)

            def term(wi, nl, lit, t=t, vt=vt, layer=layer, kd_s=kd_s, ks_s=ks_s):
                tab = lookup_layers(stack, dot(wi, t).clamp_(-1, 1), vt, layer)
                return (kd_s * tab[:, 0:1] + ks_s * tab[:, 1:2]).mul_(nl.clamp_min(0.0)[:, None])

            out[s] = world_light_sum(scene, px.position[s], n, px.geometric_normal[s], wo, term)
        return px.scatter(out)

    def shade_loop(self, gbuffer, scene, state) -> torch.Tensor:
        """:meth:`shade` by :func:`techniques.common.shade_delta` in each pixel's local frame, per object,
        through ``_tables.lookup_2d``: ``[B, H, W, 3]`` (the oracle of the kernel)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        groups = object_groups(scene, px, dtype)

        def term(wi_l, wo_l, lit):
            nl = wi_l[:, 2].clamp_min(0.0)
            f = torch.zeros(px.count, 3, dtype=dtype)
            for sel, _, params in groups:
                k = int(px.instance[sel][0])
                tab = T.lookup_2d(state["objects"][k]["table"], wi_l[sel, 0].clamp(-1, 1), wo_l[sel, 0].clamp(-1, 1))
                f[sel] = (params["kd"].to(dtype) * tab[:, 0:1] + params["ks"].to(dtype) * tab[:, 1:2]) * nl[sel, None]
            return f

        return px.scatter(shade_delta(gbuffer, scene, term))
