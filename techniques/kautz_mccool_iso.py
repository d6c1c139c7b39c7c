"""kautz_mccool_iso: prefiltered environment maps for arbitrary isotropic BRDFs, Kautz and McCool 2000
(survey §7.3.4, [35]; Eq. 24-28).

The survey's method. An isotropic BRDF is approximated by a lobe p that is radially symmetric about the
mirrored view r = r_v(n) (Eq. 24); with the assumption n.l ~ n.r (a fairly specular lobe), the cosine
moves out of the integral of Eq. 25 and the reflected radiance becomes a lookup

* 3D variant (Eq. 26): L = (n.r) M3(r, n.r), M3(r, n.r) = int p(n.r, r.l) L_in(l) dl, a stack of
  prefiltered maps over the view elevation, one per slice of n.r, linearly interpolated between
  slices (the survey's 3D texture);
* 2D variant (Eq. 27, 28): f_r ~ F(n.r) p(r.l), L = (n.r) F(n.r) M2(r), M2(r) = int p(r.l) L_in(l) dl;
  with ``lobes`` K > 1 the multi-lobe form sum_k F_k(n.r) M2_k(r), K maps.

Choices (all numerical, as the survey's "numerical approximation"):

* The fit. For each view elevation theta_v on ``slices`` nodes in [0, 89 deg] and each angle alpha from
  r on 257 nodes (dense near r, :func:`techniques._envfit.alpha_nodes`), f_r of the scene's own
  material (shadelab.brdf's ``f``, never another model) is sampled on 64 azimuths of the ring r.l =
  cos alpha; the least-squares radially symmetric lobe over the upper hemisphere (where f_r is
  defined) is the ring's mean there (0 where the ring is wholly below the horizon). That *is* the 3D
  variant's p(n.r, r.l). The 2D variant's F_k and p_k are the weighted rank-K least-squares
  factorisation of that table (alternating least squares from the weighted SVD; weights: the solid
  angle of the upper part of each ring), so K lobes approach the 3D table as K grows. The fit error
  reported in the state (``fit_error`` per object, per channel) is the relative weighted RMS of f_r
  minus its approximation over the sampled (theta_v, alpha, azimuth) points, each view weighted by
  cos^2 theta_v (the error as it reaches the image, (n.r)(f - p)); the 2D fit uses the same weights.
  ``target: brdf_cos`` (beyond the survey) fits the lobe to f_r (n.l) instead and shades without the
  (n.r) factor, so that the cosine's variation across the lobe is fitted rather than moved out.
* Multi-lobe by phenomenon (the survey: "each part has to be approximated separately"): the diffuse
  term, constant in l for every supported model (k_d/pi, or phong_fresnel's (1-F(n.v)) k_d/pi), is
  split off exactly as f_r(params) - f_r(params with k_d = 0) and rendered with an irradiance map
  (its lobe is the clamped cosine about n, where n.l stays inside the integral: exact up to the
  map's resolution). Only the rest is fitted with lobes about r.
* Prefiltering: :mod:`techniques._envspec` (group envspec), with the fitted lobes as tabulated
  kernels (:func:`techniques._envfit.table_kernel`): the sum runs over its solid-angle-correct
  downsampled source with texels small against the lobe, restricted to the lobe's support; a
  coloured lobe (Schlick F with a coloured f0) is prefiltered per channel. Maps in
  ``parameterization`` (default ``paraboloid``, Heidrich-Seidel [28], the parabolic maps of the
  Saarbruecken/Waterloo implementations; ``latlong``, ``cube`` and ``sphere`` also served) at
  ``resolution``, bilinear lookups (_envspec.lookup). The 3D variant's slices and channels are summed
  together wherever they share a source (:func:`_prefilter_slices`: one pass over the (output, source
  texel) pairs for all of them); where the maps and the source are mirror-symmetric under the world
  axes' sign flips (paraboloid, cube and lat-long maps over cube sources: all three; sphere maps: x
  and y), the kernels are read for the canonical outputs only, an eighth, and applied to the
  radiance permuted by each flip (:func:`_group_sums`), the node coordinate taken from 0.5 (1 - cos)
  in float64. Its maps are within 3.6e-7 of each map's largest value of a float64 sum of the same
  kernel rows (envfit_spheres_sky, R = 32; the earlier float32 node coordinate from cos was 1.3e-5 to
  2.1e-5 off it). Time of the 3D precompute there (scripts/bench_precompute_outliers.py, one thread,
  CPU seconds on a shared two-core machine under load): R = 16 6.5 s -> 1.9 s, R = 32 24.5 s -> 7.2 s,
  R = 64 (the sweep's 197 s wall entry) 113 s -> 31 s (old and new run side by side at load 4-9);
  with the mirrors, side by side at load ~20: R = 32 7.1 s -> 2.1 s, R = 64 43.5 s -> 8.0 s (6.1 s
  CPU, 14.7 s wall in the script at load 20-23).
* What stays an approximation: radial symmetry (p's error), separability (2D), the cosine moved out
  as (n.r) for every lobe (also light from below the horizon reaches a lobe that straddles it), the
  maps' resolution, linear interpolation between slices. No self-shadowing (Figure 11: isotropic
  only); the precompute reads materials and lights (the environment is prefiltered).

Supported: isotropic, untextured materials whose diffuse part is constant in l: lambert, phong,
phong_fresnel, modified_phong, blinn_phong, cook_torrance, ggx (the successors' model, issue 17: the
fit sees it as any isotropic BRDF), ward with alpha_x = alpha_y, lafortune with c_x = c_y in every lobe;
one environment light and no other light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.shading import front_facing
from shadelab.errors import ConfigError
from shadelab.schema import Integer, String

from . import _envfit as EF
from . import _envspec as PF
from ._chunk import block_size, chunked
from .common import environment_of, environment_reason, material_key, pixel_frame
from .registry import FRAME_CHANNELS, Technique, param, register

SUPPORTED = ("lambert", "phong", "phong_fresnel", "modified_phong", "blinn_phong", "cook_torrance", "ggx", "ward",
             "lafortune")
THETA_MAX = math.radians(89.0)
ALPHA_NODES = 257
AZIMUTHS = 64


@dataclass(frozen=True)
class Params:
    variant: str = param("3d", String(("2d", "3d")), "3d (Eq. 26) or 2d (Eq. 27-28)")
    lobes: int = param(1, Integer(ge=1, le=8), "K lobes of the 2d fit (3d: 1, its per-slice lobe is already "
                                               "the least-squares radial optimum)")
    resolution: int = param(32, Integer(ge=4, le=1024), "map resolution (_envspec's R)")
    parameterization: str = param("paraboloid", PF.PARAMETERIZATION, "map layout: latlong, cube, sphere, paraboloid")
    slices: int = param(8, Integer(ge=2, le=256), "view elevation nodes (the 3d map's third axis, the 2d fit's "
                                                  "F tabulation)")
    target: str = param("brdf", String(("brdf", "brdf_cos")),
                        "brdf fits p to f_r (Eq. 24); brdf_cos to f_r (n.l), no (n.r) at the lookup "
                        "(beyond the survey)")

    def validate(self) -> None:
        if self.variant == "3d" and self.lobes != 1:
            raise ConfigError("lobes", "the 3d variant has one lobe per slice (already the least-squares "
                              f"radial optimum); got {self.lobes}")


def _material_reason(mat) -> str | None:
    if mat.model not in SUPPORTED:
        return (f"needs an isotropic BRDF with a diffuse part constant in l ({', '.join(SUPPORTED)}); "
                f"the scene has {mat.model}")
    if mat.is_textured:
        return f"needs untextured materials; the scene's {mat.model} is textured (shift-variant)"
    if mat.model == "ward":
        if not torch.allclose(mat.params["alpha_x"].double(), mat.params["alpha_y"].double()):
            return "ward with alpha_x != alpha_y is anisotropic"
    if mat.model == "lafortune":
        for lobe in mat.lobes:
            c = lobe["c"].double().reshape(-1)
            if not torch.isclose(c[0], c[1]):
                return "lafortune with c_x != c_y is anisotropic"
    return None


def thetas(slices: int) -> torch.Tensor:
    """``[S]`` float64 view elevation nodes theta_v in [0, 89 deg] (n.r = cos theta_v)."""
    return torch.linspace(0.0, THETA_MAX, slices, dtype=torch.float64)


def fit_material(mat, variant: str, lobes: int, slices: int, target: str = "brdf") -> dict:
    """The fit of one material (module docstring): ``{"D": [S, 3] diffuse factor per slice,
    "table": [S, 3, A] (3d) or "F": [K, 3, S], "p": [K, 3, A] (2d), "fit_error": [3]}`` float64."""
    model = brdf_module.get(mat.model)
    params = mat.params_at(None, 1, torch.float64)
    spec = dict(params)
    if "kd" in spec:
        spec["kd"] = torch.zeros_like(spec["kd"])
    th = thetas(slices)
    v = torch.stack([torch.sin(th), torch.zeros_like(th), torch.cos(th)], -1)
    n = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64).expand_as(v)
    D = EF.brdf_f(model, params, n, v) - EF.brdf_f(model, spec, n, v)              # [S, 3]
    rad = EF.radial_fit(model, spec, th, ALPHA_NODES, AZIMUTHS, cosine=(target == "brdf_cos"))
    out = {"D": D}
    norm = rad["norm"].clamp(min=1e-300)
    if variant == "3d":
        out["table"] = rad["table"]
        err = rad["sse"] / norm
    else:
        sep = EF.separable_fit(rad["table"], rad["weight"], lobes)
        out["F"], out["p"] = sep["F"], sep["p"]
        err = (rad["sse"] + sep["sse"]) / norm
    out["fit_error"] = torch.where(rad["norm"] > 0, torch.sqrt(err), torch.zeros_like(err))
    return out


def _channel_kernels(tables: torch.Tensor, signed: bool) -> list:
    """Three kernels from ``[3, A]`` tables (one shared object where the channels are equal)."""
    if torch.equal(tables[0], tables[1]) and torch.equal(tables[0], tables[2]):
        k = EF.table_kernel(tables[0], signed=signed)
        return [k, k, k]
    return [EF.table_kernel(tables[c], signed=signed) for c in range(3)]


def _table_rows(table: torch.Tensor, support_cos: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The lerp rows of a lobe tabulated on _envfit's alpha nodes (``[A]``, clamped at >= 0 as
    ``table_kernel`` reads it), with its support cut folded in: ``lo[i] = p_i`` and ``dif[i] = p_(i+1) -
    p_i`` on the node intervals i inside the support cone, 0 beyond (the support of
    :func:`techniques._envfit.table_kernel` ends on a node), each ``[A - 1]`` float32."""
    tab = table.to(torch.float64).clamp(min=0.0).float()
    a = tab.shape[0]
    lo, dif = tab[:-1].clone(), tab[1:] - tab[:-1]
    if support_cos > -1.0:
        last = int(round(float(EF.node_coordinate(torch.tensor(support_cos, dtype=torch.float64), a))))
        lo[last:], dif[last:] = 0.0, 0.0
    return lo, dif


