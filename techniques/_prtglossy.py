"""Glossy precomputed radiance transfer, shared by ``prt_glossy`` (survey §7.5.1, Sloan, Kautz and
Snyder [71], Eq. 50-51) and ``cpca_prt`` (§7.4.4, Sloan, Hall, Hart and Snyder [72], which compresses
the same matrices).

Transfer matrices (Eq. 50 and the matrix below it). At a vertex p the *transferred incident radiance*
is ``L'_p(w) = V_p(w) L(w)`` (shadowed) plus, for the interreflected transfer, the light that
Lambertian reflectors send towards p, ``(1 - V_p(w)) L_out(q_p(w))`` with q_p(w) the first hit along
w. It is linear in the lighting, so its SH projection is a matrix times the lighting's coefficient
vector: ``(L'_p)_i = sum_j T_p,ij L_j`` with, for the shadowed transfer,

    T_p,ij = integral Y_i(w) V_p(w) Y_j(w) dw = delta_ij - integral Y_i (1 - V_p) Y_j dw,

computed as the identity minus the occluded part (a control variate: an unoccluded vertex has
exactly T = I, and the Monte Carlo error is confined to occluded directions), the occluded part by
``rays`` uniformly distributed directions over the vertex's upper hemisphere
(:func:`techniques._transfer.hemisphere_directions`, weight ``2 pi / D``). The lower hemisphere is
taken as unoccluded (V = 1 there, nothing cast): the BRDF product f* of Eq. 50 is zero below the
surface, so what L' holds there reaches the result only through the band-limited f*_n's leak below
the horizon, exactly as in ``kautz_sh_brdf``; taking V = 1 there keeps that leak the same as for the
unoccluded lighting and makes a convex object's transfer the identity, exactly (on a convex
polyhedron the vertex normal's tangent plane supports the mesh, so no upper-hemisphere ray hits it).
Storage: ``[V, n^2, n^2]`` per vertex, colourless (V only), symmetric.

Interreflected (``bounces`` 1 to 3): [71]'s glossy transfer with *diffuse reflectors* (its practical
form): every surface that light bounces off before reaching p reflects through its Lambertian term
``k_d / pi`` alone (models whose diffuse term is exactly that, :data:`REFLECTORS`); the receiver p
keeps its full BRDF (the view table). Per vertex q the diffuse exit-radiance transfer is computed as in
``prt_diffuse`` from cosine-distributed rays (:func:`techniques._transfer.shadowed_transfer` and
:func:`techniques._transfer.gather`): ``U^0 = T^diffuse / pi``, ``U^{b+1} = gather(rho U^b)``, and
``R_q = rho_q (U^0 + ... + U^{bounces-1})`` ``[n^2, 3]`` (light that left the environment and was
reflected 1 to ``bounces`` times, the last time at q). Then

    T_p,ijc = T^shadowed_p,ij + 2 pi / D sum_d [front hit] Y_i(w_d) R_{q_d, j, c}

over the same hemisphere rays (R at the hit interpolated over its triangle with the hit's
barycentrics; a hit on the back of a one-sided triangle brings no light, as in the reference). What
is covered: every path environment -> (1 to ``bounces`` Lambertian reflections) -> p -> eye, with the
receiver's full BRDF. What is not: light a reflector sends through its glossy lobe (glossy-to-glossy
and glossy-to-diffuse paths), which the reference has. Storage ``[V, n^2, n^2, 3]``: per colour,
since the reflectors' albedos tint the bounced light.

Shading (Eq. 51; the BRDF integration of ``kautz_sh_brdf`` [38], :mod:`techniques._shbrdf`): per
vertex the transferred radiance ``T_p L`` ``[V, n^2, 3]`` (world frame), Gouraud-interpolated to each
pixel with the G-buffer's exact barycentrics, rotated into the pixel's tangent frame (the hemisphere
rule's frame, Eq. 47: the zxzxz factorisation of :func:`shadelab.lighting.sh.rotate_pairs`), and dotted
with the BRDF product's coefficients c(v) looked up at the pixel's local view direction (the parabolic view table of each distinct material,
with the same split for textured linear parameters: :data:`techniques._shbrdf.LINEAR`). Since ``T_p L`` for T = I is the
lighting itself at every vertex and Gouraud interpolation of a constant is exact, the unshadowed
transfer gives ``kautz_sh_brdf``'s image exactly (up to the clamp: negative values of the truncated
expansion, ringing that shadowed transfer makes more frequent, are clamped at 0 here).

Memory and speed (issue 14): :func:`shade_radiance` walks each object's compacted pixels in blocks
(:mod:`techniques._chunk`): per block of up to 2^16 pixels the per-pixel scalars (frame, its Euler
angles, the view-table texels and weights), and within it per block of
:data:`techniques._shbrdf.KERNEL_BLOCK` pixels the per-coefficient work (interpolation and lookup as fused
weighted gathers, the rotation, the dot product), whose ``[n^2, 3, b]`` temporaries stay in the cache. A
material's base and linear-parameter view tables are looked up side by side in one gather. Every pixel
is independent: the image does not depend on the block size (to float rounding).

Also here (the lighting's projection is :func:`techniques.common.environment_sh`, as ``prt_diffuse``'s): the
``supports`` rules both techniques share (:func:`reason`).
"""

