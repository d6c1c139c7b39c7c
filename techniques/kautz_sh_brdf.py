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
* shade, per foreground pixel: the hemisphere rule's frame (t, b, n), ``L^w_p = R_p L`` (Eq. 47) by
  [38]'s own zxzxz factorisation of the SH rotation of that frame, applied to the lighting vector
  without building R_p (:func:`shadelab.lighting.sh.rotate_shared`, the Euler angles of the frame by
  :func:`techniques._shbrdf.frame_trig`), the bilinear lookup of ``c(v)`` at the local view (one fused
  gather, :func:`techniques._shbrdf.gather_sum`) and the dot product (Eq. 48); point and directional
  lights beside the environment are added exactly (:func:`techniques.common.direct_delta`).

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

from shadelab.brdf.shading import front_facing, shading_frame
from shadelab.lighting.sh import rotate_shared, sh_project_envmap, shared_basis
from shadelab.schema import Integer

from . import _shbrdf as SB
from ._chunk import block_size, chunked
from .common import (
    delta_lights,
    direct_delta,
    environment_of,
    environment_reason,
    object_groups,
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
        lighting rotated per pixel into its (t, b, n) frame, ``[n^2, 3, b]`` a block).

        Issue 14: per block of pixels the frame's Euler angles (:func:`techniques._shbrdf.frame_trig`)
        turn the one lighting vector by the zxzxz factorisation (its first two factors one small product,
        :func:`shadelab.lighting.sh.rotate_shared`), the view table is read by one fused bilinear gather
        (:func:`techniques._shbrdf.gather_sum`, tables in the pair layout) and the dot product runs
        coefficient-major; the heavy per-coefficient work walks blocks of
        :data:`techniques._shbrdf.KERNEL_BLOCK` pixels, which stay in the cache."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        bands, res = int(state["bands"]), int(state["resolution"])
        light = state["light"].to(dtype)
        k = light.shape[0]
        basis = shared_basis(light, bands)                                                    # [K 3, 2n - 1]
        ng, view = px.geometric_normal, px.view.to(dtype)
        out = torch.zeros(px.count, 3, dtype=dtype)
        index = state["material_index"]
        for sel, _model, P in object_groups(scene, px, dtype):
            idx = sel.nonzero().squeeze(1)
            i = index[int(px.instance[idx[0]])]
            linear = list(state[f"linear_{i}"])
            table = SB.pair_tables([state[f"base_{i}"]] + [state[f"unit_{i}_{p}"] for p in linear], dtype)
            for so in chunked(idx.numel(), block_size()):
                ii = idx[so]
                frame = shading_frame(px.shading_normal[ii], ng[ii], px.tangent[ii], view[ii])
                trig = SB.frame_trig(frame, bands)
                cols, w = SB.lookup_weights(frame.to_local(view[ii]), res)
                lin = [P[p][so].to(dtype) for p in linear]
                for si in chunked(ii.numel(), SB.KERNEL_BLOCK):
                    b = si.stop - si.start
                    local = rotate_shared([t[:, si] for t in trig], light, bands, basis)      # [K, 3, b] Eq. 47
                    c_all = SB.gather_sum(cols[si], w[si], table).view(b, 1 + len(linear), k, 3)
                    c = c_all[:, 0]
                    for j in range(len(linear)):
                        c = c.addcmul(lin[j][si][:, None, :], c_all[:, 1 + j])
                    c = c.reshape(b, k * 3).t().contiguous().view(k, 3, b)
                    out[ii[si]] = (local * c).sum(0).t()                                         # Eq. 48
        out = torch.where(front_facing(ng, px.view)[:, None], out, torch.zeros((), dtype=dtype))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene).to(dtype)
        return px.scatter(out)
