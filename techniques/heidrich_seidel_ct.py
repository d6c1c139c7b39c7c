"""heidrich_seidel_ct: Cook-Torrance from two 2D tables, Heidrich and Seidel 1999 (survey §6.2.2, [29]).

§6.2.2 (Eq. 9 and the text after it): the Cook-Torrance specular term is split into factors that each
depend on two dot products only, so that each factor is one 2D texture indexed by dot products the
hardware can compute per pixel, and the lookups are multiplied in the combiners:

    f_s cos(theta_i) = k_s * [F(h.l) D(n.h)] * [G(n.l, n.v) / (4 n.v)]

(DESIGN.md's form 4(n.l)(n.v) replaces Eq. 9's pi(n.l)(n.v); the n.l of the cosine cancels one
denominator). Table 1 holds F(h.l) D(n.h) (RGB: Schlick's F with the material's f0, or the exact
conductor F with eta, k; Beckmann D with the material's roughness m); table 2 holds
G1(l) G1(v) / (4 n.v) indexed by (n.l, n.v): the separable Walter-Smith G1 G1 of DESIGN.md, which is a
function of n.l and n.v alone (the V-cavity G of Eq. 9 would also need v.h and would not fit).
Everything comes from :mod:`shadelab.brdf` (``beckmann_d``, ``smith_g1``, ``CookTorrance.fresnel``).

Choices:

- D's axis is ``d_param``: ``"sqrt"`` (default) indexes by u = sqrt(1 - n.h), which is ~theta_h/sqrt(2)
  near the peak, so a lobe of RMS slope m spans ~m/sqrt(2) of the axis at every roughness (the
  survey's point that sharp highlights need a parameterisation that resolves them); ``"theta"``
  indexes by theta_h / (pi/2) (an acos per pixel); ``"cos"`` is the naive n.h axis, in which a lobe of
  m = 0.05 fills the last 0.25 % of the axis (kept for the reproduction figure).
- Texel centres: texture coordinates are mapped (the texture matrix) so that the first and last texel
  centres fall on the ends of each axis ([0, 1] for every dot product), so the peak n.h = 1 is a texel;
  lookups are bilinear with clamp to edge (:mod:`techniques._tables`).
- ``precision``: ``fp32``, ``fp16`` or ``8bit``, each table range-scaled by its maximum (D reaches
  1/(pi m^2); G/(4 n.v) reaches ~1/(6 m) at grazing view) and the scale multiplied after the lookup.
- The diffuse term k_d/pi (n.l) and k_s are applied analytically per pixel (k_s is a constant of the
  homogeneous material); the light's irradiance and the hemisphere rule of :mod:`shadelab.brdf.shading`
  multiply the sum. No shadows.
- The kernel (issue 14): n.l, n.v, n.h and h.l are world dot products with the hemisphere rule's normal
  (an isotropic model needs no tangent frame: :func:`techniques.common.world_light_sum`), every object's
  tables are one stack read by one gather per tap at the pixel's object (:func:`techniques.common.
  lookup_layers`, the arithmetic of ``_tables.lookup_2d``), in passes of :data:`BLOCKS_PER_PASS`
  default blocks; :meth:`HeidrichSeidelCT.shade_loop` is the per-object light loop it replaced, kept as
  its oracle (tests/techniques/test_heidrich_seidel_ct.py).

Homogeneous ``cook_torrance`` materials only (every object, no textured parameter); point and
directional lights only. The precompute reads materials, never lights: a moving light reuses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf import CookTorrance, beckmann_d, smith_g1, smith_g1_over_cos
from shadelab.brdf.shading import dot, rule_normal
from shadelab.schema import Integer, String

from . import _tables as T
from ._chunk import block_size, chunked
from .common import (delta_light_reason, layered_tables, lookup_layers, model_reason, object_groups, shade_delta,
                     world_light_sum)
from .registry import param, register

D_PARAMS = ("sqrt", "theta", "cos")
#: Default blocks (:data:`techniques._chunk.DEFAULT_BLOCK`) per pass of the kernel, as ``_fused``'s.
BLOCKS_PER_PASS = 4


def d_coordinate(nh: torch.Tensor, d_param: str) -> torch.Tensor:
    """The D table's axis coordinate in [0, 1] of n.h ``[N]`` (clamped to [0, 1])."""
    c = nh.clamp(0.0, 1.0)
    if d_param == "sqrt":
        return torch.sqrt(1.0 - c)
    if d_param == "theta":
        return torch.acos(c) / (0.5 * math.pi)
    return c


