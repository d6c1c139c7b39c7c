"""bump_blinn_phong: Kilgard's per-pixel bump-mapped Blinn-Phong (survey §6.3.1, [41] after Blinn [6]).

§6.3.1: the normal is perturbed per pixel (Blinn 1978) and the Blinn-Phong model (the survey's lighting
equation with k_d (n.l) and k_s (n.h)^N) is evaluated per pixel with it; "first, the normals are encoded
in a texture map", then l and h are expressed in the surface's tangent space (Kilgard 2000, [41]).

What is implemented, and the choices made:

- Precompute: a tangent-space normal map of ``resolution`` x ``resolution`` texels over the unit UV
  square (texel centres ((i + 0.5)/R, (j + 0.5)/R), row 0 at v = 1, the convention of
  :class:`shadelab.brdf.texture.ImageTexture`). From a height map it is Blinn's first-order perturbation
  exactly as :mod:`shadelab.brdf.bump` defines it, n + A [h_u (n x P_v) + h_v (P_u x n)] / |P_u x P_v|,
  written in the tangent frame (t along dP/du, b = n x t) of the triangle that covers the texel in UV
  (A the amplitude, h_u and h_v the height map's derivatives as :func:`shadelab.brdf.bump.height_gradient`
  gives them, central differences looked up bilinearly). For a plane of side s this is Kilgard's
  ``(-A h_u/s, -A h_v/s, 1)`` normalised; Kilgard used one constant "bump scale" for the whole map,
  which is exact only where the parameterisation does not stretch: measured on a sphere, a constant
  scale (the UV-area mean |P_u|, |P_v|) plateaus at relMSE 8.8e-5, so the map is baked against the
  mesh's own P_u, P_v per texel instead (the choice of today's normal-map bakers; texels outside the UV
  map take the mean). This is why the precompute reads ``geometry`` as well as ``materials``; it never
  reads lights, so the technique keeps ``dynamic_lighting``. A material with a tangent-space ``normal_map`` is resampled into
  the map instead.
- Encoding (``encoding``): ``rgb8`` (default, Kilgard's: normalised, then (n + 1)/2 rounded to 8 bits per
  channel; note the flat normal (0, 0, 1) has no exact RGB8 code, (128, 128, 255) tilts it by 0.3
  degrees), or ``float`` (32-bit float texels, the later hardware).
- Shade: the map looked up bilinearly with repeat (GL_REPEAT: the height map is a tiled texture that
  repeats, as the material's own textures do), then renormalised (Kilgard's normalisation cube map /
  per-pixel normalise), and taken to the world frame by the unperturbed tangent frame of the G-buffer:
  the interpolated vertex normal and the interpolated vertex tangent Gram-Schmidt'ed against it,
  bitangent = normal x tangent (never the G-buffer's exact ``shading_normal``, which is the reference's).
  Then the scene's own ``blinn_phong`` (:mod:`shadelab.brdf`) with that normal, under the hemisphere
  rule of :mod:`shadelab.brdf.shading`, for every point and directional light.
- Self-shadowing (``self_shadow``): ``kilgard`` (default) multiplies each light by Kilgard's
  s = min(1, 8 max(n.l, 0)), n the unperturbed (interpolated) normal, which darkens light within about
  7 degrees of the surface's horizon, on top of the hemisphere rule's step (the reference's);
  ``step`` is the hemisphere rule alone. Neither casts shadows from other geometry (Figure 11 claims
  none; the reference has them).

Knob ``resolution``: nested doublings of the normal map converge to the exactly bumped reference (up to
the 8-bit quantisation with ``rgb8``).
"""

from __future__ import annotations

import dataclasses

import torch

from shadelab.brdf.shading import shading_frame
from shadelab.schema import Integer, String

from ._bump import ENCODINGS, encode_normals, mapped_normals, normal_map, normal_maps  # noqa: F401 (public here too)
from .common import (blinn_phong_columns, blinn_phong_sum, delta_light_reason, eval_scene_brdf, model_reason,
                     object_groups, shade_delta)
from .registry import Technique, param, register

SELF_SHADOW = ("kilgard", "step")


