"""separable_svd: separable decomposition of a homogeneous 4D BRDF by a truncated SVD (survey §6.2.3, [36]
Kautz & McCool 1999).

The survey's equations (§6.2.3): ``f_r(v, l) = g(v) h(l)`` and ``L(v) = g(v) h(l) I/r^2 (n . l)``; [36]
generalises the one product to a sum of J of them, ``f_r ~ sum_j g_j(v) h_j(l)``, obtained by the singular
value decomposition of the BRDF sampled as a matrix, and improves it by reparameterising the 4D
function before splitting it.

Precompute (per distinct material of the scene, per colour channel): the scene's own BRDF f_r (the model
of :mod:`shadelab.brdf` with the material's constant parameters; f_r, not f_r cos) is sampled on two
parabolic maps of ``resolution`` x ``resolution`` texels (:mod:`techniques._factor`), giving an
``R^2 x R^2`` matrix ``A[row, column]``:

- ``reparameterization: standard``: rows are view directions v, columns light directions l, both in
  the local (tangent) frame: ``f ~ sum_j g_j(v) h_j(l)``;
- ``reparameterization: half_difference``: rows are half vectors h, columns difference vectors d (the
  light direction expressed in the frame of h built by Gram-Schmidt from the tangent, as [36] does):
  ``f ~ sum_j g_j(h) h_j(d)``.

Each texel is weighted by sqrt(d omega) of its solid angle (``W A W``), so that the truncated SVD minimises
the L2 error over the product of the two hemispheres' solid-angle measures (the texels outside the
parabolic disc, below the horizon, get weight 0). The J leading singular triples are kept, J = ``terms``;
the factors are unweighted by projection, ``g_j = A W v_j / sqrt(s_j)``, ``h_j = A^T W u_j / sqrt(s_j)``,
which also defines them on the zero-weight texels that bilinear filtering reads at the rim. Terms with
s_j < 1e-10 s_1 (numerically zero: a rank-1 Lambertian has no second term) are dropped.

Cells that no shading (l, v) pair reaches are read only by bilinear filtering, but they weigh in the SVD,
so how they are filled matters (our choice; [36] leaves it open): texels below the horizon (outside the
parabolic disc) hold the BRDF at the mirrored direction (x, y, |z|) with weight 0; in the half/difference
matrix, a (h, d) cell whose l or v falls below the horizon (about 80 % of the cells by count at R = 16)
holds the BRDF at the same h with theta_d pulled back until l and v are 0.5/R above the horizon
(clamp-to-edge in d). That keeps a BRDF that depends on h alone exactly rank 1 (Blinn-Phong: kd/pi +
ks c_N (n.h)^N = g(h) 1), where zeros or a mirrored l, v would break the structure the
reparameterisation exists for. Those cells weigh heavily in the SVD, though (large near the h horizon,
where f_r grows as 1/cos), so 20 EM iterations follow: the unreachable cells are replaced by the current
rank-J reconstruction and the SVD is repeated (``torch.svd_lowrank``, q = J + 8; with exact SVD steps
this EM never increases the weighted error over the reachable cells), which frees the terms for them (Cook-Torrance m = 0.3, J = 1,
R = 16: image relMSE 2.3e-2 -> 7.7e-3). ``table_relerr_i`` in the state is the weighted relative L2
error over the reachable cells. The SVD is ``torch.linalg.svd`` for R^2 <= 1024 and
``torch.svd_lowrank`` (q = J + 8, 6 power iterations) above.

Factors are stored as signed float32 textures (the floating-point textures a 2003 card could hold; [36]
split signs and scaled into 8 bits on older hardware, which we do not model). Shading per pixel and point
or directional light (the hemisphere rule of :mod:`shadelab.brdf.shading`): sum_j of the two bilinear
clamp-to-edge lookups, clamped at 0 (the frame buffer clamps negative colours), times E (n . l) with E =
I/r^2; the J terms of both maps are read in one gather a tap (:func:`techniques._factor.lookup_rows`). The precompute reads materials only, so moving a light reuses it (dynamic lighting). No shadows.

Knobs: ``terms`` (J; nested for ``standard``, an exact truncated SVD whose table error never grows with J;
for ``half_difference`` the EM fill depends on J, and its table error fell with J in every case measured),
``resolution`` (R; cell-centred grids at R and 2R are not nested), ``reparameterization``.
"""

from __future__ import annotations

import dataclasses

import torch

