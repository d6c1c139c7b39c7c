"""Shared pieces of the factorisation techniques (survey §6.2.3: ``separable_svd`` [36] and
``homomorphic_factorization`` [51]): hemisphere parameterisations as 2D textures, direction <-> texel
maps, solid-angle weights, bilinear lookup clamped to edge, the tabulated scene BRDF, and the shading
loop over point and directional lights.

Parabolic map (Heidrich & Seidel 1998, the map [36] and [51] store their factors in; the one
implementation is :func:`shadelab.lighting.parameterizations.paraboloid_project` / ``paraboloid_unproject``,
the front image of a dual paraboloid): a unit direction ``d`` of the local frame (z = the shading normal)
with d_z >= 0 maps to ``(s, t) = (d_x, d_y)/(1 + d_z)`` in the unit disc of ``[-1, 1]^2``; the inverse is
``d = (2s, 2t, 1 - s^2 - t^2)/(1 + s^2 + t^2)``. Two things differ from the environment maps' dual
paraboloid, on purpose: outside the disc the inverse's continuation (the lower hemisphere, d_z < 0)
gives every texel of the square a direction (the tables extend the BRDF smoothly past the horizon,
see :func:`upper`, where an environment map holds its rim), and directions at or below the horizon are
looked up on the rim. The solid angle of a texel is ``4/(1 + s^2 + t^2)^2 (2/R)^2`` (the map's
Jacobian), and the texels whose centres lie in the disc cover the upper hemisphere (their sum is 2 pi
to O(1/R)).

Texture layout: ``[R, R, C]`` channel-last, row index along t (the local y axis: row 0 at t = -1,
unlike an image's row 0 at the top), column index along s (the local x axis); texel (i, j) has its
centre at ``s = -1 + (2j + 1)/R``, ``t = -1 + (2i + 1)/R``. Lookups are bilinear between the four
nearest texel centres with clamp-to-edge addressing (:func:`shadelab.brdf.texture.sample_2d`:
``GL_LINEAR`` with ``GL_CLAMP_TO_EDGE``, what the hardware of [36, 51] did); a kernel reads all its
maps in one gather a tap (:func:`lookup_rows`, the same bits), in blocks of pixels that keep the
gathered texels in the cache (:func:`shade_lights`)."""

from __future__ import annotations


import torch

from shadelab import brdf as brdf_module
from shadelab.brdf import texture
from shadelab.lighting.parameterizations import paraboloid_project, paraboloid_unproject

from ._chunk import block_size, chunked
from .common import delta_light_reason, shade_delta
from .registry import SHADING_CHANNELS, Technique

__all__ = ["texel_centres", "texel_directions", "texel_solid_angle", "to_parabolic", "from_parabolic",
           "bilinear_stencil", "lookup", "lookup_rows", "upper", "clamp_difference", "homogeneous_reason", "eval_f",
           "half_difference", "from_half_difference", "shade_lights"]


# ------------------------------------------------------------------------------- parameterisation

def texel_centres(res: int, dtype=torch.float64) -> torch.Tensor:
    """Parabolic coordinates ``(s, t)`` of every texel centre, ``[R*R, 2]`` in row-major (t, s) order."""
    c = texture.texel_centres(res, -1.0, 1.0, dtype)
    t, s = torch.meshgrid(c, c, indexing="ij")
    return torch.stack([s.reshape(-1), t.reshape(-1)], dim=-1)


def from_parabolic(st: torch.Tensor) -> torch.Tensor:
    """Unit directions ``[M, 3]`` (local frame) of parabolic coordinates ``[M, 2]``; outside the unit disc
    the continuation gives the lower hemisphere."""
    return paraboloid_unproject(st[:, 0], st[:, 1])


def to_parabolic(d: torch.Tensor) -> torch.Tensor:
    """Parabolic coordinates ``[M, 2]`` of unit directions ``[M, 3]`` (local frame, d_z >= 0 expected;
    lower directions are clamped to the horizon first, which clamp-to-edge would do anyway)."""
    xy = d[:, :2]
    # directions at or below the horizon: project onto the rim (s^2 + t^2 = 1)
    nxy = xy.norm(dim=-1).clamp_min(torch.finfo(d.dtype).tiny)
    return torch.where((d[:, 2] > 0)[:, None], paraboloid_project(d), xy * (1.0 / nxy)[:, None])


def texel_directions(res: int, dtype=torch.float64) -> torch.Tensor:
    """The direction ``[R*R, 3]`` of every texel centre (lower hemisphere outside the disc)."""
    return from_parabolic(texel_centres(res, dtype))


