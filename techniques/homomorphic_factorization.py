"""homomorphic_factorization: a BRDF as a product of 2D factors fitted in log space (survey §6.2.3, [51]
McCool, Ang & Ahmad 2001).

The survey's §6.2.3 names [51] beside [36]: the 4D BRDF approximated by a product of 2D functions, each a
texture. [51]'s form, for a reciprocal f_r, is f_r(wi, wo) ~ p(wi) q(wh) p(wo) (one factor shared by the
light and view directions, so the approximation is reciprocal too), and p(wi) q(wh) r(wo) otherwise;
taking logarithms makes it linear, log f = log p(wi) + log q(wh) + log p(wo), and the texel values of the
log factors are found by a sparse linear least-squares fit to samples of f.

Precompute (per distinct material, per colour channel), as [51] does:

- samples: N = max(4096, 8 x unknowns) pairs (wi, wo), both uniform in solid angle over the upper
  hemisphere of the local frame (z = the shading normal, x the tangent), from a scrambled Sobol
  sequence (seed 0), so the unweighted least squares is an L2 fit over the product measure;
  wh = normalize(wi + wo);
- each factor is a parabolic map of ``resolution`` x ``resolution`` texels (:mod:`techniques._factor`); a
  sample's equation has, per factor, the four bilinear (clamp-to-edge) weights of its direction on the
  log texel values: [51]'s system, which treats interpolation of log values as interpolation of values
  (exact at texel centres; the textures hold exp of the solution and the hardware interpolates those);
- the right-hand side is log max(f, floor), floor = 1e-6 x the channel's largest sample (and at least
  1e-30): the floor under log 0 ([51] needs one for BRDFs that vanish);
- [51]'s smoothness regularisation: rows lambda * (4-neighbour Laplacian of each log factor) = 0, with
  lambda = 0.5 sqrt(N / R^2), which also fills texels no sample touches (those outside the parabolic disc
  that bilinear filtering reads at the rim). The weight was chosen on the probe scenes among 0.005, 0.05,
  0.5: weaker smoothing fits the samples better in log space (fit error 0.74 against 0.86 on the Ward
  torus at R = 16) but overshoots between them (image relMSE 0.41 against 0.14);
- solved by ``scipy.sparse.linalg.lsqr`` from 0 (the minimum-norm solution fixes the gauge freedom
  p -> c p, q -> q / c^2).

Shading per pixel and point or directional light (hemisphere rule of :mod:`shadelab.brdf.shading`): the three
bilinear lookups p(l) q(h) p(v) (or r(v)), read in one gather a tap (:func:`techniques._factor.lookup_rows`),
times E (n . l), the cosine applied analytically as [51] does.
The fit error (relative RMS of the reconstructed f over the samples, as shading looks it up) is recorded
in the state as ``fit_relerr_i``. The precompute reads materials only, so moving a light reuses it. No
shadows. Knob: ``resolution``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from shadelab import brdf as brdf_module
from shadelab.schema import Integer

from . import _factor as fx
from .common import distinct_materials
from .registry import param, register


#: Weight of [51]'s smoothness rows, relative to sqrt(samples per texel).
REGULARIZATION = 0.5


@dataclasses.dataclass(frozen=True)
class Params:
    resolution: int = param(32, Integer(ge=2, le=128), "parabolic-map texels per side of each factor")


def _uniform_hemisphere(u: torch.Tensor) -> torch.Tensor:
    """Uniform-in-solid-angle directions ``[M, 3]`` (z >= 0) from uniforms ``[M, 2]``."""
    z = u[:, 0]
    r = (1.0 - z * z).clamp_min(0.0).sqrt()
    phi = 2.0 * math.pi * u[:, 1]
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], dim=-1)


def sample_pairs(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` pairs (wi, wo) ``[n, 3]`` each, uniform over the upper hemisphere (scrambled Sobol, seeded)."""
    u = torch.quasirandom.SobolEngine(4, scramble=True, seed=seed).draw(n, dtype=torch.float64)
    u = u.clamp(1e-9, 1 - 1e-9)
    wi, wo = _uniform_hemisphere(u[:, :2]), _uniform_hemisphere(u[:, 2:])
    return fx.upper(wi), fx.upper(wo)


def _laplacian(res: int):
    """The 4-neighbour Laplacian on an R x R grid (reflecting at the edges) as a scipy CSR ``[R^2, R^2]``."""
    import scipy.sparse as sp
    idx = np.arange(res * res).reshape(res, res)
    rows, cols, vals = [], [], []
    for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        ii = np.clip(np.arange(res)[:, None] + di, 0, res - 1)
        jj = np.clip(np.arange(res)[None, :] + dj, 0, res - 1)
        nb = idx[ii, jj]
        same = nb == idx
        rows.append(idx[~same]); cols.append(nb[~same]); vals.append(np.ones((~same).sum()))
        rows.append(idx[~same]); cols.append(idx[~same]); vals.append(-np.ones((~same).sum()))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(res * res, res * res))


