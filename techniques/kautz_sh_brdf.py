"""kautz_sh_brdf: arbitrary BRDFs under low-frequency environment light by SH in the tangent frame
(survey §7.4.4, Eq. 44-48; Kautz, Sloan and Snyder 2002 [38], "Fast, arbitrary BRDF shading for
low-frequency lighting using spherical harmonics").

Eq. 44-45: ``L_o(v) = integral L_in(l) f*(v_w, l_w) dl`` with the BRDF product ``f* = f_r max(n.l, 0)``
in the tangent frame. Eq. 46: for each local view direction, f* is a spherical function of l,
projected onto n^2 SH; Eq. 47: the world-frame lighting coefficients are rotated into each point's
tangent frame; Eq. 48: the integral is the dot product of the two vectors.

* precompute (``reads``: materials only): for every distinct material
  (:func:`techniques.common.distinct_materials`), the coefficients ``c_i(v)`` (n = ``bands``, default
  5 as in [38]) tabulated over an R x R parabolic map of the local view direction (R =
  ``resolution``), each projected by the model's own lobe-graded hemisphere quadrature
  (:func:`techniques._shbrdf.project_brdf`, 32 x 48 nodes per BRDF term, about 1e-5 absolute on the
  coefficients against 96 x 128). Isotropic models are projected once per distinct texel radius and
  rotated about n (exact); anisotropic ones (``ward``, ``banks``, ``ashikhmin_shirley``, anisotropic
  ``lafortune``) per texel, with the G-buffer tangent as x.
* react (``react_reads``: lights): the environment's world-frame SH coefficients L_j
  (:func:`shadelab.lighting.sh.sh_project_envmap`, the exact integral of the map as the renderer
  reads it).
* shade, per foreground pixel: the hemisphere rule's frame (t, b, n), the block-diagonal SH rotation
  R_p of that frame by Ivanic-Ruedenberg's recurrence, batched over pixels
  (:func:`shadelab.lighting.sh.sh_rotation_blocks`), ``L^w_p = R_p L`` (Eq. 47,
  :func:`techniques._shbrdf.rotate_lighting`), the bilinear lookup of ``c(v)`` at the local view
  (:func:`techniques._shbrdf.lookup_coefficients`) and the dot product (Eq. 48,
  :func:`techniques._shbrdf.dot`); point and directional lights beside the environment are added
  exactly (:func:`techniques.common.direct_delta`).

Spatially varying materials. A textured parameter is supported where f* is affine in it, channel by
channel (:data:`techniques._shbrdf.LINEAR`: k_d of every model with a diffuse term, k_s of the single-lobe models, r_d of
Ashikhmin-Shirley): the table is split as ``c = c_base + sum_p p(x) (c_{p=1} - c_base)`` with the
textured parameters at 0 in ``c_base``, which is exact (the projection is linear). Textured exponents,
roughnesses, alphas, Fresnel terms or Lafortune lobes are refused (one table per distinct value would
be needed).

Exactness. With a constant environment the result is L times the tabulated albedo (no truncation:
only L_00 is non-zero). In general the result is ``integral f*_v(l) L_n(l) dl`` with L_n the
environment truncated to n bands (equivalently f* truncated), up to (i) the bilinear interpolation of
c over v (the ``resolution`` knob), (ii) the projection's quadrature (~1e-5) and (iii) the hemisphere
rule's n_g . l > 0 clause, which f* (a function of the shading frame alone) does not see. The
truncation is the ``bands`` knob: sharp lobes (Blinn-Phong N = 60, Ward alpha 0.1) need many more
bands than [38]'s five, which is the technique's documented limit (low-frequency lighting). No
shadows and no interreflections.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.brdf.shading import front_facing
from shadelab.lighting.sh import sh_project_envmap
from shadelab.schema import Integer

from . import _shbrdf as SB
from ._chunk import block_size, chunked
from .common import (
    delta_lights,
    direct_delta,
    environment_of,
    environment_reason,
    object_groups,
    pixel_frame,
)
from .registry import SHADING_CHANNELS, Technique, param, register



@dataclass(frozen=True)
class Params:
    bands: int = param(5, Integer(ge=1, le=12), "n SH bands of the BRDF and the lighting (n^2 coefficients)")
    resolution: int = param(16, Integer(ge=2, le=128), "R texels per side of the parabolic view table")


@register("kautz_sh_brdf")
class KautzShBrdf(Technique):
    """BRDF product projected onto SH per local view direction (parabolic table), lighting SH rotated into each
    pixel's tangent frame (Eq. 47), dot product (Eq. 48)"""
    survey = "§7.4.4 [38] (Eq. 44-48)"
    capabilities = frozenset({"isotropic", "anisotropic", "shift_variant", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "bands"
    reads = frozenset({"materials"})
    needs = SHADING_CHANNELS
    probes = ("glossy_teapot_sky", "ward_sphere_sky", "banks_torus_studio", "lafortune_aniso_studio",
              "phong_sphere_studio", "textured_lambert_sphere_studio", "lambert_sphere_studio_point",
              "kautz_sh_brdf_textured_ward_torus_studio")
    unsupported = ("mirror_sphere_sky", "blinn_phong_teapot", "phong_textured_exponent_sky")
    extremes = ({"bands": 3, "resolution": 4}, {"bands": 1, "resolution": 2}, {"bands": 7, "resolution": 3})

    def supports(self, scene) -> str | None:
        return environment_reason(scene) or SB.material_reason(scene)

    # ------------------------------------------------------------------------------ precompute

    def precompute(self, scene) -> dict:
        """``{"bands", "resolution", "material_index": [object -> i], "linear_i": [names],
        "base_i": [R, R, n^2 * 3] float64, "unit_i_<name>": [R, R, n^2 * 3] float64}``: the tangent-frame
        coefficients c(v) of each distinct material over the parabolic view map (textured linear
        parameters at 0 in ``base_i``; ``unit_i_<name>`` the change for that parameter at 1)."""
        n, res = self.params.bands, self.params.resolution
        return {"bands": n, "resolution": res, **SB.view_tables(scene, n, res)}

    def react(self, scene, state: dict) -> dict:
        """``state`` plus ``"light"``: the environment's world-frame SH coefficients ``[n^2, 3]`` float64."""
        env = environment_of(scene)
        return {**state, "light": sh_project_envmap(env, state["bands"]).to(torch.float64)}

    # ---------------------------------------------------------------------------------- shade

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background (world-frame
        lighting rotated per pixel into its (t, b, n) frame, ``[N, n^2, 3]``)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        wo = frame.to_local(px.view.to(dtype))
        rot = SB.frame_rotation(frame).to(dtype)                                              # [N, 3, 3]
        light = state["light"].to(dtype)
        n2 = light.shape[0]
        # per pixel: the rotation blocks (sum of (2l+1)^2 floats), the rotated lighting and c(v), n^2 x 3 each
        per_pixel = max(1, (sum((2 * l + 1) ** 2 for l in range(state["bands"])) * 2 + 6 * n2) // 192)
        block = block_size(per_pixel=per_pixel)
        out = torch.zeros(px.count, 3, dtype=dtype)
        index = state["material_index"]
        for sel, _model, P in object_groups(scene, px, dtype):
            idx = sel.nonzero().squeeze(1)
            i = index[int(px.instance[idx[0]])]
            base = state[f"base_{i}"].to(dtype)
            units = [(P[p].to(dtype), state[f"unit_{i}_{p}"].to(dtype)) for p in state[f"linear_{i}"]]
            for s in chunked(idx.numel(), block):
                ii = idx[s]
                c = SB.lookup_coefficients(base, wo[ii])
                for value, unit in units:
                    c = c + value[s][:, None, :] * SB.lookup_coefficients(unit, wo[ii])
                out[ii] = SB.dot(SB.rotate_lighting(rot[ii], light), c)                         # Eq. 47-48
        out = torch.where(front_facing(px.geometric_normal, px.view)[:, None], out, torch.zeros((), dtype=dtype))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene).to(dtype)
        return px.scatter(out)
