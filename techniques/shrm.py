"""shrm: the spherical harmonic reflection map (survey §7.4.3, Eq. 41-43; Ramamoorthi-Hanrahan 2002 [66]).

Eq. 41-42: reparameterised by the reflected view direction ``r = 2 (n . v) n - v`` (world, unit), the
exit radiance of an isotropic BRDF under distant light is a function of (r, v) alone, the normal being
``n+ = (v + r) / |v + r|``::

    L_fs(r, v) = integral K(l; r, v) L_in(l) dl,   K(l; r, v) = f_r(l, v; n+) max(n+ . l, 0),

and Eq. 43 expands its variation in the view, ``L_fs(r, v) ~ sum_i B_i(r) y_i(v)`` (the SHRM). This
module computes that expansion exactly for the SH-truncated lighting, in four steps:

* BRDF coefficients (``precompute``, reads the materials only). In the frame of r (r = the SH pole,
  world +Y of the SH module; the view in the pole's half plane of azimuth 0 at polar angle
  ``theta' = 2 theta_o``, theta_o = angle(n+, v)), the kernel's SH coefficients in the light direction,
  ``c_lm(theta') = integral K(l') Y_lm(l') dl'`` (l < ``lighting_bands``), by Gauss-Legendre in cos
  theta_i times the uniform rule in phi_i on the hemisphere ``n+ . l > 0`` itself (the hemisphere cut is
  a grid line, so no discontinuity is sampled), at ``VIEW_NODES`` Gauss-Legendre nodes in cos theta'.
  Isotropy makes the kernel of a view at azimuth phi the one at azimuth 0 turned by phi about r, so
  the double projection onto Y_lm(l') Y_pq(v') (view bands p < ``bands``) is
  ``rho_(lm),(pq) = integral Y_pq(v') [R_phi c(theta')]_lm dv'``: [66]'s rho^_lpq, non-zero only
  for |m| = |q| (the azimuthal symmetry), so it is stored for the rows |m| < ``bands``.
* Lighting (``react``, reads the lights): the environment's SH coefficients L_lm (world frame,
  :func:`shadelab.lighting.sh.sh_project_envmap`, bilinear mode: the radiance the reference sees), then
  [66]'s conversion: at every node r of a Gauss-Legendre x uniform grid of reflection directions the
  lighting is turned into r's frame (``R_0(r) = R_x(-theta_r) R_y(-phi_r)``; only the rows |m| < bands
  are needed), combined with rho into the local view coefficients ``B_pq(r)`` and turned back to
  the world frame, ``B_i(r) = [M(R_0^-1) B(r)]_i``; last, each ``B_i(r)`` is projected onto SH in r.
  ``B_i(r)`` is band-limited to degree ``lighting_bands + bands - 2`` (the band-l lighting coupled to
  a band-p view spans r-bands |l - p| .. l + p), so the grid integrates it exactly and the SHRM is
  stored as ``B_ij`` (``[bands^2, J^2, 3]`` per material, J = lighting_bands + bands - 1) with no
  tabulation error: ``L_fs(r, v) = sum_ij B_ij y_i(v) Y_j(r)``, y_i the SH of the world view direction
  (Eq. 43 as the survey writes it: the band-limited view subspace is rotation invariant, so the view
  projection in world SH equals [66]'s projection in r's frame).
* Shading (``shade``): per foreground pixel, n the hemisphere rule's frame normal, v the pixel's own
  view (not a distant viewer: per pixel, exact for a local viewer, and equal to the per-frame 2D map
  that a distant viewer would tabulate), ``r = reflect(v, n)``, ``sum_ij B_ij y_i(v) Y_j(r)``; plus the
  scene's point and directional lights exactly (techniques.common.direct_delta, unshadowed). The sum
  is contracted as ``y(v) . [Y(r) B]`` in fixed-size blocks of pixels (:mod:`techniques._chunk`), so
  the ``[block, J^2]`` SH of r bound the kernel's memory (issue 14: 1024^2, B = 1, 5.4 GB and 50 s
  with the ``[N, P^2, J^2]`` product, 0.8 GB and 2.5 s blocked, loaded machine).

What it computes, exactly (to the quadrature of rho and rounding): the view-SH projection, bands <
``bands``, over the whole sphere of views about r (every view once: theta' from 0 to pi covers
theta_o from 0 to 90 degrees), of the exit radiance under the lighting truncated to ``lighting_bands``.

Approximations, stated:
- the lighting truncated to ``lighting_bands`` (ringing around a sun; the default 16 resolves Phong
  lobes to about N = 30: the lobe's SH decays like exp(-l^2 / 2N));
- the view truncated to ``bands`` (the knob: [66]'s quadratic and cubic orders are 3 and 4). Where the
  BRDF's kernel about r does not depend on the view, a single view band is exact: that holds for
  Phong's lobe except for its cut by the hemisphere n+ . l > 0 (which moves with the view), and for
  no other model; a Lambertian term, a function of n+, varies strongly with v at fixed r;
- rho by quadrature (hemisphere grid ``hemisphere_grid(lighting_bands)``, ``VIEW_NODES`` view
  elevations): its error is measured in tests/techniques/test_shrm.py against an independent oracle;
- the hemisphere rule's ``n_g . l > 0`` is not applied inside the integral (one normal per pixel), no
  self-shadowing, no interreflection.

Measured (scripts/repro_shrm.py, sky map, 16 lighting bands; accuracy = 1 - relative L2 error of the
reflected radiance over all (r, v), P = 3 / 4): lambert 0.904 / 0.930, phong N = 8 0.954 / 0.970,
N = 32 0.962 / 0.970, N = 128 0.981 / 0.983, blinn_phong N = 32 0.988 / 0.992, cook_torrance m = 0.2
0.933 / 0.947, m = 0.5 0.884 / 0.910, isotropic ward alpha = 0.2 0.970 / 0.981. So the
reparameterisation by r is not exact even for Phong (its horizon cut moves with the view); the
reaction ([66]'s conversion) takes 0.05 to 0.3 s here (their 0.1 to 2 s).

Served: one environment light (and any point or directional lights), every object's material an
untextured, non-delta model whose ``isotropic`` flag holds (lambert, phong, modified_phong,
phong_fresnel, blinn_phong, cook_torrance, ggx, minnaert, isotropic ward, ashikhmin_shirley and
lafortune, ...). Figure 11: ``isotropic``, ``dynamic_lighting`` (a new environment re-runs the
reaction alone) and ``dynamic_objects`` (nothing depends on the geometry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.shading import front_facing
from shadelab.geometry.sampling import reflect
from shadelab.lighting.sh import (
    band_of_index,
    pair_order,
    sh_eval,
    sh_eval_rows,
    sh_project_envmap,
    sh_rotation,
    sphere_quadrature,
)
from shadelab.schema import Integer

from ._chunk import block_size, chunked
from .common import (
    delta_lights,
    direct_delta,
    distinct_materials,
    environment_of,
    environment_reason,
    pixel_frame,
)
from .registry import SHADING_CHANNELS, Technique, param, register

F64 = torch.float64
#: Gauss-Legendre nodes in cos(theta') (theta' = angle(r, v)) of the view projection of rho.
VIEW_NODES = 40


def hemisphere_grid(lighting_bands: int) -> tuple[int, int]:
    """(n_theta, n_phi) of the light-direction quadrature on the hemisphere about n+ (Gauss-Legendre in
    cos theta_i on (0, 1) times the uniform rule in phi_i)."""
    n = max(48, 3 * lighting_bands)
    return n, 2 * n


@dataclass(frozen=True)
class Params:
    bands: int = param(3, Integer(ge=1, le=4),
                       "view-expansion bands P of Eq. 43 (P^2 maps B_i; [66]: quadratic = 3, cubic = 4)")
    lighting_bands: int = param(16, Integer(ge=1, le=24),
                                "SH bands of the lighting and of the BRDF in the light direction (16: "
                                "Phong lobes to N ~ 30 resolved)")


# ----------------------------------------------------------------------------------- SH helpers

def rotate_about_pole(coeffs: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """Coefficients of ``g(d) = f(R_y(phi)^-1 d)`` (f turned by phi about world +Y, the SH pole).

    Args:
        coeffs: ``[..., L^2, C]`` world-frame coefficients.
        phi: ``[K]`` angles (radians, right-handed about +Y: +Z turns towards +X).

    Returns:
        ``[K, ..., L^2, C]``.
    """
    L2 = coeffs.shape[-2]
    bands = round(math.sqrt(L2))
    m = torch.tensor([m for l in range(bands) for m in range(-l, l + 1)])
    idx = torch.arange(L2)
    partner = idx - 2 * m                                         # (l, m) -> (l, -m)
    am = m.abs().to(coeffs.dtype)
    ang = phi.to(coeffs.dtype)[:, None] * am[None, :]             # [K, L^2]
    c, s = torch.cos(ang), torch.sin(ang)
    sign = torch.where(m > 0, -1.0, 1.0).to(coeffs.dtype)         # g_m = c_m cos - c_-m sin; g_-m = c_m sin + c_-m cos
    sign = torch.where(m == 0, 0.0, sign.to(coeffs.dtype))
    shape = (phi.shape[0],) + (1,) * (coeffs.ndim - 2) + (L2, 1)
    return (c.reshape(shape) * coeffs.unsqueeze(0)
            + (sign[None, :] * s).reshape(shape) * coeffs[..., partner, :].unsqueeze(0))


def _rotate_rows_about_pole(coeffs: torch.Tensor, rows: torch.Tensor, bands: int,
                            phi: torch.Tensor) -> torch.Tensor:
    """:func:`rotate_about_pole` of coefficients given on the rows ``rows`` only (a set closed under
    m -> -m, as :func:`view_rows` is): ``[..., S, C]`` -> ``[K, ..., S, C]``."""
    full = torch.zeros(coeffs.shape[:-2] + (bands * bands, coeffs.shape[-1]), dtype=coeffs.dtype)
    full[..., rows, :] = coeffs
    return rotate_about_pole(full, phi)[..., rows, :]


def _rot_x(angle: torch.Tensor) -> torch.Tensor:
    """``[K, 3, 3]`` right-handed rotations about world +X (+Y turns towards +Z)."""
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    return torch.stack([torch.stack([one, zero, zero], -1),
                        torch.stack([zero, c, -s], -1),
                        torch.stack([zero, s, c], -1)], -2)


def view_rows(bands: int, view_bands: int) -> torch.Tensor:
    """Flat indices (l, m) with l < bands and |m| < view_bands: the lighting rows that couple to a view
    of fewer than ``view_bands`` bands."""
    return torch.tensor([l * (l + 1) + m for l in range(bands) for m in range(-l, l + 1) if abs(m) < view_bands])


def rotation_rows(R: torch.Tensor, bands: int, rows: torch.Tensor) -> torch.Tensor:
    """The rows ``rows`` of :func:`shadelab.lighting.sh.sh_rotation` (``M_ij = integral Y_i(d)
    Y_j(R^-1 d) dw``), computed band by band so that only those rows cost: ``[K, len(rows), L^2]`` for
    ``R`` ``[K, 3, 3]`` (world frame, float64)."""
    dirs, w = sphere_quadrature(max(bands, 1), max(2 * bands, 2))
    y = sh_eval(dirs, bands)[:, rows] * w[:, None]                 # [Q, S]
    y_rot = sh_eval(dirs @ R.to(F64), bands)                        # [K, Q, L^2]
    band = band_of_index(bands)
    M = torch.einsum("qs,kqj->ksj", y, y_rot)
    return M * (band[rows][:, None] == band[None, :])


# ----------------------------------------------------------------------------------- BRDF side

def kernel_coeffs(model, params: dict, cos_view: torch.Tensor, bands: int, rows: torch.Tensor | None = None,
                  grid: tuple[int, int] | None = None) -> torch.Tensor:
    """SH coefficients in the light direction of the reparameterised kernel, in r's frame.

    The frame: r = world +Y (the SH pole), the view ``v' = (0, cos theta', sin theta')`` (azimuth 0),
    the normal ``n+ = (0, cos theta_o, sin theta_o)``, theta_o = theta' / 2; the BRDF's local shading
    frame z = n+, x = (0, -sin theta_o, cos theta_o) (towards v), y = world +X. The hemisphere grid is
    laid out once about +Y (z_local -> +Y, x_local -> +Z, y_local -> +X) and projected there; the
    frame of each view is that one turned by R_x(theta_o), whose SH rotation (its ``rows`` only)
    carries the coefficients over.

    Args:
        model: a :mod:`shadelab.brdf` model (isotropic).
        params: its parameters ``{name: [1, C]}`` (float64).
        cos_view: ``[V]`` cos theta' = r . v.
        bands: L.
        rows: the flat indices wanted (default all L^2).
        grid: the hemisphere quadrature (default :func:`hemisphere_grid`).

    Returns:
        ``[V, len(rows), 3]`` ``c_lm(theta') = integral f_r(l, v) max(n+ . l, 0) Y_lm(l) dl`` (float64).
    """
    rows = torch.arange(bands * bands) if rows is None else rows
    n_t, n_p = grid or hemisphere_grid(bands)
    z, wz = np.polynomial.legendre.leggauss(n_t)
    ct = torch.as_tensor(0.5 * (z + 1.0), dtype=F64)               # cos theta_i on (0, 1)
    wt = torch.as_tensor(0.5 * wz, dtype=F64)
    ph = (torch.arange(n_p, dtype=F64) + 0.5) * (2 * math.pi / n_p)
    st = torch.sqrt(torch.clamp(1 - ct ** 2, min=0.0))
    wi = torch.stack([st[:, None] * torch.cos(ph)[None], st[:, None] * torch.sin(ph)[None],
                      ct[:, None].expand(n_t, n_p)], -1).reshape(-1, 3)
    w = (wt[:, None] * (2 * math.pi / n_p)).expand(n_t, n_p).reshape(-1)
    y0 = sh_eval(wi[:, [1, 2, 0]], bands) * w[:, None]              # [Q, L^2] about +Y
    theta_o = 0.5 * torch.arccos(torch.clamp(cos_view.to(F64), -1.0, 1.0))
    turn = rotation_rows(_rot_x(theta_o), bands, rows)              # [V, S, L^2]
    V, Q = theta_o.shape[0], wi.shape[0]
    wo = torch.stack([torch.sin(theta_o), torch.zeros_like(theta_o), torch.cos(theta_o)], -1)
    f = model.eval(wi.repeat(V, 1), wo.repeat_interleave(Q, 0), params).reshape(V, Q, 3)   # f_r cos(theta_i)
    c0 = torch.einsum("qi,vqc->vic", y0, f)                         # [V, L^2, 3] about +Y
    return torch.einsum("vsi,vic->vsc", turn, c0)


def brdf_coeffs(model, params: dict, bands: int, view_bands: int, grid: tuple[int, int] | None = None,
                view_nodes: int = VIEW_NODES) -> torch.Tensor:
    """[66]'s BRDF coefficients rho in r's frame, ``[S, P^2, 3]`` (float64): rows the lighting indices
    of :func:`view_rows` (|m| < P), columns the view indices (p, q), p < P:
    ``rho_(lm),(pq) = integral dv' Y_pq(v') integral dl' K(l'; v') Y_lm(l')`` over the whole sphere of
    views v' about r (Gauss-Legendre in cos theta', exact uniform rule in the view azimuth)."""
    z, wz = np.polynomial.legendre.leggauss(view_nodes)
    cos_view = torch.as_tensor(z, dtype=F64)
    rows = view_rows(bands, view_bands)
    c = kernel_coeffs(model, params, cos_view, bands, rows, grid)    # [V, S, 3]
    n_phi = bands + view_bands
    phi = (torch.arange(n_phi, dtype=F64) + 0.5) * (2 * math.pi / n_phi)
    c_all = _rotate_rows_about_pole(c, rows, bands, phi)              # [F, V, S, 3]
    st = torch.sqrt(torch.clamp(1 - cos_view ** 2, min=0.0))
    v = torch.stack([st[None, :] * torch.sin(phi)[:, None], cos_view[None, :].expand(n_phi, -1),
                     st[None, :] * torch.cos(phi)[:, None]], -1)      # [F, V, 3]
    yv = sh_eval(v, view_bands)                                        # [F, V, P^2]
    w = torch.as_tensor(wz, dtype=F64) * (2 * math.pi / n_phi)
    return torch.einsum("fvp,v,fvsc->spc", yv, w, c_all)


# ----------------------------------------------------------------------------------- lighting side

def reflection_grid(bands: int, view_bands: int) -> dict:
    """The nodes r of the conversion and their rotations (geometry-free constants, float64):
    ``theta``/``phi`` ``[T]``/``[F]`` angles, ``weights`` ``[T, F]``, ``Y`` ``[T, F, J^2]`` the SH of r
    (J = bands + view_bands - 1), ``tilt_rows`` ``[T, S, L^2]`` the rows |m| < P of M(R_x(-theta)),
    ``tilt_back`` ``[T, P^2, P^2]`` M(R_x(theta))."""
    J = bands + view_bands - 1
    z, wz = np.polynomial.legendre.leggauss(J)
    theta = torch.as_tensor(np.arccos(z), dtype=F64)
    n_phi = 2 * J
    phi = (torch.arange(n_phi, dtype=F64) + 0.5) * (2 * math.pi / n_phi)
    st, ct = torch.sin(theta), torch.cos(theta)
    r = torch.stack([st[:, None] * torch.sin(phi)[None], ct[:, None].expand(-1, n_phi),
                     st[:, None] * torch.cos(phi)[None]], -1)
    weights = torch.as_tensor(wz, dtype=F64)[:, None].expand(-1, n_phi) * (2 * math.pi / n_phi)
    return {"theta": theta, "phi": phi, "weights": weights.contiguous(), "Y": sh_eval(r, J),
            "tilt_rows": rotation_rows(_rot_x(-theta), bands, view_rows(bands, view_bands)),
            "tilt_back": sh_rotation(_rot_x(theta), view_bands)}


def convert(light: torch.Tensor, rho: torch.Tensor, grid: dict) -> torch.Tensor:
    """[66]'s conversion: lighting ``[L^2, 3]`` (world) and rho ``[S, P^2, 3]`` -> the SHRM ``B_ij``
    ``[P^2, J^2, 3]`` (i: world view SH, j: SH of r), float64, by the exact quadrature over ``grid``'s
    reflection directions (:func:`reflection_grid`)."""
    light = light.to(F64)
    L_phi = rotate_about_pole(light, -grid["phi"])                             # [F, L^2, 3]
    L_loc = torch.einsum("tsk,fkc->tfsc", grid["tilt_rows"], L_phi)            # [T, F, S, 3]
    B_loc = torch.einsum("spc,tfsc->tfpc", rho, L_loc)                          # [T, F, P^2, 3]
    B_tilt = torch.einsum("tpq,tfqc->tfpc", grid["tilt_back"], B_loc)           # M(R_x(theta)) B
    F = grid["phi"].shape[0]
    # M(R_y(phi_f)) per azimuth column f
    B_w = torch.stack([rotate_about_pole(B_tilt[:, f], grid["phi"][f:f + 1])[0] for f in range(F)], 1)
    return torch.einsum("tf,tfj,tfic->ijc", grid["weights"], grid["Y"], B_w)


def evaluate(B: torch.Tensor, view: torch.Tensor, reflected: torch.Tensor, block: int | None = None) -> torch.Tensor:
    """``sum_ij B_ij y_i(v) Y_j(r)``: ``[N, 3]`` from the SHRM ``[P^2, J^2, 3]`` and world-frame ``view``
    and ``reflected`` ``[N, 3]`` (in their dtype).

    Contracted as ``sum_i y_i(v) [B^T Y(r)]_ic``, coefficient-major: per block of ``n`` pixels the SH of r
    ``[J^2, n]`` (:func:`shadelab.lighting.sh.sh_eval_rows` in the pair layout, B's columns permuted alike,
    written row by row into one preallocated buffer), one ``[P^2 3, J^2] @ [J^2, n]`` product, and the view's ``[P^2, n]`` SH weighting its rows
    (``block`` None: :data:`BLOCK`, small enough that the ``[J^2, n]`` buffer stays in the cache; no
    ``[N, P^2, J^2]`` product is ever formed)."""
    P = round(math.sqrt(B.shape[0]))
    J = round(math.sqrt(B.shape[1]))
    Bt = B.to(view.dtype)[:, pair_order(J)].permute(0, 2, 1).reshape(P * P * 3, J * J).contiguous()  # [P^2 3, J^2]
    out = torch.empty(view.shape[0], 3, dtype=view.dtype)
    size = block_size(block) if block is not None else BLOCK
    buf = torch.empty(J * J, min(size, view.shape[0]), dtype=view.dtype)
    for s in chunked(view.shape[0], size):
        n = s.stop - s.start
        yr = sh_eval_rows(reflected[s], J, out=buf if n == buf.shape[1] else None, pairs=True)  # [J^2, n]
        t = (Bt @ yr).view(P * P, 3, n)                                               # [P^2, 3, n]
        yv = sh_eval_rows(view[s], P)                                                  # [P^2, n]
        out[s] = (t * yv[:, None, :]).sum(0).t()
    return out


#: Pixels per block of :func:`evaluate`: a ``[J^2, n]`` float32 buffer of 18 bands is 10 MB at 8,192 (the
#: fastest of 4,096 / 8,192 / 16,384 at 512^2, side by side; 2^16-pixel blocks were 3-4x slower per pixel).
BLOCK = 1 << 13


# ----------------------------------------------------------------------------------- technique

@register("shrm")
class SHRM(Technique):
    """spherical harmonic reflection map: the exit radiance reparameterised by r_v, its view variation in SH (Eq.
    43), the lighting projected and converted per environment"""
    survey = "§7.4.3 [66] (Eq. 41-43)"
    capabilities = frozenset({"isotropic", "dynamic_lighting", "dynamic_objects"})
    Params = Params
    knob = "bands"
    reads = frozenset({"materials"})
    needs = SHADING_CHANNELS
    probes = ("phong_spheres_sky", "phong_sphere_studio", "glossy_teapot_sky", "lambert_sphere_studio_point")
    unsupported = ("ward_sphere_sky", "mirror_sphere_sky", "phong_textured_exponent_sky", "banks_torus_studio",
                   "blinn_phong_teapot")
    extremes = ({"bands": 2, "lighting_bands": 6}, {"bands": 1, "lighting_bands": 1}, {"bands": 4, "lighting_bands": 4},
                {"bands": 3})

    def supports(self, scene) -> str | None:
        reason = environment_reason(scene)
        if reason:
            return reason
        for obj in scene.objects:
            mat = obj.material
            model = brdf_module.get(mat.model)
            if getattr(model, "is_delta", False):
                return f"{mat.model} is a delta BRDF (object {obj.name!r}): no SH expansion"
            if mat.is_textured:
                return f"object {obj.name!r} has a textured material: one SHRM per material (not shift-variant)"
            iso = model.flags(mat.params_at(None, 1, F64))["isotropic"]
            if not bool(iso.all()):
                return f"{mat.model} with these parameters is anisotropic (object {obj.name!r}); needs an isotropic model"
        return None

    def precompute(self, scene) -> dict:
        """``{"rho": [M, S, P^2, 3], "material_of": [objects] long, "grid": reflection_grid}``: the BRDF
        coefficients of each distinct material in r's frame (float64; materials only)."""
        P, L = self.params.bands, self.params.lighting_bands
        materials, index = distinct_materials(scene)
        rho = torch.stack([brdf_coeffs(brdf_module.get(m.model), m.params_at(None, 1, F64), L, P)
                           for m in materials])
        return {"rho": rho, "material_of": torch.tensor(index), "grid": reflection_grid(L, P)}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"light"`` ``[L^2, 3]`` (the environment's SH, world) and ``"shrm"`` ``[M, P^2, J^2, 3]``
        (float64): [66]'s conversion for every distinct material."""
        light = sh_project_envmap(environment_of(scene), self.params.lighting_bands).to(F64)
        shrm = torch.stack([convert(light, rho, state["grid"]) for rho in state["rho"]])
        return {**state, "light": light, "shrm": shrm}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: Eq. 43 per foreground pixel (world-frame normal and
        view ``[N, 3]``), plus the exact point and directional lights."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n, v = frame.n.to(dtype), px.view.to(dtype)
        r = reflect(v, n)
        out = torch.zeros(px.count, 3, dtype=dtype)
        for k, sel in px.objects():
            B = state["shrm"][int(state["material_of"][k])]
            idx = sel.nonzero().squeeze(1)
            out[idx] = evaluate(B, v[idx], r[idx])
        ok = front_facing(px.geometric_normal, px.view)
        out = torch.where(ok[:, None], out, torch.zeros((), dtype=dtype))
        if delta_lights(scene):
            out = out + direct_delta(gbuffer, scene)
        return px.scatter(out)
