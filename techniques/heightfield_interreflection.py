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
  (:mod:`techniques._chunk`; issue 14: its temporaries are bounded by the block, not the image), each
  pixel's frame built once and broadcast over the D directions. For a Lambertian field (issue 14, goal
  2) the pixels are sorted by texel cell and each cell's sum is one ``[n_c, a_c] @ [a_c, 4 x 3]``
  product of the masked cosines with its four texels of L_in, over the a_c directions along which any
  of those texels receives light (the others add exact zeros), then blended bilinearly; and a scene of
  Lambertian materials takes its direct light from :func:`lambert_direct` (direct_delta's loop
  without the tangent frame a Lambertian term does not read: the same values).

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
from shadelab.brdf.shading import Frame, contributes, dot, front_facing, shading_frame
from shadelab.lighting.lights import incident

from shadelab.schema import Integer

from ._horizon import (F64, bilinear, halton, height_fields, horizon_tables, horizon_visibility,
                       horizon_visibility_fn, light_local, quad_texels, support_reason, texel_surface,
                       texel_taps, texel_uv)
from ._chunk import block_size, chunked
from .common import delta_lights, direct_delta, light_loop, object_groups
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["HeightfieldInterreflection", "Params", "gather_bounce", "lambert_direct", "scattering_textures",
           "sphere_directions"]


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

        The gather (:func:`gather_bounce`) walks each height field's compacted pixels in blocks
        (:func:`techniques._chunk.block_size` for D rows a pixel), so its ``[b, D]`` temporaries are
        bounded by the block; the image is the same for every block size up to rounding."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        visibility = horizon_visibility_fn(gbuffer, scene, state)
        if all(o.material.model == "lambert" for o in scene.objects):
            total = lambert_direct(gbuffer, scene, visibility)
        else:
            total = direct_delta(gbuffer, scene, visibility=visibility)
        d_count = self.params.directions
        weight = 4.0 * math.pi / d_count
        for hf in height_fields(scene):
            if hf.obj not in state["objects"]:
                continue
            rows_all = (px.instance == hf.obj).nonzero()[:, 0]
            if rows_all.numel() == 0:
                continue
            lin = self.incident_table(scene, hf, state, dtype)                 # [R, R, D, 3]
            world = state["dirs"] @ hf.L.T
            world = (world / world.norm(dim=-1, keepdim=True)).to(dtype)       # [D, 3]
            mat = scene.objects[hf.obj].material
            bounce = gather_bounce(hf, px, rows_all, lin, world, mat, weight)
            if rows_all.numel() == px.count:
                total += bounce
            else:
                total.index_add_(0, rows_all, bounce)
        return px.scatter(total)


def lambert_direct(gb, scene, visibility=None) -> torch.Tensor:
    """:func:`techniques.common.direct_delta` of a scene whose materials are all ``lambert``: ``[N, 3]``
    in gb's dtype, the same lanes and products in the same order (so the same values), without the
    tangent frame, the local directions and the BRDF's sanitising that a Lambertian term does not read.

    Per light (``techniques.common.light_loop``'s loop and hemisphere rule: ``front_facing``,
    ``contributes``): ``k_d (1/pi n . wi) E V`` where the light contributes and n . v > 0 (Lambert's
    eval is 0 where wo_z <= 0), with n the rule's normal (the shading normal, or n_g where it faces away
    from the viewer: ``shading_frame``'s n) and ``V = visibility(light_index, wi [N, 3], dist [N])``."""
    px = gb.pixels()
    dtype = gb.dtype
    ns, ng, view = px.shading_normal, px.geometric_normal, px.view
    n = torch.where(dot(ns, view)[:, None] <= 0, ng, ns)
    front = front_facing(ng, view) & (dot(n, view) > 0)
    groups = object_groups(scene, px, dtype)
    if len(groups) == 1 and bool(groups[0][0].all()):
        kd = groups[0][2]["kd"]
    else:
        kd = torch.zeros(px.count, 3, dtype=dtype)
        for sel, _model, params in groups:
            kd[sel] = params["kd"].to(dtype)
    total = torch.zeros(px.count, 3, dtype=dtype)
    for i, light in enumerate(delta_lights(scene)):
        wi, irradiance, dist = incident(light, px.position)
        cos_n = dot(n, wi.to(dtype))
        lit = contributes(front, cos_n, dot(ng, wi))
        value = kd * (INV_PI * cos_n)[:, None] * irradiance.to(dtype)
        if visibility is not None:
            value = value * visibility(i, wi, dist)[:, None]
        total += torch.where(lit[:, None], value, torch.zeros((), dtype=dtype))
    return total


