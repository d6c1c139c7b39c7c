"""heightfield_interreflection: one bounce of light inside a height field through scattering textures
(survey §6.4.3 and its Figure 10, [25] Heidrich, Daubert, Kautz & Seidel 2000).

The survey (§6.4.3): "a fixed set D = {d_i} of sample directions on the sphere is chosen. Then a ray is
shot from each grid point in the height field into each of the directions d_i and intersected with the
height field geometry. A scattering texture S_i holds the intersections for all rays starting at any
point in the height field in one particular direction d_i. [...] First the direct illumination of the
height field in viewing direction -d_i with light arriving from l is computed by a bump mapping step
(including self-shadowing) and stored in a texture L_d. [...] For each surface point p the visible
point q = S_i[p] is looked up in the scattering texture corresponding to d_i. q is used as an index
into the direct light texture L_d, yielding the light arriving at p in direction -d_i. [...] the
contributions from all q_i = S_i[p] have to be summed up. [...] Good quality needs more than 50 sample
directions."

What this file does (per height field, techniques/_horizon.py):

- precompute (geometry and materials only, never lights): D = ``directions`` directions d_i on the
  whole sphere of the height field's local frame (y up), the first D points of the Halton sequence in
  bases 2 and 3 mapped area-preservingly to the sphere (so the sets are nested: adding directions keeps
  the old ones), each with the solid angle 4 pi / D; for every texel x of an ``R x R`` grid
  (``resolution``), S_i(x): the texture coordinates of the first hit of the ray from x along d_i with the
  height field (marched every half grid cell, refined by 10 bisections), or none (it leaves the square
  or rises above the highest point; rays into the texel's own surface, n_g . d_i <= 0, are none). Also
  the horizon map of horizon_map (``azimuths`` K, 8 bit) for the self-shadowing of the direct light.
- shade, per frame (the light may move): L_d,i(q) = f_q(l, -d_i) cos theta_l E V_horizon(q, l) at every
  texel q and direction (the exact BRDF of the scene at the texel's own surface point, shadelab's
  hemisphere rule), then the incident radiance table L_in(x, i) = L_d,i(S_i(x)) (bilinear lookup of
  L_d at the hit coordinates: the dependent texture read), then per pixel p at its uv: bilinear L_in,
  and L_out(p) = direct(p) + sum_i f_p(d_i, v) cos theta_i L_in(p, i) 4 pi / D (for Lambert,
  rho/pi sum L cos dw), direct(p) being horizon_map's (exact BRDF x horizon visibility). The per-pixel
  gather (:func:`gather_bounce`) runs over blocks of the height field's compacted pixels
  (:mod:`techniques._chunk`; issue 14: its ``[b, D, 3]`` temporaries are bounded by the block, not the
  image), each pixel's frame built once and broadcast over the D directions; for a Lambertian field the
  sum over directions is one product of the masked cosines with L_in, times k_d / pi.

Choices: directions over the sphere (the survey's words) rather than the hemisphere, so slopes see
directions below the base plane; the solid angle is uniform, which assumes the object's transform is
a similarity (rotation, uniform scale, translation). The gather is one bounce (the survey's two
reflections, q then p): the reference to compare with has ``bounces: 1``. On a height-mapped plane the
bounce's front-facing and hemisphere tests use the bumped normal in place of the flat geometric one
(the surface the map stands for); the direct light keeps shadelab's rule. Other objects of the scene
neither receive nor send indirect light here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.base import INV_PI
from shadelab.brdf import texture
from shadelab.brdf.shading import Frame, dot, shading_frame

from shadelab.schema import Integer

from ._horizon import (F64, bilinear, halton, height_fields, horizon_tables, horizon_visibility,
                       horizon_visibility_fn, light_local, support_reason, texel_surface, texel_uv)
from ._chunk import block_size, chunked
from .common import direct_delta, light_loop
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["HeightfieldInterreflection", "Params", "gather_bounce", "scattering_textures", "sphere_directions"]


@dataclass(frozen=True)
class Params:
    directions: int = param(64, Integer(ge=1, le=4096), "D scattering directions (the survey: > 50 for quality)")
    resolution: int = param(32, Integer(ge=2, le=1024), "side of the scattering and direct-light textures")
    azimuths: int = param(32, Integer(ge=2, le=256),
                          "K of the horizon map used for the direct light's self-shadowing")


def sphere_directions(count: int) -> torch.Tensor:
    """``[D, 3]`` unit directions in the height field's local frame (x, y up, z): Halton (2, 3) mapped
    to the sphere by y = 1 - 2 u1, phi = 2 pi u2 (nested in ``count``)."""
    u1, u2 = halton(count, 2), halton(count, 3)
    y = 1.0 - 2.0 * u1
    r = torch.sqrt((1.0 - y * y).clamp_min(0.0))
    phi = 2.0 * math.pi * u2
    return torch.stack([r * torch.cos(phi), y, r * torch.sin(phi)], -1)


def scattering_textures(hf, uv: torch.Tensor, dirs: torch.Tensor, start_ok: torch.Tensor,
                        block: int = 16, bisections: int = 10) -> tuple[torch.Tensor, torch.Tensor]:
    """First hits of the rays from ``uv`` ``[T, 2]`` along local ``dirs`` ``[D, 3]`` with the height field.

    ``start_ok`` ``[T, D]`` bool: rays to trace. Returns (hit uv ``[T, D, 2]``, hit ``[T, D]`` bool)."""
    t_count, d_count = uv.shape[0], dirs.shape[0]
    hit_uv = torch.zeros(t_count, d_count, 2, dtype=F64)
    hit = torch.zeros(t_count, d_count, dtype=torch.bool)
    n, size = hf.n, hf.size
    ds = 0.5 * size / n                                           # local horizontal step: half a cell
    h0_all = hf.height(uv)
    hmax = float(hf.heights.max())
    for i in range(d_count):
        dx, dy, dz = (float(c) for c in dirs[i])
        hn = math.hypot(dx, dz)
        if hn < 1e-9:                                             # straight up: never hits; down: itself
            continue
        step_uv = torch.tensor([dx / hn, -dz / hn], dtype=F64) / size   # uv per local horizontal unit
        slope = dy / hn
        active = start_ok[:, i].nonzero().squeeze(1)
        s_prev = torch.zeros(active.numel(), dtype=F64)
        k = 0
        while active.numel() > 0:
            s = (torch.arange(k, k + block, dtype=F64) + 0.5) * ds          # [S]
            p, h0 = uv[active], h0_all[active]
            q = p[:, None, :] + s[None, :, None] * step_uv                  # [A, S, 2]
            inside = ((q >= 0.0) & (q <= 1.0)).all(-1)
            below = (hf.height(q.reshape(-1, 2)).reshape(q.shape[:2]) >= h0[:, None] + slope * s[None, :]) & inside
            any_hit = below.any(1)
            if bool(any_hit.any()):
                first = torch.argmax(below.to(torch.int8), dim=1)
                sel = any_hit.nonzero().squeeze(1)
                hi = s[first[sel]]
                lo = torch.where(first[sel] > 0, s[(first[sel] - 1).clamp_min(0)], s_prev[sel])
                ps, hs = p[sel], h0[sel]
                for _ in range(bisections):                          # the crossing, to a fraction of a step
                    mid = 0.5 * (lo + hi)
                    qm = ps + mid[:, None] * step_uv
                    under = hf.height(qm) >= hs + slope * mid
                    hi = torch.where(under, mid, hi)
                    lo = torch.where(under, lo, mid)
                idx = active[sel]
                hit_uv[idx, i] = ps + hi[:, None] * step_uv
                hit[idx, i] = True
            ray_top = h0 + slope * float(s[-1])
            done = any_hit | ~inside[:, -1] | (ray_top > hmax)
            s_prev = torch.full_like(s_prev, float(s[-1]))[~done]
            active = active[~done]
            k += block
    return hit_uv, hit


def _surface_normal(hf, geometric: torch.Tensor, shading: torch.Tensor) -> torch.Tensor:
    """The normal of the surface the bounce travels between: the mesh's geometric normal for displaced
    geometry; for a height-mapped plane the bumped normal (the displaced surface the map stands for has
    it as its geometric normal; the flat plane's would call every texel lit from below back-facing)."""
    return shading if hf.kind == "bump" else geometric


@register("heightfield_interreflection")
class HeightfieldInterreflection(Technique):
    """scattering textures S_i (first hits of D directions per texel) gather one bounce of the direct light L_d
    inside a height field (Heidrich et al. 2000, survey Fig. 10)"""
    survey = "§6.4.3 [25]"
    # Figure 11 (`shadelab figure11 --compact`; bound 0.05): bump_mapping is served on the bounce twin
    # bump_mapping/height_map_bounce (4.8e-06). self_shadowing and interreflections are not claimed at its
    # defaults: relMSE 0.061 on self_shadowing/heightfield_bounce and 0.145 on interreflections/
    # point_heightfield, the direct light's shadow edges in its 32^2 horizon map (the bounce itself is
    # accurate: its test measures 0.0017); at resolution 64 the self-shadowing probe scores 0.013.
    capabilities = frozenset({"bump_mapping", "dynamic_lighting"})
    Params = Params
    knob = "directions"
    reads = frozenset({"geometry", "materials"})
    needs = SHADING_CHANNELS + ("uv",)
    probes = ("heightfield_bounce",)
    unsupported = ("heightfield_grazing", "diffuse_corner", "heightfield_sky")
    extremes = ({"directions": 1, "resolution": 2, "azimuths": 2}, {"directions": 32, "resolution": 8, "azimuths": 8})

    def supports(self, scene) -> str | None:
        reason = support_reason(scene)
        if reason is None and int(scene.bounces) < 1:
            reason = "adds one bounce of interreflection; the scene asks for none (bounces: 0)"
        return reason

    def precompute(self, scene) -> dict:
        """``{"objects", "dirs" [D, 3] local, "horizon_<k>" [R, R, K], "hit_uv_<k>" [R, R, D, 2],
        "hit_<k>" [R, R, D] bool}`` (float64)."""
        p = self.params
        res, d_count = p.resolution, p.directions
        out = horizon_tables(scene, p.azimuths, res, "8bit")
        dirs = sphere_directions(d_count)
        out["dirs"] = dirs
        for hf in height_fields(scene):
            uv = texel_uv(res).reshape(-1, 2)
            sp = texel_surface(scene, hf, uv)
            world = dirs @ hf.L.T
            world = world / world.norm(dim=-1, keepdim=True)
            start_ok = (_surface_normal(hf, sp.geometric_normal, sp.shading_normal) @ world.T) > 0   # [T, D]
            hit_uv, hit = scattering_textures(hf, uv, dirs, start_ok)
            out[f"hit_uv_{hf.obj}"] = hit_uv.reshape(res, res, d_count, 2)
            out[f"hit_{hf.obj}"] = hit.reshape(res, res, d_count)
        return out

    def incident_table(self, scene, hf, state: dict, dtype: torch.dtype) -> torch.Tensor:
        """L_in ``[R, R, D, 3]``: radiance arriving at each texel from each d_i after one reflection of
        the direct light (zero where S_i has no hit)."""
        res, d_count = self.params.resolution, self.params.directions
        uv = texel_uv(res).reshape(-1, 2)
        t_count = uv.shape[0]
        sp = texel_surface(scene, hf, uv)
        world = state["dirs"] @ hf.L.T
        world = world / world.norm(dim=-1, keepdim=True)                     # [D, 3]
        wo = (-world)[None].expand(t_count, d_count, 3).reshape(-1, 3)       # towards the receiving p
        rep = lambda x: x[:, None].expand(t_count, d_count, *x.shape[1:]).reshape(-1, *x.shape[1:])
        ns, tan = rep(sp.shading_normal), rep(sp.tangent)
        ng = rep(_surface_normal(hf, sp.geometric_normal, sp.shading_normal))
        frame = shading_frame(ns, ng, tan, wo)
        mat = scene.objects[hf.obj].material
        model = brdf_module.get(mat.model)
        params = mat.params_at(rep(sp.uv) if mat.is_textured else None, t_count * d_count, F64)
        table = state[f"horizon_{hf.obj}"]

        def visibility(i, wi, dist):
            # the horizon map at the T texels (wi is the same for each texel's D copies), then copied
            wi_t = wi.reshape(t_count, d_count, 3)[:, 0]
            phi, s = light_local(hf, wi_t)
            return rep(horizon_visibility(table, uv, phi, s))                  # [T D]

        ld = light_loop(scene, rep(sp.position), frame, ng, wo,
                        lambda wi_l, wo_l, lit: model.eval(wi_l, wo_l, params), visibility, F64)
        ld = ld.reshape(res, res, d_count, 3)
        hit_uv = state[f"hit_uv_{hf.obj}"].reshape(-1, 2)
        hit = state[f"hit_{hf.obj}"].reshape(-1)
        channel = torch.arange(d_count).repeat(t_count)
        lin = bilinear(ld, hit_uv, channel) * hit[:, None].to(F64)
        return lin.reshape(res, res, d_count, 3).to(dtype)

    def shade(self, gbuffer, scene, state):
        """[B, H, W, 3] radiance in the G-buffer's dtype: direct (exact BRDF x horizon visibility) plus
        one bounce gathered through the scattering textures.

        The gather runs over blocks of compacted pixels of each height field
        (:func:`techniques._chunk.chunked`; default :func:`techniques._chunk.block_size` for D rows a
        pixel), so its ``[b, D, 3]`` temporaries are bounded by the block; the image is the same for
        every block size."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        total = direct_delta(gbuffer, scene, visibility=horizon_visibility_fn(gbuffer, scene, state))
        d_count = self.params.directions
        weight = 4.0 * math.pi / d_count
        size = block_size(per_pixel=d_count)
        for hf in height_fields(scene):
            if hf.obj not in state["objects"]:
                continue
            rows_all = (px.instance == hf.obj).nonzero()[:, 0]
            if rows_all.numel() == 0:
                continue
            lin = self.incident_table(scene, hf, state, dtype)                 # [R, R, D, 3]
            world = state["dirs"] @ hf.L.T
            world = (world / world.norm(dim=-1, keepdim=True)).to(dtype)       # [D, 3]
            for s in chunked(rows_all.numel(), size):
                rows = rows_all[s]
                total[rows] += gather_bounce(hf, px, rows, lin, world, scene.objects[hf.obj].material, weight)
        return px.scatter(total)


def gather_bounce(hf, px, rows: torch.Tensor, lin: torch.Tensor, world: torch.Tensor, mat, weight: float,
                  fast: bool = True) -> torch.Tensor:
    """The bounce at the foreground pixels ``rows`` ``[b]`` of one height field: ``sum_i [lit]
    f_p(d_i, v) cos theta_i L_in(p, i) weight`` ``[b, 3]`` (world directions ``world`` ``[D, 3]``, the
    incident table ``lin`` ``[R, R, D, 3]`` read bilinearly at each pixel's uv).

    The pixel's frame is built once for its D directions. ``fast`` and a Lambertian ``mat``:
    ``f cos = k_d / pi cos theta_i``, so the sum is one ``[b, 1, 4 D] @ [b, 4 D, 3]`` product of the
    masked cosines (``[b, 3] @ [3, D]``) times the four bilinear weights with the four texels' L_in,
    times k_d / pi (the BRDF's eval and the lookup regrouped: equal up to rounding); otherwise the
    model's eval over the ``[b D]`` (pixel, direction) pairs, the frame broadcast over the directions."""
    dtype = lin.dtype
    b, d_count = rows.numel(), world.shape[0]
    uv = px.uv[rows].to(F64)
    ns, tan, view = px.shading_normal[rows], px.tangent[rows], px.view[rows]
    ng = _surface_normal(hf, px.geometric_normal[rows], ns)
    frame = shading_frame(ns, ng, tan, view)                                    # [b] frames
    params = mat.params_at(uv if mat.is_textured else None, b, dtype)          # [b, C] per pixel
    zero = torch.zeros((), dtype=dtype)
    if fast and mat.model == "lambert":
        cos = frame.n @ world.T                                                 # [b, D] n . d_i
        keep = (cos > 0) & ((ng @ world.T) > 0) & (dot(frame.n, view) > 0)[:, None]   # lit_side, eval's wo_z
        w = torch.where(keep, cos, zero)
        res = lin.shape[0]
        x = texture.texel_coordinate(uv[:, 0], res)
        y = texture.texel_coordinate(uv[:, 1], res)
        idx, beta = texture.bilinear_taps(x, y, res, res)                        # [b, 4] texels, weights
        corners = lin.reshape(res * res, d_count * 3)[idx.reshape(-1)].reshape(b, 4 * d_count, 3)
        wb = (beta.to(dtype)[:, :, None] * w[:, None, :]).reshape(b, 1, 4 * d_count)
        return params["kd"].to(dtype) * (torch.bmm(wb, corners)[:, 0] * (INV_PI * weight))
    lin_px = bilinear(lin, uv)                                                  # [b, D, 3]
    wi_l = Frame(frame.t[:, None], frame.b[:, None], frame.n[:, None]).to_local(world[None])   # [b, D, 3]
    wo_l = frame.to_local(view)                                                 # [b, 3]
    ok = (dot(frame.n[:, None], world[None]) > 0) & (dot(ng[:, None], world[None]) > 0)     # lit_side, [b, D]
    model = brdf_module.get(mat.model)
    rep = {k: v.repeat_interleave(d_count, 0) for k, v in params.items()}     # [b D, C]
    f = model.eval(wi_l.reshape(-1, 3), wo_l[:, None].expand(b, d_count, 3).reshape(-1, 3), rep)
    contrib = torch.where(ok.reshape(-1, 1), f * lin_px.reshape(-1, 3), zero)
    return contrib.reshape(b, d_count, 3).sum(1) * weight
