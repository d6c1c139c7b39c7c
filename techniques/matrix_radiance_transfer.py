"""matrix_radiance_transfer: Lehtinen and Kautz's matrix radiance transfer (survey §7.4.4, [45], Eq. 49).

The exit radiance of a point p under distant lighting, Eq. 44-45, ``L_o(v) = integral L_in(l)
f*(v_w, l_w) dl`` with the BRDF product ``f* = f_r max(0, n . l)`` in p's tangent frame (``_w``: local
coordinates), becomes with the lighting in SH (world vector ``L``, n^2 coefficients, Eq. 39) and its
rotation into the tangent frame (Eq. 47, ``L^w_p = R_p L``) a product of matrices (Eq. 49)::

    L_mrt(v_w) = sum_{k=1..M} g_k(v_w) (A_p L)_k,    A_p = G B R_p,

``B`` the BRDF doubly projected into SH (lighting SH index i: ``c_i(v_w) = integral f*(v_w, l_w)
y_i(l_w) dl_w``, tabulated over the outgoing direction), ``G`` the change from the outgoing
representation to a locally supported basis g_k of M piecewise-bilinear functions over the hemisphere,
so that a view direction needs four of them (four dot products per point), and ``A_p`` (M x n^2 per
colour channel) compressed by PCA over the points of each object.

This implementation, per object (its material; every object's own PCA):

* precompute (``reads``: geometry, materials): the local basis is a hemi-octahedral grid of
  ``basis`` = M = R x R nodes at cell centres over the upper hemisphere of the tangent frame (square
  coordinates ``(s, t) = (p_x + p_y, p_x - p_y)``, ``p = (x, y) / (|x| + |y| + z)``); g_k is the
  bilinear hat of node k (clamped at the square's edges, so a view at the horizon takes the outermost
  nodes' values). ``G B`` is the doubly projected BRDF evaluated at the nodes: the rows
  ``C[k, i, c] = c_i(w_k)`` by a lobe-graded hemisphere quadrature per node (:func:`shadelab.brdf.
  hemisphere_quadrature`, the grid :func:`shadelab.brdf.directional_albedo` uses; the projection is
  ``kautz_sh_brdf``'s, :func:`techniques._shbrdf.project_brdf`, in its tangent-frame SH convention), i.e. the outgoing side is resolved by the M-node interpolation itself (the
  limit of an unbounded outgoing SH order, then the change of basis). Points: the mesh vertices
  (the paper's per-vertex setting), tangent frame F_p = [t b n] (vertex normal, tangent
  Gram-Schmidt against it, b = n x t), ``R_p`` the SH rotation by the matrix of rows (b, n, t)
  (:func:`techniques._shbrdf.frame_rotation`'s: the lighting as a function of local directions, polar
  axis n, azimuth 0 along t). ``A_p = C R_p`` is compressed exactly in the metric of A: with ``C = U S W^T``
  (thin SVD, C as [3M, n^2]), ``||A_p - A_q|| = ||S W^T (R_p - R_q)||``, so the PCA runs on the small
  ``Z_p = S W^T R_p`` ([n^2, n^2]) and maps back: ``A_p ~ U (mean Z + sum_t w_pt E_t)``, the first
  ``terms`` principal matrices (all of them, exact, when ``terms`` reaches the rank, at most
  ``sum_l (2l + 1)^2`` = 165 at 5 bands).
* react (``react_reads``: lights): ``L = sh_project_envmap(env, bands)`` (world SH, Eq. 39); each PCA
  basis matrix and the mean times L (``[terms + 1, M, 3]``: the per-light-change cost), then per
  vertex ``e_p = mean + sum_t w_pt (B_t L)`` ``[V, M, 3]``, the exit radiance at the M nodes.
* shade: per camera and vertex, the view direction from the vertex to the eye in the vertex's frame
  (a direction below the vertex's horizon clamped to it), its four bilinear weights and nodes, four
  dot products, clamped at 0 (SH ringing); the vertex radiances Gouraud-interpolated with the G-buffer's exact barycentrics;
  pixels that see the back of their triangle are 0 (as in the reference).

Approximations, stated: the lighting truncated to ``bands`` (the BRDF product's lighting side too:
exact, whatever the BRDF, when the environment itself is band-limited to ``bands``); the outgoing
dependence interpolated bilinearly between M nodes (the ``basis`` knob); the PCA truncation (``terms``);
per-vertex evaluation and Gouraud interpolation (the mesh's subdivision); the quadrature of the
projection (relative ~1e-5 of the albedo, :mod:`shadelab.brdf.albedo`); the hemisphere rule's
``n_g . l > 0`` is not applied (a vertex has no geometric normal); no shadows, no interreflections.
Under a constant environment only L_00 is non-zero, R_p keeps it, and the result at a node is the
material's directional albedo there times the radiance, exactly to the quadrature, for any ``terms``.

Figure 11: arbitrary isotropic and anisotropic BRDFs (any analytic model but the mirror's delta),
homogeneous per object (textured and bump-mapped materials are refused: the matrices are per material
and per vertex frame); dynamic lighting (a new environment re-runs ``react`` only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab import brdf as brdf_module
from shadelab.errors import ConfigError
from shadelab.lighting.sh import sh_project_envmap, sh_rotation
from shadelab.schema import Integer

from . import _shbrdf as SB
from ._vertex import gouraud, vertex_surface
from .common import distinct_materials, environment_of, environment_reason, material_key
from .registry import Technique, param, register

__all__ = [
    "MatrixRadianceTransfer",
    "Params",
    "bilinear_taps",
    "grid_directions",
    "pca_compress",
]

F64 = torch.float64
#: (polar, azimuthal) nodes of the lobe-graded hemisphere quadrature per node and BRDF term.


@dataclass(frozen=True)
class Params:
    basis: int = param(144, Integer(ge=4, le=4096),
                       "M piecewise-bilinear basis functions over the hemisphere (a square R x R, R >= 2)")
    terms: int = param(16, Integer(ge=0, le=1024),
                       "PCA terms beside the mean (at or above the rank, at most sum (2l+1)^2: exact)")
    bands: int = param(5, Integer(ge=1, le=8), "n SH bands of the lighting (n^2 coefficients)")

    def validate(self) -> None:
        r = math.isqrt(self.basis)
        if r * r != self.basis:
            raise ConfigError("basis", f"expected a square number of basis functions (R x R), got {self.basis}")


# ------------------------------------------------------------------------- the local basis

def _side(basis: int) -> int:
    return math.isqrt(basis)


def grid_directions(side: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """The M = side^2 node directions ``[M, 3]`` in the tangent frame (z = normal), row-major in
    (s, t): node ``a * side + b`` at ``s = -1 + (2a + 1)/side``, ``t = -1 + (2b + 1)/side``."""
    c = -1.0 + (2.0 * torch.arange(side, dtype=F64) + 1.0) / side
    s, t = torch.meshgrid(c, c, indexing="ij")
    px, py = 0.5 * (s + t), 0.5 * (s - t)
    d = torch.stack([px, py, 1.0 - px.abs() - py.abs()], dim=-1).reshape(-1, 3)
    return (d / d.norm(dim=-1, keepdim=True)).to(dtype)


def bilinear_taps(wo_local: torch.Tensor, side: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The four basis functions g_k that a view direction needs: node indices ``[..., 4]`` (long) and
    weights ``[..., 4]`` (wo_local's dtype, summing to 1) for tangent-frame directions ``[..., 3]``
    (not necessarily unit; z < 0 is clamped to the horizon)."""
    x, y = wo_local[..., 0], wo_local[..., 1]
    z = wo_local[..., 2].clamp_min(0.0)
    norm1 = (x.abs() + y.abs() + z).clamp_min(1e-30)
    px, py = x / norm1, y / norm1
    s, t = px + py, px - py
    fs = ((s + 1.0) * (0.5 * side) - 0.5).clamp(0.0, side - 1.0)
    ft = ((t + 1.0) * (0.5 * side) - 0.5).clamp(0.0, side - 1.0)
    i0 = fs.floor().clamp(max=side - 2).long()
    j0 = ft.floor().clamp(max=side - 2).long()
    a, b = fs - i0.to(fs.dtype), ft - j0.to(ft.dtype)
    idx = torch.stack([i0 * side + j0, i0 * side + j0 + 1, (i0 + 1) * side + j0, (i0 + 1) * side + j0 + 1], dim=-1)
    w = torch.stack([(1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b], dim=-1)
    return idx, w


# --------------------------------------------------------------------- the doubly projected BRDF

_TABLES: dict = {}


def _node_table(material, side: int, bands: int) -> torch.Tensor:
    """:func:`project_brdf` at the grid's nodes for one material ``[side^2, bands^2, 3]``, memoised
    in the process by (material spec, side, bands): a pure function of them."""
    key = (material_key(material), side, bands)
    if key in _TABLES:
        return _TABLES[key]
    nodes = grid_directions(side)
    table = SB.project_brdf(brdf_module.get(material.model), material.params_at(None, nodes.shape[0], F64),
                            nodes, bands)
    if not key[0].startswith("id:"):               # built without a spec: no content key, no memo
        if len(_TABLES) >= 32:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = table
    return table


# ------------------------------------------------------------------------------------ PCA

def pca_compress(C: torch.Tensor, R: torch.Tensor, terms: int) -> dict:
    """PCA of the points' matrices ``A_p = C R_p`` in their own Frobenius metric.

    ``C`` ``[M, n^2, 3]`` (node, lighting SH index, channel), ``R`` ``[V, n^2, n^2]`` the points' SH
    rotations. With ``C`` as ``[3M, n^2]`` = ``U S W^T``, ``A_p = U Z_p``, ``Z_p = S W^T R_p``; the PCA of
    the ``Z_p`` (mean and the first ``terms`` principal directions, fewer if the rank is lower) gives
    ``{"mean": [3M... as [M, 3, n^2]], "basis": [T, M, 3, n^2], "weights": [V, T], "rank": int}``,
    float64, with ``A_p ~ mean + sum_t weights[p, t] basis[t]`` (rows (node, channel), columns SH)."""
    M, n2, _ = C.shape
    Cf = C.permute(0, 2, 1).reshape(M * 3, n2)                                   # rows (k, c)
    U, S, Wh = torch.linalg.svd(Cf, full_matrices=False)                        # [3M, r], [r], [r, n^2]
    keep = S > S.max().clamp_min(1e-300) * 1e-13
    U, S, Wh = U[:, keep], S[keep], Wh[keep]
    Z = torch.einsum("r,rj,vjk->vrk", S, Wh, R).reshape(R.shape[0], -1)         # [V, r n^2]
    mean = Z.mean(0)
    X = Z - mean
    if X.shape[0] > 1 and terms > 0:
        ev, vec = torch.linalg.eigh(X.T @ X)                                     # ascending
        ev, vec = ev.flip(0), vec.flip(1)
        rank = int((ev > ev.max().clamp_min(1e-300) * 1e-12).sum())
        E = vec[:, :min(terms, rank)].T                                          # [T, r n^2]
    else:
        rank = 0
        E = X.new_zeros(0, X.shape[1])
    weights = X @ E.T                                                            # [V, T]
    r = S.shape[0]
    to_a = lambda z: (U @ z.reshape(-1, r, n2)).reshape(-1, M, 3, n2)
    return {"mean": to_a(mean)[0], "basis": to_a(E), "weights": weights, "rank": rank}


# ------------------------------------------------------------------------------- technique

def _material_reason(scene) -> str | None:
    for obj in scene.objects:
        mat = obj.material
        model = brdf_module.get(mat.model)
        if model.is_delta:
            return f"needs a BRDF without a delta lobe; the scene has {mat.model}"
        if mat.is_textured:
            return "needs homogeneous materials (one matrix set per material); the scene has a textured one"
        if mat.has_bump:
            return "needs materials without a bump or normal map (per-vertex frames)"
    return None


@register("matrix_radiance_transfer")
class MatrixRadianceTransfer(Technique):
    """matrix radiance transfer: per-vertex matrices A_p (rotation, doubly projected BRDF, piecewise-bilinear exit
    basis) compressed by PCA; four basis functions per vertex"""
    survey = "§7.4.4 [45] (Eq. 49)"
    capabilities = frozenset({"isotropic", "anisotropic", "dynamic_lighting"})
    Params = Params
    knob = "terms"
    reads = frozenset({"geometry", "materials"})
    needs = ("geometric_normal", "view")
    probes = ("glossy_teapot_sky", "ward_sphere_sky", "phong_sphere_studio", "lafortune_aniso_studio",
              "banks_torus_studio", "lambert_sphere_studio")
    unsupported = ("mirror_sphere_sky", "textured_lambert_sphere_studio", "lambert_sphere_studio_point",
                   "cook_torrance_spheres", "bump_plane")
    extremes = ({"basis": 4, "terms": 1024, "bands": 2}, {"basis": 4, "terms": 0, "bands": 1},
                {"basis": 16, "terms": 3, "bands": 6})
    invalid = ({"basis": 50}, {"basis": 5})

    def supports(self, scene) -> str | None:
        return environment_reason(scene, alone=True) or _material_reason(scene)

    def precompute(self, scene) -> dict:
        """Per object: the PCA of its vertices' matrices (:func:`pca_compress`), and every vertex's
        position and tangent frame (``[V, 3]`` each, world, float64)."""
        p = self.params
        side = _side(p.basis)
        materials, which = distinct_materials(scene)
        tables = [_node_table(m, side, p.bands) for m in materials]             # [M, n^2, 3] each
        vs = vertex_surface(scene)
        Ft = torch.stack([vs.tangent, vs.bitangent, vs.normal], dim=-2)         # rows: [V, 3, 3]
        objects = []
        for k in range(len(scene.objects)):
            lo, hi = int(vs.offsets[k]), int(vs.offsets[k + 1])
            R = sh_rotation(Ft[lo:hi, [1, 2, 0]], p.bands)                      # rows b, n, t (_shbrdf)
            objects.append(pca_compress(tables[which[k]], R, p.terms))
        return {"side": side, "bands": p.bands, "objects": objects, "offsets": vs.offsets,
                "position": vs.position, "frame": Ft}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"exit"`` ``[V, M, 3]`` float64 (and ``"exit32"``): each vertex's exit radiance at the M
        nodes, from the environment's world SH ``[n^2, 3]`` through the PCA basis."""
        L = sh_project_envmap(environment_of(scene), state["bands"]).to(F64)    # [n^2, 3]
        parts = []
        for obj in state["objects"]:
            mean = torch.einsum("kcj,jc->kc", obj["mean"], L)                    # [M, 3]
            basis = torch.einsum("tkcj,jc->tkc", obj["basis"], L)                # [T, M, 3]
            parts.append(mean + torch.einsum("vt,tkc->vkc", obj["weights"], basis))
        exit_ = torch.cat(parts)
        return {**state, "exit": exit_, "exit32": exit_.to(torch.float32)}

    @staticmethod
    def vertex_radiance(state: dict, eyes: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
        """Eq. 49 at every vertex for every eye: ``[B, V, 3]`` in ``dtype``, for eye positions ``[B, 3]``
        (world): the view from the vertex to the eye in its tangent frame, four bilinear taps of the
        exit radiance ``state["exit"]`` (the nodes of :func:`bilinear_taps`), weighted, clamped at 0
        (the truncated SH product rings below 0 where the lighting has more than ``bands``)."""
        exit_ = state["exit32"] if dtype == torch.float32 else state["exit"].to(dtype)
        pos = state["position"]
        wo = (eyes.to(F64)[:, None, :] - pos[None]).to(dtype)                    # [B, V, 3] world
        local = torch.einsum("vij,bvj->bvi", state["frame"].to(dtype), wo)      # tangent frame
        idx, w = bilinear_taps(local, state["side"])                            # [B, V, 4]
        taps = exit_[torch.arange(pos.shape[0])[None, :, None], idx]            # [B, V, 4, 3]
        return (w[..., None] * taps).sum(-2).clamp_min(0.0)                     # SH ringing < 0: none

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: :meth:`vertex_radiance` for each camera's eye,
        Gouraud-interpolated per pixel with the exact barycentrics; 0 where a pixel sees the back of its
        triangle and on the background."""
        return gouraud(gbuffer, self.vertex_radiance(state, gbuffer.camera_positions(), gbuffer.dtype))
