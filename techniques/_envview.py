"""Private helpers of the "envview" family (configs/sweeps/envmap_envview.yaml: ``cabral_rsibr``,
``latta_kolb``): the 4D environment map of the survey's Eq. 29, sampled at sparse view directions, and
the lookups both techniques need.

Why not ``techniques/_envspec.py``: that module (group "envspec") prefilters radially symmetric
kernels into the four parameterisations. Eq. 29 is not a radially symmetric kernel: the integrand is the
scene's own BRDF at a fixed (view, normal) configuration, f_r(l, v; n) (n.l)+, so the prefilter here
is a different sum. Its cost trick (isotropy, the ``t*`` of Eq. 29):

* every stored view v_k gets a right-handed frame ``F_k = [t_k, b_k, v_k]`` (columns; world = F_k
  local), its tangent chosen arbitrarily (Eq. 29's t*, allowed because the BRDF is isotropic);
* a view's map is an OpenGL sphere map in that frame (Cabral et al.'s parameterisation): texel
  (row, col) has image position x = 2 (col + 1/2) / M - 1, y = 1 - 2 (row + 1/2) / M and the local
  normal n = (x, y, sqrt(1 - x^2 - y^2)) (radius clipped to ``RHO_MAX`` outside the disc, so that
  bilinear lookups at the rim read rim values); the local view is +z for every view;
* hence the BRDF weight of a light direction given *in the view frame* is the same for every view:
  ``W[t, j] = f_r(l_j, z; n_t) (n_t . l_j)+`` on a fixed lat-long quadrature grid ``l_j`` about +z
  is computed once per material, and each view only needs the environment's power ``E_k[j]``
  (radiance times solid angle) per grid cell *in its own frame*;
* ``E_k`` is exact in energy: every texel of the environment (Mitsuba layout, power = texel value
  times its exact bilinear integration weight, ``EnvMap.integration_weights``) is splatted into the
  grid cell of its direction rotated into the view frame (nearest cell); the only approximation is
  that the BRDF is evaluated at the cell centre (cells of 180/grid_h degrees, small against the
  lobes this group is scored on; a mirror is not served);
* ``L_tab[k, t] = sum_j W[t, j] E_k[j]``: one matrix product per channel.

Cost: (M^2 x J) BRDF evaluations per material plus (K x env texels) splats plus a (K x M^2 x J)
product, instead of K x M^2 x env texels BRDF evaluations.

Directions are unit, world frame, float64 unless said otherwise.
"""

from __future__ import annotations

import math

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf import texture
from shadelab.geometry.frames import tangent_frame
from shadelab.lighting.envmap import cube_coords

from .common import environment_reason
from .registry import FRAME_CHANNELS, Technique

F64 = torch.float64
RHO_MAX = 0.9995          # sphere-map radius clip: n . v >= 0.0316 at the rim texels
GEODESIC_COUNTS = (12, 42, 162, 642, 2562)


# ------------------------------------------------------------------------------ view sphere