def gather_bounce(hf, px, rows: torch.Tensor, lin: torch.Tensor, world: torch.Tensor, mat, weight: float,
                  fast: bool = True, block: int | None = None) -> torch.Tensor:
    """The bounce at the foreground pixels ``rows`` ``[b]`` of one height field: ``sum_i [lit]
    f_p(d_i, v) cos theta_i L_in(p, i) weight`` ``[b, 3]`` (world directions ``world`` ``[D, 3]``, the
    incident table ``lin`` ``[R, R, D, 3]`` read bilinearly at each pixel's uv), in blocks of
    ``block`` pixels (default :func:`techniques._chunk.block_size` for D rows a pixel).

    ``fast`` and a Lambertian ``mat``: :func:`_lambert_bounce` (the sum regrouped per texel cell:
    equal up to rounding); otherwise the model's eval over the ``[b D]`` (pixel, direction) pairs of
    each block (:func:`_brdf_bounce`)."""
    size = block_size(block, per_pixel=world.shape[0])
    if fast and mat.model == "lambert":
        return _lambert_bounce(hf, px, rows, lin, world, mat, weight, size)
    out = torch.empty(rows.numel(), 3, dtype=lin.dtype)
    for s in chunked(rows.numel(), size):
        out[s] = _brdf_bounce(hf, px, rows[s], lin, world, mat, weight)
    return out