from shadelab.errors import ConfigError
from shadelab.schema import Integer, String

from . import _factor as fx
from .common import distinct_materials
from .registry import param, register

_REPARAMS = ("standard", "half_difference")
#: EM iterations that re-fill the half/difference cells no (l, v) pair reaches (see the module docstring).
EM_ITERATIONS = 20


@dataclasses.dataclass(frozen=True)
class Params:
    terms: int = param(4, Integer(ge=1, le=64), "J, the terms of the truncated SVD")
    resolution: int = param(32, Integer(ge=2, le=64), "parabolic-map texels per side of each factor")
    reparameterization: str = param("half_difference", String(_REPARAMS), "the BRDF's axes: standard (l, v) or "
                                    "half_difference (h, d)")

    def validate(self) -> None:
        if self.terms > self.resolution ** 2:
            raise ConfigError("terms", f"{self.terms} exceeds the matrix rank bound resolution^2 = "
                              f"{self.resolution ** 2}")


def sample_matrix(mat, res: int, reparameterization: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The material's f_r sampled as ``A`` ``[3, R^2, R^2]`` float64 (``A[c, row, column]``, rows v or h,
    columns l or d, texels of two parabolic maps in row-major order, local frame) and ``valid``
    ``[R^2, R^2]`` bool: the cells whose l and v both lie above the horizon (the others hold the
    mirrored extension, see the module docstring)."""
    dirs = fx.texel_directions(res)                        # [M, 3]
    m = dirs.shape[0]
    out = torch.empty(3, m, m, dtype=torch.float64)
    valid = torch.empty(m, m, dtype=torch.bool)
    rows_per = max(1, (1 << 18) // m)
    for a in range(0, m, rows_per):
        b = min(a + rows_per, m)
        r = dirs[a:b, None, :].expand(b - a, m, 3).reshape(-1, 3)
        c = dirs[None, :, :].expand(b - a, m, 3).reshape(-1, 3)
        if reparameterization == "standard":
            ok = (r[:, 2] > 0) & (c[:, 2] > 0)
            wo, wi = fx.upper(r), fx.upper(c)
        else:
            h, d = fx.upper(r), fx.upper(c)
            wi, wo = fx.from_half_difference(h, d)
            ok = (r[:, 2] > 0) & (c[:, 2] > 0) & (wi[:, 2] > 0) & (wo[:, 2] > 0)
            wi, wo = fx.from_half_difference(h, fx.clamp_difference(h, d, 0.5 / res))
        out[:, a:b, :] = fx.eval_f(mat, wi, wo).T.reshape(3, b - a, m)
        valid[a:b] = ok.reshape(b - a, m)
    return out, valid


def _svd(Aw: torch.Tensor, terms: int, exact: bool, niter: int = 6):
    """The ``terms`` leading singular triples (U [M, J], s [J], V [M, J]) of ``Aw``: the full SVD when
    ``exact``, else ``torch.svd_lowrank`` with q = J + 8 (seeded, so the precompute is reproducible)."""
    m = Aw.shape[0]
    if exact:
        U, s, Vh = torch.linalg.svd(Aw, full_matrices=False)
        V = Vh.T
    else:
        with torch.random.fork_rng():
            torch.manual_seed(0)
            U, s, V = torch.svd_lowrank(Aw, q=min(terms + 8, m), niter=niter)
    return U[:, :terms], s[:terms], V[:, :terms]


def factorize(A: torch.Tensor, weights: torch.Tensor, terms: int, valid: torch.Tensor | None = None,
              em_iterations: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Truncated weighted SVD of ``A`` ``[3, M, M]`` with texel weights ``weights`` ``[M]`` (sqrt d omega).

    With ``valid`` ``[M, M]`` and ``em_iterations`` > 0, the cells outside ``valid`` start from their
    extension values and are then replaced by the current rank-J reconstruction before each new SVD
    (EM for a low-rank fit with missing entries: the weighted error over the valid cells never grows).

    Returns ``(G [3, M, J], H [3, M, J], s [3, J])`` with ``A ~ sum_j G[:, :, j] H[:, :, j]^T``; dropped
    (numerically zero) terms are zero columns.
    """
    m = A.shape[1]
    exact = m <= 1024
    G = torch.zeros(3, m, terms, dtype=torch.float64)
    H = torch.zeros(3, m, terms, dtype=torch.float64)
    S = torch.zeros(3, terms, dtype=torch.float64)
    W = weights[:, None] * weights[None, :]
    for c in range(3):
        Ac = A[c]
        if valid is not None and em_iterations > 0:
            for _ in range(em_iterations):
                U, s, V = _svd(W * Ac, terms, False, niter=2)
                approx = ((U * s) @ V.T) / W.clamp_min(1e-300)
                Ac = torch.where(valid | (W <= 0), A[c], approx)
        U, s, V = _svd(W * Ac, terms, exact)
        keep = s > 1e-10 * s[0].clamp_min(1e-300)
        root = s.clamp_min(1e-300).sqrt()
        g = (Ac @ (weights[:, None] * V)) / root               # A W v_j / sqrt(s_j)
        h = (Ac.T @ (weights[:, None] * U)) / root             # A^T W u_j / sqrt(s_j)
        k = s.shape[0]
        G[c, :, :k] = torch.where(keep[None, :], g, 0.0)
        H[c, :, :k] = torch.where(keep[None, :], h, 0.0)
        S[c, :k] = torch.where(keep, s, 0.0)
    return G, H, S


