"""ltc_area: rect area lights on GGX by linearly transformed cosines (Heitz, Dupuy, Hill and Neubelt 2016,
"Real-Time Polygonal-Light Shading with Linearly Transformed Cosines"; TECHNIQUES.md, "Beyond the survey").

**Precompute** (reads no scene part: the table is over (cos theta_v, alpha), the same for every scene):
the lab's ``ggx`` specular lobe with F = 1 fitted per cell of a ``lut_resolution``^2 table by a linearly
transformed cosine, as the authors' fitter does (:mod:`techniques._ltc`: Nelder-Mead on their three
parameters, each cell warm-started from its neighbour at the previous alpha, alpha >= 1e-4, their L3
error with both lobes importance-sampled); stored: M^-1 (four entries), the magnitude n_D (the lobe's
directional albedo), the Fresnel term f_D and the fit's error per cell. The axes are the authors':
sqrt(1 - cos theta_v) uniform (t / (R - 1)) and roughness = sqrt(alpha) uniform (a / (R - 1), alpha =
roughness^2 clamped to 1e-4); at the default 64^2 the fit takes about 4 minutes on one loaded core
(240 s measured; 8^2: 5 s, 16^2: 26 s). The runner caches it on disk
(one entry for every scene); in a process :func:`techniques._ltc.cached_table` keeps it.

**Shade** (per pixel and rect light, batched over the foreground): the rectangle's four corners in the
pixel's frame (n the shading normal of the hemisphere rule, t = the view's component orthogonal to n,
the authors' frame, so that the view is (sin theta, 0, cos theta)), transformed by the M^-1 looked up
at (n.v, alpha) (bilinear on the table's axes), clipped to the upper hemisphere, and integrated in
closed form (Lambert's edge sum, :func:`techniques._ltc.polygon_form_factor`):

    L_o = L_light [ k_d I(P) + k_s (f0 n_D + (1 - f0) f_D) I(M^-1 P) ]

with I the clamped cosine's integral over the polygon divided by pi (k_d/pi E, E = pi L I(P), exact for
Lambert: the diffuse part is the polygon formula itself). The light is one-sided: a pixel behind its
emitting side (or on its plane) gets 0. The scene's point and directional lights are added exactly
(:func:`techniques.common.direct_delta`).

Its error against the reference is the LTC approximation (the shape of D G1 G1 by three parameters,
Schlick's F moved out of the integral as the split f0 n_D + (1 - f0) f_D), the table's interpolation
(the knob), and, where the scene has ``shadows: true``, the missing shadow: LTC casts none (nor
does the point variant). The hemisphere rule is applied to the shading normal (the clip) and to the
eye (a pixel showing a triangle's back is 0); the geometric normal's half of it (n_g . l > 0) is not
applied inside the polygon, so an interpolated normal that leans over its facet's horizon keeps a
sliver of light that the reference drops.

**``variant: point``**: what the 2003 rows can do for an area light, as issue 17 asks: the same ``ggx``
model evaluated exactly per pixel (as ``phong_per_pixel`` does) under ONE point light at the
rectangle's centre with the same power. A one-sided Lambertian emitter of radiance L and area A emits
Phi = pi L A (:attr:`shadelab.lighting.lights.RectLight.power`); an isotropic point light of that power
has I = Phi / (4 pi) = L A / 4 in every direction (:data:`POINT_INTENSITY` = "same_power", the choice
made here: the issue's "same power", literally; it also lights what lies behind the panel, and along
the panel's normal it is 4x dimmer than the panel's far field). The alternative, I = L A (the
panel's on-axis intensity, its far field along the normal: right far away in front, but 4x the
power), is what ``scripts/repro_ltc_area.py`` reports beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.shading import dot, front_facing, shading_frame
from shadelab.lighting.lights import PointLight, RectLight, scene_lights
from shadelab.schema import Integer, String

from . import _ltc
from ._chunk import block_size, chunked
from ._fused import keep, lit_bits
from .common import DELTA_LIGHT_TYPES, delta_lights, direct_delta, model_reason
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["LtcArea", "Params", "VARIANTS", "POINT_INTENSITY", "point_intensity", "rect_lights"]

VARIANTS = ("ltc", "point")
#: How the point variant's intensity is chosen: an isotropic point light of the rect's power, Phi / (4 pi).
POINT_INTENSITY = "same_power"


@dataclass(frozen=True)
class Params:
    lut_resolution: int = param(64, Integer(ge=2, le=256),
                                "cells per axis of the LTC table over (cos theta_v, alpha)")
    variant: str = param("ltc", String(VARIANTS),
                         "ltc: the LTC integral; point: the exact ggx under one point light at each "
                         "rect's centre with the same power (the 2003 stand-in)")


def rect_lights(scene) -> list[RectLight]:
    """The scene's rect lights (world frame, float64), in scene order."""
    if all(spec["type"] != "rect" for spec in scene.lights):
        return []
    return [light for light in scene_lights(scene) if isinstance(light, RectLight)]


