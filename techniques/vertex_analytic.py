"""vertex_analytic: an analytic isotropic BRDF evaluated per vertex, Gouraud-interpolated
(survey §6.2.1, NVIDIA's vertex-shader Minnaert [62] of Minnaert's model [56]).

§6.2.1: "some BRDFs can be implemented directly in such a vertex shader. NVIDIA [62] has shown that
e.g. the Minnaert BRDF [56] can be implemented per vertex. This technique can also produce Gouraud
artifacts, if the used mesh is not tesselated finely enough." The vertex program evaluates the
scene's own model exactly (:mod:`shadelab.brdf`; Minnaert by default in the probe scenes) at every
vertex: its position, vertex normal and tangent frame, the material's parameters at the vertex's uv,
the view vector from each camera's eye (local viewer, so per camera b), the point and directional
lights of Eq. 8, unshadowed; the hemisphere rule at the vertex with its vertex normal. The colours are
then interpolated with the G-buffer's exact barycentrics. The error against the unshadowed reference is
interpolation alone; no knob (the mesh's ``subdivisions``, swept in the scene, is its curve).

Served: any analytic isotropic model (lambert, phong, phong_fresnel, modified_phong, blinn_phong,
cook_torrance, minnaert; ward with alpha_x = alpha_y; ashikhmin_shirley with nu = nv; lafortune
with cx = cy), decided by the model's own ``isotropic`` flag at every vertex. Not served: ``mirror``
(a delta, no analytic value at a vertex), ``banks`` (anisotropic by construction), anisotropic
parameters, bump or normal maps (a vertex program sees no per-pixel normal), environment lights.
"""

from __future__ import annotations

import torch

from shadelab import brdf as brdf_module

from ._vertex import shade_gouraud, vertex_surface
from .common import delta_light_reason
from .registry import Technique, register


@register("vertex_analytic")
class VertexAnalytic(Technique):
    """an analytic isotropic BRDF (Minnaert [56] as in [62]) per vertex, Gouraud-interpolated"""
    survey = "§6.2.1 [62, 56]"
    capabilities = frozenset({"certain_isotropic"})
    needs = ("geometric_normal", "view")
    probes = ("minnaert_torus", "textured_blinn_phong")
    unsupported = ("ward_torus", "banks_torus", "lafortune_aniso_point", "shift_variant_textured",
                   "mirror_sphere_point", "bump_plane", "lambert_sphere_studio")

    def supports(self, scene) -> str | None:
        reason = delta_light_reason(scene)
        if reason:
            return reason
        vs = None
        for k, obj in enumerate(scene.objects):
            mat = obj.material
            if mat.model == "mirror":
                return "mirror is a delta BRDF: no analytic value to evaluate per vertex"
            if mat.model == "banks":
                return "banks is anisotropic (a lobe about the tangent); needs an isotropic model"
            if mat.has_bump:
                return f"object {obj.name!r} has a bump or normal map, which per-vertex shading cannot resolve"
            if mat.is_textured:
                vs = vs or vertex_surface(scene)
                lo, hi = int(vs.offsets[k]), int(vs.offsets[k + 1])
                params = mat.params_at(vs.uv[lo:hi], hi - lo, torch.float64)
            else:
                params = mat.params_at(None, 1, torch.float64)
            iso = brdf_module.get(mat.model).flags(params)["isotropic"]
            if not bool(iso.all()):
                return f"{mat.model} with these parameters is anisotropic (object {obj.name!r}); needs an isotropic model"
        return None

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]``: per-vertex colours interpolated per pixel (:func:`_vertex.shade_gouraud`)."""
        return shade_gouraud(gbuffer, scene)