def _bounce_normal(hf, px, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(n, n_g, front) at the pixels ``rows``: the normal of the BRDF's frame ``[b, 3]``
    (:func:`shadelab.brdf.shading.shading_frame`'s: the shading normal, or n_g where it faces away
    from the viewer), the bounce's geometric normal ``[b, 3]`` (:func:`_surface_normal`) and whether
    n faces the viewer ``[b]`` (the BRDF's wo_z > 0)."""
    ns, view, ng = _rows(px.shading_normal, rows), _rows(px.view, rows), _rows(px.geometric_normal, rows)
    ng = _surface_normal(hf, ng, ns)
    n = torch.where(dot(ns, view)[:, None] <= 0, ng, ns)
    return n, ng, dot(n, view) > 0


def _rows(x: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """``x[rows]``, or ``x`` itself where ``rows`` is every row in order (``x.shape[0]`` of them)."""
    n = x.shape[0]
    if rows.numel() == n and (n == 0 or (int(rows[0]) == 0 and int(rows[-1]) == n - 1)):
        return x
    return x.index_select(0, rows)


def _lambert_bounce(hf, px, rows: torch.Tensor, lin: torch.Tensor, world: torch.Tensor, mat, weight: float,
                    size: int) -> torch.Tensor:
    """:func:`gather_bounce` of a Lambertian field, ``[b, 3]``: ``k_d / pi weight sum_i w_i L_in(p, i)``
    with ``w_i = [n . d_i > 0][n_g . d_i > 0] n . d_i`` (eval's cosine and lit side; zero where n
    faces away from the viewer).

    L_in(p, i) is bilinear in the four texels of p's cell, so the sum is, per cell c, one product
    ``W [n_c, a_c] @ Q_c [a_c, 4 x 3]`` (Q_c the cell's four texels of L_in, :func:`_horizon.quad_texels`)
    blended with the pixels' bilinear weights, over the a_c directions along which some texel of the
    cell receives light at all (the rest have Q rows of exact zeros: no hit, or a hit in the dark; on
    the bench probe a_c is 9 of 64 on average, 26 at most). The pixels are sorted by cell (a stable
    sort); per cell (in pieces of at most ``size`` pixels) the weights are two ``[n_c, 3] @ [3, a_c]``
    products, the lit-side mask a product with ``sign(max(n_g . d_i, 0))`` (1 or 0), and one ``mm``
    with Q_c. The same sum as over all D directions (the dropped terms are exact zeros), regrouped:
    equal up to rounding."""
    dtype = lin.dtype
    b, d_count = rows.numel(), world.shape[0]
    res = lin.shape[0]
    uv = _rows(px.uv, rows).to(F64)
    n, ng, front = _bounce_normal(hf, px, rows)
    taps = texel_taps(uv, res)
    key = taps.base.to(torch.int16 if res * res < 2 ** 15 else torch.int32)
    order = torch.sort(key, stable=True).indices                                # pixels by cell
    counts = torch.bincount(taps.base, minlength=res * res)
    cells = counts.nonzero()[:, 0]
    quad = quad_texels(lin).transpose(-1, -2).reshape(res * res, d_count, 12)  # [R R, D, 4 x 3]
    live = (quad != 0).any(-1)                                                  # [R R, D]
    alive = live.sum(1)
    amax = int(alive[cells].max()) if cells.numel() else 0
    first = torch.sort(live.to(torch.int8), dim=1, descending=True, stable=True).indices[:, :amax]
    world_a = world.T[:, first].permute(1, 0, 2)                                # [R R, 3, amax] live first
    quad_a = quad.gather(1, first[..., None].expand(-1, -1, 12))                # [R R, amax, 12]
    masked = hf.kind != "bump"               # on a height-mapped plane n_g is n (_surface_normal): no mask
    n_s, ng_s = n.index_select(0, order), ng.index_select(0, order)
    y = torch.zeros(b, 12, dtype=dtype)
    start = 0
    for cell, count, a in zip(cells.tolist(), counts[cells].tolist(), alive[cells].tolist()):
        end = start + count
        if a:
            wa, qa = world_a[cell, :, :a], quad_a[cell, :a]
            for s0 in range(start, end, size):
                s1 = min(end, s0 + size)
                w = torch.mm(n_s[s0:s1], wa).clamp_(min=0.0)                   # n . d_i, lit
                if masked:
                    w.mul_(torch.mm(ng_s[s0:s1], wa).clamp_(min=0.0).sign_())  # [n_g . d_i > 0]
                torch.mm(w, qa, out=y[s0:s1])
        start = end
    wx, wy = taps.wx.index_select(0, order).to(dtype), taps.wy.index_select(0, order).to(dtype)
    ux, uy = 1.0 - wx, 1.0 - wy
    beta = torch.stack([ux * uy, wx * uy, ux * wy, wx * wy], dim=-1)            # [b, 4] bilinear weights
    out = torch.empty(b, 3, dtype=dtype)
    out.index_copy_(0, order, torch.bmm(beta.view(b, 1, 4), y.view(b, 4, 3)).view(b, 3))
    out = torch.where(front[:, None], out, torch.zeros((), dtype=dtype))
    params = mat.params_at(uv if mat.is_textured else None, b, dtype)          # [b, C] per pixel
    return params["kd"].to(dtype) * (out * (INV_PI * weight))


def _brdf_bounce(hf, px, rows: torch.Tensor, lin: torch.Tensor, world: torch.Tensor, mat, weight: float) -> torch.Tensor:
    """:func:`gather_bounce` by the model's eval, ``[b, 3]`` for one block: the pixel's frame built
    once and broadcast over its D directions."""
    dtype = lin.dtype
    b, d_count = rows.numel(), world.shape[0]
    uv = px.uv[rows].to(F64)
    ns, tan, view = px.shading_normal[rows], px.tangent[rows], px.view[rows]
    ng = _surface_normal(hf, px.geometric_normal[rows], ns)
    frame = shading_frame(ns, ng, tan, view)                                    # [b] frames
    params = mat.params_at(uv if mat.is_textured else None, b, dtype)          # [b, C] per pixel
    zero = torch.zeros((), dtype=dtype)
    lin_px = bilinear(lin, uv)                                                  # [b, D, 3]
    wi_l = Frame(frame.t[:, None], frame.b[:, None], frame.n[:, None]).to_local(world[None])   # [b, D, 3]
    wo_l = frame.to_local(view)                                                 # [b, 3]
    ok = (dot(frame.n[:, None], world[None]) > 0) & (dot(ng[:, None], world[None]) > 0)     # lit_side, [b, D]
    model = brdf_module.get(mat.model)
    rep = {k: v.repeat_interleave(d_count, 0) for k, v in params.items()}     # [b D, C]
    f = model.eval(wi_l.reshape(-1, 3), wo_l[:, None].expand(b, d_count, 3).reshape(-1, 3), rep)
    contrib = torch.where(ok.reshape(-1, 1), f * lin_px.reshape(-1, 3), zero)
    return contrib.reshape(b, d_count, 3).sum(1) * weight