from __future__ import annotations

import math

import torch

from shadelab.brdf.shading import front_facing, shading_frame
from shadelab.lighting.sh import pair_order, rotate_pairs, sh_eval
from shadelab.raster.surface import SceneArrays

from . import _shbrdf as SB
from ._chunk import block_size, chunked
from ._transfer import (
    INTERREFLECTED,
    cast,
    cosine_directions,
    gather,
    hemisphere_directions,
    shadowed_transfer,
)
from ._vertex import vertex_groups, vertex_surface
from .common import (
    environment_reason,
    environment_sh,
    object_groups,
)
from .registry import FRAME_CHANNELS, Technique

__all__ = [
    "GlossyTransfer",
    "REFLECTORS",
    "reason",
    "reflected_transfer",
    "shade_radiance",
    "transfer_matrices",
    "transferred_radiance",
    "vertex_count",
]

F64 = torch.float64

#: Models whose diffuse term is exactly ``k_d / pi`` (DESIGN.md's BRDF list): they reflect bounced light
#: in the interreflected transfer through that term. (phong_fresnel weights it by 1 - F(n.v), banks by
#: sqrt(1 - (l.t)^2); Ashikhmin-Shirley's and Minnaert's diffuse terms are not Lambertian.)
REFLECTORS = frozenset({"lambert", "phong", "modified_phong", "blinn_phong", "cook_torrance", "ggx", "ward",
                        "lafortune"})

# Rays per chunk of the matrix accumulation (bounds the [c, D, n^2, 3] hit values it holds).
_RAYS_PER_CHUNK = 1 << 15


def reason(scene, transfer: str, bounces: int) -> str | None:
    """None if the glossy transfer techniques can shade ``scene`` with this ``transfer``, else why
    not: one environment light and nothing else (the transfer is precomputed for distant light; a
    point or directional light would need its own shadow rays each frame), no delta BRDF, textured
    parameters only where f* is linear in them, and for ``interreflected`` every reflector's diffuse
    term k_d / pi. As ``prt_diffuse``, ``interreflected`` adds its ``bounces`` whatever the scene's
    ``bounces`` asks of the reference (a sweep pairs them; a mismatch is scored as the error it is)."""
    why = environment_reason(scene, alone=True) or SB.material_reason(scene)
    if why:
        return why
    if transfer == "interreflected":
        others = sorted({o.material.model for o in scene.objects} - REFLECTORS)
        if others:
            return (f"the interreflected transfer bounces light off Lambertian k_d/pi terms; the diffuse term of "
                    f"{', '.join(others)} is not k_d/pi")
    return None


