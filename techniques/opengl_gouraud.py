"""opengl_gouraud: fixed-function OpenGL lighting, Blinn-Phong per vertex, Gouraud-interpolated
(survey §6.1, the Blinn-Phong model [7] of Eq. 8 under point lights).

§6.1: "standard OpenGL only evaluates the model at every vertex and uses bilinear interpolation within
triangles (also called Gouraud shading) ... for more specular objects, this often results in
undersampled highlights." This technique is that structure with the lab's exact ``blinn_phong`` model
(DESIGN.md's normalisation, so that its only difference from ``phong_per_pixel`` is where it is
evaluated):

- per vertex: the vertex's own position, vertex normal and tangent, the material's parameters at the
  vertex's uv; the view vector from each camera's eye to the vertex (GL_LIGHT_MODEL_LOCAL_VIEWER on),
  so the vertex colours are computed per camera b; the point and directional lights of Eq. 8,
  unshadowed (fixed-function OpenGL casts no shadows);
- the hemisphere rule at the vertex with its vertex normal (n . l > 0; n . v <= 0 gives 0, the BRDF's
  upper-hemisphere domain);
- per pixel: the vertex colours interpolated with the G-buffer's exact barycentrics (perspective-
  correct, as the interpolation of the hit point's barycentrics on the triangle); pixels seeing the
  back of a triangle are 0 (as in the reference).

The error against the unshadowed reference is interpolation alone; it has no knob: the mesh's
``subdivisions``, swept in the scene, is its curve. Exact where the shading is affine over every
triangle, e.g. a Lambertian (ks = 0) plane under a directional light (constant shading).
"""

from __future__ import annotations

from ._vertex import shade_gouraud
from .common import delta_light_reason, model_reason
from .registry import Technique, register


@register("opengl_gouraud")
class OpenGLGouraud(Technique):
    """fixed-function OpenGL: Blinn-Phong per vertex (local viewer), Gouraud-interpolated"""
    survey = "§6.1 [7]"
    capabilities = frozenset({"certain_isotropic", "dynamic_lighting", "dynamic_objects"})
    needs = ("geometric_normal", "view")
    probes = ("blinn_phong_teapot", "heightfield_grazing", "textured_blinn_phong")
    unsupported = ("cook_torrance_spheres", "lambert_sphere_studio", "unlit_teapot")

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"blinn_phong"}) or delta_light_reason(scene)

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]``: per-vertex colours interpolated per pixel (:func:`_vertex.shade_gouraud`)."""
        return shade_gouraud(gbuffer, scene)
