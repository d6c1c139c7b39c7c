"""SH projections of BRDFs in the tangent frame, and the per-point rotation of SH lighting into it
(survey §7.4.4: Kautz, Sloan and Snyder 2002 [38], Eq. 44-48; shared with ``matrix_radiance_transfer``
[45], which starts from the same per-view projection).

The tangent frame as an SH frame. :mod:`shadelab.lighting.sh` evaluates its basis in a frame whose polar
axis is world +Y and whose azimuth is measured from world +Z towards +X (its SH frame (x', y', z') =
(world z, world x, world y)). Here a local direction ``d = (d.t, d.b, d.n)`` (x the tangent, y the
bitangent, z the shading normal, :class:`shadelab.brdf.shading.Frame`) is handed to ``sh_eval`` as
``(d.b, d.n, d.t)`` (:func:`sh_local`), so that the SH frame of the tangent-space basis is exactly
(t, b, n): polar axis the normal, azimuth from the tangent towards the bitangent, the convention of
[38]. A world function ``L`` seen in the tangent frame of a point is ``g(w) = L(G w)`` with ``G`` the
matrix whose columns are (b, n, t); its coefficients are ``M(G^T) L`` (``sh_rotation``'s convention
``g(d) = f(R^-1 d)`` with ``R = G^T``, the rows (b, n, t): :func:`frame_rotation`, a proper rotation).

Projection (Eq. 46). For a view direction ``v`` (local), ``c_i(v) = integral over the upper hemisphere
of f_r(l, v) max(cos theta_l, 0) Y_i(l) dl`` (the BRDF product f* of Eq. 45, i.e. the model's
``eval``), by the quadrature :func:`shadelab.brdf.albedo.hemisphere_quadrature` graded towards each of
the model's terms (its lobe hints: the same grids ``directional_albedo`` integrates, accurate to about
2e-5 in albedo at (96, 128) nodes, see there), the term times the SH basis summed term by term. So
``c_0(v) sqrt(4 pi)`` is the directional albedo of the model.
"""

from __future__ import annotations

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.albedo import hemisphere_quadrature
from shadelab.brdf.shading import Frame
from shadelab.brdf.texture import Texture, taps_1d, texel_coordinate
from shadelab.lighting.sh import euler_trig, pair_order, rotate_shared, sh_bands, sh_eval, sh_rotation_blocks

from . import _factor as PM
from .common import distinct_materials

__all__ = [
    "LINEAR", "textured_params", "constant_params", "material_reason", "view_tables",
    "QUADRATURE",
    "KERNEL_BLOCK",
    "dot",
    "frame_rotation",
    "frame_trig",
    "lookup_coefficients",
    "lookup_weights",
    "gather_sum",
    "pair_tables",
    "project_brdf",
    "rotate_lighting",
    "sh_local",
    "view_table",
]

#: (polar, azimuthal) quadrature nodes per BRDF term of the projection (K = their product per view).
QUADRATURE = (32, 48)
_ROWS_PER_CHUNK = 1 << 17
#: Pixels per block of the per-pixel SH kernels (kautz_sh_brdf, prt_glossy, cpca_prt): 4,096 keeps a
#: block's ``[b, 3, n^2]`` temporaries (1.2 MB at 5 bands, float32) in the cache, where blocks of 2^16
#: pixels (20 MB each) ran 5-10x slower per element on this machine's eager torch (issue 14).
KERNEL_BLOCK = 1 << 12



#: Parameters in which each model's f* is affine, channel by channel (textures of these are served by
#: kautz_sh_brdf and the glossy transfer techniques: one table per texture channel).
LINEAR: dict[str, tuple[str, ...]] = {
    "lambert": ("kd",), "minnaert": ("kd",), "lafortune": ("kd",), "ashikhmin_shirley": ("rd",),
    "phong": ("kd", "ks"), "phong_fresnel": ("kd", "ks"), "modified_phong": ("kd", "ks"),
    "blinn_phong": ("kd", "ks"), "cook_torrance": ("kd", "ks"), "ggx": ("kd", "ks"), "ward": ("kd", "ks"),
    "banks": ("kd", "ks"),
}


