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
``GL_LINEAR`` with ``GL_CLAMP_TO_EDGE``, what the hardware of [36, 51] did)."""

from __future__ import annotations


import torch

from shadelab import brdf as brdf_module
from shadelab.brdf import texture
from shadelab.lighting.parameterizations import paraboloid_project, paraboloid_unproject

from .common import delta_light_reason, shade_delta
from .registry import SHADING_CHANNELS, Technique

__all__ = ["texel_centres", "texel_directions", "texel_solid_angle", "to_parabolic", "from_parabolic",
           "bilinear_stencil", "lookup", "upper", "clamp_difference", "homogeneous_reason", "eval_f",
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


def lookup(table: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
    """Bilinear, clamp-to-edge lookup of a parabolic map ``table`` ``[R, R, C]`` at local unit directions
    ``d`` ``[M, 3]`` -> ``[M, C]`` (in ``d``'s dtype)."""
    return texture.sample_2d(table, *_texel_xy(to_parabolic(d), table.shape[0]))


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
    (d_z = h . wi = cos theta_d >= 0), both local-frame unit vectors."""
    h = wi + wo
    h = h / h.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    tp, bp = _gram_schmidt(h)
    d = torch.stack([(wi * tp).sum(-1), (wi * bp).sum(-1), (wi * h).sum(-1)], dim=-1)
    return h, d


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

def shade_lights(gb, scene, state: dict, brdf_of) -> torch.Tensor:
    """Radiance ``[B, H, W, 3]`` in the G-buffer's dtype: for each object group of the foreground,
    sum over the point and directional lights of ``brdf_of(index, wi_l, wo_l) * E * (n . l)`` under the
    hemisphere rule (the one loop, :func:`techniques.common.shade_delta`); ``brdf_of(i, wi_l [n, 3],
    wo_l [n, 3]) -> [n, 3]`` is the technique's approximation of f_r of the material with state index
    ``i`` (local frame), evaluated only where the light contributes."""
    px = gb.pixels()
    dtype = gb.dtype
    index = state["material_index"]
    groups = [(sel, index[k]) for k, sel in px.objects()]

    def term(wi_l, wo_l, lit):
        out = torch.zeros(px.count, 3, dtype=dtype)
        cos = wi_l[:, 2].clamp_min(0.0)
        for sel, i in groups:
            s = sel & lit
            if not bool(s.any()):
                continue
            out[s] = brdf_of(i, wi_l[s], wo_l[s]) * cos[s, None]
        return out

    return px.scatter(shade_delta(gb, scene, term, dtype=dtype))