def d_cosine(u: torch.Tensor, d_param: str) -> torch.Tensor:
    """Inverse of :func:`d_coordinate`: n.h at axis coordinate ``u`` (float64)."""
    u = u.clamp(0.0, 1.0)
    if d_param == "sqrt":
        return 1.0 - u * u
    if d_param == "theta":
        return torch.cos(u * 0.5 * math.pi)
    return u


def _unit_at(cos_theta: torch.Tensor) -> torch.Tensor:
    """Local unit vectors ``[M, 3]`` at polar cosine ``cos_theta`` ``[M]`` (azimuth 0)."""
    c = cos_theta.clamp(0.0, 1.0)
    return torch.stack([torch.sqrt((1.0 - c * c).clamp_min(0.0)), torch.zeros_like(c), c], dim=-1)


def build_tables(material_params: dict, resolution: int, precision: str, d_param: str) -> dict:
    """The two tables of one homogeneous ``cook_torrance`` material (parameters ``{name: [1, C]}``, float64).

    ``fd``: F(h.l) D(n.h) ``[R, R, 3]`` on (h.l, D axis); ``g``: G1(l) G1(v)/(4 n.v) ``[R, R]`` on (n.l, n.v).
    """
    model = CookTorrance()
    P = model.prepare(material_params, torch.zeros(1, 3, dtype=torch.float64))
    m = P["roughness"][0, 0]

    def fd(hl, u):
        shape = hl.shape
        h = _unit_at(d_cosine(u.reshape(-1), d_param))
        D = beckmann_d(h, m.expand(h.shape[0]))
        F = model.fresnel({k: v[:1].expand(h.shape[0], -1) for k, v in P.items()}, hl.reshape(-1).clamp(0, 1))
        return (F * D[:, None]).reshape(*shape, 3)

    def g(nl, nv):
        shape = nl.shape
        wl, wv = _unit_at(nl.reshape(-1)), _unit_at(nv.reshape(-1))
        mm = m.expand(wl.shape[0])
        val = 0.25 * smith_g1(wl, mm) * smith_g1_over_cos(wv, mm)
        val = torch.where(nl.reshape(-1) > 0, val, torch.zeros_like(val))
        return val.reshape(shape)

    return {"fd": T.build_2d(fd, resolution, [0.0, 0.0], [1.0, 1.0], precision, ends=True),
            "g": T.build_2d(g, resolution, [0.0, 0.0], [1.0, 1.0], precision, ends=True)}


@dataclass(frozen=True)
class Params:
    resolution: int = param(64, Integer(ge=2, le=1 << 14), "texels per axis of both tables")
    precision: str = T.precision_param()
    d_param: str = param("sqrt", String(D_PARAMS), "D axis: sqrt(1 - n.h), theta_h or n.h (naive)")