def _table(F: torch.Tensor, res: int) -> torch.Tensor:
    """``[3, M, J]`` factors -> a parabolic map ``[R, R, J*3]`` (channel index j*3 + c)."""
    j = F.shape[2]
    return F.permute(1, 2, 0).reshape(res, res, j * 3).to(torch.float32).contiguous()


@register("separable_svd")
class SeparableSVD(fx.Factorization):
    """separable decomposition of the homogeneous 4D BRDF by truncated SVD into J products of two parabolic-map
    textures, standard or half/difference reparameterised (Kautz & McCool 1999)"""
    survey = "§6.2.3 [36]"
    Params = Params
    knob = "terms"
    probes = ("ward_torus", "blinn_phong_teapot")
    extremes = ({"terms": 1, "resolution": 2}, {"terms": 16, "resolution": 4},
                {"terms": 2, "resolution": 8, "reparameterization": "standard"})
    invalid = ({"terms": 17, "resolution": 4},)                  # more terms than the rank bound R^2

    def precompute(self, scene) -> dict:
        """``{"material_index": [object -> i], "g_i", "h_i": [R, R, J*3] float32 parabolic maps,
        "sigma_i": [3, J] singular values, "table_relerr_i": weighted relative L2 error of the fit}``."""
        p = self.params
        res = p.resolution
        weights = fx.texel_solid_angle(res).sqrt()
        materials, index = distinct_materials(scene)
        state: dict = {"material_index": index,
                       "resolution": res, "terms": p.terms, "reparameterization": p.reparameterization}
        for i, mat in enumerate(materials):
            A, valid = sample_matrix(mat, res, p.reparameterization)
            G, H, S = factorize(A, weights, p.terms, valid, EM_ITERATIONS if p.reparameterization != "standard" else 0)
            W = (weights[:, None] * weights[None, :] * valid)[None]
            approx = torch.einsum("cmj,cnj->cmn", G, H)
            err = float((((approx - A) * W) ** 2).sum() / ((A * W) ** 2).sum().clamp_min(1e-300))
            state[f"g_{i}"] = _table(G, res)
            state[f"h_{i}"] = _table(H, res)
            state[f"sigma_{i}"] = S.to(torch.float32)
            state[f"table_relerr_{i}"] = err ** 0.5
        return state

    def brdf(self, state: dict, i: int, wi_l: torch.Tensor, wo_l: torch.Tensor) -> torch.Tensor:
        """The factored f_r ``[n, 3]`` of material ``i`` at local unit directions ``wi_l``, ``wo_l`` ``[n, 3]``."""
        g, h = state[f"g_{i}"], state[f"h_{i}"]
        if state["reparameterization"] == "standard":
            a, b = wo_l, wi_l
        else:
            a, b = fx.half_difference(wi_l, wo_l)
        n = wi_l.shape[0]
        v = fx.lookup_rows([g, h], [a, b]).view(-1, 3, 2, n)                   # [J, 3, (g, h), n]: one gather a tap
        return (v[:, :, 0] * v[:, :, 1]).sum(0).clamp_min_(0.0).T

    def shade(self, gbuffer, scene, state):
        """Radiance ``[B, H, W, 3]`` (the G-buffer's dtype), 0 on the background."""
        return fx.shade_lights(gbuffer, scene, state, lambda i, wi, wo: self.brdf(state, i, wi, wo))