@dataclasses.dataclass(frozen=True)
class Params:
    resolution: int = param(256, Integer(ge=1, le=8192), "normal-map texels per side")
    encoding: str = param("rgb8", String(tuple(ENCODINGS)),
                          "normal-map texels: rgb8 (Kilgard's 8 bit per channel) or float")
    self_shadow: str = param("kilgard", String(SELF_SHADOW), "kilgard: s = min(1, 8 max(n.l, 0)); step: the "
                             "hemisphere rule alone")


@register("bump_blinn_phong")
class BumpBlinnPhong(Technique):
    """Kilgard's bump mapping: per-pixel Blinn-Phong with a tangent-space normal map (RGB8 or float) built from the
    height map, bilinear lookup and renormalisation, Kilgard's self-shadowing clamp"""
    survey = "§6.3.1 [41]"
    capabilities = frozenset({"certain_isotropic", "bump_mapping", "dynamic_lighting"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"geometry", "materials"})
    needs = ("position", "geometric_normal", "normal", "uv", "view")
    probes = ("bump_plane", "textured_blinn_phong")
    unsupported = ("unlit_teapot", "lambert_sphere_studio", "ward_torus")
    extremes = ({"resolution": 1, "encoding": "rgb8", "self_shadow": "kilgard"},
                {"resolution": 2, "encoding": "float", "self_shadow": "step"},
                {"resolution": 1024, "encoding": "rgb8", "self_shadow": "kilgard"})

    def supports(self, scene) -> str | None:
        reason = model_reason(scene, {"blinn_phong"})
        if reason:
            return reason
        reason = delta_light_reason(scene)
        if reason:
            return reason
        for o in scene.objects:
            if o.material.has_bump and o.mesh.uvs is None:
                return f"object {o.name!r} has a bump map but no texture coordinates"
        return None

    def precompute(self, scene) -> dict:
        """``{"maps": {object index (str): [R, R, 3] float32 decoded tangent-space normals}}``."""
        p = self.params
        maps = normal_maps(scene, p.resolution, p.encoding)
        return {"maps": maps, "resolution": p.resolution, "encoding": p.encoding}

    def perturbed_normals(self, gbuffer, scene, state) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(bumped normal, unperturbed normal, unperturbed tangent), world ``[N, 3]`` in gb's dtype."""
        return mapped_normals(gbuffer, scene, state["maps"])

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in gb's dtype, 0 on the background (no shadows from geometry): the
        fused Blinn-Phong light sum (:func:`techniques.common.blinn_phong_sum`) on the bumped normal,
        with Kilgard's clamp on the unperturbed one; :meth:`shade_loop` is the same sum by the generic
        light loop (the oracle of tests/techniques/test_bump_blinn_phong.py)."""
        px = gbuffer.pixels()
        bumped, n, _t = self.perturbed_normals(gbuffer, scene, state)
        material, index = blinn_phong_columns(scene, px, gbuffer.dtype)
        total = blinn_phong_sum(scene, px.position, bumped, px.geometric_normal, px.view, material, index,
                                clamp_normal=n if self.params.self_shadow == "kilgard" else None)
        return px.scatter(total)

    def shade_loop(self, gbuffer, scene, state):
        """:meth:`shade` by :func:`techniques.common.shade_delta` with ``blinn_phong``'s ``eval`` in the
        bumped normal's frame and Kilgard's clamp as a visibility: ``[B, H, W, 3]`` in gb's dtype."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        bumped, n, t = self.perturbed_normals(gbuffer, scene, state)
        frame = shading_frame(bumped, px.geometric_normal, t, px.view)
        groups = object_groups(scene, px, dtype)
        kilgard = None
        if self.params.self_shadow == "kilgard":
            def kilgard(i, wi, dist):
                # Kilgard's self-shadowing clamp on the unperturbed normal
                return (8.0 * (n * wi).sum(-1)).clamp(0.0, 1.0)
        total = shade_delta(gbuffer, scene, lambda wi_l, wo_l, lit: eval_scene_brdf(groups, wi_l, wo_l),
                            visibility=kilgard, frame=frame)
        return px.scatter(total)