CHUNK_ELEMS = 1 << 16


def _keys(dirs: torch.Tensor) -> torch.Tensor:
    """One int64 per unit direction ``[N, 3]``: its coordinates rounded to 2^-19, 21 bits each."""
    q = torch.round(dirs * (1 << 19)).long() + (1 << 19)
    return (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]


def _mirror_maps(dirs: torch.Tensor, bijective: bool = True) -> list:
    """Per world axis (x, y, z) the index map ``[N]`` of the mirror image of ``dirs`` ``[N, 3]`` (unit,
    float64) under the sign flip of that axis, ``dirs[idx] == flip(dirs)`` to 1e-12; None for an axis
    under which the set is not mirror-symmetric or, with ``bijective``, where the image is not a
    permutation (repeated directions)."""
    key = _keys(dirs)
    sk, order = torch.sort(key)
    maps = []
    for axis in range(3):
        fl = dirs.clone()
        fl[:, axis] = -fl[:, axis]
        kf = _keys(fl)
        idx = order[torch.searchsorted(sk, kf).clamp(max=key.shape[0] - 1)]
        ok = bool((key[idx] == kf).all()) and float((dirs[idx] - fl).abs().max()) <= 1e-12
        if ok and bijective:
            ok = torch.unique(idx).numel() == idx.numel()
        maps.append(idx if ok else None)
    return maps