def texel_solid_angle(res: int, dtype=torch.float64) -> torch.Tensor:
    """Solid angle ``[R*R]`` of each texel whose centre lies in the disc (the upper hemisphere), 0 outside."""
    st = texel_centres(res, dtype)
    r2 = (st * st).sum(-1)
    dw = 4.0 / (1.0 + r2) ** 2 * (2.0 / res) ** 2
    return torch.where(r2 <= 1.0, dw, torch.zeros_like(dw))


def upper(d: torch.Tensor) -> torch.Tensor:
    """The mirror image ``(x, y, |z|)`` ``[M, 3]``: the continuous extension used to fill table cells
    whose direction lies below the horizon (cells shading never needs, but bilinear filtering reads),
    with z kept at least 1e-6 so that models with 1/cos terms stay finite there."""
    z = d[:, 2].abs().clamp_min(1e-6)
    out = torch.stack([d[:, 0], d[:, 1], z], dim=-1)
    return out / out.norm(dim=-1, keepdim=True)


def _texel_xy(st: torch.Tensor, res: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Continuous texel indices (column along s, row along t) of parabolic coordinates ``st`` ``[M, 2]``."""
    return texture.texel_coordinate(st[:, 0], res, -1.0, 1.0), texture.texel_coordinate(st[:, 1], res, -1.0, 1.0)


def bilinear_stencil(st: torch.Tensor, res: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Bilinear filtering with clamp-to-edge: the four texel indices ``[M, 4]`` (flat, row-major) and
    weights ``[M, 4]`` (summing to 1) of parabolic coordinates ``st`` ``[M, 2]``
    (:func:`shadelab.brdf.texture.bilinear_taps`)."""
    return texture.bilinear_taps(*_texel_xy(st, res), res, res)


def _taps(d: torch.Tensor, res: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The bilinear taps of local unit directions ``d`` ``[M, 3]`` on a parabolic map of ``res`` texels a
    side: (the flat index of the (y0, x0) texel ``[M]`` long, the column and row weights ``[M]``), the
    taps of :func:`shadelab.brdf.texture.taps_1d` (clamp to edge: the others are +1 and +R)."""
    sx, sy = _parabolic_components(d)
    x0, _, wx = texture.taps_1d(texture.texel_coordinate(sx, res, -1.0, 1.0), res, "clamp")
    y0, _, wy = texture.taps_1d(texture.texel_coordinate(sy, res, -1.0, 1.0), res, "clamp")
    return y0 * res + x0, wx, wy


def _parabolic_components(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`to_parabolic` of ``d`` ``[M, 3]`` as two ``[M]`` columns (s, t), the same bits: the
    paraboloid's (d_x, d_y) / (1 + |d_z|), and the rim's (d_x, d_y) / |(d_x, d_y)| where d_z <= 0."""
    dx, dy, dz = d.T
    inv = 1.0 / (1.0 + dz.abs())
    sx, sy = dx * inv, dy * inv
    rim = (dz <= 0).nonzero()[:, 0]
    if rim.numel():
        st = to_parabolic(d[rim])
        sx[rim], sy[rim] = st[:, 0], st[:, 1]
    return sx, sy


def lookup_rows(tables: list[torch.Tensor], dirs: list[torch.Tensor]) -> torch.Tensor:
    """Bilinear, clamp-to-edge lookups of K parabolic maps ``tables`` (each ``[R, R, C]``, one R and C),
    map k at its own local unit directions ``dirs[k]`` ``[M, 3]`` -> ``[C, K, M]`` (rows: the
    channels; in the directions' dtype).

    One gather per tap for all K maps (their texels stacked as the columns of one ``[C, K R^2]``
    table, each map's taps offset by k R^2), filtered as :func:`shadelab.brdf.texture.sample_2d` does,
    a + w_x (b - a) along the columns, then along the rows: the same bits as :func:`lookup`'s of
    each map alone."""
    res, channels, k, m = tables[0].shape[0], tables[0].shape[2], len(tables), dirs[0].shape[0]
    dtype = dirs[0].dtype
    rows = torch.cat([t.reshape(res * res, channels) for t in tables]).to(dtype).T.contiguous()   # [C, K R^2]
    taps = [_taps(d, res) for d in dirs]
    base = torch.cat([b + i * res * res for i, (b, _, _) in enumerate(taps)])
    wx = torch.cat([w for _, w, _ in taps]).to(dtype)
    wy = torch.cat([w for _, _, w in taps]).to(dtype)
    v00, v01 = rows.index_select(1, base), rows.index_select(1, base + 1)
    v10, v11 = rows.index_select(1, base + res), rows.index_select(1, base + (res + 1))
    top = torch.sub(v01, v00).mul_(wx).add_(v00)
    bottom = torch.sub(v11, v10).mul_(wx).add_(v10)
    return torch.sub(bottom, top).mul_(wy).add_(top).view(channels, k, m)


def lookup(table: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
    """Bilinear, clamp-to-edge lookup of a parabolic map ``table`` ``[R, R, C]`` at local unit directions
    ``d`` ``[M, 3]`` -> ``[M, C]`` (in ``d``'s dtype; :func:`lookup_rows` of one map)."""
    return lookup_rows([table], [d])[:, 0].T


# ------------------------------------------------------------------------------- half/difference

def _gram_schmidt(h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The frame of [36] about half vectors ``h`` ``[M, 3]``: t' = the local tangent x made orthogonal
    to h (Gram-Schmidt), b' = h x t'. t' is unit wherever h is not along x (never, with h_z > 0)."""
    x = torch.zeros_like(h)
    x[:, 0] = 1.0
    tp = x - h[:, 0:1] * h
    tp = tp / tp.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    bp = torch.cross(h, tp, dim=-1)
    return tp, bp


def half_difference(wi: torch.Tensor, wo: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(h, d) ``[M, 3]`` each: the half vector and the light direction in h's Gram-Schmidt frame
    (d_z = h . wi = cos theta_d >= 0), both local-frame unit vectors. On components (the frame of
    :func:`_gram_schmidt` written out: t' = x - h_x h normalised, b' = h x t')."""
    ix, iy, iz = wi.T
    hx, hy, hz = wi.T + wo.T
    inv = 1.0 / (hx * hx + hy * hy + hz * hz).sqrt_().clamp_min_(1e-12)
    hx, hy, hz = hx.mul_(inv), hy.mul_(inv), hz.mul_(inv)
    tx, ty, tz = 1.0 - hx * hx, -hx * hy, -hx * hz
    inv = 1.0 / (tx * tx + ty * ty + tz * tz).sqrt_().clamp_min_(1e-12)
    tx, ty, tz = tx.mul_(inv), ty.mul_(inv), tz.mul_(inv)
    bx, by, bz = hy * tz - hz * ty, hz * tx - hx * tz, hx * ty - hy * tx
    d = torch.stack([ix * tx + iy * ty + iz * tz, ix * bx + iy * by + iz * bz, ix * hx + iy * hy + iz * hz], dim=-1)
    return torch.stack([hx, hy, hz], dim=-1), d


def clamp_difference(h: torch.Tensor, d: torch.Tensor, margin: float) -> torch.Tensor:
    """The difference vectors ``[M, 3]`` with theta_d pulled back (phi_d kept) until both l and v lie at
    least ``margin`` above the horizon: clamp-to-edge in (h, d) space, the extension of the table to the
    cells no (l, v) pair reaches. With a = t'_z cos(phi_d) + b'_z sin(phi_d), l_z and v_z are
    h_z cos(theta_d) +- a sin(theta_d), so the bound is theta_d <= acos(margin/rho) - atan2(|a|, h_z),
    rho = sqrt(h_z^2 + a^2). ``h`` must have h_z > 0."""
    tp, bp = _gram_schmidt(h)
    sin_t = d[:, :2].norm(dim=-1)
    cos_t = d[:, 2].clamp(-1.0, 1.0)
    theta = torch.atan2(sin_t, cos_t)
    phi = torch.atan2(d[:, 1], d[:, 0])
    a = (tp[:, 2] * torch.cos(phi) + bp[:, 2] * torch.sin(phi)).abs()
    hz = h[:, 2]
    rho = (hz * hz + a * a).sqrt().clamp_min(1e-300)
    lim = torch.acos((margin / rho).clamp(max=1.0)) - torch.atan2(a, hz)
    th = torch.minimum(theta, lim.clamp_min(0.0))
    st = torch.sin(th)
    return torch.stack([st * torch.cos(phi), st * torch.sin(phi), torch.cos(th)], dim=-1)


def from_half_difference(h: torch.Tensor, d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse of :func:`half_difference`: (wi, wo) ``[M, 3]`` local unit vectors (d_z >= 0 expected)."""
    tp, bp = _gram_schmidt(h)
    wi = d[:, 0:1] * tp + d[:, 1:2] * bp + d[:, 2:3] * h
    wo = 2.0 * (wi * h).sum(-1, keepdim=True) * h - wi
    return wi, wo


# ------------------------------------------------------------------------------- materials

def homogeneous_reason(scene) -> str | None:
    """Why a factorisation cannot serve ``scene``'s materials (None if it can): textured parameters
    (inhomogeneous) and the delta ``mirror`` cannot be tabulated as a 4D function of directions."""
    for k, obj in enumerate(scene.objects):
        mat = obj.material
        if mat.model == "mirror":
            return f"mirror is a delta BRDF and cannot be tabulated (object {k})"
        if mat.is_textured:
            return (f"needs homogeneous materials (constant parameters); object {k}'s {mat.model} "
                    f"has textured parameters")
    return None


def lights_reason(scene) -> str | None:
    return delta_light_reason(scene)


class Factorization(Technique):
    """What the factorisations of a homogeneous 4D BRDF (``separable_svd``, ``homomorphic_factorization``)
    declare alike: any finite BRDF with constant parameters, isotropic or not, tabulated from the
    materials only and shaded per pixel under point and directional lights (so the light moves
    freely). Not registered; each technique adds its survey row, parameters, knob and kernel."""

    capabilities = frozenset({"isotropic", "anisotropic", "dynamic_lighting"})
    reads = frozenset({"materials"})
    needs = SHADING_CHANNELS
    unsupported = ("shift_variant_textured", "cook_torrance_textured", "mirror_sphere_point", "lambert_sphere_studio",
                   "unlit_teapot")

    def supports(self, scene) -> str | None:
        return homogeneous_reason(scene) or lights_reason(scene)


def eval_f(mat, wi: torch.Tensor, wo: torch.Tensor, chunk: int = 1 << 18) -> torch.Tensor:
    """The material's f_r (the BRDF itself, not the cosine) at local pairs ``[M, 3]`` -> ``[M, 3]``
    (float64), in chunks; directions below the horizon must be replaced (see :func:`upper`) before."""
    model = brdf_module.get(mat.model)
    params = mat.params_at(None, 1, torch.float64)
    out = torch.empty(wi.shape[0], 3, dtype=torch.float64)
    for a in range(0, wi.shape[0], chunk):
        b = min(a + chunk, wi.shape[0])
        out[a:b] = model.f(wi[a:b], wo[a:b], params)
    return out


# ------------------------------------------------------------------------------- shading

#: Rows a pixel is counted for in :func:`shade_lights`' blocks (:func:`techniques._chunk.block_size`:
#: 2^14 pixels a call of ``brdf_of`` by default), so that the lookups' ``[C, K, n]`` temporaries (C = 3 J
#: channels, K maps) stay in the cache: with the whole image at once (separable_svd, J = 4, 1024^2) they
#: were 50 MB each, and the gathers and filters of its two maps took about 3x as long.
ROWS_PER_PIXEL = 64


def shade_lights(gb, scene, state: dict, brdf_of) -> torch.Tensor:
    """Radiance ``[B, H, W, 3]`` in the G-buffer's dtype: for each object group of the foreground,
    sum over the point and directional lights of ``brdf_of(index, wi_l, wo_l) * E * (n . l)`` under the
    hemisphere rule (the one loop, :func:`techniques.common.shade_delta`); ``brdf_of(i, wi_l [n, 3],
    wo_l [n, 3]) -> [n, 3]`` is the technique's approximation of f_r of the material with state index
    ``i`` (local frame), evaluated only where the light contributes, in blocks of
    :func:`techniques._chunk.block_size` (``per_pixel`` = :data:`ROWS_PER_PIXEL`) pixels a call."""
    px = gb.pixels()
    dtype = gb.dtype
    index = state["material_index"]
    groups = [(sel, index[k]) for k, sel in px.objects()]

    def term(wi_l, wo_l, lit):
        out = torch.zeros(px.count, 3, dtype=dtype)
        cos = wi_l[:, 2].clamp_min(0.0)
        for sel, i in groups:
            idx = (sel & lit).nonzero()[:, 0]
            k = idx.numel()
            if k == 0:
                continue
            every = k == px.count
            wi_s, wo_s = (wi_l, wo_l) if every else (wi_l.index_select(0, idx), wo_l.index_select(0, idx))
            value = torch.empty(k, 3, dtype=dtype)
            for b in chunked(k, block_size(per_pixel=ROWS_PER_PIXEL)):
                value[b] = brdf_of(i, wi_s[b], wo_s[b])
            value *= (cos if every else cos.index_select(0, idx))[:, None]
            if every:
                out = value
            else:
                out.index_copy_(0, idx, value)
        return out

    return px.scatter(shade_delta(gb, scene, term, dtype=dtype))