def fit(mat, res: int, reciprocal: bool, seed: int = 0) -> tuple[list[torch.Tensor], dict]:
    """Fit the factors of ``mat``'s f_r: ``[p, q]`` (reciprocal) or ``[p, q, r]``, each ``[R, R, 3]``
    float64 (texel values, exp of the log fit), and diagnostics ``{fit_relerr, log_rms, samples}``."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import lsqr

    m = res * res
    nfac = 2 if reciprocal else 3
    unknowns = nfac * m
    n = max(4096, 8 * unknowns)
    wi, wo = sample_pairs(n, seed)
    wh = wi + wo
    wh = wh / wh.norm(dim=-1, keepdim=True)
    f = fx.eval_f(mat, wi, wo)                                                   # [n, 3]

    dirs = [wi, wh, wo]
    owner = [0, 1, 0] if reciprocal else [0, 1, 2]
    rows, cols, vals = [], [], []
    for d, k in zip(dirs, owner):
        idx, w = fx.bilinear_stencil(fx.to_parabolic(d), res)
        rows.append(np.repeat(np.arange(n), 4))
        cols.append((idx + k * m).reshape(-1).numpy())
        vals.append(w.reshape(-1).numpy())
    data = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, unknowns))
    lam = REGULARIZATION * math.sqrt(n / m)
    lap = _laplacian(res)
    reg = sp.block_diag([lap] * nfac, format="csr") * lam
    system = sp.vstack([data, reg], format="csr")

    factors = torch.zeros(nfac, m, 3, dtype=torch.float64)
    log_res = []
    for c in range(3):
        fc = f[:, c]
        floor = max(float(fc.max()) * 1e-6, 1e-30)
        b = torch.log(fc.clamp_min(floor)).numpy()
        rhs = np.concatenate([b, np.zeros(reg.shape[0])])
        x = lsqr(system, rhs, atol=1e-10, btol=1e-10, iter_lim=5000)[0]
        log_res.append(float(np.sqrt(np.mean((data @ x - b) ** 2))))
        factors[:, :, c] = torch.from_numpy(np.exp(x.clip(-300.0, 300.0))).reshape(nfac, m)
    tables = [factors[k].reshape(res, res, 3) for k in range(nfac)]
    approx = reconstruct(tables, wi, wo)
    relerr = float(((approx - f) ** 2).mean() / (f ** 2).mean().clamp_min(1e-300)) ** 0.5
    return tables, {"fit_relerr": relerr, "log_rms": max(log_res), "samples": n}


def reconstruct(tables: list[torch.Tensor], wi: torch.Tensor, wo: torch.Tensor) -> torch.Tensor:
    """p(wi) q(wh) p(wo) (or r(wo)) ``[M, 3]`` by bilinear lookups at local unit directions ``[M, 3]``."""
    wh = wi + wo
    wh = wh / wh.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    p, q = tables[0], tables[1]
    r = tables[2] if len(tables) == 3 else p
    v = fx.lookup_rows([p, q, r], [wi, wh, wo])                                # [3, (p, q, r), M]: one gather a tap
    return (v[:, 0] * v[:, 1] * v[:, 2]).T


def is_reciprocal(mat) -> bool:
    model = brdf_module.get(mat.model)
    flags = model.flags(mat.params_at(None, 1, torch.float64), like=torch.zeros(1, 3, dtype=torch.float64))
    return bool(flags["reciprocal"].all())


@register("homomorphic_factorization")
class HomomorphicFactorization(fx.Factorization):
    """homomorphic factorisation f ~ p(wi) q(wh) p(wo) (p q r if not reciprocal), fitted by sparse least squares in
    log space, factors in parabolic maps (McCool, Ang & Ahmad 2001)"""
    survey = "§6.2.3 [51]"
    Params = Params
    knob = "resolution"
    probes = ("ward_torus", "cook_torrance_spheres")
    extremes = ({"resolution": 2}, {"resolution": 16})

    def precompute(self, scene) -> dict:
        """``{"material_index": [object -> i], "factors_i": [F, R, R, 3] float32 (F = 2: p, q; 3: p, q, r),
        "fit_relerr_i", "log_rms_i", "reciprocal_i"}``."""
        res = self.params.resolution
        materials, index = distinct_materials(scene)
        state: dict = {"material_index": index, "resolution": res}
        for i, mat in enumerate(materials):
            rec = is_reciprocal(mat)
            tables, diag = fit(mat, res, rec)
            state[f"factors_{i}"] = torch.stack(tables).to(torch.float32)
            state[f"reciprocal_{i}"] = rec
            state[f"fit_relerr_{i}"] = diag["fit_relerr"]
            state[f"log_rms_{i}"] = diag["log_rms"]
        return state

    def brdf(self, state: dict, i: int, wi_l: torch.Tensor, wo_l: torch.Tensor) -> torch.Tensor:
        """The factored f_r ``[n, 3]`` of material ``i`` at local unit directions ``[n, 3]``."""
        return reconstruct(list(state[f"factors_{i}"]), wi_l, wo_l)

    def shade(self, gbuffer, scene, state):
        """Radiance ``[B, H, W, 3]`` (the G-buffer's dtype), 0 on the background."""
        return fx.shade_lights(gbuffer, scene, state, lambda i, wi, wo: self.brdf(state, i, wi, wo))