def _symmetry(out: torch.Tensor, src, cache: dict | None = None) -> tuple[list, torch.Tensor, torch.Tensor, list]:
    """The axis mirrors (x, y, z sign flips) that map both the output directions ``out`` ``[N, 3]`` and
    the source texels (directions and solid angles) onto themselves. Returns (axes, reps ``[R]`` the
    output indices of the canonical outputs (non-negative along those axes), ``where`` ``[N, 2]`` = (row
    in reps, flip pattern) of every output, ``perms``: per flip pattern ``[F]`` the source permutation
    ``[S]`` (the texel that the flip maps each texel onto)). ``cache`` (a dict) keeps the mirror maps
    of the outputs and of each source across calls."""
    cache = {} if cache is None else cache
    if ("src", id(src)) not in cache:
        maps = _mirror_maps(src.dirs)
        cache[("src", id(src))] = (src, [m if m is not None and torch.allclose(src.weights[m], src.weights,
                                                                                rtol=1e-12, atol=0.0) else None
                                         for m in maps])
    if ("out", id(out)) not in cache:
        cache[("out", id(out))] = (out, _mirror_maps(out, bijective=False))
    src_maps, out_maps = cache[("src", id(src))][1], cache[("out", id(out))][1]
    axes = [ax for ax in range(3) if src_maps[ax] is not None and out_maps[ax] is not None]
    maps = [src_maps[ax] for ax in axes]
    canon = out.clone()
    pattern = torch.zeros(out.shape[0], dtype=torch.long)
    for b, ax in enumerate(axes):
        neg = canon[:, ax] < 0
        canon[:, ax] = canon[:, ax].abs()
        pattern |= neg.long() << b
    rep_of = torch.arange(out.shape[0])
    if axes:
        key, kc = _keys(out), _keys(canon)
        sk, order = torch.sort(key)
        rep_of = order[torch.searchsorted(sk, kc).clamp(max=key.shape[0] - 1)]
    reps, row = torch.unique(rep_of, return_inverse=True)
    perms = []
    for f in range(1 << len(axes)):
        pi = torch.arange(src.dirs.shape[0])
        for b in range(len(axes)):
            if f >> b & 1:
                pi = maps[b][pi]
        perms.append(pi)
    return axes, reps, torch.stack([row, pattern], 1), perms


