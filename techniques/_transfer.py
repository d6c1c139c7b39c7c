"""Per-vertex light transport by ray casting, shared by the precomputed-transfer techniques
(survey §7.5.1: Sloan, Kautz and Snyder [71]; Ng, Ramamoorthi and Hanrahan [60]) and by
``vertex_interreflection`` (§6.4.3, [15]).

What a transfer precompute needs, written once:

- :func:`scene_rays` / :func:`ray_offset`: the scene's Embree scene (built once per Scene object) and the
  origin offset along the vertex normal (2e-5 of the scene's extent, as the reference uses);
- direction sets per vertex, stratified and seeded (the same seed gives the same transfer):
  :func:`cosine_directions` (cosine-weighted over the vertex normal's hemisphere, estimator weight
  ``pi / D``) and :func:`sphere_directions` (uniform over the sphere, weight ``4 pi / D``); both are a
  Fibonacci lattice turned by a seeded random rotation per vertex, so that neighbouring vertices'
  stratification errors decorrelate instead of lining up into bands;
- :func:`cast`: Embree first hits of ``[V, D]`` rays from the vertices, in chunks of vertices with a
  progress bar, kept as :class:`VertexRays` (escapes to the environment, hit face, barycentrics, and
  whether the hit sees the front of its triangle);
- the diffuse SH transfer of [71] (Eq. 52-53 of the survey's §7.5.1, in this lab's SH module
  :mod:`shadelab.lighting.sh`: Sloan's real basis, world frame, polar axis +Y):

  * unshadowed, in closed form: ``T_lm(p) = A^_l Y_lm(n_p)`` (Funk-Hecke: the projection of the clamped
    cosine ``max(n . w, 0)``; :func:`cosine_transfer`), so that no ray is cast for it;
  * shadowed: ``T_lm(p) = integral V_p(w) max(n . w, 0) Y_lm(w) dw``, computed as the closed form
    minus the occluded part, ``A^_l Y_lm(n) - pi/D sum_d (1 - V_d) Y_lm(w_d)`` over D cosine-distributed
    rays (:func:`shadowed_transfer`). The closed form is a control variate: a convex object (V = 1) gets
    the unshadowed transfer exactly, and the Monte Carlo error is confined to the occluded directions;
  * interreflected: [71]'s iteration, each bounce gathering the previous one from the hit points,
    ``R^{b+1}_p = rho_p / pi * pi/D sum_d [front hit] R^b(q_d)``, R^b(q) interpolated over the hit
    triangle with the hit's barycentrics, ``R^0 = rho / pi T`` (:func:`gather`, :func:`interreflect`).
    A ray that hits the back of a one-sided triangle brings no light, as in the reference.

Vertices are all objects' concatenated in scene order (:func:`techniques._vertex.vertex_surface`), the
order ``GBuffer.interpolate`` expects. Everything here is float64, world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.errors import ConfigError
from shadelab.geometry.rays import RayScene
from shadelab.lighting.sh import band_of_index, sh_eval, zonal_convolution_coeffs
from shadelab.raster.surface import SceneArrays
from shadelab.schema import Integer, String

from .registry import param

#: ``capability_params`` of a transfer technique: Figure 11 measures interreflections with the
#: interreflected transfer (the defaults shadow only).
INTERREFLECTED = {"interreflections": {"transfer": "interreflected"}}

__all__ = ["TRANSFERS", "TransferParams", "VertexRays", "scene_rays", "ray_offset", "cosine_directions", "sphere_directions", "cast",
           "cosine_transfer", "shadowed_transfer", "gather", "interreflect", "random_rotations",
           "visible_pairs", "hemisphere_directions", "INTERREFLECTED"]

F64 = torch.float64
#: The transfer a §7.5 technique precomputes: the cosine alone, with visibility, or with bounces.
TRANSFERS = ("unshadowed", "shadowed", "interreflected")
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
#: Rays per Embree call (about 32 MB of float64 directions): the chunk the progress bar counts.
RAYS_PER_CHUNK = 1 << 20


@dataclass(frozen=True)
class TransferParams:
    """The ray-casting parameters every per-vertex transfer technique shares (prt_diffuse, prt_glossy,
    cpca_prt): a technique's ``Params`` derives from it and adds its own fields (its ``bands`` first
    among them). ``bounces`` other than 1 is refused unless the transfer is interreflected."""

    rays: int = param(256, Integer(ge=1, le=65536), "rays per vertex that sample visibility (and the bounces)")
    transfer: str = param("shadowed", String(TRANSFERS), "unshadowed, shadowed or interreflected")
    bounces: int = param(1, Integer(ge=1, le=3), "Lambertian bounces of the interreflected transfer")
    seed: int = param(0, Integer(ge=0), "seed of each vertex's random rotation of its ray directions")

    def validate(self) -> None:
        if self.transfer != "interreflected" and self.bounces != 1:
            raise ConfigError("bounces", f"bounces apply to transfer: interreflected only; "
                                         f"transfer is {self.transfer!r}")


def scene_rays(scene) -> RayScene:
    """The scene's Embree scene (all objects, one geometry each), built once per Scene object."""
    rs = scene.__dict__.get("_transfer_rays")
    if rs is None:
        rs = scene.__dict__["_transfer_rays"] = RayScene([o.mesh for o in scene.objects])
    return rs


