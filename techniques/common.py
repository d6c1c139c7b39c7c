"""Pieces every technique kernel shares: per-pixel frames, per-object BRDF evaluation, delta lights.

Kernels work on the compacted foreground (``gb.pixels()``, ``[N, C]``) in the G-buffer's dtype and
scatter back at the end. The hemisphere rule is :mod:`shadelab.brdf.shading`'s, the BRDFs
:mod:`shadelab.brdf`'s: a technique's error is its own approximation, never a different model.
"""

from __future__ import annotations

import torch

from shadelab import brdf as brdf_module
from shadelab.lighting.lights import EnvironmentLight, incident, scene_lights
from shadelab.brdf.shading import Frame, lit_side, shading_frame

__all__ = ["pixel_frame", "object_groups", "eval_scene_brdf", "delta_lights", "direct_delta",
           "has_environment", "environment_of", "environment_reason", "models_of", "model_reason", "delta_light_reason"]


def pixel_frame(px) -> Frame:
    """The hemisphere rule's frame per foreground pixel (world, ``[N, 3]`` each)."""
    return shading_frame(px.shading_normal, px.geometric_normal, px.tangent, px.view)


def object_groups(scene, px, dtype: torch.dtype) -> list[tuple[torch.Tensor, object, dict]]:
    """(pixel selection ``[N]``, BRDF, parameters ``{name: [n_k, C]}``) per object in the foreground."""
    out = []
    for k, sel in px.objects():
        mat = scene.objects[k].material
        uv = px.uv[sel].to(torch.float64) if mat.is_textured else None
        out.append((sel, brdf_module.get(mat.model), mat.params_at(uv, int(sel.sum()), dtype)))
    return out


def eval_scene_brdf(groups, wi_l: torch.Tensor, wo_l: torch.Tensor) -> torch.Tensor:
    """f_r cos(theta_i) of each pixel's own material, local directions ``[N, 3]`` -> ``[N, 3]``."""
    out = torch.zeros_like(wi_l)
    for sel, model, params in groups:
        out[sel] = model.eval(wi_l[sel], wo_l[sel], params)
    return out


def delta_lights(scene) -> list:
    return [light for light in scene_lights(scene) if not isinstance(light, EnvironmentLight)]


def has_environment(scene) -> bool:
    return any(isinstance(light, EnvironmentLight) for light in scene_lights(scene))


def models_of(scene) -> set[str]:
    return {o.material.model for o in scene.objects}


def model_reason(scene, allowed, label: str | None = None) -> str | None:
    """None if every object's material model is in ``allowed``, else the reason a technique gives:
    ``"needs {label} materials; the scene has {the others}"`` (label defaults to the allowed keys)."""
    others = models_of(scene) - set(allowed)
    if not others:
        return None
    return f"needs {label or ' or '.join(sorted(allowed))} materials; the scene has {', '.join(sorted(others))}"


def delta_light_reason(scene) -> str | None:
    """None if the scene is lit by point or directional lights alone (at least one), else why not: the
    supports() rule of every local-illumination technique (survey §6, Eq. 8)."""
    if has_environment(scene):
        return "point and directional lights only; the scene has an environment light"
    if not delta_lights(scene):
        return "needs a point or directional light"
    return None


def direct_delta(gb, scene, visibility=None) -> torch.Tensor:
    """Exact direct lighting from the point and directional lights ``[N, 3]`` (gb's dtype).

    ``visibility(light_index, wi [N, 3], dist [N]) -> [N]`` in [0, 1] multiplies each light (shadow
    techniques pass theirs); None means unshadowed.
    """
    px = gb.pixels()
    dtype = gb.dtype
    frame = pixel_frame(px)
    wo_l = frame.to_local(px.view)
    groups = object_groups(scene, px, dtype)
    total = torch.zeros(px.count, 3, dtype=dtype)
    for i, light in enumerate(delta_lights(scene)):
        wi, irradiance, dist = incident(light, px.position)
        ok = lit_side(frame, px.geometric_normal, wi)
        f = eval_scene_brdf(groups, frame.to_local(wi), wo_l)
        term = torch.where(ok[:, None], f * irradiance.to(dtype), 0.0)
        if visibility is not None:
            term = term * visibility(i, wi, dist)[:, None]
        total += term
    return total


def environment_of(scene):
    """The scene's single environment light's EnvMap, or None."""
    envs = [lt for lt in scene_lights(scene) if isinstance(lt, EnvironmentLight)]
    return envs[0].envmap if envs else None


def environment_reason(scene) -> str | None:
    """None if the scene has exactly one environment light, else why not (read from the spec, so
    that no map is built)."""
    n = sum(1 for spec in scene.lights if spec["type"] == "environment")
    if n == 0:
        return "needs an environment light"
    if n > 1:
        return f"one environment light only; the scene has {n}"
    return None