def textured_params(material) -> list[str]:
    """The names of the material's textured parameters (Lafortune lobes as ``lobes``)."""
    names = [k for k, v in material.params.items() if isinstance(v, Texture)]
    if any(isinstance(v, Texture) for lobe in material.lobes for v in lobe.values()):
        names.append("lobes")
    return names


def material_reason(scene) -> str | None:
    """None if every object's material has an SH projection of f* that textures can enter linearly,
    else why not: a delta BRDF (mirror), or a textured parameter outside :data:`LINEAR`."""
    for k, obj in enumerate(scene.objects):
        mat = obj.material
        if mat.model == "mirror":
            return f"mirror is a delta BRDF: its product with the cosine has no SH projection (object {k})"
        bad = [p for p in textured_params(mat) if p not in LINEAR.get(mat.model, ())]
        if bad:
            return (f"object {k}'s {mat.model} has textured {', '.join(bad)}: only parameters f* is "
                    f"linear in ({', '.join(LINEAR.get(mat.model, ())) or 'none'}) may be textured")
    return None


def constant_params(mat, linear: list[str]) -> dict:
    """The material's constant parameters ``{name: [1, C]}`` float64 (the textured ``linear`` ones left out)."""
    out = {k: v.reshape(1, -1).to(torch.float64) for k, v in mat.params.items()
           if k not in linear and not isinstance(v, Texture)}
    if mat.lobes:
        for key in ("rho", "c", "n"):
            out[f"lobes_{key}"] = torch.stack([lobe[key].reshape(1, -1).to(torch.float64)
                                               for lobe in mat.lobes], dim=1)
    return out


def sh_local(d: torch.Tensor) -> torch.Tensor:
    """``[..., 3]`` local (t, b, n) directions as the argument of ``sh_eval`` (``(d.b, d.n, d.t)``),
    so that the tangent-frame SH have polar axis n and azimuth 0 along t."""
    return d[..., [1, 2, 0]]


def frame_rotation(frame: Frame) -> torch.Tensor:
    """``[N, 3, 3]``: the rotation whose SH matrix takes world-frame coefficients to the tangent-frame
    ones of each point (rows b, n, t; see the module docstring)."""
    return torch.stack([frame.b, frame.n, frame.t], dim=-2)