@register("heidrich_seidel_ct")
class HeidrichSeidelCT(T.TableTechnique):
    """Cook-Torrance from two 2D tables, F(h.l)D(n.h) and G(n.l, n.v)/(n.v), looked up bilinearly per pixel and
    multiplied (Heidrich-Seidel 1999)"""
    survey = "§6.2.2 [29]"
    capabilities = frozenset({"certain_isotropic", "dynamic_lighting"})
    probes = ("cook_torrance_spheres",)
    unsupported = ("cook_torrance_textured", "glossy_teapot_sky", "blinn_phong_teapot")
    extremes = ({"resolution": 2, "precision": "8bit", "d_param": "theta"},
                {"resolution": 2, "precision": "fp16", "d_param": "cos"},
                {"resolution": 256, "precision": "fp32", "d_param": "sqrt"})

    Params = Params

    def supports(self, scene) -> str | None:
        reason = model_reason(scene, {"cook_torrance"})
        if reason:
            return reason
        for o in scene.objects:
            if o.material.is_textured:
                return (f"needs homogeneous materials (one table pair per material); object {o.name!r} has "
                        f"textured parameters")
        return delta_light_reason(scene)

    def precompute(self, scene) -> dict:
        """Per object: ``{"fd": table [R, R, 3], "g": table [R, R]}`` (see :func:`build_tables`)."""
        p = self.params
        objects = []
        for o in scene.objects:
            params = o.material.params_at(None, 1, torch.float64)
            objects.append(build_tables(params, p.resolution, p.precision, p.d_param))
        return {"objects": objects}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """Radiance ``[B, H, W, 3]`` in the G-buffer's dtype; world ``[N, 3]`` directions and dot products
        with the hemisphere rule's normal (module docstring)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        objects = state["objects"]
        fd = layered_tables([o["fd"] for o in objects], dtype)
        g = layered_tables([o["g"] for o in objects], dtype)
        params = [o.material.params_at(None, 1, dtype) for o in scene.objects]
        kd = torch.cat([P["kd"].to(dtype).expand(1, 3) for P in params])             # [K, 3]
        ks = torch.cat([P["ks"].to(dtype).expand(1, 3) for P in params])
        n = rule_normal(px.shading_normal, px.geometric_normal, px.view)
        out = torch.empty(px.count, 3, dtype=dtype)
        for s in chunked(px.count, BLOCKS_PER_PASS * block_size()):
            layer = px.instance[s] if len(objects) > 1 else None
            out[s] = self._kernel(scene, px.position[s], n[s], px.geometric_normal[s], px.view[s], layer, fd, g,
                                  kd if layer is None else kd.index_select(0, layer),
                                  ks if layer is None else ks.index_select(0, layer))
        return px.scatter(out)

    def _kernel(self, scene, position, n, geometric_normal, wo, layer, fd, g, kd, ks) -> torch.Tensor:
        """:meth:`shade`'s sum over the lights at ``[m]`` pixels: world ``[m, 3]`` each, ``layer`` ``[m]``
        (the pixels' objects, or None: one object), ``kd``, ``ks`` ``[m, 3]`` or ``[1, 3]``."""
        tiny = torch.finfo(n.dtype).tiny
        nv = dot(n, wo)
        d_param = self.params.d_param

        def term(wi, nl, lit):
            hv = wi + wo
            length = dot(hv, hv).sqrt_().clamp_min_(tiny)
            nh, hl = dot(n, hv).div_(length), dot(hv, wi).div_(length)
            spec = lookup_layers(fd, hl, d_coordinate(nh, d_param), layer).mul_(ks)
            spec.mul_(lookup_layers(g, nl, nv, layer)[:, None])
            return spec.add_(kd * (nl.clamp_min(0.0) / math.pi)[:, None])

        return world_light_sum(scene, position, n, geometric_normal, wo, term)

    def shade_loop(self, gbuffer, scene, state) -> torch.Tensor:
        """:meth:`shade` by :func:`techniques.common.shade_delta` in each pixel's local frame, per object,
        through ``_tables.lookup_2d``: ``[B, H, W, 3]`` (the oracle of the kernel)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        groups = object_groups(scene, px, dtype)
        d_param = self.params.d_param

        def term(wi_l, wo_l, lit):
            hv = wi_l + wo_l
            h = hv / hv.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(dtype).tiny)
            nl, nv, nh = wi_l[:, 2], wo_l[:, 2], h[:, 2]
            hl = (h * wi_l).sum(-1)
            f = torch.zeros(px.count, 3, dtype=dtype)
            for sel, _, params in groups:
                k = int(px.instance[sel][0])
                tabs = state["objects"][k]
                fd = T.lookup_2d(tabs["fd"], hl[sel], d_coordinate(nh[sel], d_param))
                g = T.lookup_2d(tabs["g"], nl[sel], nv[sel])
                spec = params["ks"].to(dtype) * fd * g[:, None]
                diff = params["kd"].to(dtype) * (nl[sel].clamp_min(0.0) / math.pi)[:, None]
                f[sel] = diff + spec
            return f

        return px.scatter(shade_delta(gbuffer, scene, term))