def point_intensity(light: RectLight, choice: str = POINT_INTENSITY) -> torch.Tensor:
    """The point stand-in's intensity ``[3]`` (W/sr): ``same_power``, Phi / (4 pi) = L A / 4; ``on_axis``,
    L A (the panel's intensity along its normal)."""
    if choice == "same_power":
        return light.power / (4.0 * math.pi)
    if choice == "on_axis":
        return light.radiance * light.area
    raise ValueError(f"unknown point intensity {choice!r}; known: same_power, on_axis")


def _materials(scene, px, dtype):
    """Per-pixel (k_d, k_s, f0 ``[3, N]`` (rows: the channels), alpha ``[N]``): ``lambert`` has k_s = 0.
    Constants are filled per object, textures sampled at the object's pixels (float64 uv, as
    :func:`techniques.common.object_groups` samples them)."""
    n = px.count
    kd = torch.zeros(3, n, dtype=dtype)
    ks = torch.zeros(3, n, dtype=dtype)
    f0 = torch.ones(3, n, dtype=dtype)
    alpha = torch.ones(1, n, dtype=dtype)
    textured = any(o.material.is_textured for o in scene.objects)
    uv = px.material_uv().to(torch.float64) if textured else None
    for k, sel in px.objects():
        mat = scene.objects[k].material
        idx = sel.nonzero()[:, 0]
        names = ("kd", "ks", "f0", "alpha") if mat.model == "ggx" else ("kd",)
        for name, rows in zip(names, (kd, ks, f0, alpha)):
            value = mat.params[name]
            if isinstance(value, torch.Tensor):             # a constant [C]: one fill per row
                value = value.to(dtype).expand(rows.shape[0])
                for c in range(rows.shape[0]):
                    rows[c].index_fill_(0, idx, float(value[c]))
            else:
                rows[:, idx] = mat.sample(name, uv[idx], idx.numel()).to(dtype).T[:rows.shape[0]]
    return kd, ks, f0, alpha[0]


@register("ltc_area")
class LtcArea(Technique):
    """rect lights on GGX by linearly transformed cosines (fitted table, polygon integral in closed form, clipped
    to the horizon); variant point: one point light of the same power"""
    survey = "beyond the survey: Heitz, Dupuy, Hill, Neubelt 2016"
    capabilities = frozenset({"diffuse", "certain_isotropic", "shift_variant", "dynamic_lighting",
                              "dynamic_objects"})
    Params = Params
    knob = "lut_resolution"
    needs = SHADING_CHANNELS
    probes = ("ggx_sphere_rect", "rect_ground")
    unsupported = ("ggx_sphere_studio", "blinn_phong_teapot")
    extremes = ({"lut_resolution": 8}, {"lut_resolution": 2}, {"lut_resolution": 8, "variant": "point"})

    def supports(self, scene) -> str | None:
        reason = model_reason(scene, {"ggx", "lambert"})
        if reason:
            return reason
        others = sorted({spec["type"] for spec in scene.lights} - {"rect", *DELTA_LIGHT_TYPES})
        if others:
            named = " and ".join(f"{'an' if t[0] in 'aeiou' else 'a'} {t} light" for t in others)
            return f"rect, point and directional lights only; the scene has {named}"
        if not any(spec["type"] == "rect" for spec in scene.lights):
            return "needs a rect light"
        return None

    def precompute(self, scene) -> dict:
        if self.params.variant == "point":
            return {}
        table = _ltc.cached_table(self.params.lut_resolution)
        return {"inv": table["inv"], "magnitude": table["magnitude"], "fresnel": table["fresnel"],
                "error": table["error"], "l1": table["l1"], "fit_s": float(table["fit_s"])}

    def shade(self, gbuffer, scene, state):
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        if self.params.variant == "point":      # the stand-ins and the scene's own delta lights, one loop
            standins = [PointLight(light.center, point_intensity(light)) for light in rect_lights(scene)]
            return px.scatter(direct_delta(gbuffer, scene, lights=standins + delta_lights(scene)))
        out = self._ltc(px, scene, state, dtype)
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene)
        return px.scatter(out)

    # --------------------------------------------------------------------------------------- kernels

    def _ltc(self, px, scene, state, dtype) -> torch.Tensor:
        """``[N, 3]``: the LTC integral of every rect light at the foreground pixels (world frame), in
        blocks of :data:`techniques._chunk.DEFAULT_BLOCK` pixels (:func:`techniques._chunk.chunked`);
        :func:`_ltc_block` works on rows (``[3, n]`` vectors and colours, ``[4, n]`` corner components)."""
        view = px.view.to(dtype)
        ns, ng = px.shading_normal.to(dtype), px.geometric_normal.to(dtype)
        n = ns.clone()                                   # the hemisphere rule's normal (pixel_frame's n)
        away = (dot(ns, view) <= 0).nonzero()[:, 0]
        if away.numel():
            n[away] = ng[away]
        kd, ks, f0, alpha = _materials(scene, px, dtype)
        visible = front_facing(px.geometric_normal, px.view)
        rows = [t.T.contiguous() for t in (n, view, px.position.to(dtype))] + [kd, ks, f0]
        table = {k: state[k] for k in ("inv", "magnitude", "fresnel")}
        lights = [(torch.stack([c, c + u, c + u + v, c + v]), c, light.normal.to(dtype), light.radiance.to(dtype))
                  for light in rect_lights(scene)
                  for c, u, v in [tuple(t.to(dtype) for t in (light.corner, light.u, light.v))]]
        spec_on = (ks > 0).any(0)
        out = torch.empty(3, px.count, dtype=dtype)
        for s in chunked(px.count, block_size()):
            spec = spec_on[s].nonzero()[:, 0]
            out[:, s] = _ltc_block(*(r[:, s] for r in rows), visible[s], alpha[s], spec, table, lights,
                                   lambda i, s=s: _frame_tangent(px, dtype, s, i))
        return out.T


