"""prt_glossy: precomputed radiance transfer for glossy surfaces (survey §7.5.1, Sloan, Kautz and
Snyder [71], Eq. 50-51; the BRDF integration of Kautz, Sloan and Snyder [38], §7.4.4, Eq. 44-48).

Eq. 50: ``L_out(v) = integral L_s(l) V_p(l) f*_r(v, l) dl``. [71] precomputes, per vertex, a transfer
matrix T_p that maps the lighting's SH vector L to the SH vector of the *transferred incident radiance*
(the lighting times visibility, plus interreflected light), ``L*_p = T_p L``; rotates it into the
local frame, ``L*w_p = R_p T_p L``; and integrates it against the BRDF product's coefficients c_i(v)
of [38] (Eq. 51: ``L_prt(v) = sum_i L*w_p,i c_i(v)``).

The technique's steps (the registry's protocol; the shared code is :mod:`techniques._prtglossy`, whose
docstring states the transfer exactly):

* precompute (``reads`` geometry and materials): the per-vertex matrices T ``[V, n^2, n^2, C]`` float64
  (world frame, vertices of all objects in scene order), ``transfer``:

  - ``unshadowed``: T = I (stored once, ``[1, n^2, n^2, 1]``): the result is ``kautz_sh_brdf``'s;
  - ``shadowed`` (default): ``T_ij = integral Y_i V_p Y_j dw`` as the identity minus the occluded part,
    by ``rays`` uniformly distributed directions over each vertex's upper hemisphere (the lower one
    taken as unoccluded: f* is zero there), C = 1: colourless, ``n^4`` floats per vertex (625 at the
    default 5 bands);
  - ``interreflected`` (``bounces`` 1-3; pair it with the scene's): plus the light bounced 1 to ``bounces``
    times off Lambertian reflectors (every surface's k_d / pi term; its glossy lobe is not a reflector),
    C = 3: ``3 n^4`` floats per vertex (1875 at 5 bands);

  and the view tables of the BRDF product c(v) of every distinct material (``kautz_sh_brdf``'s:
  ``resolution`` x ``resolution`` parabolic map of the local view; textured linear parameters split).
* react (``react_reads`` lights): the environment projected on ``bands`` bands, ``L`` ``[n^2, 3]``
  (bilinear: the exact integral of the reading the reference integrates). A turned environment needs
  no new precompute: [71]'s dynamic lighting.
* shade (the kernel): per vertex ``T_p L`` ``[V, n^2, 3]`` (float64 state times L), Gouraud-interpolated
  to each foreground pixel with the exact barycentrics, rotated into the pixel's tangent frame (the
  hemisphere rule's frame) by the batched SH rotation, dotted with c(v) at the pixel's local view.

Cast shadows on a receiver (the ground under a torus) are the receiver's own transfer: resolved where
its vertices are dense enough (the probes' ground has 33 x 33 vertices); self-shadowing and cast
shadows are the same computation.

Approximations, stated: the lighting and the transferred radiance truncated to ``bands`` bands (the
``bands`` knob: sharp lobes and sharp shadows need more; storage grows as n^4); the Monte Carlo estimate
of the occluded part (``rays``); per-vertex visibility (from the vertex, lifted 2e-5 of the scene's
extent along its normal) linearly interpolated over triangles; the view table's bilinear interpolation
(``resolution``) and its quadrature (~1e-5); the hemisphere rule's n_g . l > 0 clause, which f* does
not see; for ``interreflected``, reflectors' glossy lobes left out. Negative values of the truncated
expansion (Gibbs ringing, in deep shadow mostly) are clamped at 0 per pixel.

Figure 11: arbitrary isotropic and anisotropic BRDFs (not the delta mirror), shift-variant through the
linear textured parameters, self-shadowing, interreflections, dynamic lighting. Environment light
only: point and directional lights are refused (they would need their own shadow rays each frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.schema import Integer

from . import _prtglossy as PG
from . import _shbrdf as SB
from ._transfer import TransferParams
from .registry import param, register

__all__ = ["PRTGlossy", "Params"]


@dataclass(frozen=True)
class Params(TransferParams):
    bands: int = param(5, Integer(ge=2, le=8), "SH bands n of the transfer, the lighting and the BRDF (n^2 coefficients)")
    resolution: int = param(16, Integer(ge=2, le=128), "R texels per side of the parabolic view table of c(v)")


@register("prt_glossy")
class PRTGlossy(PG.GlossyTransfer):
    """per-vertex SH transfer matrices by ray casting (unshadowed, shadowed or interreflected), transferred
    radiance interpolated, rotated per pixel and integrated against the BRDF (Eq. 51)"""
    survey = "§7.5.1 [71] (Eq. 50-51)"
    Params = Params
    knob = "bands"
    probes = ("prt_glossy_torus_ground_studio", "prt_ward_torus_ground_studio", "prt_torus_ground_studio",
              "prt_textured_torus_ground_studio")
    unsupported = ("lambert_sphere_studio_point", "blinn_phong_teapot", "mirror_sphere_sky",
                   "phong_textured_exponent_sky")
    # (the first setting is the one the dynamic-scene checks use; small view tables: the anisotropic
    # Ward probe projects its table per texel)
    extremes = ({"rays": 16, "bands": 3, "resolution": 4}, {"transfer": "unshadowed", "bands": 5, "resolution": 3},
                {"rays": 1, "bands": 2, "resolution": 2}, {"bands": 8, "rays": 4, "resolution": 2},
                {"transfer": "interreflected", "bounces": 3, "rays": 4, "bands": 3, "resolution": 2})
    invalid = ({"bands": 1}, {"bands": 9}, {"rays": 0}, {"transfer": "ambient"}, {"bounces": 4},
               {"transfer": "shadowed", "bounces": 2})

    def precompute(self, scene) -> dict:
        """``{"T": [V, n^2, n^2, C] float64 (world; [1, ...] for unshadowed), "bands", "resolution",
        "material_index", "base_i", "linear_i", "unit_i_<name>"}`` (module docstring)."""
        p = self.params
        T = PG.transfer_matrices(scene, p.bands, p.rays, p.transfer, p.bounces, p.seed)
        return {"T": T, "bands": p.bands, "resolution": p.resolution,
                **SB.view_tables(scene, p.bands, p.resolution)}

    def vertex_radiance(self, scene, state: dict) -> torch.Tensor:
        """``T_p L`` per vertex ``[V, n^2, 3]`` (world SH): each vertex's transfer matrix times the lighting."""
        return PG.transferred_radiance(state["T"], state["L"], PG.vertex_count(scene))
