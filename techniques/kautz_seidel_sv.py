"""kautz_seidel_sv: per-pixel shift-variant analytic BRDFs with table lookups, Kautz and Seidel 2000 (§6.3.2, [37]).

§6.3.2: [37] evaluates analytic models per pixel with their parameters read from textures (so the
BRDF varies over the surface: shift-variant), in the perturbed frame of a bump map, and replaces what
the fragment hardware of the time could not compute (exponentiation, exp, tan, ...) by texture lookups.
Models here (DESIGN.md, :mod:`shadelab.brdf`): ``ashikhmin_shirley`` (the anisotropic Phong standing for
[37]'s anisotropic Blinn-Phong), ``ward`` [77] and ``lafortune`` [42, 50] (and ``lambert``, which needs
no table, so that a scene's ground can be served).

What is a table and what is arithmetic (the choice made, as a 2002 fragment shader had to):

- arithmetic, evaluated exactly as the model defines it: +, -, x, /, dot products, normalisation and
  sqrt (a normalisation cube map / the combiners' renormalise), max, integer powers (Schlick's
  (1 - v.h)^5 by multiplication), the components of the half vector, hence tan^2 theta_h =
  (h_x^2 + h_y^2)/h_z^2 and Ward's exponent argument;
- tables (transcendental functions), built by :mod:`techniques._tables` (bilinear or linear
  filtering, clamp to edge, the domains' ends on texel centres) at ``precision``:

  * ``exp``: 1D, ``resolution`` texels, E(y) = exp(-y) on y in [0, ``Y_MAX``], for Ward's
    exp(-tan^2 theta_h (...)) = E(argument);
  * ``pow_as`` / ``pow_laf`` (the models present): x^e as 2D tables of ``resolution`` x
    ``resolution`` texels on a log-spaced exponent axis t = log(1 + e) over the scene's exponent range
    (the exponent texture holds log(1 + e), as a texture may store any function of its values): ``low``,
    x^e for x in [0, 1] on u = sqrt(1 - x) (which resolves the sharp end near x = 1, as D's axis does in
    heidrich_seidel_ct), at ``precision``; and ``high``, for x in [1, x_max] when a Lafortune lobe has
    |c| > 1 (x^e > 1 there, capped at e^40 as the model caps its lobes), in float32 whatever
    ``precision`` says: range scaling one table by that maximum flushed ordinary values (x^e ~ 1) to
    zero at 8-bit and fp16. A linear exponent axis over 1 to 1e4 put 0.9^10 between texels hundreds
    of exponents apart (it read 0.697 for 0.349); the log axis keeps neighbouring exponents a constant
    ratio apart. The u axis bounds what R texels resolve: a lobe of exponent e is about
    R / sqrt(e) texels wide, so at R = 256 and e = 1e4 it spans a few texels (the error then grows;
    the test states it per decade). Used for Ashikhmin-Shirley's (n.h)^e(h) and Lafortune's
    s^n (a.l)^n.

Everything else follows the model's code in :mod:`shadelab.brdf.microfacet` and
:mod:`shadelab.brdf.lafortune` term by term, so at high resolution in float32 the technique converges
to the exact model. Parameters per pixel come from the material's textures at the G-buffer's UV
(``Material.params_at``). A bumped material's normal is read from a tangent-space normal map baked at
``normal_resolution`` in ``normal_encoding`` (:mod:`techniques._bump`, as ``bump_blinn_phong``: bilinear
lookup, renormalised per pixel), not taken from the G-buffer's exactly perturbed normal, so that the
survey's caveat on filtering normal maps (§6.3.2) is part of the error; the hemisphere rule of
:mod:`shadelab.brdf.shading` decides which light counts. Point and directional lights, no shadows.
The precompute reads materials (the table ranges, the height maps) and geometry (the UV layout the
normal map is baked over).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf import schlick
from shadelab.brdf.texture import value_range
from shadelab.schema import Integer, String

from . import _tables as T
from ._bump import ENCODINGS, mapped_frame, normal_maps
from .common import delta_light_reason, indexed_groups, model_reason, object_groups, shade_delta
from .registry import param, register

MODELS = ("ashikhmin_shirley", "ward", "lafortune", "lambert")
LOG_MAX = 40.0      # x^e is capped at e^40, the cap of shadelab.brdf.lafortune's lobes
Y_MAX = 40.0        # exp(-y) beyond 40 (4e-18) is clamped to the edge texel


def table_ranges(scene) -> dict:
    """The domains of the tables, from the scene's materials: ``{"as": (e_lo, e_hi)}`` over the
    Ashikhmin-Shirley exponents n_u, n_v, ``{"laf": (e_lo, e_hi, x_max)}`` over the Lafortune lobes'
    exponents and the largest lobe scale max |c| (>= 1)."""
    out = {}
    for o in scene.objects:
        m = o.material
        if m.model == "ashikhmin_shirley":
            lo, hi = out.get("as", (math.inf, -math.inf))
            for name in ("nu", "nv"):
                a, b = value_range(m.params[name]) if name in m.params else (100.0, 100.0)
                lo, hi = min(lo, a), max(hi, b)
            out["as"] = (lo, hi)
        elif m.model == "lafortune" and m.lobes:
            lo, hi, xm = out.get("laf", (math.inf, -math.inf, 1.0))
            for lobe in m.lobes:
                a, b = value_range(lobe["n"])
                cl, ch = value_range(lobe["c"])
                lo, hi, xm = min(lo, a), max(hi, b), max(xm, abs(cl), abs(ch))
            out["laf"] = (lo, hi, xm * (1.0 + 1e-6))
    return out


def pow_table(resolution: int, precision: str, e_lo: float, e_hi: float, x_max: float = 1.0) -> dict:
    """x^e as 2D tables on a log-spaced exponent axis t = log(1 + e) over [log(1 + e_lo), log(1 + e_hi)]
    (module docstring): ``"low"`` x^e for x in [0, 1] on u = sqrt(1 - x), at ``precision``; and, when
    ``x_max`` > 1, ``"high"`` min(x^e, e^40) for x in [1, x_max] on a linear axis, in float32."""
    t_lo, t_hi = math.log1p(e_lo), math.log1p(e_hi)
    if t_hi <= t_lo:
        t_hi = t_lo + 1.0                                   # one exponent: its column is an exact texel

    def low(u, t):
        x = (1.0 - u * u).clamp_min(0.0)
        return torch.where(x > 0, torch.exp(torch.expm1(t) * torch.log(x.clamp_min(1e-300))), torch.zeros_like(x))

    def high(x, t):
        # capped at e^40 as shadelab.brdf.lafortune caps s^n (a.l)^n (absurd lobes only; finite in float32)
        return torch.exp((torch.expm1(t) * torch.log(x)).clamp(max=LOG_MAX))

    tab = {"low": T.build_2d(low, resolution, [0.0, t_lo], [1.0, t_hi], precision, ends=True), "x_max": float(x_max)}
    if x_max > 1.0:
        tab["high"] = T.build_2d(high, resolution, [1.0, t_lo], [x_max, t_hi], "fp32", ends=True)
    return tab


def table_pow(table: dict, x: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
    """x^e ``[N]`` by one bilinear lookup of :func:`pow_table` (x in [0, x_max], clamp to edge in e):
    its ``low`` table for x <= 1, its ``high`` one above."""
    t = torch.log1p(e)
    value = T.lookup_2d(table["low"], torch.sqrt((1.0 - x).clamp(0.0, 1.0)), t)
    if "high" in table:
        value = torch.where(x > 1.0, T.lookup_2d(table["high"], x, t), value)
    return value


def build_tables(resolution: int, precision: str, ranges: dict) -> dict:
    """``{"exp": 1D exp(-y) on [0, Y_MAX]}``, plus ``"pow_as"`` / ``"pow_laf"`` (:func:`pow_table`) for the
    models present."""
    out = {"exp": T.build_1d(lambda y: torch.exp(-y), resolution, 0.0, Y_MAX, precision, ends=True)}
    if "as" in ranges:
        out["pow_as"] = pow_table(resolution, precision, *ranges["as"])
    if "laf" in ranges:
        lo, hi, xm = ranges["laf"]
        out["pow_laf"] = pow_table(resolution, precision, lo, hi, xm)
    return out


def _ashikhmin_shirley(tables, wi, wo, P):
    """Terms of :class:`shadelab.brdf.AshikhminShirley` ``[n, 3]``, (n.h)^e from the 2D pow table."""
    tiny = torch.finfo(wi.dtype).tiny
    rd, rs = P["rd"], P["rs"]
    nu, nv = P["nu"][:, 0], P["nv"][:, 0]
    nl, nvv = wi[:, 2], wo[:, 2]
    hv = wi + wo
    h = hv / hv.norm(dim=-1, keepdim=True).clamp_min(tiny)
    vh = (wo * h).sum(-1)
    rho2 = hv[:, 0] ** 2 + hv[:, 1] ** 2
    ex = torch.where(rho2 > 0, (nu * hv[:, 0] ** 2 + nv * hv[:, 1] ** 2) / rho2.clamp_min(tiny), nu)
    lobe = torch.sqrt((nu + 1.0) * (nv + 1.0)) / (8.0 * math.pi) * table_pow(tables["pow_as"], h[:, 2].clamp(0.0, 1.0), ex)
    F = schlick(rs, vh)
    cos_ratio = nl / torch.maximum(nl, nvv).clamp_min(tiny)
    spec = F * (lobe * cos_ratio / vh.clamp_min(1e-20))[:, None]
    damp = (1.0 - (1.0 - 0.5 * nl) ** 5) * (1.0 - (1.0 - 0.5 * nvv) ** 5)
    diff = 28.0 / (23.0 * math.pi) * rd * (1.0 - rs) * (damp * nl)[:, None]
    return diff + spec


def _ward(tables, wi, wo, P):
    """Terms of :class:`shadelab.brdf.Ward` ``[n, 3]``, exp(-.) from the 1D table."""
    ax, ay = P["alpha_x"][:, 0], P["alpha_y"][:, 0]
    hv = wi + wo
    hz2 = (hv[:, 2] ** 2).clamp_min(torch.finfo(hv.dtype).tiny)
    arg = ((hv[:, 0] ** 2 / (ax * ax) + hv[:, 1] ** 2 / (ay * ay)) / hz2).clamp(max=1e30)
    ratio = torch.sqrt(wi[:, 2] / wo[:, 2].clamp_min(1e-20))
    spec = T.lookup_1d(tables["exp"], arg) * ratio / (4.0 * math.pi * ax * ay)
    return P["kd"] * (wi[:, 2:3] / math.pi) + P["ks"] * spec[:, None]


def _lafortune(tables, wi, wo, P):
    """Terms of :class:`shadelab.brdf.Lafortune` ``[n, 3]``: max(c . (v o l), 0)^n from the 2D pow table."""
    out = P["kd"] * (wi[:, 2:3] / math.pi)
    rho = P.get("lobes_rho")
    if rho is None or rho.shape[1] == 0:
        return out
    c, ex = P["lobes_c"], P["lobes_n"]
    for i in range(rho.shape[1]):                                   # over lobes, not pixels
        base = (c[:, i] * wo * wi).sum(-1)
        val = torch.where(base > 0, table_pow(tables["pow_laf"], base.clamp_min(0.0), ex[:, i]),
                          torch.zeros_like(base))
        out = out + rho[:, i] * (val * wi[:, 2])[:, None]
    return out


_KERNELS = {"ashikhmin_shirley": _ashikhmin_shirley, "ward": _ward, "lafortune": _lafortune}


@dataclass(frozen=True)
class Params:
    resolution: int = param(256, Integer(ge=2, le=1 << 14), "texels of the 1D exp table; R x R texels of each pow table")
    precision: str = T.precision_param()
    normal_resolution: int = param(256, Integer(ge=1, le=8192), "normal-map texels per side (bumped materials)")
    normal_encoding: str = param("rgb8", String(tuple(ENCODINGS)), "normal-map texels: rgb8 or float")


@register("kautz_seidel_sv")
class KautzSeidelSV(T.TableTechnique):
    """per-pixel shift-variant Ashikhmin-Shirley / Ward / Lafortune from textured parameters, with exp as a 1D and
    pow as a 2D table lookup (Kautz-Seidel 2000)"""
    survey = "§6.3.2 [37]"
    # Figure 11: bump_mapping is not claimed: relMSE 0.079 on bump_mapping/point_normal_map_ward (`shadelab
    # figure11 --compact`; bound 0.05), the filtering of its own 256-texel normal map at the checker's edges
    # under Ward's sharp lobe (§6.3.2's caveat); 0.00099 at normal_resolution 512, 0.00057 at 1024.
    capabilities = frozenset({"certain_anisotropic", "shift_variant"})
    reads = frozenset({"geometry", "materials"})
    needs = ("position", "geometric_normal", "normal", "shading_normal", "tangent", "view", "uv")
    probes = ("shift_variant_textured", "ward_torus")
    unsupported = ("cook_torrance_spheres", "lambert_sphere_studio")
    extremes = ({"resolution": 2, "precision": "8bit"}, {"resolution": 2, "precision": "fp16"},
                {"resolution": 256, "precision": "fp32"})

    Params = Params

    def supports(self, scene) -> str | None:
        return model_reason(scene, MODELS, 'ashikhmin_shirley, ward or lafortune') or delta_light_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"tables": {"exp": 1D [R], "pow_as"/"pow_laf": {"low": 2D [R, R], "high"?}}, "maps": {object
        index (str): [R_n, R_n, 3] tangent-space normals}}`` (table ranges from the scene's materials;
        normal maps of the bumped objects, :func:`techniques._bump.normal_maps`)."""
        p = self.params
        return {"tables": build_tables(p.resolution, p.precision, table_ranges(scene)),
                "maps": normal_maps(scene, p.normal_resolution, p.normal_encoding)}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """Radiance ``[B, H, W, 3]`` in the G-buffer's dtype; world ``[N, 3]`` directions, local per pixel."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        groups = indexed_groups(object_groups(scene, px, dtype), px.count)
        tables = state["tables"]
        up = torch.tensor([0.0, 0.0, 1.0], dtype=dtype)

        def term(wi_l, wo_l, lit):
            # unlit lanes (their values are discarded) evaluate at the normal, where the kernels are finite
            wi_a = torch.where(lit[:, None], wi_l, up)
            wo_a = torch.where(lit[:, None], wo_l, up)
            whole = isinstance(groups[0][0], slice)
            f = None if whole else torch.empty(px.count, 3, dtype=dtype)
            for sel, model, params in groups:
                wi_s = wi_a if whole else wi_a.index_select(0, sel)
                wo_s = wo_a if whole else wo_a.index_select(0, sel)
                if model.key == "lambert":
                    value = model.eval(wi_s, wo_s, params)
                else:
                    value = _KERNELS[model.key](tables, wi_s, wo_s, model.prepare(params, wo_s))
                if whole:
                    return value
                f.index_copy_(0, sel, value)
            return f

        return px.scatter(shade_delta(gbuffer, scene, term, frame=mapped_frame(gbuffer, scene, state["maps"])))
