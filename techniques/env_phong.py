"""env_phong: Phong environment maps (survey §7.3.3, Heidrich and Seidel [29], Miller and Hoffman [54];
Eq. 19-23), with the diffuse (irradiance) map of §7.3.2 (Eq. 18).

Precompute (reads materials and lights): for every distinct exponent N of the scene's ``phong`` /
``phong_fresnel`` materials one prefiltered map of the normalised Phong lobe,

    Q_N(r) = integral over the lobe's hemisphere r.l > 0 of (N+1)/(2 pi) (r.l)^N L_in(l) dl   (Eq. 22),

and one irradiance map E(n) = integral over n.l > 0 of (n.l) L_in(l) dl (Eq. 18), each in the
parameterisation ``parameterization`` (default ``paraboloid``, the dual paraboloid of [29]; also
``latlong``, ``cube``, ``sphere``) at ``resolution`` R (a 2R x R lat-long, R x R cube faces, an R x R
sphere map, two R x R paraboloid images), prefiltered by :mod:`techniques._envspec` (downsampled
solid-angle-correct copy of the map, sums restricted to the lobe's support cone; see there).

Per frame, per foreground pixel (batched, the hemisphere rule's normal n, the view v, the mirrored
view r_v = 2 (n.v) n - v, both maps looked up bilinearly in the G-buffer's dtype):

- ``variant: plain`` (``phong`` materials, DESIGN.md's Eq. 19 with its lobe normalised):
  L = k_d/pi E(n) + k_s Q_N(r_v)                                          (Eq. 21-22)
- ``variant: fresnel`` (``phong_fresnel`` materials, Eq. 23's mix, Schlick F of n.v with ``f0``):
  L = (1 - F(n.v)) k_d/pi E(n) + F(n.v) k_s Q_N(r_v)                      (Eq. 23)

``lambert`` objects are served by the diffuse map alone in both variants. Point and directional
lights, if the scene has any beside its environment, are added exactly (:func:`direct_delta`). No
shadows: the precompute ignores geometry (Figure 11: certain isotropic only).

Exactness. The Eq. 20 -> 21 step is exact for this model (the 1/(n.l) of Eq. 19 cancels the cosine);
Eq. 22 is not: the map integrates over the lobe's own hemisphere r.l > 0, the model (and the
reference) over the surface's, n.l > 0 (and n_g.l > 0). So the technique over-estimates the glossy
term by the lobe's share below the horizon: under uniform light it returns k_s where the truth is
k_s A(theta_v), A = 0.959, 0.803, 0.612 at theta_v = 60, 75, 85 degrees for N = 10 (the test measures
this per pixel). The diffuse map is exact up to its resolution (and to the n_g.l > 0 clause). Beyond
that, the error is the map's resolution and the bilinear reading (the ``resolution`` knob) and the
prefilter's source quadrature (about 1e-3 relative).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.schema import Integer, String

from . import _envphong as EL
from . import _envspec as PF
from .common import (
    environment_of,
)
from .registry import SHADING_CHANNELS, Technique, param, register

VARIANTS = {"plain": "phong", "fresnel": "phong_fresnel"}


@dataclass(frozen=True)
class Params:
    resolution: int = param(32, Integer(ge=2), "map size per side")
    variant: str = param("plain", String(tuple(VARIANTS)), "plain (Eq. 22) or fresnel (Eq. 23's mix)")
    parameterization: str = param("paraboloid", PF.PARAMETERIZATION, "map layout: latlong, cube, sphere, paraboloid")


@register("env_phong")
class EnvPhong(Technique):
    """Phong environment map: a Phong-lobe prefiltered map per exponent (Eq. 22) plus the irradiance map, looked up
    by r_v and n; Eq. 23's Fresnel mix as variant"""
    survey = "§7.3.3 [29, 54] (Eq. 19-23)"
    capabilities = frozenset({"certain_isotropic"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"materials", "lights"})
    needs = SHADING_CHANNELS
    probes = ("phong_sphere_studio", "textured_lambert_sphere_studio")
    unsupported = ("phong_textured_exponent_sky", "ward_sphere_sky", "blinn_phong_teapot")
    extremes = ({"resolution": 2, "parameterization": "latlong"}, {"resolution": 2, "parameterization": "cube"},
                {"resolution": 2, "parameterization": "sphere"}, {"resolution": 2, "parameterization": "paraboloid"},
                {"resolution": 16, "parameterization": "cube"})

    def _model(self) -> str:
        return VARIANTS[self.params.variant]

    def supports(self, scene) -> str | None:
        return EL.lobe_reason(scene, self._model(), "env_phong")

    def precompute(self, scene) -> dict:
        """``{"parameterization", "resolution", "exponents": [K] float64, "glossy": [*map, 3K] float64
        (Q_N per exponent), "irradiance": [*map, 3] float64}`` (world frame)."""
        env = environment_of(scene)
        param = PF.canonical(self.params.parameterization)
        exps = EL.constant_exponents(scene, self._model())
        state = {"parameterization": param, "resolution": self.params.resolution,
                 "exponents": torch.tensor(exps, dtype=torch.float64),
                 "irradiance": EL.irradiance_map(env, param, self.params.resolution)}
        state["glossy"] = (EL.phong_maps(env, exps, param, self.params.resolution) if exps
                           else torch.zeros(0))
        return state

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background (world frame)."""
        param, dtype = state["parameterization"], gbuffer.dtype
        exps = [float(e) for e in state["exponents"].tolist()]
        return EL.shade_lobes(
            gbuffer, scene, lambda n: EL.lookup(param, state["irradiance"], n, dtype),
            lambda k, r: EL.lookup(param, state["glossy"][..., 3 * k:3 * k + 3], r, dtype), exps)
