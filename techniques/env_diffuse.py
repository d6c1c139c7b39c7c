"""env_diffuse: the brute-force irradiance environment map (survey §7.3.2, [54, 21]; Eq. 18).

Eq. 18: a Lambertian surface under distant light reflects ``L_o = k_d/pi E(n)`` with the irradiance
``E(n) = integral L_in(w) max(n . w, 0) dw``, a function of the normal alone. Miller-Hoffman [54] and
Greene [21] precompute E for every normal into an environment map (a cosine-weighted prefilter of the
environment) and look it up per pixel by the normal. This technique does exactly that:

* precompute: E at the texel directions of a world-frame map in ``parameterization`` (default
  ``cube``, 6 x R x R; also latlong [R, 2R], sphere, paraboloid) at ``resolution`` R, by
  :func:`techniques._envspec.prefilter_map` with :func:`techniques._envspec.cosine_kernel`:
  the sum over a solid-angle-correct downsampled cube copy of the environment (the module's source
  rule: a 32 x 32 x 6 cube copy for the cosine lobe, supersampled from the full map, so the sun is
  integrated with its full power; worst relative error of E on a constant map 2e-4), restricted to the hemisphere about each texel direction;
  "brute force" as the survey says (every source texel of the hemisphere, no SH);
* shade: ``k_d(x)/pi * lookup(E, n)`` bilinear, n the hemisphere rule's frame normal (shading normal,
  or geometric where it faces away from the eye), plus the scene's point and directional lights
  evaluated exactly (shadelab.brdf's lambert via techniques.common.direct_delta, unshadowed).

Approximations, stated: E is tabulated and bilinearly interpolated (error -> 0 with resolution, the
knob); the hemisphere rule's ``n_g . l > 0`` condition is not applied inside the integral (E is a
function of one normal; where a shading normal departs from n_g this differs from the reference);
no self-shadowing and no interreflection (the reference with ``shadows: true`` shows what it misses).
Against the reference's irradiance on a convex Lambert object it converges to the closed form (a
constant environment: E = pi L exactly; a band-limited SH environment: shadelab.lighting.sh's
``irradiance_from_sh``).

Figure 11: ``diffuse``; the precompute reads only ``lights`` (the map), so objects move freely:
``dynamic_objects``. A new environment needs a new map (not ``dynamic_lighting``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.schema import Integer

from . import _envspec as P
from .common import diffuse_image, environment_of, environment_reason, model_reason, pixel_frame
from .registry import SHADING_CHANNELS, Technique, param, register


@dataclass(frozen=True)
class Params:
    resolution: int = param(16, Integer(ge=2, le=1024), "R texels per side of the irradiance map")
    parameterization: str = param("cube", P.PARAMETERIZATION, "its layout: latlong, cube, sphere, paraboloid")


@register("env_diffuse")
class EnvDiffuse(Technique):
    """brute-force irradiance environment map (cosine prefilter), looked up by the normal, times k_d/pi"""
    survey = "§7.3.2 [54, 21] (Eq. 18)"
    capabilities = frozenset({"diffuse", "dynamic_objects"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"lights"})
    needs = SHADING_CHANNELS
    probes = ("lambert_sphere_studio", "lambert_sphere_studio_point",
              "textured_lambert_sphere_studio")
    unsupported = ("phong_spheres_sky", "diffuse_corner")
    extremes = ({"resolution": 2, "parameterization": "latlong"}, {"resolution": 2, "parameterization": "cube"},
                {"resolution": 2, "parameterization": "sphere"}, {"resolution": 2, "parameterization": "paraboloid"},
                {"resolution": 16, "parameterization": "latlong"})

    def supports(self, scene) -> str | None:
        return model_reason(scene, {"lambert"}) or environment_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"param": str, "irradiance": image float32}``: E(n) at the texel directions (world)."""
        env = environment_of(scene)
        p = P.canonical(self.params.parameterization)
        E = P.prefilter_map(env, p, self.params.resolution, P.cosine_kernel())
        return {"param": p, "irradiance": E.contiguous()}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_d/pi E(n)`` (+ exact delta lights), per
        foreground pixel (normals ``[N, 3]`` world)."""
        n = pixel_frame(gbuffer.pixels()).n
        return diffuse_image(gbuffer, scene, P.lookup(state["param"], state["irradiance"], n))
