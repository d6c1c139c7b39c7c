"""horizon_ellipse: shadows in bump maps from an ellipse fitted to each texel's horizon (survey §6.4.2,
[25] Heidrich, Daubert, Kautz & Seidel 2000, "Illuminating micro geometry based on precomputed
visibility").

The survey (§6.4.2): "The other technique [25] fits an ellipse to the horizon, stores the parameters of
the ellipse in texture maps and performs per-pixel operations to check whether a pixel is inside or
outside the ellipse, i.e. whether it is lit or in shadow." Eq. 8 (point and directional lights) is
shaded with the exact BRDF of the scene (techniques/common.direct_delta and the hemisphere rule) times
this visibility.

Precompute (geometry and materials only; never lights, so moving a light reuses it): per texel of an
``R x R`` texture (``resolution``, the knob) of each height field (techniques/_horizon.py), the
horizon elevation e_k at ``fit_azimuths`` azimuths phi_k (marched as horizon_map does); the boundary of
the visible cone, projected orthographically onto the tangent (base) plane, is the closed curve of
points cos(max(e_k, 0)) (cos phi_k, sin phi_k) (a horizon below the base plane is clamped to it: the
representation covers the upper hemisphere, as the paper's). An ellipse is fitted to these points by
linear least squares in the conic form Q(x, y) = a x^2 + b x y + c y^2 + d x + e y = 1 (the zenith, at
the origin, is always visible from a height field, so the conic's constant can be normalised to -1).
The five coefficients are stored at ``precision`` (8 bit by default, the paper's RGBA-era textures:
each coefficient range-scaled over the texture to unorm; 5 bytes per texel).

Shade: the five coefficients are looked up bilinearly (clamp to edge), the light direction in the
tangent frame is projected to (x, y); lit where Q(x, y) < 1 and the light is above the base plane, hard
(no smoothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.texture import PRECISIONS
from shadelab.schema import Integer, String

from ._horizon import (F64, HorizonTechnique, height_fields, lerp_taps, light_local, march_horizons, quad_texels,
                       stored, texel_taps, texel_uv, visibility_fn)
from .common import direct_delta
from .registry import param, register

COEFFICIENTS = 5


@dataclass(frozen=True)
class Params:
    resolution: int = param(64, Integer(ge=2, le=4096), "ellipse texture side (texels)")
    fit_azimuths: int = param(32, Integer(ge=5, le=1024), "horizon samples the ellipse is fitted to, per texel")
    precision: str = param("8bit", String(PRECISIONS), "storage of the 5 conic coefficients")


def fit_ellipses(elev: torch.Tensor, phis: torch.Tensor) -> torch.Tensor:
    """Least-squares conics ``[M, 5]`` (a, b, c, d, e) through the projected horizons ``elev`` ``[M, K]``
    (radians, azimuths ``phis`` ``[K]``): Q(x, y) = a x^2 + b x y + c y^2 + d x + e y ~ 1."""
    r = torch.cos(elev.clamp(0.0, 0.5 * math.pi))
    x, y = r * torch.cos(phis), r * torch.sin(phis)
    design = torch.stack([x * x, x * y, y * y, x, y], dim=-1)                 # [M, K, 5]
    rhs = torch.ones(*x.shape, 1, dtype=F64)
    # normal equations, regularised a hair so that a degenerate texel still has a solution
    ata = design.transpose(1, 2) @ design + 1e-12 * torch.eye(COEFFICIENTS, dtype=F64)
    return torch.linalg.solve(ata, design.transpose(1, 2) @ rhs)[..., 0]


def conic(coef: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Q(x, y) for coefficients ``[N, 5]`` and points ``[N]`` (or ``[1]``: one point for every row)."""
    return (coef[:, 0] * x * x + coef[:, 1] * x * y + coef[:, 2] * y * y + coef[:, 3] * x + coef[:, 4] * y)


@register("horizon_ellipse")
class HorizonEllipse(HorizonTechnique):
    """an ellipse fitted (least squares) to each texel's projected horizon; light inside the ellipse is visible
    (Heidrich, Daubert, Kautz & Seidel 2000)"""
    survey = "§6.4.2 [25]"
    # Figure 11: self_shadowing is not claimed (HorizonTechnique's other two are): relMSE 0.152 on
    # self_shadowing/point_heightfield (`shadelab figure11 --compact`; bound 0.05; horizon_map 0.014 on the
    # same): one ellipse per texel does not follow the bumps' horizons under the grazing sun.
    capabilities = frozenset({"bump_mapping", "dynamic_lighting"})
    Params = Params
    knob = "resolution"
    extremes = ({"resolution": 2, "fit_azimuths": 5, "precision": "8bit"},
                {"resolution": 4, "fit_azimuths": 64, "precision": "fp16"},
                {"resolution": 8, "fit_azimuths": 5, "precision": "fp32"})

    def precompute(self, scene) -> dict:
        """``{"objects": [...], "ellipse_<k>": [R, R, 5] stored conic coefficients}`` (float64)."""
        p = self.params
        phis = torch.arange(p.fit_azimuths, dtype=F64) * (2.0 * math.pi / p.fit_azimuths)
        out = {"objects": []}
        for hf in height_fields(scene):
            uv = texel_uv(p.resolution).reshape(-1, 2)
            coef = fit_ellipses(march_horizons(hf, uv, phis), phis)
            lo, hi = coef.min(0).values, coef.max(0).values
            out["objects"].append(hf.obj)
            table = stored(coef, p.precision, lo, hi)
            out[f"ellipse_{hf.obj}"] = table.reshape(p.resolution, p.resolution, COEFFICIENTS)
        return out

    def visibility_fn(self, gb, scene, state):
        """``visibility(light_index, wi [N, 3], dist [N]) -> [N]`` (for direct_delta).

        Per point, the four texels' coefficients are one gather (``[n, 5, 4]``) blended in
        :func:`techniques._horizon.bilinear`'s order. One direction for every pixel (a directional
        light): Q is linear in the coefficients, so Q(x, y) is evaluated at the ``R x R`` texels first
        ``[R R]`` and each pixel reads one bilinear lookup of it (the same sum regrouped: equal up to
        rounding)."""
        def test(k, hf, uv, wi, memo):
            table = state[f"ellipse_{k}"]
            if "taps" not in memo:
                memo["taps"] = texel_taps(uv, table.shape[0])
            taps = memo["taps"]
            phi, s = light_local(hf, wi)
            r = torch.sqrt((1.0 - s * s).clamp_min(0.0))
            x, y = r * torch.cos(phi), r * torch.sin(phi)
            if phi.numel() == 1:
                q_texels = conic(table.reshape(-1, COEFFICIENTS), x, y).reshape(table.shape[:2])
                q = lerp_taps(quad_texels(q_texels).index_select(0, taps.base), taps)
            else:
                q = conic(lerp_taps(quad_texels(table).index_select(0, taps.base), taps), x, y)
            return (q < 1.0) & (s > 0)
        return visibility_fn(gb, scene, state, test)

    def shade(self, gbuffer, scene, state):
        """[B, H, W, 3] radiance in the G-buffer's dtype: exact BRDF x ellipse visibility."""
        px = gbuffer.pixels()
        return px.scatter(direct_delta(gbuffer, scene, visibility=self.visibility_fn(gbuffer, scene, state)))