def project_brdf(model, params: dict, wo: torch.Tensor, bands: int,
                 resolution: tuple[int, int] = QUADRATURE) -> torch.Tensor:
    """Tangent-frame SH coefficients of f*(., wo) = f_r(., wo) max(cos theta_i, 0) (Eq. 46).

    Args:
        model: a :class:`shadelab.brdf.BRDF` (not the delta mirror).
        params: its parameters, constants (``[1, C]`` or numbers: the same at every view).
        wo: ``[V, 3]`` local unit view directions with wo_z > 0 (0 is returned where wo_z <= 0).
        bands: n (n^2 coefficients).
        resolution: quadrature nodes per term (polar, azimuthal).

    Returns:
        ``[V, n^2, 3]`` float64, index ``l (l + 1) + m`` in the (t, b, n) SH frame.
    """
    wo = wo.to(torch.float64)
    V = wo.shape[0]
    out = torch.zeros(V, bands * bands, 3, dtype=torch.float64)
    valid = wo[:, 2] > 0
    wo_s = torch.where(valid[:, None], wo, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
    P = model.prepare(params, wo_s)
    K = resolution[0] * resolution[1]
    step = max(1, _ROWS_PER_CHUNK // K)
    for a in range(0, V, step):
        b = min(V, a + step)
        n = b - a
        wo_c = wo_s[a:b]
        P_c = {k: v[a:b] for k, v in P.items()}
        P_rep = {k: v.repeat_interleave(K, dim=0) for k, v in P_c.items()}
        wo_rep = wo_c.repeat_interleave(K, dim=0)
        for j, hint in enumerate(model._hints(wo_c, P_c)):      # one graded grid per term
            dirs, wts = hemisphere_quadrature(hint, resolution)   # [n, K, 3], [n, K]
            wi = dirs.reshape(n * K, 3)
            ok = wi[:, 2] > 0
            wi = torch.where(ok[:, None], wi, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64))
            term = model.eval_terms(wi, wo_rep, P_rep)[j]
            term = torch.where(ok[:, None], term, torch.zeros_like(term)) * wts.reshape(-1, 1)
            y = sh_eval(sh_local(wi), bands)                      # [n K, n^2]
            out[a:b] += torch.einsum("nki,nkc->nic", y.reshape(n, K, -1), term.reshape(n, K, 3))
    return torch.where(valid[:, None, None], out, torch.zeros_like(out))


def view_table(model, params: dict, bands: int, res: int,
               resolution: tuple[int, int] = QUADRATURE, isotropic: bool = False) -> torch.Tensor:
    """:func:`project_brdf` at the texel centres of an R x R parabolic map of the local view direction
    (:mod:`techniques._factor`'s layout; texels outside the disc hold the mirrored direction's values,
    the continuous extension that bilinear filtering at the rim reads): ``[R, R, n^2 * 3]`` float64,
    channel index ``3 i + c``.

    ``isotropic``: the model is invariant under rotations about n, so ``c(Rz(phi) v0) = M(P Rz(phi)
    P^T) c(v0)`` (M the SH rotation, P the :func:`sh_local` permutation): the projection runs once per
    distinct texel radius (about R^2 / 8 of them, the map's 8-fold symmetry) at azimuth 0, and every
    texel's coefficients are that vector rotated about n by the texel's azimuth, exactly (to rounding).
    """
    if not isotropic:
        wo = PM.upper(PM.texel_directions(res))
        return project_brdf(model, params, wo, bands, resolution).reshape(res, res, -1)
    st = PM.texel_centres(res)                                            # [R^2, 2] (s, t)
    k = torch.arange(res, dtype=torch.int64) * 2 + 1 - res                # R * (texel centre)
    q = (k[None, :] ** 2 + k[:, None] ** 2).reshape(-1)                   # R^2 (s^2 + t^2), exact integers
    uq, inv = torch.unique(q, return_inverse=True)
    r = torch.sqrt(uq.to(torch.float64)) / res
    wo0 = PM.upper(PM.from_parabolic(torch.stack([r, torch.zeros_like(r)], dim=-1)))
    c0 = project_brdf(model, params, wo0, bands, resolution)[inv]         # [R^2, n^2, 3] at azimuth 0
    phi = torch.atan2(st[:, 1], st[:, 0])
    cos, sin = torch.cos(phi), torch.sin(phi)
    one, zero = torch.ones_like(phi), torch.zeros_like(phi)
    # P Rz(phi) P^T in sh_local coordinates (b, n, t): a rotation about the second axis
    Q = torch.stack([torch.stack([cos, zero, sin], -1), torch.stack([zero, one, zero], -1),
                     torch.stack([-sin, zero, cos], -1)], dim=-2)
    out = torch.cat([torch.matmul(blk, c0[:, l * l:(l + 1) ** 2])
                     for l, blk in enumerate(sh_rotation_blocks(Q, bands))], dim=1)
    return out.reshape(res, res, -1)


def rotate_lighting(R: torch.Tensor, light: torch.Tensor) -> torch.Tensor:
    """Eq. 47: the lighting coefficients in each point's tangent frame.

    Args:
        R: ``[N, 3, 3]`` rotations (:func:`frame_rotation`).
        light: ``[n^2, 3]`` world-frame SH coefficients of the incident radiance.

    Returns:
        ``[N, n^2, 3]`` in R's dtype, flat index order: ``M(R_p) L`` per point, by the zxzxz factorisation
        of :func:`shadelab.lighting.sh.rotate_shared` (the block-diagonal R_p of Eq. 47 is never built).
    """
    bands = sh_bands(light.shape[0])
    x = rotate_shared(euler_trig(R, bands), light.to(R.dtype), bands)                        # [n^2, 3, N] pairs
    return x[torch.argsort(pair_order(bands))].permute(2, 0, 1)


def lookup_coefficients(table: torch.Tensor, wo: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup of a :func:`view_table` at local views ``[N, 3]`` -> ``[N, n^2, 3]`` (wo's dtype)."""
    return PM.lookup(table.to(wo.dtype), wo).reshape(wo.shape[0], -1, 3)


def dot(light_local: torch.Tensor, coeffs: torch.Tensor) -> torch.Tensor:
    """Eq. 48: ``sum_i L^w_p,i c_i(v)`` per point and channel, ``[N, n^2, 3]`` twice -> ``[N, 3]``."""
    return (light_local * coeffs).sum(1)


def frame_trig(frame: Frame, bands: int) -> tuple[torch.Tensor, ...]:
    """The Euler-angle cos / sin tables (:func:`shadelab.lighting.sh.euler_trig`, each ``[N, n - 1]``) of
    each point's :func:`frame_rotation`: what :func:`shadelab.lighting.sh.rotate_pairs` needs to take
    world-frame coefficients into the (t, b, n) frame (Eq. 47) without building the rotation blocks."""
    return euler_trig(frame_rotation(frame), bands)


def pair_tables(tables: list[torch.Tensor], dtype: torch.dtype) -> torch.Tensor:
    """View tables ``[R, R, n^2 * 3]`` (channel index ``3 i + c``) side by side, coefficients in the pair
    layout of :func:`shadelab.lighting.sh.pair_order`: ``[R * R, T * n^2 * 3]`` in ``dtype``, texel-major,
    then table, coefficient, channel (so a lookup's row reshapes to ``[T, n^2, 3]``)."""
    res = tables[0].shape[0]
    k = tables[0].shape[-1] // 3
    perm = pair_order(sh_bands(k))
    parts = [t.reshape(res * res, k, 3)[:, perm] for t in tables]                            # [R^2, K, 3]
    return torch.stack(parts, dim=1).reshape(res * res, -1).to(dtype).contiguous()


def gather_sum(cols: torch.Tensor, weights: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """``sum_j weights[r, j] table[cols[r, j]]`` per row r: ``[b, C]`` from ``cols``, ``weights`` ``[b, k]``
    and ``table`` ``[T, C]`` (a bilinear lookup, a barycentric interpolation), in one fused pass
    (``embedding_bag``'s weighted sum: no ``[b, k, C]`` gather is made)."""
    return torch.nn.functional.embedding_bag(cols, table, mode="sum", per_sample_weights=weights.to(table.dtype))


def lookup_weights(wo: torch.Tensor, res: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The four texels and bilinear weights of :func:`techniques._factor.lookup` (clamp to edge, the
    parabolic map of the local view) at local views ``wo`` ``[b, 3]``: flat texel indices ``[b, 4]``
    (row-major in an ``[R, R]`` map) and weights ``[b, 4]`` in wo's dtype, summing to 1."""
    st = PM.to_parabolic(wo)
    x0, x1, wx = taps_1d(texel_coordinate(st[:, 0], res, -1.0, 1.0), res)
    y0, y1, wy = taps_1d(texel_coordinate(st[:, 1], res, -1.0, 1.0), res)
    cols = torch.stack([y0 * res + x0, y0 * res + x1, y1 * res + x0, y1 * res + x1], dim=-1)
    ux, uy = 1.0 - wx, 1.0 - wy
    w = torch.stack([ux * uy, wx * uy, ux * wy, wx * wy], dim=-1)
    return cols, w


def view_tables(scene, bands: int, resolution: int) -> dict:
    """The BRDF side of Eq. 48 (kautz_sh_brdf) and Eq. 51 (prt_glossy, cpca_prt):
    ``{"material_index": [object -> i], "linear_i": [names], "base_i": [R, R, n^2 * 3], "unit_i_<name>": [R, R, n^2 * 3]}`` float64, the
    tangent-frame coefficients c(v) of each distinct material's f* over the R x R parabolic map of the
    local view (textured linear parameters at 0 in ``base_i``, ``unit_i_<name>`` the change for that
    parameter at 1)."""
    materials, index = distinct_materials(scene)
    state: dict = {"material_index": index}
    for i, mat in enumerate(materials):
        model = brdf_module.get(mat.model)
        linear = [p for p in textured_params(mat) if p in LINEAR.get(mat.model, ())]
        params = constant_params(mat, linear)
        iso = bool(model.flags(params, torch.zeros(1, 3, dtype=torch.float64))["isotropic"].all())
        base = view_table(model, {**params, **{p: 0.0 for p in linear}}, bands, resolution, isotropic=iso)
        state[f"base_{i}"] = base
        state[f"linear_{i}"] = linear
        for p in linear:
            others = {q: 0.0 for q in linear if q != p}
            state[f"unit_{i}_{p}"] = view_table(model, {**params, **others, p: 1.0}, bands, resolution,
                                                isotropic=iso) - base
    return state