# ------------------------------------------------------------------------------- view tables

# -------------------------------------------------------------------------- transfer matrices

def _albedo(scene, vs) -> torch.Tensor:
    """The reflectors' Lambertian albedo k_d at every vertex ``[V, 3]`` float64 (textures at the uv)."""
    return torch.cat([params["kd"].to(F64).expand(sl.stop - sl.start, 3)
                      for sl, _model, params in vertex_groups(scene, vs, F64)])


def reflected_transfer(scene, bands: int, rays: int, bounces: int, seed: int = 0,
                       desc: str = "prt_glossy bounce rays") -> torch.Tensor:
    """The diffuse exit-radiance transfer of every vertex as a reflector, ``R_q = rho_q (U^0 + ... +
    U^{bounces-1})`` ``[V, n^2, 3]`` float64 (world; module docstring): ``L_out(q) = sum_j R_qjc L_jc``
    is the radiance q sends in every direction after 1 to ``bounces`` Lambertian reflections (``rays``
    cosine-distributed rays per vertex, seeded by ``seed``)."""
    vs = vertex_surface(scene)
    dirs = cosine_directions(vs.normal, vs.tangent, vs.bitangent, rays, seed)
    hits = cast(scene, vs.position, vs.normal, dirs, desc=desc)
    u = shadowed_transfer(vs.normal, hits, bands) / math.pi                                 # [V, K]
    albedo = _albedo(scene, vs)
    v, k = u.shape
    cur = u[:, :, None].expand(v, k, 3)
    total = cur.clone()
    for _ in range(int(bounces) - 1):
        cur = gather(scene, hits, (albedo[:, None, :] * cur).reshape(v, k * 3)).reshape(v, k, 3)
        total = total + cur
    return albedo[:, None, :] * total


