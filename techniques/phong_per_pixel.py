"""phong_per_pixel: per-pixel Blinn-Phong with a local viewer, the exact baseline (survey §6.1, [7]).

§6.1 describes OpenGL's lighting: the Blinn-Phong model evaluated per vertex and Gouraud-interpolated,
and notes that per-pixel evaluation removes the interpolation error. This technique is that per-pixel
evaluation: the scene's own ``blinn_phong`` material (normalised as DESIGN.md defines it) under its
point and directional lights, per G-buffer pixel, with the true (local) view vector. It has no
precompute and no knob; against the unshadowed reference its error is float32 rounding alone. It casts
no shadows (Figure 11 claims none).
"""

from __future__ import annotations

from .common import delta_light_reason, direct_delta, model_reason
from .registry import SHADING_CHANNELS, Technique, register


@register("phong_per_pixel")
class PhongPerPixel(Technique):
    """Blinn-Phong evaluated per pixel with a local viewer (the exact per-pixel baseline)"""
    survey = "§6.1 [7]"
    capabilities = frozenset({"certain_isotropic", "dynamic_lighting", "dynamic_objects"})
    needs = SHADING_CHANNELS
    probes = ("blinn_phong_teapot", "bump_plane", "textured_blinn_phong")
    unsupported = ("diffuse_corner", "lambert_sphere_studio", "unlit_teapot")

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"blinn_phong"}) or delta_light_reason(scene)

    def shade(self, gbuffer, scene, state):
        px = gbuffer.pixels()
        return px.scatter(direct_delta(gbuffer, scene))