def _group_sums(src, out: torch.Tensor, rows: list, support_cos: float, chunk_elems: int = CHUNK_ELEMS,
                symmetric: bool = True, mirrors: dict | None = None) -> torch.Tensor:
    """The sums of one source's kernels: ``[G, N, 3]`` float64, ``sum_t p_j(out_n . d_t) L_t w_t`` for the
    G kernels whose lerp rows (:func:`_table_rows`) are ``rows`` and the N unit world directions ``out``
    ``[N, 3]``, restricted per bin of outputs to the source texels that can lie inside the widest
    support (``support_cos``).

    Mirror symmetry: where the outputs and the source are both symmetric under sign flips of world
    axes (paraboloid, cube and lat-long maps, cube sources: all three), the kernel readings of an
    output o = M c (M a flip, c canonical) against texel t equal those of c against M t, so the
    readings are made for the canonical outputs only (an eighth) and applied to the radiance permuted
    by each flip in one matrix product. Per (canonical output, source texel) pair the node coordinate
    is computed once, from 0.5 (1 - cos) in float64 (no cancellation near the lobe's peak), then in
    float32 over blocks of at most ``chunk_elems`` pairs (small enough to stay in cache: the pass is
    memory-bound); per kernel a gather of its rows and a lerp, then the product with the flips'
    solid-angle-weighted radiance; float32 within a block, float64 across blocks."""
    lo = torch.stack([r[0] for r in rows])                                       # [G, A - 1]
    dif = torch.stack([r[1] for r in rows])
    nk, a = lo.shape[0], lo.shape[1] + 1
    alpha = math.acos(max(-1.0, min(1.0, support_cos)))
    wr = (src.radiance * src.weights[:, None]).float()                          # [S, 3]
    if symmetric:
        axes, reps, where, perms = _symmetry(out, src, mirrors)
    else:
        reps, where, perms = torch.arange(out.shape[0]), torch.stack([torch.arange(out.shape[0]),
                                                                       torch.zeros(out.shape[0], dtype=torch.long)], 1), [None]
    nf = len(perms)
    # the flips' radiance side by side: [S, 3 * F] (column c * F + f: channel c of flip f)
    wrf = torch.stack([wr if p is None else wr[p] for p in perms], 2).reshape(-1, 3 * nf)
    # 0.5 (1 - cos) (A - 1)^4 as one product of augmented vectors: its fourth root is the node coordinate
    scale = 0.5 * float(a - 1) ** 4
    cand = out[reps]
    sums = torch.zeros(nk, cand.shape[0], 3 * nf, dtype=torch.float64)
    for idx in PF._bins(cand, 48, total=out.shape[0]):
        d = cand[idx]
        sel = PF._reachable(src, d, alpha)
        sd, sw = (src.dirs, wrf) if sel is None else (src.dirs[sel], wrf[sel])
        if sd.shape[0] == 0:
            continue
        m = d.shape[0]
        da = torch.cat([d * -scale, torch.full((m, 1), scale, dtype=torch.float64)], 1)        # [m, 4]
        sa = torch.cat([sd, torch.ones(sd.shape[0], 1, dtype=torch.float64)], 1)               # [k, 4]
        step = max(1, chunk_elems // m)
        acc = torch.zeros(nk, m, 3 * nf, dtype=torch.float64)
        for b in range(0, sd.shape[0], step):
            x = (da @ sa[b:b + step].T).float().clamp_(min=0.0).sqrt_().sqrt_()      # [m, k] node coordinate
            i0 = x.to(torch.int32).clamp_(max=a - 2)
            t = x.sub_(i0).clamp_(0.0, 1.0).reshape(-1)
            flat = i0.reshape(-1)
            sw_b = sw[b:b + step]
            for j in range(nk):
                kv = torch.addcmul(lo[j].index_select(0, flat), dif[j].index_select(0, flat), t).reshape(m, -1)
                acc[j] += (kv @ sw_b).double()
        sums[:, idx] = acc
    # output n = flip f of canonical row r: its channel c is column c * F + f of row r
    sums = sums.reshape(nk, cand.shape[0], 3, nf)
    return sums[:, where[:, 0], :, where[:, 1]].permute(1, 0, 2) if nk else sums.new_zeros(0, out.shape[0], 3)


def _prefilter_slices(env, param: str, res: int, tables: torch.Tensor, sources: dict, floor: float,
                      chunk_elems: int = CHUNK_ELEMS, mirrors: dict | None = None) -> list:
    """The 3D variant's maps, one ``[..., 3]`` float64 world-frame map per slice of ``tables``
    ``[S, 3, A]``: the same sums as :func:`techniques._envfit.prefilter_channels` with one
    :func:`techniques._envfit.table_kernel` per slice and channel (the same source per kernel, chosen in
    the same order, the same support), but every kernel that shares a source is summed in one pass
    over the (output, source texel) pairs (:func:`_group_sums`): the angle's node coordinate and
    interval are computed once per pair, each kernel is two gathers and a lerp from its rows
    (:func:`_table_rows`, the support cut folded in), and the pairs are those of the canonical outputs
    only where the maps and the source are mirror-symmetric. ``mirrors``: a dict that keeps the
    sources' mirror maps across calls (:func:`_symmetry`)."""
    mirrors = {} if mirrors is None else mirrors
    shape = PF.texel_directions(param, res).shape[:-1]
    flat = PF.texel_directions(param, res).reshape(-1, 3)
    out = flat / torch.linalg.vector_norm(flat, dim=-1, keepdim=True).clamp(min=1e-300)
    maps = [torch.zeros(out.shape[0], 3, dtype=torch.float64) for _ in range(tables.shape[0])]
    groups: dict[int, dict] = {}
    for s in range(tables.shape[0]):
        tab = tables[s]
        if float(tab.abs().max()) <= 0:
            continue
        kernels = _channel_kernels(tab, False)
        seen: dict[int, tuple] = {}
        for c, k in enumerate(kernels):
            if id(k) in seen:                     # a kernel shared by channels: summed once
                owner, j = seen[id(k)]
                if owner is not None:
                    owner["copies"].append((j, s, c))
                continue
            w = max(k.width, floor)
            src = EF.source_for(env, w, sources)  # also for a zero kernel: the sources are made in order
            if float(tab[c].clamp(min=0.0).max()) <= 0:
                seen[id(k)] = (None, -1)
                continue
            grp = groups.setdefault(id(src), {"src": src, "rows": [], "dst": [], "copies": [], "sc": 1.0})
            seen[id(k)] = (grp, len(grp["rows"]))
            grp["rows"].append(_table_rows(tab[c], k.support_cos))
            grp["dst"].append((s, c))
            grp["sc"] = min(grp["sc"], k.support_cos)
    for grp in groups.values():
        sums = _group_sums(grp["src"], out, grp["rows"], grp["sc"], chunk_elems, mirrors=mirrors)
        for j, (s, c) in enumerate(grp["dst"]):
            maps[s][:, c] = sums[j, :, c]
        for j, s, c in grp["copies"]:
            maps[s][:, c] = sums[j, :, c]
    return [mp.reshape(*shape, 3) for mp in maps]


@register("kautz_mccool_iso")
class KautzMcCoolIso(Technique):
    """Kautz-McCool: a radially symmetric lobe fitted to an arbitrary isotropic BRDF, prefiltered environment maps
    (2D: F(n.r) p(r.l), Eq. 27-28; 3D: p(n.r, r.l), Eq. 26)"""
    survey = "§7.3.4 [35]"
    capabilities = frozenset({"isotropic"})
    Params = Params
    knob = "resolution"
    reads = frozenset({"materials", "lights"})
    needs = FRAME_CHANNELS
    probes = ("phong_sphere_studio", "lambert_sphere_studio", "ggx_sphere_studio")
    unsupported = ("ward_sphere_sky", "banks_torus_studio", "lafortune_aniso_studio", "cook_torrance_spheres",
                   "lambert_sphere_studio_point")
    extremes = ({"resolution": 4, "slices": 2},
                {"variant": "2d", "lobes": 1, "resolution": 4, "slices": 2, "target": "brdf_cos",
                 "parameterization": "latlong"},
                {"variant": "2d", "lobes": 8, "resolution": 4, "slices": 2})
    invalid = ({"variant": "3d", "lobes": 2},)                    # one lobe per slice in 3d

    def supports(self, scene) -> str | None:
        reason = environment_reason(scene, alone=True)
        if reason:
            return reason
        for obj in scene.objects:
            reason = _material_reason(obj.material)
            if reason:
                return reason
        return None

    def precompute(self, scene) -> dict:
        """Per object: the fit and its maps. State ``{"objects": {str(k): {"E": irradiance map, "D":
        [S, 3], "M": [..., S*3] (3d) or [..., K*3] (2d) world-frame maps (float32), "F": [K, 3, S] (2d),
        "fit_error": [3]}}, "param", "variant", "slices"}``."""
        p = self.params
        env = environment_of(scene)
        param, res = p.parameterization, p.resolution
        irr = PF.prefilter_map(env, param, res, PF.cosine_kernel(), dtype=torch.float32)
        objects, done, sources, mirrors = {}, {}, {}, {}
        floor = PF.texel_angle(param, res)
        for k, obj in enumerate(scene.objects):
            key = material_key(obj.material)
            if key in done:
                objects[str(k)] = done[key]
                continue
            fit = fit_material(obj.material, p.variant, p.lobes, p.slices, p.target)
            entry = {"E": irr, "D": fit["D"].float(), "fit_error": fit["fit_error"].float()}
            if p.variant == "3d":
                maps = _prefilter_slices(env, param, res, fit["table"], sources, floor, mirrors=mirrors)
            else:
                maps = [EF.prefilter_channels(env, param, res, _channel_kernels(fit["p"][j], True), sources, floor)
                        for j in range(p.lobes)]
                entry["F"] = fit["F"].float()
            entry["M"] = torch.cat(maps, dim=-1).float()
            objects[str(k)] = entry
            done[key] = entry
        return {"objects": objects, "param": param, "variant": p.variant, "slices": p.slices,
                "cosine_out": p.target == "brdf"}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: D(n.v) E(n) + (n.r) x the variant's lookup at
        r = 2 (n.v) n - v (world ``[N, 3]``, n the hemisphere rule's normal), 0 on the background and
        where the geometric normal faces away from the eye."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n, v = frame.n, px.view
        c = (n * v).sum(-1).clamp(0.0, 1.0)
        r = 2 * c[:, None] * n - v
        x = torch.acos(c.to(torch.float64)).clamp(max=THETA_MAX) / THETA_MAX * (state["slices"] - 1)
        x = x.to(dtype)
        param = state["param"]
        out = torch.zeros(px.count, 3, dtype=dtype)
        for k, sel in px.objects():
            st = state["objects"][str(k)]
            rows_all = sel.nonzero()[:, 0]
            Dk = st["D"].to(dtype)[None]
            for s in chunked(rows_all.numel(), block_size()):            # [b, K * 3] lookups per block
                rows = rows_all[s]
                m, xs = rows.numel(), x[rows]
                E = PF.lookup(param, st["E"], n[rows], dtype).to(dtype)
                D = EF.lerp_nodes(Dk.expand(m, -1, -1), xs)
                if state["variant"] == "3d":                             # the two slices each pixel reads
                    spec = PF.lookup_slices(param, st["M"], r[rows], xs)
                else:
                    M = PF.lookup(param, st["M"], r[rows], dtype).to(dtype)
                    F = st["F"].to(dtype)                                       # [K, 3, S]
                    kk = F.shape[0]
                    Fv = EF.lerp_nodes(F.permute(2, 0, 1).reshape(1, -1, kk * 3).expand(m, -1, -1), xs)
                    spec = (Fv.reshape(m, kk, 3) * M.reshape(m, kk, 3)).sum(1)
                spec = spec.clamp(min=0.0)
                out[rows] = D * E + (c[rows, None] * spec if state["cosine_out"] else spec)
        out = torch.where(front_facing(px.geometric_normal, v)[:, None], out, torch.zeros_like(out))
        return px.scatter(out)
