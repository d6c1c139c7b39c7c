"""prt_diffuse: precomputed radiance transfer for diffuse surfaces (survey §7.5.1, Sloan, Kautz and
Snyder [71]; Eq. 52-54).

[71] writes the light a Lambertian point p reflects under distant lighting ``L(w)`` as a linear map of
the lighting's SH coefficients: ``L_o(p) = rho_p / pi sum_i T_i(p) L_i`` with a transfer vector
``T(p)`` precomputed per vertex, and ``L_i = integral L Y_i`` projected per frame. Three transfers:

* ``unshadowed``: ``T_i = integral max(n . w, 0) Y_i(w) dw``, in closed form ``A^_l Y_lm(n)``
  (Funk-Hecke; the transfer of ``sh_irradiance``, here per vertex);
* ``shadowed`` (the default): ``T_i = integral V_p(w) max(n . w, 0) Y_i(w) dw`` with the vertex's
  visibility V_p, by ray casting (Embree) over ``rays`` cosine-distributed directions per vertex: the
  closed form minus the occluded part (:func:`techniques._transfer.shadowed_transfer`), so that a convex
  object gets the unshadowed transfer exactly;
* ``interreflected``: [71]'s iteration for ``bounces`` Lambertian bounces. Written per vertex for the
  light *arriving* (receiver albedo left out, so that a textured albedo is applied per pixel):
  ``U^0 = T / pi`` (shadowed), ``U^{b+1}_p = 1/D sum_d [front hit] (rho U^b)(q_d)``, the hit q_d's
  value interpolated over its triangle with the hit's barycentrics (:func:`techniques._transfer.gather`),
  and ``L_o(x) = rho(x) sum_i U_i(x) L_i`` with ``U = U^0 + ... + U^bounces``: U has a colour axis,
  since the albedos of the surfaces light bounces off tint it.

The technique's steps (the registry's protocol):

* precompute (``reads`` geometry and materials: the bounces carry the albedo; unshadowed and shadowed
  transfers depend on the geometry alone, but the registry's ``reads`` is one per technique, so a new
  material recomputes them too): ``U`` ``[V, bands**2, C]`` float64 per vertex of all objects (scene
  order; C = 1, or 3 for ``interreflected``), world frame;
* react (``react_reads`` lights): the environment projected on ``bands`` bands
  (:func:`shadelab.lighting.sh.sh_project_envmap`, ``bilinear``: the exact integral of the reading the
  reference integrates; rotation and scale in) ``[bands**2, 3]``. A turned environment needs no new
  precompute: [71]'s dynamic lighting;
* shade: per vertex ``E_v = pi U_v . L`` ``[V, 3]``, interpolated over each pixel's triangle with the
  G-buffer's exact barycentrics (Gouraud, as [71] shades per vertex), then ``k_d(x)/pi E`` with the
  pixel's own k_d (:func:`techniques.common.diffuse_image`); 0 where a pixel sees a triangle's back.

Ground planes and other receivers are meshes like any other: each of their vertices has its own
transfer, so a shadow *cast* on the ground is captured where the ground's vertices are dense enough to
resolve it (the per-vertex sampling of [71]); self-shadowing and cast shadows are the same computation.

Approximations, stated: the truncation to ``bands`` bands (the lighting's detail beyond band
``bands - 1`` is lost: the shadows of a small bright source blur, [60]'s point); the Monte Carlo
estimate of the occluded part (``rays``, the knob: its error falls like a stratified estimator's);
per-vertex sampling and linear interpolation over triangles; visibility from the vertex (lifted 2e-5
of the scene's extent along its normal) rather than from each shaded point; the bounce's values at hit
points interpolated from vertices. ``interreflected`` adds its ``bounces`` whatever the scene's
``bounces`` asks of the reference (a sweep pairs them; a mismatch is scored as the error it is).
Negative results of the truncated expansion are not clamped.

Figure 11: ``diffuse``, ``self_shadowing``, ``interreflections``, ``dynamic_lighting``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.schema import Integer

from ._transfer import INTERREFLECTED, TransferParams, cast, cosine_directions, cosine_transfer, gather, shadowed_transfer
from ._vertex import vertex_groups, vertex_surface
from .common import diffuse_image, environment_reason, environment_sh, model_reason
from .registry import Technique, param, register

__all__ = ["PRTDiffuse", "vertex_transfer"]

F64 = torch.float64


@dataclass(frozen=True)
class Params(TransferParams):
    bands: int = param(3, Integer(ge=3, le=10), "SH bands L of the transfer and the lighting (L^2 coefficients)")


def vertex_transfer(scene, bands: int, rays: int, transfer: str, bounces: int = 1, seed: int = 0,
                    desc: str = "prt_diffuse rays") -> torch.Tensor:
    """The per-vertex transfer ``U`` ``[V, bands**2, C]`` (float64, world; module docstring) of the
    scene's vertices (all objects, scene order): ``T / pi`` with C = 1 for ``unshadowed`` and
    ``shadowed``, ``U^0 + ... + U^bounces`` with C = 3 for ``interreflected``."""
    vs = vertex_surface(scene)
    if transfer == "unshadowed":
        return (cosine_transfer(vs.normal, bands) / math.pi)[:, :, None]
    dirs = cosine_directions(vs.normal, vs.tangent, vs.bitangent, rays, seed)              # [V, D, 3]
    hits = cast(scene, vs.position, vs.normal, dirs, desc=desc, hits=transfer == "interreflected")
    u = (shadowed_transfer(vs.normal, hits, bands) / math.pi)[:, :, None]                # [V, K, 1]
    if transfer == "shadowed":
        return u
    albedo = torch.cat([params["kd"].to(F64).expand(sl.stop - sl.start, 3)
                        for sl, _model, params in vertex_groups(scene, vs, F64)])         # [V, 3]
    v, k = u.shape[:2]
    cur = u.expand(v, k, 3)
    total = cur.clone()
    for _ in range(int(bounces)):
        cur = gather(scene, hits, (albedo[:, None, :] * cur).reshape(v, k * 3)).reshape(v, k, 3)
        total = total + cur
    return total


@register("prt_diffuse")
class PRTDiffuse(Technique):
    """per-vertex SH transfer vectors by ray casting (unshadowed, shadowed or interreflected), dotted with the
    lighting's SH per vertex, interpolated, times k_d/pi"""
    survey = "§7.5.1 [71] (Eq. 52-54)"
    capabilities = frozenset({"diffuse", "self_shadowing", "interreflections", "dynamic_lighting"})
    capability_params = INTERREFLECTED
    Params = Params
    knob = "rays"
    reads = frozenset({"geometry", "materials"})
    needs = ("geometric_normal", "view")
    probes = ("prt_torus_ground_studio", "prt_torus_ground_studio_bounce", "prt_textured_torus_ground_studio",
              "lambert_sphere_studio", "lambert_sphere_sky")
    unsupported = ("lambert_sphere_studio_point", "phong_sphere_studio", "diffuse_corner",
                   "prt_glossy_torus_ground_studio", "prt_ward_torus_ground_studio")
    # (the first setting is the one the dynamic-scene checks use)
    extremes = ({"rays": 32}, {"transfer": "unshadowed"}, {"rays": 1}, {"bands": 10, "rays": 16},
                {"transfer": "interreflected", "rays": 16}, {"transfer": "interreflected", "bounces": 3, "rays": 4})
    invalid = ({"bands": 2}, {"bands": 11}, {"rays": 0}, {"transfer": "ambient"}, {"bounces": 4},
               {"transfer": "shadowed", "bounces": 2})

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"lambert"}) or environment_reason(scene, alone=True)

    def precompute(self, scene) -> dict:
        """``{"U": [V, bands**2, C] float64, "bands": L}`` (module docstring; world frame, vertices of
        all objects in scene order)."""
        p = self.params
        u = vertex_transfer(scene, p.bands, p.rays, p.transfer, p.bounces, p.seed)
        return {"U": u, "bands": p.bands}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"L"`` ``[bands**2, 3]`` float64: the environment's SH coefficients (world)."""
        return {**state, "L": environment_sh(scene, state["bands"])}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_d(x)/pi E(x)``, ``E`` the per-vertex
        ``pi U_v . L`` ``[V, 3]`` interpolated with the exact barycentrics."""
        dtype = gbuffer.dtype
        u, light = state["U"].to(dtype), state["L"].to(dtype)
        if u.shape[2] == 1:                                                                 # colourless transfer
            e_vertex = math.pi * (u[:, :, 0] @ light)                                        # [V, 3]
        else:
            e_vertex = math.pi * torch.einsum("vkc,kc->vc", u, light)
        return diffuse_image(gbuffer, scene, gbuffer.interpolate_compact(e_vertex))