def transfer_matrices(scene, bands: int, rays: int, transfer: str, bounces: int = 1, seed: int = 0,
                      desc: str = "prt_glossy rays") -> torch.Tensor:
    """The per-vertex transfer matrices ``T`` ``[V, n^2, n^2, C]`` float64 (world frame; vertices of all
    objects in scene order; module docstring): ``unshadowed``: the identity, ``[1, n^2, n^2, 1]`` (the
    same for every vertex, no rays); ``shadowed``: C = 1, ``I - 2 pi / D sum_d [occluded] Y(w_d) Y(w_d)^T``
    over ``rays`` hemisphere directions per vertex; ``interreflected``: C = 3, plus the light of
    ``bounces`` Lambertian bounces gathered along the same rays (:func:`reflected_transfer`)."""
    k = bands * bands
    eye = torch.eye(k, dtype=F64)
    if transfer == "unshadowed":
        return eye[None, :, :, None]
    vs = vertex_surface(scene)
    inter = transfer == "interreflected"
    dirs = hemisphere_directions(vs.normal, vs.tangent, vs.bitangent, rays, seed)           # [V, D, 3]
    hits = cast(scene, vs.position, vs.normal, dirs, desc=desc, hits=inter)
    refl = reflected_transfer(scene, bands, rays, bounces, seed) if inter else None          # [V, K, 3]
    faces = SceneArrays.of(scene).faces
    v, d = dirs.shape[:2]
    w = 2.0 * math.pi / d
    out = torch.empty(v, k, k, 3 if inter else 1, dtype=F64)
    step = max(1, _RAYS_PER_CHUNK // max(d, 1))
    for lo in range(0, v, step):
        hi = min(v, lo + step)
        y = sh_eval(dirs[lo:hi], bands)                                                      # [c, D, K]
        occluded = y * (~hits.escaped[lo:hi]).to(F64)[..., None]
        t = eye - w * torch.einsum("cdi,cdj->cij", occluded, y)                              # [c, K, K]
        if not inter:
            out[lo:hi, :, :, 0] = t
            continue
        front = hits.front[lo:hi]                                                             # [c, D]
        corners = faces[hits.face[lo:hi][front]]                                              # [h, 3]
        bary = hits.barycentric[lo:hi][front]                                                 # [h, 3]
        seen = torch.zeros(hi - lo, d, k, 3, dtype=F64)
        seen[front] = sum(refl[corners[:, a]] * bary[:, a, None, None] for a in range(3))   # [c, D, K, 3]
        out[lo:hi] = t[..., None] + w * torch.einsum("cdi,cdjx->cijx", y, seen)
    return out


# --------------------------------------------------------------------------------- per frame

def vertex_count(scene) -> int:
    """V: the scene's vertices, all objects."""
    return sum(int(o.mesh.vertices.shape[0]) for o in scene.objects)


def transferred_radiance(T: torch.Tensor, light: torch.Tensor, count: int) -> torch.Tensor:
    """``T_p L`` per vertex ``[count, n^2, 3]`` (world, float64) from transfer matrices ``T``
    ``[V, n^2, n^2, C]`` (or ``[1, ...]``: the same at every vertex) and the lighting ``[n^2, 3]``;
    a colourless T (C = 1) multiplies the three channels alike."""
    light = light.to(F64)
    if T.shape[-1] == 1:
        out = torch.matmul(T[..., 0], light)                                                 # [V, K, 3]
    else:
        out = torch.einsum("vijc,jc->vic", T, light)
    return out.expand(count, -1, -1) if out.shape[0] == 1 else out


def shade_radiance(gbuffer, scene, state: dict, radiance: torch.Tensor, block: int | None = None) -> torch.Tensor:
    """Eq. 51 at the foreground pixels: the per-vertex transferred radiance ``radiance`` ``[V, n^2, 3]``
    (world SH) interpolated with the exact barycentrics, rotated into each pixel's (t, b, n) frame
    (Eq. 47), dotted with the pixel's material's c(v) at its local view (``state``: :func:`techniques._shbrdf.view_tables`
    plus ``"bands"``). Returns ``[B, H, W, 3]`` in the G-buffer's dtype, 0 where a pixel sees a
    triangle's back and on the background; negative values of the truncated expansion (ringing, in
    deep shadow mostly) clamped at 0.

    The per-pixel work runs object by object over blocks of ``block`` compacted pixels
    (:func:`techniques._chunk.chunked`; default :data:`techniques._shbrdf.KERNEL_BLOCK`, small enough that a
    block's temporaries stay in the cache), and the result is the same for every block size (every
    pixel is independent). Per block (issue 14): the interpolation and the bilinear view-table lookup
    are each one fused weighted gather (:func:`techniques._shbrdf.gather_sum`) over tables whose
    coefficients are in the pair layout (:func:`shadelab.lighting.sh.pair_order`), and the rotation is
    the zxzxz factorisation applied to the interpolated vectors, coefficient-major ``[n^2, 3, b]``
    (:func:`shadelab.lighting.sh.rotate_pairs`): no rotation matrix is built per pixel."""
    px = gbuffer.pixels()
    dtype = gbuffer.dtype
    bands = int(state["bands"])
    v, k = radiance.shape[:2]
    values = radiance.to(dtype)[:, pair_order(bands)].reshape(v, k * 3).contiguous()        # [V, K 3] pair layout
    arrays = SceneArrays.of(gbuffer.scene)
    corners = arrays.faces[arrays.face_offsets[px.instance] + px.triangle]                   # [N, 3] vertices
    bary = gbuffer.foreground_barycentric().to(dtype)                                        # [N, 3]
    ns, ng, tan, view = px.shading_normal, px.geometric_normal, px.tangent, px.view.to(dtype)
    out = torch.zeros(px.count, 3, dtype=dtype)
    index = state["material_index"]
    outer = block_size(block)
    inner = min(outer, SB.KERNEL_BLOCK)
    res = int(state["resolution"])
    tables: dict[int, tuple[torch.Tensor, list[str]]] = {}
    for sel, _model, P in object_groups(scene, px, dtype):
        rows_all = sel.nonzero()[:, 0]
        i = index[int(px.instance[rows_all[0]])]
        if i not in tables:
            linear = list(state[f"linear_{i}"])
            parts = [state[f"base_{i}"]] + [state[f"unit_{i}_{p}"] for p in linear]
            tables[i] = SB.pair_tables(parts, dtype), linear                                # [R^2, (1 + P) K 3]
        table, linear = tables[i]
        for so in chunked(rows_all.numel(), outer):          # per-pixel scalars: frame, angles, texel weights
            rows_o = rows_all[so]
            frame = shading_frame(ns[rows_o], ng[rows_o], tan[rows_o], view[rows_o])
            trig = SB.frame_trig(frame, bands)                                               # [n - 1, b] each
            cols, w = SB.lookup_weights(frame.to_local(view[rows_o]), res)                   # [b, 4] each
            front = front_facing(ng[rows_o], view[rows_o])
            lin = [P[p][so].to(dtype) for p in linear]
            for si in chunked(rows_o.numel(), inner):        # per-coefficient work, in the cache
                rows = rows_o[si]
                b = rows.numel()
                lp = SB.gather_sum(corners[rows], bary[rows], values)                        # [b, K 3] world SH
                local = rotate_pairs([t[:, si] for t in trig], lp.t().contiguous().view(k, 3, b), bands)
                c_all = SB.gather_sum(cols[si], w[si], table).view(b, 1 + len(linear), k, 3)
                c = c_all[:, 0]
                for j in range(len(linear)):
                    c = c.addcmul(lin[j][si][:, None, :], c_all[:, 1 + j])
                c = c.reshape(b, k * 3).t().contiguous().view(k, 3, b)                       # [K, 3, b]
                res_b = (local * c).sum(0).t()                                               # [b, 3]
                out[rows] = torch.where(front[si][:, None], res_b, 0.0).clamp_min_(0.0)
    return px.scatter(out)


class GlossyTransfer(Technique):
    """What ``prt_glossy`` and ``cpca_prt`` share (§7.5.1, Eq. 51): the declarations of a glossy
    transfer technique, its support rule (:func:`reason`), the reaction (the environment's world SH
    ``"L"`` ``[n^2, 3]`` float64) and the shade: the transferred radiance per vertex ``[V, n^2, 3]``
    (world SH) of :meth:`vertex_radiance`, interpolated, rotated into each pixel's tangent frame and
    integrated against the view tables (:func:`shade_radiance`), ``[B, H, W, 3]`` in the G-buffer's
    dtype, over blocks of compacted pixels. A subclass gives its survey line, parameters (with
    ``transfer`` and ``bounces``), probes, precompute and :meth:`vertex_radiance`."""

    capabilities = frozenset({"isotropic", "anisotropic", "shift_variant", "self_shadowing", "interreflections",
                              "dynamic_lighting"})
    capability_params = INTERREFLECTED
    reads = frozenset({"geometry", "materials"})
    needs = FRAME_CHANNELS

    def supports(self, scene) -> str | None:
        return reason(scene, self.params.transfer, self.params.bounces)

    def react(self, scene, state: dict) -> dict:
        """Adds ``"L"`` ``[n^2, 3]`` float64: the environment's world-frame SH coefficients."""
        return {**state, "L": environment_sh(scene, state["bands"])}

    def vertex_radiance(self, scene, state: dict) -> torch.Tensor:
        """The transferred radiance ``T_p L`` per vertex ``[V, n^2, 3]`` (world SH, float64)."""
        raise NotImplementedError

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        return shade_radiance(gbuffer, scene, state, self.vertex_radiance(scene, state))
