"""env_specular: Blinn-Newell mirror environment mapping (survey §7.3.1, [8]; Eq. 15).

Eq. 15: for a perfect mirror the reflected radiance is ``L_o(v) = k_s L_in(r_v)``, the environment
looked up in the mirrored view direction ``r_v = 2 (n.v) n - v``. Environment mapping, as the survey
describes it, stores ``L_in`` in one 2D parameterisation and looks it up per pixel with the texture
hardware's bilinear filter. This technique does exactly that:

* precompute: the scene's environment light (its rotation and scale applied) resampled into one
  world-frame map, ``parameterization`` in ``latlong`` ([R, 2R]), ``cube`` (6 x R x R, OpenGL),
  ``sphere`` (GL_SPHERE_MAP, R x R, viewing axis +Z; alias ``sphere_map``) or ``paraboloid``
  (Heidrich-Seidel's dual paraboloid [28], 2 x R x R; alias ``dual_paraboloid``) at ``resolution`` R,
  each texel the solid-angle-weighted average of the source map over the texel (supersampled
  with the parameterisation's Jacobian: shadelab.lighting.envmap's exact conversions, through
  :func:`techniques._envspec.resample`; ``supersample = 0`` picks about one sub-sample per source
  row covered, :func:`techniques._envspec.auto_supersample`);
* shade: ``k_s(x) * lookup(r_v)`` bilinear (edge-clamped within a cube face or disc image, as the
  hardware without seamless filtering), where the hemisphere rule of shadelab.brdf.shading lets light in
  (``n_s . r > 0`` and ``n_g . r > 0``; frame on n_g where n_s faces away from the eye), else 0.

It is exact up to the resampling and interpolation of the map: the reference's mirror estimator is
deterministic (the delta lobe: ``k_s lookup(r_v)`` with the same hemisphere rule), so the error
converges to 0 with resolution, and ``latlong`` at the source's own size with ``supersample = 1``
reproduces the reference to float rounding (the nodes are the source's texels). Distant-environment
assumptions: no self-occlusion (the reference with ``shadows: true`` sees the object in its own
reflection; this technique does not), no parallax.

Figure 11. TECHNIQUES.md says "specular only": mirrors are none of the survey's BRDF columns (not
diffuse, and "certain isotropic" means a family of glossy lobes), so no BRDF column is claimed. The
precompute reads only ``lights`` (the map), so objects may move and rotate freely: ``dynamic_objects``.
It does not claim ``dynamic_lighting``: a changed environment needs a new map (a resample, cheap, but a
precompute). Delta (point, directional) lights contribute nothing to a mirror (its ``eval`` is 0), so
they are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.brdf.shading import front_facing, lit_side
from shadelab.schema import Integer

from . import _envspec as P
from .common import environment_of, environment_reason, model_reason, object_groups, pixel_frame
from .registry import FRAME_CHANNELS, Technique, param, register


@dataclass(frozen=True)
class Params:
    parameterization: str = param("cube", P.PARAMETERIZATION, "map layout: latlong, cube, sphere, paraboloid")
    resolution: int = param(64, Integer(ge=2, le=4096), "R texels per side (latlong [R, 2R])")
    supersample: int = param(0, Integer(ge=0, le=64), "sub-samples per texel side of the resampling, 0 = automatic")


@register("env_specular")
class EnvSpecular(Technique):
    """mirror environment mapping: the environment in one parameterisation (latlong, cube, sphere, paraboloid), k_s
    L_in(r_v) looked up bilinearly"""
    survey = "§7.3.1 [8] (Eq. 15), parameterisations [28]"
    capabilities = frozenset({"dynamic_objects"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"lights"})
    needs = FRAME_CHANNELS
    probes = ("mirror_sphere_sky",)
    unsupported = ("mirror_sphere_point", "lambert_sphere_studio")
    extremes = ({"resolution": 2, "parameterization": "latlong"}, {"resolution": 2, "parameterization": "cube"},
                {"resolution": 2, "parameterization": "sphere"},
                {"resolution": 2, "parameterization": "paraboloid", "supersample": 64},
                {"resolution": 64, "parameterization": "cube", "supersample": 0})

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"mirror"}) or environment_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"param": str, "map": image float32}`` (world frame; shape per
        :func:`techniques._envspec.texel_directions` plus 3 channels)."""
        env = environment_of(scene)
        p = P.canonical(self.params.parameterization)
        img = P.resample(env, p, self.params.resolution, self.params.supersample)
        return {"param": p, "map": img.to(torch.float32).contiguous()}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_s lookup(r_v)`` per foreground pixel.

        Per pixel (``[N, 3]`` world): frame n (hemisphere rule), view v, ``r = 2 (n.v) n - v``."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        v = px.view
        r = 2.0 * (frame.n * v).sum(-1, keepdim=True) * frame.n - v
        ok = lit_side(frame, px.geometric_normal, r) & ((frame.n * v).sum(-1) > 0) & front_facing(px.geometric_normal, v)
        le = P.lookup(state["param"], state["map"], r).to(dtype)
        ks = torch.zeros(px.count, 3, dtype=dtype)
        for sel, _model, params in object_groups(scene, px, dtype):
            ks[sel] = params["ks"].to(dtype).expand(int(sel.sum()), 3)
        out = torch.where(ok[:, None], ks * le, torch.zeros((), dtype=dtype))
        return px.scatter(out)
