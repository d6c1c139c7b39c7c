"""Shared prefiltering of environment maps (survey §7.3, Eq. 18 and 22), owned by group "envspec".

Import only; the registry skips this module (its name starts with "_"). Everything here is in the
WORLD frame: an :class:`shadelab.lighting.envmap.EnvMap`'s rotation is applied by the EnvMap's own conversions,
so a prefiltered map is looked up with world directions (a prefiltered lat-long map is stored with
the identity rotation: its map frame is the world frame).

The four parameterisations (``PARAMETERIZATIONS``; every function also takes the aliases
``sphere_map`` and ``dual_paraboloid``) and their image shapes at a ``resolution`` R:

==================  ======================  =========================================================
``latlong``         ``[R, 2R, 3]`` (H, W)   Mitsuba 3's lat-long (rows at v = j / (H - 1)), world frame
``cube``            ``[6, R, R, 3]``        OpenGL cube, faces +X, -X, +Y, -Y, +Z, -Z
``sphere``          ``[R, R, 3]``           OpenGL GL_SPHERE_MAP, viewing axis +Z (centre +Z, rim -Z)
``paraboloid``      ``[2, R, R, 3]``        Heidrich-Seidel [28], front (z >= 0) and back (z < 0)
==================  ======================  =========================================================

Texel counts: latlong 2R^2, cube 6R^2, sphere map R^2 (pi R^2 / 4 of them inside the disc), dual
paraboloid 2R^2. Texel positions, solid angles and bilinear lookups are shadelab.lighting.envmap's
(``latlong_node_directions``, ``cube_texel_directions``, ``sphere_map_direction``,
``paraboloid_direction``, ``*_solid_angles``, ``*_lookup``); nothing is re-derived here.

Public API
----------
* :func:`texel_directions(param, R)` -> ``[..., 3]`` float64 world directions of every texel of a map
  (image shape without the channel axis); disc texels outside the unit disc get the rim direction
  shadelab.lighting.envmap assigns them (sphere map: -Z; paraboloid: the rim point on their ray), so that a
  bilinear lookup near the rim is not darkened.
* :func:`lookup(param, image, dirs)` -> ``[..., 3]``: bilinear lookup of a map (edge-clamped per cube
  face / disc image; lat-long with Mitsuba's rule), world ``dirs [..., 3]``, image's dtype.
* :func:`lookup_slices(param, image, dirs, x)` -> ``[N, 3]``: a stack of K maps in the channel axis read
  at fractional slice ``x [N]`` (linear between the two slices about it; only those two are gathered).
* :func:`solid_angles(param, R)` -> exact per-texel solid angles (image shape).
* :func:`resample(env, param, R, supersample)` (0 = :func:`auto_supersample`) -> the environment itself in a parameterisation, each
  texel the solid-angle-weighted mean of ``env.lookup`` over the texel (``supersample^2`` stratified
  sub-samples with the parameterisation's Jacobian; lat-long: uniform in solid angle over the cell).
  This is the "solid-angle-correct filtering" of a plain (unprefiltered) map, as env_specular uses.
* Kernels: :func:`phong_kernel(N)` ((N+1)/2pi max(cos, 0)^N, integral 1) and
  :func:`cosine_kernel()` (max(cos, 0), integral pi: prefiltering with it gives irradiance E(n)).
  A :class:`Kernel` holds ``fn(cos [M, K]) -> [M, K]``, its support cone ``support_cos``, an angular
  ``width`` (radians, half width at half maximum, used for the source-resolution rule) and its exact
  ``integral`` over the sphere. Any callable may be passed instead (see :func:`prefilter`).
* :func:`prefilter(env, out_dirs [M, 3], kernel, ...)` -> ``[M, 3]`` float64:
  ``sum_t L_t K(out . d_t) w_t``, an approximation of ``integral L(w) K(out . w) dw``.
* :func:`prefilter_map(env, param, R, kernel)` -> image of that parameterisation (float32), the
  prefiltered values at the texel directions: look it up with :func:`lookup`.
* :func:`make_source` / :class:`Source`: the texels the sums run over (the rule below).
* :func:`prefilter_bruteforce(env, out_dirs, kernel)`: the oracle, a full unrestricted sum over the
  environment's own lat-long nodes with its exact bilinear integration weights.

The source rule (what the sums run over). Cost is output texels x source texels, so the sums are
restricted twice:

1. Source resolution. For a kernel of angular width ``width`` (half width at half maximum) the sum
   runs over a *solid-angle-correct downsampled copy* of the environment: a cube map from
   ``EnvMap.to_cube(Rs, supersample)`` (each texel the Jacobian-weighted mean of ``lookup`` over the
   texel, exact solid angles summing to 4 pi), with its texel size ``(pi/2)/Rs <= width / 8`` (so
   a texel is small against the lobe: the midpoint rule's relative error is O((h/width)^2); measured
   on a constant map, worst over directions: 2e-4 for the cosine kernel at Rs = 32, whose kink at the
   horizon dominates, and 5e-4 for Phong N = 10 at h = width / 4.7), ``Rs`` between 32 and
   ``max_source`` (512); the sub-sampling ``supersample = ceil((H - 1)
   / Rs)`` (capped at 16) puts at least about one sub-sample per source lat-long row into each cube
   texel, so the copy's texels are true averages. If the environment's own lat-long texels are
   already as small as or smaller than that cube's texels would be (a lobe as sharp as the map's own
   texels) *and* has fewer texels than that cube, the sum runs over the environment's own lat-long
   nodes with its exact bilinear integration weights (``EnvMap.integration_weights``: then ``sum L_t
   w_t`` is the exact integral of ``lookup``; only the kernel is point-sampled). A lobe sharper than
   the environment's texels still gets a cube copy fine enough for the lobe (an upsampled copy of the
   bilinear reading, which is what the reference integrates), up to ``max_source``.
2. Support. A kernel's ``support_cos`` restricts each output's sum to the cone ``out . d >=
   support_cos`` (Phong lobes: the cone outside which the lobe holds a fraction < ``tol`` of its
   power; cosine: the hemisphere, exactly). Outputs are grouped into spatially coherent bins (cells
   of a coarse cube over the output directions); for each bin only the source texels within angle
   ``beta + alpha + h`` of the bin's centroid are gathered (beta the bin's angular radius, alpha the
   support cone's, h the source texel's half-diagonal), then a dense ``[m, k]`` product over chunks
   of at most ``chunk_elems`` entries (memory bound).

Everything runs in float64 (radiance up to 1e6 and weights down to 1e-9 do not lose digits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from shadelab.brdf.texture import sample_2d, texel_coordinate
from shadelab.lighting.envmap import (
    EnvMap, cube_coords, cube_lookup, cube_solid_angles, cube_texel_directions, image_coords, latlong_lookup,
    latlong_node_directions, latlong_solid_angles, lookup_dtype, paraboloid_direction, paraboloid_lookup,
    paraboloid_solid_angles, sphere_map_direction, sphere_map_lookup, sphere_map_solid_angles,
)
from shadelab.schema import String

__all__ = ["PARAMETERIZATIONS", "ALIASES", "PARAMETERIZATION", "canonical", "Kernel", "Source", "phong_kernel", "cosine_kernel", "texel_directions",
           "texel_count", "resolution_for_texels", "texel_angle", "auto_supersample", "solid_angles", "lookup", "lookup_slices", "resample", "make_source",
           "prefilter", "prefilter_map", "prefilter_bruteforce"]

F64 = torch.float64
#: Canonical names (TECHNIQUES.md's knob values); ALIASES maps the long names onto them.
PARAMETERIZATIONS = ("latlong", "cube", "sphere", "paraboloid")
ALIASES = {"sphere_map": "sphere", "dual_paraboloid": "paraboloid", "lat_long": "latlong"}
#: The spec of a ``parameterization`` parameter (canonical names and aliases).
PARAMETERIZATION = String(PARAMETERIZATIONS + tuple(ALIASES))


def canonical(param: str) -> str:
    """The canonical parameterisation name of ``param`` (aliases accepted); ValueError if unknown."""
    p = ALIASES.get(param, param)
    if p not in PARAMETERIZATIONS:
        raise ValueError(f"unknown parameterization {param!r}; known: {', '.join(PARAMETERIZATIONS)} "
                         f"(aliases {', '.join(ALIASES)})")
    return p


def _check_param(param: str) -> str:
    return canonical(param)


def _centres(resolution: int) -> torch.Tensor:
    """``[R, R, 2]`` float64 image positions (s, t) of texel centres (s = column, t = row)."""
    c = (torch.arange(resolution, dtype=F64) + 0.5) / resolution
    t, s = torch.meshgrid(c, c, indexing="ij")
    return torch.stack([s, t], dim=-1)


# ------------------------------------------------------------------------------ parameterisations

def texel_count(param: str, resolution: int) -> int:
    """Number of texels of a map (latlong 2R^2, cube 6R^2, sphere map R^2, dual paraboloid 2R^2)."""
    param = _check_param(param)
    r = int(resolution)
    return {"latlong": 2 * r * r, "cube": 6 * r * r, "sphere": r * r, "paraboloid": 2 * r * r}[param]


def resolution_for_texels(param: str, texels: int) -> int:
    """The resolution R whose :func:`texel_count` is nearest ``texels`` (at least 2)."""
    per = texel_count(param, 1)
    return max(2, int(round(math.sqrt(texels / per))))


def texel_directions(param: str, resolution: int) -> torch.Tensor:
    """World directions of a map's texels, float64, shaped as the image without its channel axis:
    latlong ``[R, 2R, 3]``, cube ``[6, R, R, 3]``, sphere map ``[R, R, 3]``, dual paraboloid
    ``[2, R, R, 3]`` (outside-disc texels: shadelab.lighting.envmap's rim directions)."""
    param = _check_param(param)
    r = int(resolution)
    if param == "latlong":
        return latlong_node_directions(2 * r, r)
    if param == "cube":
        return cube_texel_directions(r)
    st = _centres(r)
    if param == "sphere":
        return sphere_map_direction(st)[0]
    return torch.stack([paraboloid_direction(side, st)[0] for side in (0, 1)], dim=0)


def solid_angles(param: str, resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """Exact texel solid angles, image shape without channels (sum 4 pi; 0 outside discs)."""
    param = _check_param(param)
    r = int(resolution)
    if param == "latlong":
        return latlong_solid_angles(2 * r, r, dtype)
    if param == "cube":
        return cube_solid_angles(r, dtype)
    if param == "sphere":
        return sphere_map_solid_angles(r, dtype)
    return paraboloid_solid_angles(r, dtype)


def lookup(param: str, image: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Bilinear lookup of a world-frame map.

    Args:
        param: one of :data:`PARAMETERIZATIONS`.
        image: the map, shaped as :func:`texel_directions` plus a channel axis ``C``.
        dirs: ``[..., 3]`` world directions (need not be unit).
        dtype: None (coordinates and filter in float64) or float32 for a float32 map at float32
            directions (the kernels' path, :func:`shadelab.lighting.parameterizations.lookup_dtype`;
            lat-long is always Mitsuba's float64 rule).

    Returns:
        ``[..., C]`` in the image's dtype.
    """
    param = _check_param(param)
    if param == "latlong":
        return latlong_lookup(image, dirs)
    if param == "cube":
        return cube_lookup(image, dirs, dtype)
    if param == "sphere":
        return sphere_map_lookup(image, dirs, dtype)
    return paraboloid_lookup(image, dirs, dtype)


def lookup_slices(param: str, image: torch.Tensor, dirs: torch.Tensor, x: torch.Tensor,
                  channels: int = 3) -> torch.Tensor:
    """A stack of K world-frame maps stored side by side in the channel axis (``image``: the
    :func:`texel_directions` shape plus ``[K * channels]``, slice k in channels ``k*C .. k*C + C``),
    read bilinearly at ``dirs`` ``[N, 3]`` (world) and linearly between slices at the fractional slice
    coordinates ``x`` ``[N]`` in [0, K - 1]: ``[N, channels]`` in ``x``'s dtype.

    Equal to ``techniques._envfit.lerp_nodes(lookup(param, image, dirs).reshape(N, K, C), x)`` (the
    same float64 bilinear filter per slice, cast to the image's dtype, then the same lerp in ``x``'s
    dtype) but gathers only the two slices each point reads (8 taps of C channels instead of 4 of
    K * C): the 3D texture lookup of Kautz et al.'s (t, v.t) maps (§7.3.6) and of the isotropic
    reflectance maps (§7.3.4). The lat-long layout falls back to the full lookup. The two slices are
    read as one 2C-channel texel (a ``[..., K - 1, 2C]`` stack of neighbouring slices), with coordinates
    and filter in float32 where ``x``, the map and ``dirs`` are float32 (else float64)."""
    param = _check_param(param)
    n = dirs.shape[0]
    k = image.shape[-1] // channels
    i0 = torch.floor(x).long().clamp(0, max(k - 2, 0))
    t = (x - i0).clamp(0.0, 1.0)[:, None]
    i1 = (i0 + 1).clamp(max=k - 1)
    if param == "latlong":
        v = lookup(param, image, dirs).to(x.dtype).reshape(n, k, channels)
        ar = torch.arange(n)
        return v[ar, i0] * (1 - t) + v[ar, i1] * t
    layer, s, tt = image_coords(param, dirs.to(lookup_dtype(image, dirs, x.dtype)))
    images = image[None] if param == "sphere" else image
    r = images.shape[1]
    st = images.reshape(*images.shape[:3], k, channels)                        # [L, R, R, K, C]
    lo, hi = (st[..., :-1, :], st[..., 1:, :]) if k > 1 else (st, st)
    pairs = torch.cat([lo, hi], dim=-1)                                        # [L, R, R, max(K-1, 1), 2C]
    cx, cy = texel_coordinate(s, r), texel_coordinate(tt, r)
    v = sample_2d(pairs, cx, cy, layer=layer, channel=i0).to(image.dtype).to(x.dtype)   # slices i0, i0 + 1
    return v[:, :channels] * (1 - t) + v[:, channels:] * t


def _latlong_resample(env: EnvMap, width: int, height: int, sub: int) -> torch.Tensor:
    """``[H, W, 3]`` world-frame lat-long whose node (j, i) holds the mean of ``env.lookup`` over its
    cell (u in [i, i+1]/W, theta in [j -+ 1/2] pi/(H-1) clipped), sub x sub stratified sub-samples
    uniform in solid angle (uniform in u and cos theta)."""
    if sub == 1:                                        # point-sampled at the nodes themselves
        return env.lookup(latlong_node_directions(width, height)).to(F64)
    step = math.pi / (height - 1)
    j = torch.arange(height, dtype=F64)
    z0 = torch.cos(((j - 0.5) * step).clamp(min=0.0))
    z1 = torch.cos(((j + 0.5) * step).clamp(max=math.pi))
    k = (torch.arange(sub, dtype=F64) + 0.5) / sub
    z = z0[:, None] + (z1 - z0)[:, None] * k[None, :]                              # [H, sub]
    u = (torch.arange(width, dtype=F64)[:, None] + k[None, :]) / width             # [W, sub]
    zz = z[:, None, :, None].expand(height, width, sub, sub)
    uu = u[None, :, None, :].expand(height, width, sub, sub)
    s = torch.sqrt((1 - zz * zz).clamp(min=0.0))
    phi = 2 * math.pi * uu
    d = torch.stack([torch.sin(phi) * s, zz, -torch.cos(phi) * s], dim=-1)         # world (identity map)
    vals = env.lookup(d.reshape(height, width, sub * sub, 3)).to(F64)
    return vals.mean(-2)


def texel_angle(param: str, resolution: int) -> float:
    """The largest angular extent (radians) of one texel along an image axis, roughly: latlong
    pi/(R-1), cube (pi/2)/R, sphere map 8/R (its rim is stretched; 4/R at the centre), paraboloid 4/R."""
    param = _check_param(param)
    r = int(resolution)
    return {"latlong": math.pi / max(r - 1, 1), "cube": (math.pi / 2) / r, "sphere": 8.0 / r,
            "paraboloid": 4.0 / r}[param]


def auto_supersample(env: EnvMap, param: str, resolution: int, cap: int = 32) -> int:
    """Sub-samples per texel side so that a texel's average sees about one sub-sample per source
    lat-long row it covers: ``ceil(texel_angle / (pi / (H - 1)))`` clamped to [2, cap]."""
    src = math.pi / (env.height - 1)
    return max(2, min(int(cap), int(math.ceil(texel_angle(param, resolution) / src))))


def resample(env: EnvMap, param: str, resolution: int, supersample: int = 4) -> torch.Tensor:
    """The environment (unprefiltered) in a world-frame parameterisation, solid-angle-correct.

    Args:
        env: the source map.
        param: one of :data:`PARAMETERIZATIONS`.
        resolution: R (latlong is ``[R, 2R]``).
        supersample: n; each texel averages ``env.lookup`` over n x n stratified sub-samples weighted
            by the parameterisation's Jacobian (1 = point-sampled at the texel centre; latlong: at
            the node); 0 = :func:`auto_supersample`.

    Returns:
        The image (:func:`texel_directions` shape plus 3 channels) in the env's dtype.
    """
    param = _check_param(param)
    r = int(resolution)
    n = auto_supersample(env, param, r) if int(supersample) == 0 else max(1, int(supersample))
    if param == "latlong":
        return _latlong_resample(env, 2 * r, r, n).to(env.dtype)
    if param == "cube":
        return env.to_cube(r, n)[0]
    if param == "sphere":
        return env.to_sphere_map(r, n)[0]
    return env.to_paraboloid(r, n)[0]


# ------------------------------------------------------------------------------------ kernels

@dataclass(frozen=True)
class Kernel:
    """A radially symmetric kernel about the output direction.

    Attributes:
        fn: ``cos_angle [M, K] (float64) -> weights [M, K]``.
        support_cos: weights are taken as 0 where ``cos_angle < support_cos``.
        width: angular half width at half maximum (radians): sets the source resolution.
        integral: its exact integral over the sphere (of the kernel restricted to its support).
        name: for messages.
    """

    fn: Callable[[torch.Tensor], torch.Tensor]
    support_cos: float
    width: float
    integral: float
    name: str = "kernel"

    def __call__(self, cos: torch.Tensor) -> torch.Tensor:
        return self.fn(cos)


def phong_kernel(exponent: float, tol: float = 1e-6) -> Kernel:
    """The normalised Phong lobe ``(N+1)/(2 pi) max(cos, 0)^N`` (integral 1 over the sphere).

    Its support is the cone ``cos >= tol^(1/N)`` (clipped to the hemisphere); the power outside it is
    ``tol^((N+1)/N) <= tol`` of the whole (``integral_{theta_s}^{pi/2} (N+1) cos^N sin = cos^(N+1)
    theta_s``), so ``integral`` = 1 - that. Width: ``acos(2^(-1/N))``.
    """
    n = float(exponent)
    if not n > 0 or not math.isfinite(n):
        raise ValueError(f"exponent must be > 0 and finite, got {exponent}")
    sc = max(0.0, tol ** (1.0 / n))
    c = (n + 1) / (2 * math.pi)
    fn = lambda cos: c * cos.clamp(min=0.0) ** n                                   # noqa: E731
    return Kernel(fn, sc, math.acos(2.0 ** (-1.0 / n)), 1.0 - sc ** (n + 1), f"phong({n:g})")


def cosine_kernel() -> Kernel:
    """The clamped cosine ``max(cos, 0)``: prefiltering with it gives irradiance E(n) = integral
    L(w) max(n.w, 0) dw (Eq. 18 without the k_d/pi); integral pi; support the hemisphere."""
    return Kernel(lambda cos: cos.clamp(min=0.0), 0.0, math.pi / 3, math.pi, "cosine")


# ------------------------------------------------------------------------------------- source

@dataclass(frozen=True)
class Source:
    """The texels a prefilter sums over: ``dirs [S, 3]`` unit world, ``radiance [S, 3]``,
    ``weights [S]`` (solid angles, sum 4 pi), all float64; ``half_diag`` the largest angular distance
    (radians) from a texel's point to the edge of its texel; ``kind`` "cube:Rs" or "latlong"."""

    dirs: torch.Tensor
    radiance: torch.Tensor
    weights: torch.Tensor
    half_diag: float
    kind: str


def make_source(env: EnvMap, width: float, max_source: int = 512, cube_resolution: int | None = None) -> Source:
    """The downsampled copy of ``env`` a kernel of angular ``width`` is summed over (module rule).

    ``cube_resolution`` forces a cube copy at that resolution (tests, convergence studies); 0 forces
    the environment's own lat-long nodes.
    """
    h_ll = math.pi / (env.height - 1)                      # the env's own texel height (radians)
    if cube_resolution is None:
        rs = int(math.ceil((math.pi / 2) / max(width / 8.0, 1e-9)))
        rs = max(32, min(int(max_source), rs))
        use_latlong = h_ll <= (math.pi / 2) / rs and env.width * env.height <= 6 * rs * rs
    else:
        rs = int(cube_resolution)
        use_latlong = rs <= 0
    if use_latlong:
        dirs = env.texel_directions().to(F64).reshape(-1, 3)
        rad = env.latlong.to(F64).reshape(-1, 3)
        w = env.integration_weights().to(F64).reshape(-1)
        return Source(dirs, rad, w, h_ll * 1.5, "latlong")
    sub = max(1, min(16, int(math.ceil((env.height - 1) / rs))))
    faces, omega = env.to_cube(rs, sub)
    dirs = cube_texel_directions(rs).reshape(-1, 3)
    # half-diagonal of the largest (central) cube texel, in angle
    return Source(dirs, faces.to(F64).reshape(-1, 3), omega.to(F64).reshape(-1),
                  math.sqrt(2) * math.atan(1.0 / rs), f"cube:{rs}")


# ---------------------------------------------------------------------------------- prefilter

def _reachable(src, d: torch.Tensor, alpha: float) -> torch.Tensor | None:
    """The source texels (indices ``[K]``) that may lie within ``alpha`` (radians, the kernel's support)
    of one of the output directions ``d`` ``[M, 3]`` of a bin: a cone about the bin's mean direction
    wide enough for the bin, the support and the texels' half diagonal; None when every texel may."""
    c = d.sum(0)
    cn = float(torch.linalg.vector_norm(c))
    if cn <= 1e-9:
        return None
    c = c / cn
    reach = float(torch.acos((d @ c).min().clamp(-1.0, 1.0))) + alpha + src.half_diag
    if reach >= math.pi:
        return None
    return torch.nonzero(src.dirs @ c >= math.cos(reach)).squeeze(1)


def _bins(out_dirs: torch.Tensor, per_bin: int, total: int | None = None) -> list[torch.Tensor]:
    """Spatially coherent groups of the indices of ``out_dirs`` ``[M, 3]``: the cells of a coarse cube
    of side G laid over ``total`` outputs (default M; ``per_bin`` a cell on average), at most
    ``4 per_bin`` a group. A subset of the outputs (e.g. the canonical ones under a symmetry) passes the
    whole map's ``total`` to be binned as finely as the whole."""
    m = out_dirs.shape[0] if total is None else int(total)
    g = max(1, int(round(math.sqrt(m / (6.0 * per_bin)))))
    face, st = cube_coords(out_dirs)
    cell = (face * g + (st[:, 1] * g).long().clamp(0, g - 1)) * g + (st[:, 0] * g).long().clamp(0, g - 1)
    order = torch.argsort(cell, stable=True)
    counts = torch.bincount(cell, minlength=6 * g * g)
    groups = []
    for idx in torch.split(order, counts.tolist()):
        if idx.numel():
            groups.extend(torch.split(idx, 4 * per_bin))
    return groups


def prefilter(env: EnvMap, out_dirs: torch.Tensor, kernel, support_cos: float | None = None, *,
              width: float | None = None, source: Source | None = None, pairwise: bool = False,
              per_bin: int = 256, chunk_elems: int = 1 << 22) -> torch.Tensor:
    """``integral L(w) K(out, w) dw`` for each output direction, as a sum over source texels.

    Args:
        env: the environment (its rotation and scale apply).
        out_dirs: ``[M, 3]`` world output directions (normalised here).
        kernel: a :class:`Kernel`; or a callable ``kernel(cos [m, k]) -> [m, k]`` (radial, the
            default); or with ``pairwise=True`` a callable ``kernel(out [m, 3], in [k, 3]) -> [m, k]``
            (all float64 world unit vectors) for kernels that are not radially symmetric.
        support_cos: the support cone about each output direction (``cos >= support_cos``); default
            the Kernel's, else -1 (the whole sphere).
        width: angular width for the source rule (default the Kernel's, else pi/3).
        source: the texels to sum over (default :func:`make_source(env, width)`).
        pairwise: see ``kernel``.
        per_bin: outputs per coherent group; chunk_elems: the largest [m, k] block held at once.

    Returns:
        ``[M, 3]`` float64.
    """
    if isinstance(kernel, Kernel):
        sc = kernel.support_cos if support_cos is None else float(support_cos)
        wd = kernel.width if width is None else float(width)
    else:
        sc = -1.0 if support_cos is None else float(support_cos)
        wd = math.pi / 3 if width is None else float(width)
    src = source if source is not None else make_source(env, wd)
    out = torch.as_tensor(out_dirs).to(F64).reshape(-1, 3)
    out = out / torch.linalg.vector_norm(out, dim=-1, keepdim=True).clamp(min=1e-300)
    result = torch.zeros(out.shape[0], 3, dtype=F64)
    if out.shape[0] == 0:
        return result
    alpha = math.acos(max(-1.0, min(1.0, sc)))
    for idx in _bins(out, per_bin):
        d = out[idx]
        sel = _reachable(src, d, alpha)
        if sel is None:
            sd, sr, sw = src.dirs, src.radiance, src.weights
        else:
            sd, sr, sw = src.dirs[sel], src.radiance[sel], src.weights[sel]
        k = sd.shape[0]
        if k == 0:
            continue
        step = max(1, chunk_elems // max(1, d.shape[0]))
        acc = torch.zeros(d.shape[0], 3, dtype=F64)
        for a in range(0, k, step):
            dd, rr, ww = sd[a:a + step], sr[a:a + step], sw[a:a + step]
            cos = d @ dd.T
            kv = kernel(d, dd) if pairwise else kernel(cos)
            kv = torch.where(cos >= sc, kv, torch.zeros_like(kv))
            acc += (kv * ww[None, :]) @ rr
        result[idx] = acc
    return result


def prefilter_map(env: EnvMap, param: str, resolution: int, kernel, dtype: torch.dtype = torch.float32,
                  **kwargs) -> torch.Tensor:
    """A prefiltered world-frame map: :func:`prefilter` at every :func:`texel_directions` of
    ``(param, resolution)``; returns the image (that shape plus 3 channels) in ``dtype``; look it
    up with :func:`lookup`. ``kwargs`` go to :func:`prefilter`."""
    dirs = texel_directions(param, resolution)
    vals = prefilter(env, dirs.reshape(-1, 3), kernel, **kwargs)
    return vals.reshape(*dirs.shape[:-1], 3).to(dtype)


def prefilter_bruteforce(env: EnvMap, out_dirs: torch.Tensor, kernel) -> torch.Tensor:
    """Oracle: the full sum over ``env``'s own lat-long nodes with its exact bilinear integration
    weights, no support restriction, no downsampling. ``[M, 3]`` world -> ``[M, 3]`` float64. Cost
    M x (W H): small maps only."""
    src = make_source(env, 0.0, cube_resolution=0)
    out = torch.as_tensor(out_dirs).to(F64).reshape(-1, 3)
    out = out / torch.linalg.vector_norm(out, dim=-1, keepdim=True)
    fn = kernel.fn if isinstance(kernel, Kernel) else kernel
    res = torch.zeros(out.shape[0], 3, dtype=F64)
    for a in range(0, out.shape[0], 256):
        cos = out[a:a + 256] @ src.dirs.T
        res[a:a + 256] = (fn(cos) * src.weights[None, :]) @ src.radiance
    return res