def _frame_tangent(px, dtype, s: slice, i: torch.Tensor) -> torch.Tensor:
    """The hemisphere rule's tangent ``[k, 3]`` (world, :func:`techniques.common.pixel_frame`'s) of the
    pixels ``i`` of block ``s``: the view's tangential part where the view is along the normal."""
    rows = torch.arange(px.count)[s][i]
    return shading_frame(px.shading_normal[rows], px.geometric_normal[rows], px.tangent[rows],
                         px.view[rows]).t.to(dtype)


def _ltc_block(n, view, x, kd, ks, f0, visible, alpha, spec, table, lights, tangent) -> torch.Tensor:
    """One block of :meth:`LtcArea._ltc`: ``[3, n]`` (rows: colour channels) from the hemisphere rule's
    normal, the view, the position (world) and the materials k_d, k_s, f0, all ``[3, n]`` (rows: the
    components), the eye test and alpha ``[n]``, the pixels ``spec`` ``[k]`` with k_s > 0 (the only
    ones whose M^-1 polygon is integrated), the LTC table, the lights ``(corners [4, 3], corner,
    normal, radiance)`` (world) and ``tangent(pixels) -> [k, 3]``, the frame's tangent where the view
    is along the normal.

    On components: the pixel's frame (t1 the view's part orthogonal to n, t2 = n x t1, n), the rect's
    corners in it as ``[4, n]`` x, y, z, and M^-1 (whose (1, 1) entry is 1 and the rest of its middle
    row and column 0) applied to the k_s pixels' x and z alone; the diffuse and the specular polygons
    are integrated in one :func:`techniques._ltc.form_factor_components` call (``[4, n + k]``)."""
    dtype = view.dtype
    m = view.shape[1]
    nx, ny, nz = n
    vx, vy, vz = view
    ox, oy, oz = x
    cos_v = vx * nx + vy * ny + vz * nz
    t1x, t1y, t1z = vx - cos_v * nx, vy - cos_v * ny, vz - cos_v * nz
    length = (t1x * t1x + t1y * t1y + t1z * t1z).sqrt_()
    inv = 1.0 / length.clamp_min(torch.finfo(dtype).tiny)
    t1x, t1y, t1z = t1x.mul_(inv), t1y.mul_(inv), t1z.mul_(inv)
    # at normal incidence the lobe is isotropic about n: any tangent serves (the frame's own)
    along = (length <= 1e-6).nonzero()[:, 0]
    if along.numel():
        t = tangent(along)
        t1x[along], t1y[along], t1z[along] = t[:, 0], t[:, 1], t[:, 2]
    t2x, t2y, t2z = ny * t1z - nz * t1y, nz * t1x - nx * t1z, nx * t1y - ny * t1x
    k = spec.numel()
    if k:
        look = _ltc.lookup(table, cos_v[spec].clamp(0.0, 1.0), alpha[spec])
        m00, m02, m20, m22 = look["inv"].T.contiguous()
        f0s = f0[:, spec]
        scale = ks[:, spec] * (f0s * look["magnitude"] + (1.0 - f0s) * look["fresnel"])      # [3, k]
    basis = [(t1x, t1y, t1z), (t2x, t2y, t2z), (nx, ny, nz)]
    out = torch.zeros(3, m, dtype=dtype)
    for corners, c, normal, radiance in lights:
        rx = corners[:, 0, None] - ox                                                 # [4, n]
        ry = corners[:, 1, None] - oy
        rz = corners[:, 2, None] - oz
        lx, ly, lz = (torch.mul(rx, bx).addcmul_(ry, by).addcmul_(rz, bz) for bx, by, bz in basis)
        if k:
            sx, sz = lx.index_select(1, spec), lz.index_select(1, spec)
            ff = _ltc.form_factor_components(torch.cat([lx, sx * m00 + sz * m02], dim=1),
                                             torch.cat([ly, ly.index_select(1, spec)], dim=1),
                                             torch.cat([lz, sx * m20 + sz * m22], dim=1))
        else:
            ff = _ltc.form_factor_components(lx, ly, lz)
        value = kd * ff[:m]
        if k:
            value.index_add_(1, spec, scale * ff[m:])
        front = (ox - c[0]) * normal[0] + (oy - c[1]) * normal[1] + (oz - c[2]) * normal[2] > 0
        lit = front & visible
        out += keep(value.mul_(radiance[:, None]), lit_bits(lit, dtype).expand(3, m))
    return out