def ray_offset(scene) -> float:
    """The distance rays start above a vertex along its normal: 2e-5 of the scene's extent."""
    lo, hi = scene.bounds()
    return 2e-5 * max(float((hi - lo).norm()), 1e-12)


def random_rotations(count: int, seed: int) -> torch.Tensor:
    """``count`` rotation matrices ``[count, 3, 3]`` (float64), uniformly distributed over SO(3) (unit
    quaternions from normal deviates), the same for the same ``seed``."""
    g = torch.Generator().manual_seed(int(seed) * 1000003 + 29)
    q = torch.randn(count, 4, generator=g, dtype=F64)
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        torch.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        torch.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def cosine_directions(normal: torch.Tensor, tangent: torch.Tensor, bitangent: torch.Tensor, d: int,
                      seed: int) -> torch.Tensor:
    """D cosine-weighted stratified directions per vertex ``[V, D, 3]`` (world, unit, float64) over the
    hemisphere of ``normal`` ``[V, 3]`` (frame ``tangent``, ``bitangent`` ``[V, 3]``): Malley's method on
    a Fibonacci lattice (u1 = (i + 1/2)/D, phi = 2 pi frac(i g)), turned about the normal by a seeded
    random angle per vertex. pdf ``cos(theta) / pi``: an integral of ``f cos`` is ``pi/D sum f``."""
    i = torch.arange(d, dtype=F64)
    u1 = (i + 0.5) / d
    phi0 = 2.0 * math.pi * torch.remainder(i * _GOLDEN, 1.0)
    g = torch.Generator().manual_seed(int(seed) * 1000003 + 17)
    rot = 2.0 * math.pi * torch.rand(normal.shape[0], 1, generator=g, dtype=F64)
    phi = phi0[None, :] + rot                                                      # [V, D]
    r = torch.sqrt(u1)[None, :]
    z = torch.sqrt((1.0 - u1).clamp_min(0.0))[None, :]
    x, y = r * torch.cos(phi), r * torch.sin(phi)
    w = x[..., None] * tangent[:, None] + y[..., None] * bitangent[:, None] + z[..., None] * normal[:, None]
    return w / w.norm(dim=-1, keepdim=True)


def sphere_directions(count: int, d: int, seed: int) -> torch.Tensor:
    """D uniform stratified directions over the whole sphere for each of ``count`` vertices
    ``[count, D, 3]`` (world, unit, float64): a Fibonacci sphere (z = 1 - (2i + 1)/D, phi = 2 pi frac(i g))
    turned by a seeded uniform random rotation per vertex (:func:`random_rotations`). pdf ``1 / 4 pi``."""
    i = torch.arange(d, dtype=F64)
    z = 1.0 - (2.0 * i + 1.0) / d
    r = torch.sqrt((1.0 - z * z).clamp_min(0.0))
    phi = 2.0 * math.pi * torch.remainder(i * _GOLDEN, 1.0)
    base = torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], -1)           # [D, 3]
    return torch.einsum("vij,dj->vdi", random_rotations(count, seed), base)


@dataclass(frozen=True, eq=False)
class VertexRays:
    """First hits of D rays from each of V vertices (all ``[V, D]`` unless noted).

    ``directions`` ``[V, D, 3]`` world unit float64; ``escaped`` bool (no hit: the ray sees the
    environment, V = 1); ``face`` int64 global face index (-1 where escaped); ``barycentric``
    ``[V, D, 3]`` float64 (0 where escaped); ``front`` bool (the hit sees its triangle's front side)."""

    directions: torch.Tensor
    escaped: torch.Tensor
    face: torch.Tensor
    barycentric: torch.Tensor
    front: torch.Tensor

    @property
    def count(self) -> int:
        """Rays per vertex D."""
        return int(self.directions.shape[1])


