"""Private helpers of the "envphong" family (configs/sweeps/envmap_envphong.yaml: env_phong,
mcallister_lafortune_env).

The prefiltering itself is group "envspec"'s shared :mod:`techniques._envspec` (imported, not
copied): a solid-angle-correct downsampled cube copy of the environment whose texels are small
against the lobe (or the map's own lat-long nodes with their exact bilinear weights when the lobe is
as sharp as the map's texels), each output texel's sum restricted to its kernel's support cone
(Phong lobes: the cone outside which the normalised lobe holds < 1e-6 of its power; the clamped
cosine: the hemisphere). Two of its arguments are set here (:data:`MAX_SOURCE`, :data:`PER_BIN`, for cost alone). This
module only stacks such maps and reads them back:

- :func:`phong_maps`: Q_N(r) = integral (N+1)/(2 pi) max(r . l, 0)^N L_in(l) dl (survey Eq. 22 with
  the normalised lobe) for several exponents, as one ``[*map_shape, 3 K]`` image so that one bilinear
  lookup reads every level at once;
- :func:`irradiance_map`: E(n) = integral max(n . l, 0) L_in(l) dl (Eq. 18 without k_d / pi);
- :func:`lobe_reason`, :func:`constant_exponents`, :func:`exponent_at`: the scenes a technique that
  filters one map per constant Phong exponent serves (``env_phong``, ``paraboloid_filtering``), its
  exponents, and which one a pixel group reads; :func:`shade_lobes`, their kernel given the maps;

All maps are world-frame, float64, in one of ``_envspec.PARAMETERIZATIONS``.
"""

from __future__ import annotations

import torch

from shadelab.brdf.base import schlick
from shadelab.brdf.shading import front_facing
from shadelab.geometry.sampling import reflect

from . import _envspec as PF
from .common import (
    delta_lights,
    direct_delta,
    environment_reason,
    models_of,
    object_groups,
    pixel_frame,
)

__all__ = ["phong_maps", "irradiance_map", "lookup", "lobe_reason", "constant_exponents", "exponent_at",
           "shade_lobes",
           "MAX_SOURCE", "PER_BIN"]

F64 = torch.float64
#: The source cube copy is capped at 256 texels per face side (the shared default is 512): with the
#: shared width/8 rule this changes nothing for N <= ~450 and keeps N = 1e4 (stress) at 4x fewer texels.
MAX_SOURCE = 256
#: Outputs per spatially coherent bin: 16 instead of the shared 256, so that a bin's bounding cone is
#: small against sharp lobes on small maps (measured 4-5x faster at R = 8..32 for N = 30..1e4).
PER_BIN = 16


def _prefiltered(env, parameterization: str, resolution: int, kernel) -> torch.Tensor:
    src = PF.make_source(env, kernel.width, max_source=MAX_SOURCE)
    return PF.prefilter_map(env, parameterization, resolution, kernel, dtype=F64, source=src, per_bin=PER_BIN)


def phong_maps(env, exponents, parameterization: str, resolution: int) -> torch.Tensor:
    """Normalised Phong-lobe maps for K exponents -> ``[*map_shape, 3 K]`` float64 (level k in
    channels 3k..3k+2), world frame."""
    maps = [_prefiltered(env, parameterization, resolution, PF.phong_kernel(float(n))) for n in exponents]
    return torch.cat(maps, dim=-1)


def irradiance_map(env, parameterization: str, resolution: int) -> torch.Tensor:
    """E(n) ``[*map_shape, 3]`` float64, world frame (clamped-cosine kernel)."""
    return _prefiltered(env, parameterization, resolution, PF.cosine_kernel())


def lookup(parameterization: str, image: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """Bilinear lookup of a world-frame map at world ``dirs [M, 3]`` -> ``[M, C]`` in ``dtype`` (computed in
    it: float32 coordinates and filter for float32, :func:`techniques._envspec.lookup`)."""
    return PF.lookup(parameterization, image.to(dtype), dirs.to(dtype), dtype)


def lobe_reason(scene, model: str, technique: str) -> str | None:
    """Why ``technique``, which filters the environment with one lobe per constant exponent of
    ``model`` materials (and serves lambert ones by their irradiance), cannot serve ``scene``; None
    if it can."""
    reason = environment_reason(scene)
    if reason:
        return reason
    others = models_of(scene) - {model, "lambert"}
    if others:
        return f"needs {model} (or lambert) materials; the scene has {', '.join(sorted(others))}"
    for o in scene.objects:
        if o.material.model == model and not isinstance(o.material.params["exponent"], torch.Tensor):
            return f"the exponent is a texture; {technique} filters one map per (constant) exponent"
    return None


def constant_exponents(scene, model: str) -> list[float]:
    """The distinct exponents of the scene's ``model`` materials, ascending (a map each)."""
    return sorted({float(o.material.params["exponent"].reshape(-1)[0]) for o in scene.objects
                   if o.material.model == model})


def exponent_at(scene, px, sel: torch.Tensor) -> float:
    """The exponent of the object that the pixels ``sel`` (``[N]`` bool, one object group of
    :func:`techniques.common.object_groups`) belong to."""
    return float(scene.objects[int(px.instance[sel][0])].material.params["exponent"].reshape(-1)[0])


def shade_lobes(gbuffer, scene, irradiance, glossy, exponents: list[float]) -> torch.Tensor:
    """The kernel of the techniques that filter one map per Phong exponent: ``[B, H, W, 3]`` in the
    G-buffer's dtype, per foreground pixel ``k_d/pi E(n) + k_s Q_N(r_v)`` (``phong``), Eq. 23's mix
    ``(1 - F) k_d/pi E + F k_s Q_N`` with Schlick's F of n.v (``phong_fresnel``), ``k_d/pi E`` (``lambert``);
    zero where the pixel sees a triangle's back; plus the delta lights exactly.

    Args:
        irradiance: ``E(n)`` for world normals ``[N, 3]`` -> ``[N, 3]`` (the shading dtype).
        glossy: ``Q(k, r)`` for the k-th exponent of ``exponents`` and world mirrored views ``[M, 3]``
            -> ``[M, 3]``.
        exponents: the exponents the maps were filtered for (:func:`constant_exponents`).
    """
    px = gbuffer.pixels()
    dtype = gbuffer.dtype
    n, v = pixel_frame(px).n, px.view.to(dtype)
    ndv = (n * v).sum(-1)
    r = reflect(v, n)
    irr = irradiance(n)
    out = torch.zeros(px.count, 3, dtype=dtype)
    for sel, model, P in object_groups(scene, px, dtype):
        diffuse = P["kd"] * (irr[sel] / torch.pi)
        if model.key == "lambert":
            out[sel] = diffuse
            continue
        spec = P["ks"] * glossy(exponents.index(exponent_at(scene, px, sel)), r[sel])
        if model.key == "phong_fresnel":
            F = schlick(P["f0"], ndv[sel])
            out[sel] = (1.0 - F) * diffuse + F * spec
        else:
            out[sel] = diffuse + spec
    out = torch.where(front_facing(px.geometric_normal, v)[:, None], out, torch.zeros_like(out))
    if delta_lights(scene):
        out = out + direct_delta(gbuffer, scene).to(dtype)
    return px.scatter(out)
