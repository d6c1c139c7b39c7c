"""latta_kolb: homomorphic factorisation of the 4D environment map of cabral_rsibr (survey §7.3.5;
[44] Latta and Kolb 2002, using [51] McCool, Ang and Ahmad 2001).

What it stores (the survey's text, §7.3.5): "Latta and Kolb use the same input data [as Cabral et al.,
the 4D map L_tab(v, n) of Eq. 29], but compress the 4D environment map using a homomorphic
factorization. Rendering is very simple and works in real-time, it only requires blending of various
textures"; §8: "If the lighting is static, then the method by Latta and Kolb is best".

Choices made here (the survey does not say which 2D factors [44] uses; this is our reading, and a
doubt reported by the group):

* ``variant: two_factor`` (the default) is [44]'s own claim, "materials in complex lighting situations
  can be simulated with only two textures" (its abstract): L(v, n) ~ P(n) Q(r), one factor indexed by
  the normal and one by the reflected view. We read the pair as (n, r) because [44] presents the
  factorisation as "a generalized approach to several environment map prefiltering techniques", and
  the prefiltered maps it generalises are indexed by exactly these two: the irradiance map by n
  (diffuse, [65]-style) and the glossy map by r ([9], [39]); a Lambertian is P(n) alone, a Phong lobe
  Q(r) alone. ``three_factor`` adds S(v) (our extension; the lab's form before the audit of issue 13):
  the view-dependent scale a product of n and r alone cannot carry.

* Input: Eq. 29's L_tab(v_k, n) at the vertices of a geodesic view sphere (``views``) on sphere maps of
  ``samples`` x ``samples`` normals per view, exactly cabral_rsibr's prefilter
  (:func:`techniques._envview.tabulate`: the scene's own BRDF, exact environment power per cell).
* Model: L(v, n) ~ P(n) Q(r) [S(v)], two (three) 2D factors of world directions, r = 2 (n . v) n - v the
  reflected view: P carries what follows the normal (the diffuse part, irradiance-like), Q what follows
  the reflection (the glossy lobe's prefiltered environment), S the view-dependent scale (Fresnel and
  masking at the view's elevation are absorbed as far as a product can). Each factor is a cube map of
  ``resolution`` x ``resolution`` texels per face (OpenGL's layout, :func:`shadelab.lighting.envmap.cube_lookup`),
  read with bilinear filtering within a face.
* Homomorphic fit (McCool et al.): per colour channel, log L = log P + log Q + log S is a sparse
  linear least-squares problem in the log-texel values (each sample ties the 4 bilinear taps of each of
  the 3 factors), with a weak first-difference smoothness term between neighbouring texels of a face
  (weight ``smoothness`` relative to the data rows per texel) that fills texels no sample reaches;
  L is floored at 1e-4 x the channel's mean before the log; solved by scipy's LSMR. The factors are
  stored as exp of the solution; shading looks them up bilinearly and multiplies (the textures, not the
  logs, are filtered, as blending hardware does). The two-factor form fits P and Q alone (S is stored as
  ones, so that one kernel serves both forms).
* ``elevation_factor: true`` (an option of ours, not [44]) multiplies a fourth factor T(n . v), a 1D
  texture of ``max(resolution, 8)`` linearly interpolated texels over n . v in [0, 1], fitted in the
  same least squares: it absorbs the Fresnel / masking dependence on the view's elevation that
  P(n) Q(r) S(v) can only spread over world directions.
* The factorisation error (relMSE of the product against the input samples, and the relative RMS) is
  part of the state: ``fit_relmse``, ``fit_rel_rms``.

Per pixel (batched): n the hemisphere-rule normal, v the per-pixel view (local viewer; [44], like [9],
assumes a distant one), r as above; radiance P(n) Q(r) S(v). Shapes: ``[N, 3]`` world; state factors
``P, Q, S [O, 6, R, R, 3]`` (O objects), ``T [O, Rt, 3]`` (ones without ``elevation_factor``). No self-shadowing; static lighting (the fit reads the lights).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from shadelab.brdf import texture
from shadelab.geometry.sampling import reflect
from shadelab.lighting.envmap import cube_lookup
from shadelab.schema import Boolean, Integer, Number, OneOf, String, Vector

from . import _envview as ev
from ._chunk import block_size, chunked
from .common import distinct_materials, environment_of, pixel_frame
from .registry import param, register

F64 = torch.float64
#: The factor models: [44]'s two textures P(n) Q(r), and P(n) Q(r) S(v).
VARIANTS = ("two_factor", "three_factor")


@dataclasses.dataclass(frozen=True)
class Params:
    resolution: int = param(16, Integer(ge=1, le=512), "cube-map face side of each factor")
    views: int = param(162, OneOf(ev.GEODESIC_COUNTS), "geodesic views of the input 4D map")
    samples: int = param(24, Integer(ge=2, le=512), "sphere-map side of each input view")
    grid: tuple = param((128, 64), Vector(2, Integer(ge=2)), "prefilter quadrature grid [width, height]")
    smoothness: float = param(0.05, Number(gt=0.0), "weight of the texel-difference regulariser")
    elevation_factor: bool = param(False, Boolean(), "a 1D factor T(n . v) more (not in [44]; module docstring)")
    variant: str = param("two_factor", String(VARIANTS),
                         "two_factor: [44]'s P(n) Q(r); three_factor: P(n) Q(r) S(v) (module docstring)")


def _face_differences(r: int) -> np.ndarray:
    """``[E, 2]`` pairs of flat texel indices of horizontally and vertically adjacent texels within
    each face of a cube map of side r."""
    idx = np.arange(6 * r * r).reshape(6, r, r)
    h = np.stack([idx[:, :, :-1].ravel(), idx[:, :, 1:].ravel()], 1)
    v = np.stack([idx[:, :-1, :].ravel(), idx[:, 1:, :].ravel()], 1)
    return np.concatenate([h, v], 0)


def linear_taps(c: torch.Tensor, m: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Linear interpolation over [0, 1] (clamped) in a 1D texture of m >= 2 texels at its ends and
    evenly between: ``(index [N, 2], weights [N, 2])``."""
    i0, i1, w = texture.taps_1d(_t_coordinate(c, m), m)
    return torch.stack([i0, i1], 1), torch.stack([1 - w, w], 1)


