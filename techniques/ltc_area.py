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

from shadelab.brdf.shading import front_facing
from shadelab.lighting.lights import PointLight, RectLight, scene_lights
from shadelab.schema import Integer, String

from . import _ltc
from ._chunk import block_size, chunked
from .common import (DELTA_LIGHT_TYPES, delta_lights, direct_delta, model_reason,
                     object_groups, pixel_frame)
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
    """Per-pixel (k_d, k_s, f0 ``[N, 3]``, alpha ``[N]``): ``lambert`` has k_s = 0."""
    n = px.count
    kd = torch.zeros(n, 3, dtype=dtype)
    ks = torch.zeros(n, 3, dtype=dtype)
    f0 = torch.ones(n, 3, dtype=dtype)
    alpha = torch.ones(n, dtype=dtype)
    groups = object_groups(scene, px, dtype)
    for sel, model, params in groups:
        m = int(sel.sum())
        kd[sel] = params["kd"].to(dtype).expand(m, 3)
        if model.key == "ggx":
            ks[sel] = params["ks"].to(dtype).expand(m, 3)
            f0[sel] = params["f0"].to(dtype).expand(m, 3)
            alpha[sel] = params["alpha"].to(dtype)[:, 0].expand(m)
    return kd, ks, f0, alpha, groups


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
        blocks of a quarter of :data:`techniques._chunk.DEFAULT_BLOCK` pixels (:func:`techniques._chunk.chunked`), so that the ``[n, 8, 3]``
        clipped polygons of one block are the largest temporaries."""
        frame = pixel_frame(px)
        view = px.view.to(dtype)
        kd, ks, f0, alpha, _ = _materials(scene, px, dtype)
        visible = front_facing(px.geometric_normal, px.view)
        x = px.position.to(dtype)
        table = {k: state[k] for k in ("inv", "magnitude", "fresnel")}
        lights = [(torch.stack([c, c + u, c + u + v, c + v]), c, light.normal.to(dtype), light.radiance.to(dtype))
                  for light in rect_lights(scene)
                  for c, u, v in [tuple(t.to(dtype) for t in (light.corner, light.u, light.v))]]
        out = torch.zeros(px.count, 3, dtype=dtype)
        for s in chunked(px.count, block_size(per_pixel=4)):     # ~10 [n, 8, 3] temporaries alive
            out[s] = _ltc_block(frame.n[s].to(dtype), frame.t[s].to(dtype), view[s], x[s], visible[s],
                                kd[s], ks[s], f0[s], alpha[s], table, lights)
        return out


def _ltc_block(n, t, view, x, visible, kd, ks, f0, alpha, table, lights) -> torch.Tensor:
    """One block of :meth:`LtcArea._ltc`: ``[n, 3]`` from the hemisphere rule's normal and tangent, the
    view, the position ``[n, 3]`` (world), the eye test ``[n]``, the materials ``[n, 3]`` / ``[n]``, the
    LTC table and the lights ``(corners [4, 3], corner, normal, radiance)`` (world)."""
    dtype = view.dtype
    cos_v = (view * n).sum(-1)
    t1 = view - cos_v[:, None] * n
    length = t1.norm(dim=-1, keepdim=True)
    # at normal incidence the lobe is isotropic about n: any tangent serves (the frame's own)
    t1 = torch.where(length > 1e-6, t1 / length.clamp_min(torch.finfo(dtype).tiny), t)
    t2 = torch.linalg.cross(n, t1, dim=-1)
    basis = torch.stack([t1, t2, n], dim=1)                                           # [n, 3 (rows), 3]
    spec_on = (ks > 0).any(-1)
    any_spec = bool(spec_on.any())
    look = _ltc.lookup(table, cos_v.clamp(0.0, 1.0), alpha)
    minv = _ltc.inverse_from_table(look["inv"])                                        # [n, 3, 3]
    scale = f0 * look["magnitude"][:, None] + (1.0 - f0) * look["fresnel"][:, None]
    out = torch.zeros_like(view)
    for corners, c, normal, radiance in lights:
        rel = corners[None] - x[:, None]                                               # [n, 4, 3]
        local = torch.bmm(rel, basis.transpose(1, 2))                                  # basis @ rel, per vertex
        front = ((x - c) * normal).sum(-1) > 0
        diffuse = _ltc.polygon_form_factor(local)
        if any_spec:
            spec = _ltc.polygon_form_factor(torch.bmm(local, minv.transpose(1, 2)))
            spec = torch.where(spec_on, spec, torch.zeros_like(spec))
            value = kd * diffuse[:, None] + ks * scale * spec[:, None]
        else:                                   # k_s = 0 everywhere in the block: the same sum, spec = 0
            value = kd * diffuse[:, None] + ks * scale * torch.zeros_like(diffuse)[:, None]
        lit = front & visible
        out = out + torch.where(lit[:, None], value * radiance, torch.zeros((), dtype=dtype))
    return out