def cast(scene, origins: torch.Tensor, normals: torch.Tensor, directions: torch.Tensor,
         desc: str = "transfer rays", hits: bool = True) -> VertexRays:
    """Cast ``directions`` ``[V, D, 3]`` from ``origins`` ``[V, 3]`` (each lifted by :func:`ray_offset` along
    its unit normal ``normals`` ``[V, 3]``) through the scene's Embree scene, chunked by vertices with a
    progress bar (shown on a terminal only). ``hits=False`` asks visibility alone (Embree's occlusion
    query, faster); ``face``, ``barycentric`` and ``front`` are then empty ``[V, 0]`` tensors."""
    rays = scene_rays(scene)
    eps = ray_offset(scene)
    v, d = directions.shape[:2]
    start = origins.to(F64) + eps * normals.to(F64)
    per = max(1, RAYS_PER_CHUNK // max(d, 1))
    escaped = torch.zeros(v, d, dtype=torch.bool)
    if hits:
        a = SceneArrays.of(scene)
        face = torch.full((v, d), -1, dtype=torch.int64)
        bary = torch.zeros(v, d, 3, dtype=F64)
        front = torch.zeros(v, d, dtype=torch.bool)
    from tqdm import tqdm
    for lo in tqdm(range(0, v, per), desc=desc, unit="chunk", leave=False, disable=None):
        hi = min(v, lo + per)
        o = start[lo:hi, None, :].expand(-1, d, -1).reshape(-1, 3)
        w = directions[lo:hi].reshape(-1, 3)
        if not hits:
            escaped[lo:hi] = ~rays.occluded(o, w, float("inf")).reshape(hi - lo, d)
            continue
        h = rays.intersect(o, w)
        f = torch.where(h.hit, a.face_offsets[h.instance.clamp_min(0)] + h.triangle.clamp_min(0),
                        torch.full_like(h.triangle, -1))
        escaped[lo:hi] = ~h.hit.reshape(hi - lo, d)
        face[lo:hi] = f.reshape(hi - lo, d)
        bary[lo:hi] = torch.where(h.hit[:, None], h.barycentric, 0.0).reshape(hi - lo, d, 3)
        facing = (a.face_normals[f.clamp_min(0)] * w).sum(-1) < 0
        front[lo:hi] = (h.hit & facing).reshape(hi - lo, d)
    if not hits:
        empty = torch.zeros(v, 0, dtype=torch.int64)
        return VertexRays(directions, escaped, empty, empty.to(F64), empty.bool())
    return VertexRays(directions, escaped, face, bary, front)


def cosine_transfer(normals: torch.Tensor, bands: int) -> torch.Tensor:
    """Unshadowed diffuse transfer ``T_lm = A^_l Y_lm(n)`` ``[V, bands**2]`` (float64, world) at unit
    ``normals`` ``[V, 3]``: the SH projection of ``max(n . w, 0)``, exact (no rays)."""
    a = zonal_convolution_coeffs(bands).to(F64)[band_of_index(bands)]
    return sh_eval(normals.to(F64), bands) * a


def shadowed_transfer(normals: torch.Tensor, rays: VertexRays, bands: int, chunk: int = 4096) -> torch.Tensor:
    """Shadowed diffuse transfer ``T_lm = integral V max(n . w, 0) Y_lm dw`` ``[V, bands**2]`` (float64,
    world): :func:`cosine_transfer` minus ``pi/D sum_d (1 - V_d) Y_lm(w_d)``. ``rays`` must be
    cosine-distributed about ``normals`` (:func:`cosine_directions`)."""
    t = cosine_transfer(normals, bands)
    d = rays.count
    for lo in range(0, t.shape[0], chunk):
        hi = min(t.shape[0], lo + chunk)
        blocked = ~rays.escaped[lo:hi]
        if not bool(blocked.any()):
            continue
        y = sh_eval(rays.directions[lo:hi][blocked], bands)                      # [K, L^2]
        owner = blocked.nonzero()[:, 0]
        occ = torch.zeros(hi - lo, bands * bands, dtype=F64).index_add_(0, owner, y)
        t[lo:hi] -= (math.pi / d) * occ
    return t


def gather(scene, rays: VertexRays, values: torch.Tensor, chunk: int = 2048) -> torch.Tensor:
    """The cosine-weighted average of per-vertex ``values`` ``[V, C]`` seen along each vertex's rays:
    ``1/D sum_d [front hit] values(q_d)`` ``[V, C]`` (float64), ``values(q)`` interpolated over the hit
    triangle with the hit's barycentrics. With cosine-distributed rays this is ``1/pi integral
    (1 - V) values(q(w)) max(n . w, 0) dw``: a Lambertian bounce without its albedo."""
    faces = SceneArrays.of(scene).faces
    values = values.to(F64)
    out = torch.zeros(rays.escaped.shape[0], values.shape[1], dtype=F64)
    d = rays.count
    for lo in range(0, out.shape[0], chunk):
        hi = min(out.shape[0], lo + chunk)
        sel = rays.front[lo:hi]
        if not bool(sel.any()):
            continue
        owner = sel.nonzero()[:, 0]
        corners = faces[rays.face[lo:hi][sel]]                                  # [K, 3]
        b = rays.barycentric[lo:hi][sel]                                        # [K, 3]
        seen = (values[corners] * b[..., None]).sum(1)                          # [K, C]
        out[lo:hi] = torch.zeros(hi - lo, values.shape[1], dtype=F64).index_add_(0, owner, seen)
    return out / d


def interreflect(scene, rays: VertexRays, direct: torch.Tensor, albedo: torch.Tensor, bounces: int) -> torch.Tensor:
    """[71]'s interreflected transfer: the sum of ``bounces`` Lambertian bounces of ``direct``.

    Args:
        direct: ``[V, K, 3]`` per-vertex outgoing transfer of the direct light ``R^0 = rho/pi T``
            (K SH coefficients, three colour channels), float64.
        albedo: ``[V, 3]`` Lambertian albedo ``rho`` at the vertices.
        bounces: 1 or more.

    Returns:
        ``[V, K, 3]``: ``R^1 + ... + R^bounces`` (the direct part not included), with
        ``R^{b+1} = rho * gather(R^b)`` (:func:`gather`; cosine-distributed ``rays``).
    """
    v, k, c = direct.shape
    cur = direct.to(F64)
    total = torch.zeros_like(cur)
    for _ in range(int(bounces)):
        cur = gather(scene, rays, cur.reshape(v, k * c)).reshape(v, k, c) * albedo.to(F64)[:, None, :]
        total = total + cur
    return total


def visible_pairs(scene, origins: torch.Tensor, normals: torch.Tensor, vertex: torch.Tensor,
                  directions: torch.Tensor, eps: float | None = None) -> torch.Tensor:
    """Visibility of one ray per (vertex, direction) pair, for transfers whose rays per vertex differ in
    number (e.g. only the cube-map texels above each vertex's horizon, ``wavelet_shadows``).

    Args:
        origins, normals: ``[V, 3]`` vertex positions and unit normals (world); each ray starts
            :func:`ray_offset` above its vertex along the normal, as in :func:`cast`.
        vertex: ``[M]`` int64, the vertex of each ray.
        directions: ``[M, 3]`` world unit directions.
        eps: the offset, :func:`ray_offset` unless given (a caller that loops passes it once).

    Returns:
        ``[M]`` bool, True where the ray escapes to the environment (Embree's occlusion query, in
        chunks of :data:`RAYS_PER_CHUNK`; no progress bar: the caller's loop has one).
    """
    rays = scene_rays(scene)
    eps = ray_offset(scene) if eps is None else float(eps)
    m = int(vertex.shape[0])
    out = torch.zeros(m, dtype=torch.bool)
    for lo in range(0, m, RAYS_PER_CHUNK):
        hi = min(m, lo + RAYS_PER_CHUNK)
        v = vertex[lo:hi]
        o = origins[v].to(F64) + eps * normals[v].to(F64)
        out[lo:hi] = ~rays.occluded(o, directions[lo:hi].to(F64), float("inf"))
    return out


def hemisphere_directions(normal: torch.Tensor, tangent: torch.Tensor, bitangent: torch.Tensor, d: int,
                          seed: int) -> torch.Tensor:
    """D uniformly distributed stratified directions per vertex ``[V, D, 3]`` (world, unit, float64) over
    the hemisphere of ``normal`` ``[V, 3]`` (frame ``tangent``, ``bitangent`` ``[V, 3]``): a Fibonacci
    lattice on the hemisphere (cos theta = (i + 1/2)/D, phi = 2 pi frac(i g)), turned about the normal
    by a seeded random angle per vertex (as :func:`cosine_directions`, with its own seed stream). pdf
    ``1 / 2 pi``: an integral over the hemisphere is ``2 pi / D sum f``. For the glossy transfer
    matrices of ``prt_glossy`` (survey §7.5.1 [71]), whose integrand carries no cosine."""
    i = torch.arange(d, dtype=F64)
    z = ((i + 0.5) / d)[None, :]
    phi0 = 2.0 * math.pi * torch.remainder(i * _GOLDEN, 1.0)
    g = torch.Generator().manual_seed(int(seed) * 1000003 + 41)
    rot = 2.0 * math.pi * torch.rand(normal.shape[0], 1, generator=g, dtype=F64)
    phi = phi0[None, :] + rot                                                      # [V, D]
    r = torch.sqrt((1.0 - z * z).clamp_min(0.0))
    x, y = r * torch.cos(phi), r * torch.sin(phi)
    w = x[..., None] * tangent[:, None] + y[..., None] * bitangent[:, None] + z[..., None] * normal[:, None]
    return w / w.norm(dim=-1, keepdim=True)