def _t_coordinate(c: torch.Tensor, m: int) -> torch.Tensor:
    """The continuous texel index of n . v values ``c`` in T's texture (texels at 0, 1 and evenly between)."""
    return c.to(F64).clamp(0.0, 1.0) * (m - 1)


def lookup_t(t: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """``T [Rt, 3]`` at n . v values ``c [N]`` -> ``[N, 3]``."""
    return texture.sample_1d(t, _t_coordinate(c, t.shape[0]))


def factorize(samples_v: torch.Tensor, samples_n: torch.Tensor, values: torch.Tensor, resolution: int,
              smoothness: float, elevation: bool = False, factors: int = 3) -> dict:
    """Homomorphic factorisation L(v, n) ~ P(n) Q(r) S(v), or P(n) Q(r) with ``factors=2`` (module
    docstring).

    Args:
        samples_v, samples_n: ``[D, 3]`` unit world view and normal of each sample (n . v > 0).
        values: ``[D, 3]`` L_tab at those samples (>= 0).
        resolution: R, cube face side of each factor; smoothness: regulariser weight.
        factors: 2 (P, Q) or 3 (P, Q, S).

    Returns:
        ``{"P", "Q", "S": [6, R, R, 3] float64 (S ones when ``factors=2``), "T": [Rt, 3] (ones unless
        ``elevation``), "fit_relmse": float, "fit_rel_rms": float}``.
    """
    if factors not in (2, 3):
        raise ValueError(f"factors must be 2 or 3, got {factors}")
    import scipy.sparse as sp
    from scipy.sparse.linalg import lsmr

    r = resolution
    t = 6 * r * r
    v, n = samples_v.to(F64), samples_n.to(F64)
    refl = 2 * (n * v).sum(-1, keepdim=True) * n - v
    cols, wts = [], []
    for f, d in enumerate((n, refl, v)[:factors]):
        i, w = ev.cube_bilinear_taps(d, r)
        cols.append(i + f * t)
        wts.append(w)
    rt = max(resolution, 8)
    unknowns = factors * t + (rt if elevation else 0)
    ndv = (n * v).sum(-1)
    if elevation:
        i, w = linear_taps(ndv, rt)
        cols.append(i + factors * t)
        wts.append(w)
    cols = torch.cat(cols, 1).numpy()
    wts = torch.cat(wts, 1).numpy()
    d_rows = cols.shape[0]
    rows = np.repeat(np.arange(d_rows), cols.shape[1])
    a_data = sp.csr_matrix((wts.ravel(), (rows, cols.ravel())), shape=(d_rows, unknowns))
    pairs = _face_differences(r)
    pairs = [pairs + f * t for f in range(factors)]
    if elevation:
        pairs.append(np.stack([np.arange(rt - 1), np.arange(1, rt)], 1) + factors * t)
    pairs = np.concatenate(pairs, 0)
    lam = float(smoothness) * np.sqrt(d_rows / (factors * t))
    e = pairs.shape[0]
    reg = sp.csr_matrix((np.concatenate([np.full(e, lam), np.full(e, -lam)]),
                         (np.concatenate([np.arange(e), np.arange(e)]), pairs.T.ravel())), shape=(e, unknowns))
    a = sp.vstack([a_data, reg]).tocsr()
    y = values.to(F64)
    floor = 1e-4 * y.mean(0).clamp_min(1e-30)
    logy = torch.log(y.clamp_min(0.0) + floor).numpy()
    sol = np.zeros((unknowns, 3))
    for c in range(3):
        rhs = np.concatenate([logy[:, c], np.zeros(e)])
        sol[:, c] = lsmr(a, rhs, atol=1e-7, btol=1e-7, maxiter=2000)[0]
    fac = torch.from_numpy(np.exp(sol))
    P, Q, *S = (fac[f * t:(f + 1) * t].reshape(6, r, r, 3) for f in range(factors))
    S = S[0] if S else torch.ones(6, r, r, 3, dtype=F64)
    T = fac[factors * t:] if elevation else torch.ones(rt, 3, dtype=F64)
    approx = cube_lookup(P, n) * cube_lookup(Q, refl) * cube_lookup(S, v) * lookup_t(T, ndv)
    relmse = float(((approx - y) ** 2 / (y * y + 0.01)).mean())
    rel_rms = float(torch.sqrt(((approx - y) ** 2).mean() / (y * y).mean().clamp_min(1e-300)))
    return {"P": P, "Q": Q, "S": S, "T": T, "fit_relmse": relmse, "fit_rel_rms": rel_rms}


def input_samples(views: torch.Tensor, table: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The 4D map's samples inside the sphere-map disc: ``(v [D, 3], n [D, 3], L [D, 3])`` world."""
    k, m = table.shape[0], table.shape[1]
    frames = ev.view_frames(views)
    c = (torch.arange(m, dtype=F64) + 0.5) * (2.0 / m) - 1.0
    yy, xx = torch.meshgrid(-c, c, indexing="ij")
    inside = (xx * xx + yy * yy <= 1.0).reshape(-1)
    n_loc = ev.sphere_map_normals(m).reshape(-1, 3)[inside]                       # [T, 3]
    n_w = torch.einsum("kcj,tj->ktc", frames, n_loc).reshape(-1, 3)
    v_w = views[:, None, :].expand(k, n_loc.shape[0], 3).reshape(-1, 3)
    vals = table.reshape(k, m * m, 3)[:, inside].reshape(-1, 3)
    return v_w, n_w, vals


@register("latta_kolb")
class LattaKolb(ev.ViewDependentEnvMap):
    """homomorphic factorisation of Eq. 29's 4D environment map into [44]'s two cube-map factors P(n) Q(r) (variant
    three_factor: times S(v)), looked up bilinearly and multiplied (static light)"""
    survey = "§7.3.5 [44]"
    Params = Params
    knob = "resolution"
    probes = ("glossy_teapot_sky", "lambert_sphere_studio")
    unsupported = ("ward_sphere_sky", "mirror_sphere_sky", "diffuse_corner", "lambert_sphere_studio_point")
    extremes = ({"resolution": 1, "views": 12, "samples": 2, "grid": (16, 8)},
                {"resolution": 4, "views": 42, "samples": 8, "grid": (16, 8), "smoothness": 100.0,
                 "elevation_factor": True},
                {"resolution": 2, "views": 12, "samples": 4, "grid": (16, 8), "smoothness": 1e-6,
                 "variant": "three_factor"})

    def precompute(self, scene) -> dict:
        """Factors ``P, Q, S [O, 6, R, R, 3]``, ``T [O, Rt, 3]`` float64 per object, fit errors ``[O]``."""
        p = self.params
        views, _ = ev.geodesic_sphere(int(p.views))
        env = environment_of(scene)
        materials, index = distinct_materials(scene)
        fits = []
        for mat in materials:
            sv, sn, vals = input_samples(views, ev.tabulate(mat, env, views, int(p.samples), tuple(p.grid)))
            fits.append(factorize(sv, sn, vals, int(p.resolution), float(p.smoothness), bool(p.elevation_factor),
                                  factors=2 if p.variant == "two_factor" else 3))
        per = [fits[i] for i in index]
        return {"P": torch.stack([f["P"] for f in per]), "Q": torch.stack([f["Q"] for f in per]),
                "S": torch.stack([f["S"] for f in per]), "T": torch.stack([f["T"] for f in per]),
                "fit_relmse": torch.tensor([f["fit_relmse"] for f in per], dtype=F64),
                "fit_rel_rms": torch.tensor([f["fit_rel_rms"] for f in per], dtype=F64)}

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background: P(n) Q(r) S(v) T(n . v)
        per foreground pixel (world ``[N, 3]``), computed in the G-buffer's dtype in blocks of pixels
        (:mod:`techniques._chunk`); a factor that is all ones (S and T of the two-factor form, T without
        ``elevation_factor``) is not read (its bilinear reading is exactly 1)."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n = frame.n.to(dtype)
        v = px.view.to(dtype)
        r = reflect(v, n)
        facing = (px.geometric_normal.to(F64) * px.view.to(F64)).sum(-1) > 0
        out = torch.zeros(px.count, 3, dtype=dtype)
        for k, sel in px.objects():
            P, Q = state["P"][k].to(dtype), state["Q"][k].to(dtype)
            S = None if bool((state["S"][k] == 1).all()) else state["S"][k].to(dtype)
            T = None if bool((state["T"][k] == 1).all()) else state["T"][k].to(dtype)
            idx = sel.nonzero().squeeze(1)
            for s in chunked(idx.numel(), block_size()):
                ii = idx[s]
                ni, vi = n[ii], v[ii]
                val = cube_lookup(P, ni, dtype) * cube_lookup(Q, r[ii], dtype)
                if S is not None:
                    val = val * cube_lookup(S, vi, dtype)
                if T is not None:
                    val = val * texture.sample_1d(T, (ni * vi).sum(-1).clamp(0.0, 1.0) * (T.shape[0] - 1))
                out[ii] = val
        out = torch.where(facing[:, None], out, 0.0)
        return px.scatter(out)