def geodesic_sphere(count: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The subdivided icosahedron with ``count`` vertices (12, 42, 162, 642, 2562: each level
    splits every triangle in four, so the vertex sets are nested).

    Returns:
        ``(vertices [K, 3] float64 unit, faces [F, 3] long)``, faces counter-clockwise seen from
        outside.
    """
    if count not in GEODESIC_COUNTS:
        raise ValueError(f"a geodesic view sphere has one of {GEODESIC_COUNTS} vertices, not {count}")
    p = (1 + math.sqrt(5)) / 2
    v = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p), (0, 1, -p),
         (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
         (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [torch.tensor(x, dtype=F64) / math.sqrt(1 + p * p) for x in v]
    faces = list(f)
    while len(verts) < count:
        mid: dict[tuple[int, int], int] = {}

        def middle(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = verts[a] + verts[b]
                verts.append(m / m.norm())
                mid[key] = len(verts) - 1
            return mid[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return torch.stack(verts), torch.tensor(faces, dtype=torch.long)


def view_frames(views: torch.Tensor) -> torch.Tensor:
    """``[K, 3]`` unit views -> ``[K, 3, 3]`` frames, columns (t, b, v), right-handed (b = v x t);
    the tangent is the projection of world +Y's neighbour (an arbitrary t*, Eq. 29)."""
    seed = torch.tensor([0.3, 1.0, 0.2], dtype=F64).expand_as(views)
    t, b = tangent_frame(views, seed / seed.norm(dim=-1, keepdim=True))
    return torch.stack([t, b, views], dim=-1)


def triangle_inverses(views: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """``[F, 3, 3]`` inverses of the matrices whose columns are each face's three vertices."""
    m = views[faces].transpose(1, 2)                                 # [F, 3 (xyz), 3 (vertex)]
    return torch.linalg.inv(m)


def vertex_faces(faces: torch.Tensor, count: int) -> torch.Tensor:
    """``[K, 6]`` the faces around each vertex (a geodesic vertex has 5 or 6; padded by repeating)."""
    lists: list[list[int]] = [[] for _ in range(count)]
    for f, tri in enumerate(faces.tolist()):
        for v in tri:
            lists[v].append(f)
    return torch.tensor([(x + x * 6)[:6] for x in lists], dtype=torch.long)


def blend_weights(v: torch.Tensor, faces: torch.Tensor, inverses: torch.Tensor, views: torch.Tensor | None = None,
                  adjacency: torch.Tensor | None = None, chunk: int = 4096) -> tuple[torch.Tensor, torch.Tensor]:
    """The three stored views to blend for each view direction, and their barycentric weights.

    The spherical triangle that holds ``v`` is searched among the faces around the nearest stored
    view (``views`` and ``adjacency`` from :func:`vertex_faces` given), and among all faces for the
    directions where none of those holds it (or when they are not given); the weights are the
    barycentric coordinates of the point where the ray along ``v`` meets that triangle's plane
    (gnomonic barycentrics: continuous across edges, 1 at a vertex, linear along edges).

    Args:
        v: ``[N, 3]`` unit view directions (world), float32 or float64 (other dtypes: float64).
        faces: ``[F, 3]``; inverses: ``[F, 3, 3]`` from :func:`triangle_inverses`.
        views: ``[K, 3]``; adjacency: ``[K, 6]`` (optional, for speed).

    Returns:
        ``(index [N, 3] long into the views, weights [N, 3] in v's dtype, >= 0, summing to 1)``.

    The candidate faces' barycentrics are one gather of the nearest view's six inverses (stored
    component-major, ``[K, 3, 18]``) and three products, computed in ``v``'s dtype; a face holds ``v``
    where its smallest coordinate is at least -1e-12 (float64) or -5e-7 (float32, a few roundings).
    """
    dtype = v.dtype if v.dtype in (torch.float32, F64) else F64
    v = v.to(dtype)
    inverses = inverses.to(dtype)
    n = v.shape[0]
    best = torch.full((n,), -1, dtype=torch.long)
    if views is not None and adjacency is not None and n:
        near = (v @ views.to(dtype).T).argmax(-1)
        k = adjacency.shape[0]
        rows = inverses[adjacency].permute(0, 3, 1, 2).reshape(k, 3 * 18)        # [K, j, (face, i)]
        g = rows.index_select(0, near).view(n, 3, 18)
        lam = g[:, 0] * v[:, 0:1]
        lam.add_(g[:, 1] * v[:, 1:2]).add_(g[:, 2] * v[:, 2:3])                  # [N, 6 * 3]
        score = lam.view(n, 6, 3).min(-1).values
        top = score.argmax(-1, keepdim=True)
        ok = score.gather(1, top)[:, 0] >= (-1e-12 if dtype == F64 else -5e-7)
        best = torch.where(ok, adjacency.index_select(0, near).gather(1, top)[:, 0], best)
    rest = (best < 0).nonzero().squeeze(1)
    for s in range(0, rest.numel(), chunk):
        sel = rest[s:s + chunk]
        lam = torch.einsum("fij,nj->nfi", inverses, v[sel])           # [n, F, 3]
        best[sel] = lam.min(-1).values.argmax(-1)                     # the face whose min coordinate is largest
    g = inverses.reshape(-1, 9).index_select(0, best).view(n, 3, 3)
    w = g[..., 0] * v[:, 0:1]
    w = w.add_(g[..., 1] * v[:, 1:2]).add_(g[..., 2] * v[:, 2:3]).clamp_min_(0.0)
    w = w / w.sum(-1, keepdim=True).clamp_min(1e-300 if dtype == F64 else torch.finfo(dtype).tiny)
    return faces.index_select(0, best), w


# ------------------------------------------------------------------------------ sphere maps

def sphere_map_normals(resolution: int) -> torch.Tensor:
    """``[M, M, 3]`` float64 local normals (z = the view) of the sphere-map texel centres, radius
    clipped to :data:`RHO_MAX`."""
    c = (torch.arange(resolution, dtype=F64) + 0.5) * (2.0 / resolution) - 1.0
    y, x = torch.meshgrid(-c, c, indexing="ij")                      # row 0 at the top (y = +1)
    rho = torch.sqrt(x * x + y * y)
    f = torch.where(rho > RHO_MAX, RHO_MAX / rho.clamp_min(1e-300), torch.ones_like(rho))
    x, y = x * f, y * f
    return torch.stack([x, y, torch.sqrt((1 - x * x - y * y).clamp_min(0.0))], dim=-1)


def sphere_map_bilinear(images: torch.Tensor, index: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup (clamped to the edge texels; :func:`shadelab.brdf.texture.sample_2d`) in ``images[index]``.

    Args:
        images: ``[K, M, M, C]``; index: ``[N]`` long; xy: ``[N, 2]`` sphere-map coordinates (the
            local normal's x, y; x to the right, y up).

    Returns:
        ``[N, C]`` in the images' dtype (computed in it).
    """
    r = images.shape[1]
    xy = xy.to(images.dtype)
    col = texture.texel_coordinate(xy[:, 0], r, -1.0, 1.0)
    row = texture.texel_coordinate(-xy[:, 1], r, -1.0, 1.0)                  # row 0 at the top (y = +1)
    return texture.sample_2d(images, col, row, layer=index)


def reflection_xy(r_local: torch.Tensor) -> torch.Tensor:
    """Sphere-map coordinates of local reflection directions ``[N, 3]`` (the normal n = unit(r + z)
    that mirrors the view +z into r): ``[N, 2]``."""
    h = r_local + torch.tensor([0.0, 0.0, 1.0], dtype=r_local.dtype)
    h = h / h.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return h[:, :2]


# ------------------------------------------------------------------------------ environment

def grid_directions(width: int, height: int) -> torch.Tensor:
    """``[height * width, 3]`` float64 local cell-centre directions of a lat-long grid about +z
    (theta from +z in ``height`` rows, phi in ``width`` columns)."""
    th = (torch.arange(height, dtype=F64) + 0.5) * (math.pi / height)
    ph = (torch.arange(width, dtype=F64) + 0.5) * (2 * math.pi / width)
    th, ph = torch.meshgrid(th, ph, indexing="ij")
    s = torch.sin(th)
    return torch.stack([s * torch.cos(ph), s * torch.sin(ph), torch.cos(th)], dim=-1).reshape(-1, 3)


def splat_environment(env, frames: torch.Tensor, width: int, height: int, chunk: int = 8) -> torch.Tensor:
    """The environment's power per grid cell in each view frame.

    Args:
        env: an EnvMap (world frame via its rotation).
        frames: ``[K, 3, 3]`` view frames (columns t, b, v).
        width, height: the quadrature grid (:func:`grid_directions`).

    Returns:
        ``[K, height * width, 3]`` float64: the sum of radiance x solid angle of the texels whose
        direction falls in each cell (exactly the map's integral in total).
    """
    dirs = env.texel_directions().to(F64).reshape(-1, 3)
    power = (env.latlong.to(F64) * env.integration_weights().to(F64)[..., None]).reshape(-1, 3)
    keep = power.sum(-1) > 0
    dirs, power = dirs[keep], power[keep]
    k = frames.shape[0]
    out = torch.zeros(k, height * width, 3, dtype=F64)
    for s in range(0, k, chunk):
        loc = torch.einsum("tc,kcj->ktj", dirs, frames[s:s + chunk])  # [k, T, 3] local
        th = torch.acos(loc[..., 2].clamp(-1.0, 1.0))
        ph = torch.remainder(torch.atan2(loc[..., 1], loc[..., 0]), 2 * math.pi)
        row = torch.floor(th * (height / math.pi)).long().clamp(0, height - 1)
        col = torch.floor(ph * (width / (2 * math.pi))).long().clamp(0, width - 1)
        cell = row * width + col                                      # [k, T]
        kk = cell.shape[0]
        flat = (cell + torch.arange(kk)[:, None] * (height * width)).reshape(-1)
        acc = torch.zeros(kk * height * width, 3, dtype=F64)
        acc.index_add_(0, flat, power.expand(kk, -1, -1).reshape(-1, 3))
        out[s:s + kk] = acc.reshape(kk, height * width, 3)
    return out


def material_brdf(material):
    return brdf_module.get(material.model)


def brdf_weights(material, normals: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """``W[t, j, c] = f_r(l_j, z; n_t) (n_t . l_j)+`` for the view +z (local view frame).

    Args:
        material: a scene Material (untextured).
        normals: ``[T, 3]`` local unit normals (z = view); grid: ``[J, 3]`` local light directions.

    Returns:
        ``[T, J, 3]`` float64.
    """
    model = material_brdf(material)
    t_, j_ = normals.shape[0], grid.shape[0]
    seed = torch.tensor([1.0, 0.0, 0.0], dtype=F64).expand(t_, 3)
    tt, bb = tangent_frame(normals, seed)
    view = torch.tensor([0.0, 0.0, 1.0], dtype=F64)
    wo_l = torch.stack([tt[:, 2], bb[:, 2], normals[:, 2]], dim=-1)              # view in each normal frame
    wi_l = torch.stack([grid @ tt.T, grid @ bb.T, grid @ normals.T], dim=-1)     # [J, T, 3]
    wi_l = wi_l.transpose(0, 1).reshape(-1, 3)
    wo_rep = wo_l[:, None, :].expand(t_, j_, 3).reshape(-1, 3)
    params = material.params_at(None, t_ * j_, F64)
    f = model.eval(wi_l, wo_rep, params)
    lit = (wi_l[:, 2] > 0)[:, None]
    del view
    return torch.where(lit, f, 0.0).reshape(t_, j_, 3)


def tabulate(material, env, views: torch.Tensor, resolution: int, grid: tuple[int, int],
             chunk_texels: int = 64) -> torch.Tensor:
    """Eq. 29 at the stored views: ``L_tab[k, row, col, c]`` for the sphere-map texels of each view.

    Args:
        material: untextured scene Material; env: EnvMap; views: ``[K, 3]`` unit (world).
        resolution: M (sphere map side); grid: (width, height) of the quadrature grid.

    Returns:
        ``[K, M, M, 3]`` float64 outgoing radiance towards v_k from a surface with normal
        ``F_k n_texel``.
    """
    frames = view_frames(views)
    gw, gh = grid
    e = splat_environment(env, frames, gw, gh)                        # [K, J, 3]
    normals = sphere_map_normals(resolution).reshape(-1, 3)
    dirs = grid_directions(gw, gh)
    out = torch.zeros(views.shape[0], normals.shape[0], 3, dtype=F64)
    for s in range(0, normals.shape[0], chunk_texels):
        w = brdf_weights(material, normals[s:s + chunk_texels], dirs)  # [t, J, 3]
        out[:, s:s + chunk_texels] = torch.einsum("tjc,kjc->ktc", w, e)
    return out.reshape(views.shape[0], resolution, resolution, 3)


# ------------------------------------------------------------------------------ scene checks

class ViewDependentEnvMap(Technique):
    """What the view-dependent environment maps (``cabral_rsibr``, ``latta_kolb``) declare alike: Eq. 29's
    4D map of an arbitrary isotropic BRDF under the environment, built from the materials and the
    lights, looked up by the pixel's frame. Not registered; each technique adds its survey row,
    parameters, knob and kernel."""

    capabilities = frozenset({"isotropic"})
    reads = frozenset({"materials", "lights"})
    needs = FRAME_CHANNELS

    def supports(self, scene) -> str | None:
        return envview_support(scene)


def envview_support(scene) -> str | None:
    """The reason the envview techniques cannot serve ``scene``, or None."""
    reason = environment_reason(scene, alone=True)
    if reason:
        return reason
    for i, obj in enumerate(scene.objects):
        mat = obj.material
        model = material_brdf(mat)
        if model.is_delta:
            return f"object {i}: {mat.model} is a delta BRDF (Eq. 29 needs a finite BRDF to integrate)"
        if mat.is_textured:
            return f"object {i}: textured {mat.model} material (shift-variant); needs one BRDF per object"
        params = mat.params_at(None, 1, F64)
        iso = model.flags(params, torch.zeros(1, 3, dtype=F64))["isotropic"]
        if not bool(iso.all()):
            return f"object {i}: {mat.model} with these parameters is not isotropic"
    return None


# ------------------------------------------------------------------------------ cube maps

def cube_bilinear_taps(dirs: torch.Tensor, resolution: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The four texels and weights of :func:`shadelab.lighting.envmap.cube_lookup` (bilinear within a face,
    clamped to its edge texels; :func:`shadelab.brdf.texture.bilinear_taps`) for world directions ``[N, 3]``.

    Returns:
        ``(flat texel index [N, 4] into [6 * R * R], weights [N, 4] float64)``.
    """
    r = resolution
    face, st = cube_coords(dirs)
    x, y = texture.texel_coordinate(st[..., 0], r), texture.texel_coordinate(st[..., 1], r)
    idx, w = texture.bilinear_taps(x, y, r, r)
    return idx + (face * (r * r))[..., None], w
