"""Rasterisation into exact G-buffers: pyrender's visibility buffer, then float64 barycentrics in torch.

``rasterize(scene, width, height) -> GBuffer``, batched over the scene's cameras (the survey's
deferred shading, Kautz 2003 §2: a G-buffer of exact surface samples, one per pixel centre).

1. pyrender over OSMesa renders, per camera, the id of the triangle covering each pixel centre
   (:mod:`shadelab.raster.gl`).
2. torch intersects each foreground pixel's centre ray (:mod:`shadelab.geometry.camera`) with the plane of that
   triangle in float64, Moller-Trumbore's terms as three affine forms per (camera, triangle) over the
   image plane (:class:`~shadelab.raster.primary.PrimaryRays`): the barycentrics, and the distance
   along the ray, are exact to float64 for that triangle.
3. GL's fixed-point rasteriser may give a pixel at an edge or a silhouette to another triangle than
   the float64 ray hits (or cover a pixel the ray misses, or miss one it hits): only the pixels that
   can be wrong (outside their own triangle, at a depth discontinuity, on the background's rim) are
   re-decided against candidate triangles (:func:`_resolve_edges`).
4. :meth:`GBuffer.from_hits` keeps the foreground's faces and hits; every channel, and the
   ``[B, H, W]`` id and barycentric images, are derived on first access only.
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.raster import gl as _gl
from shadelab.raster.gbuffer import GBuffer
from shadelab.raster.primary import PrimaryRays
from shadelab.raster.surface import SceneArrays
from shadelab.scene import Scene

__all__ = ["rasterize"]


def _near_far(scene: Scene, probe: int = 65) -> list[tuple[float, float]]:
    """Per camera, (near, far) clip distances that keep the 24-bit depth buffer precise.

    The depth buffer's resolution at distance z is about z^2 / (near 2^24), so near must be as large as
    the scene allows: 0.8 of the smallest depth any visible surface can have, the smaller of the
    in-frustum vertices' depths and of the first hits of a ``probe`` x ``probe`` grid of rays spanning
    the image to its borders (a surface entering the frustum from outside reaches its least depth on
    the border or at a vertex). Far encloses the scene's bounding sphere. Computed once per Scene
    object (it builds an Embree scene for the probes) and kept on it.
    """
    cached = scene.__dict__.get("_near_far")
    if cached is not None and cached[0] == probe:
        return cached[1]                           # once per Scene object, like its SceneArrays
    from shadelab.geometry.frames import F64
    from shadelab.geometry.rays import RayScene

    lo, hi = scene.bounds()
    centre, radius = 0.5 * (lo + hi), 0.5 * float((hi - lo).norm())
    rays = RayScene([o.mesh for o in scene.objects])
    verts = torch.cat([o.mesh.vertices for o in scene.objects])
    out = []
    for cam in scene.cameras:
        dist = float((cam.origin() - centre).norm())
        far = (dist + radius) * 1.1
        right, up, forward = cam.basis()
        rel = verts - cam.origin()
        z = rel @ forward
        t = np.tan(np.radians(cam.fov_deg) / 2.0)
        inside = (z > 0) & ((rel @ up).abs() <= t * z * 1.01) & ((rel @ right).abs() <= t * z * 1.01 * 4.0)
        depths = [float(z[inside].min())] if inside.any() else []
        u = torch.linspace(-1.0, 1.0, probe, dtype=F64)
        yy, xx = torch.meshgrid(u, u, indexing="ij")
        # the grid spans a square frustum as wide as the widest aspect ratio we render (4:1)
        d = (xx.reshape(-1, 1) * t * 4.0) * right + (yy.reshape(-1, 1) * t) * up + forward
        hits = rays.intersect(cam.origin().expand(d.shape[0], 3), d / d.norm(dim=-1, keepdim=True))
        if hits.hit.any():
            depths.append(float((hits.t[hits.hit] / d[hits.hit].norm(dim=-1)).min()))
        near = 0.8 * min(depths) if depths else max(dist - radius, 0.0) * 0.9
        out.append((max(near, 1e-6 * radius, 1e-9), far))
    scene.__dict__["_near_far"] = (probe, out)
    return out


_TOL = 1e-9                # a barycentric below -_TOL is outside its triangle
_NEIGHBOURS = torch.tensor([[-1, -1], [-1, 0], [-1, 1], [0, -1], [0, 0], [0, 1], [1, -1], [1, 0], [1, 1]])


def _pool3(img: torch.Tensor, op) -> torch.Tensor:
    """3x3 max (``op=torch.maximum``) or min pool of ``[B, h + 2, w + 2]`` (padded) to ``[B, h, w]``,
    separably: four elementwise passes instead of ``max_pool2d``'s index-keeping one."""
    r = op(op(img[:, :, :-2], img[:, :, 1:-1]), img[:, :, 2:])
    return op(op(r[:, :-2], r[:, 1:-1]), r[:, 2:])


def _suspects(depth: torch.Tensor, fg_img: torch.Tensor) -> torch.Tensor:
    """Flat indices ``[S]`` (sorted) of the pixels at a depth discontinuity or on the background's rim.

    ``depth`` ``[B, H, W]`` float32 (1e30 on the background), ``fg_img`` its foreground ``[B, H, W]``.
    A foreground pixel is suspect when a 3x3 neighbour is more than 2 % nearer or farther (the image
    border counts as background); a background pixel when a neighbour is foreground. The pools run
    on the foreground's bounding box plus one pixel only (no pixel outside it can be either).
    """
    b, h, w = depth.shape
    rows = fg_img.any(2).any(0).nonzero()
    cols = fg_img.any(1).any(0).nonzero()
    r0, r1 = max(int(rows[0]) - 1, 0), min(int(rows[-1]) + 2, h)
    c0, c1 = max(int(cols[0]) - 1, 0), min(int(cols[-1]) + 2, w)
    img = depth[:, r0:r1, c0:c1]
    pad = torch.nn.functional.pad(img, (1, 1, 1, 1), value=1e30)
    far, near = _pool3(pad, torch.maximum), _pool3(pad, torch.minimum)
    sus = torch.where(fg_img[:, r0:r1, c0:c1], (far > 1.02 * img) | (near < 0.98 * img), near < 1e29)
    cb, cr, cc = sus.nonzero(as_tuple=True)
    return cb * (h * w) + (cr + r0) * w + (cc + c0)


def _inside(u: torch.Tensor, v: torch.Tensor, tol: float = _TOL) -> torch.Tensor:
    """Bool ``[M]``: barycentrics ``(1 - u - v, u, v)`` all at least ``-tol`` (False where non-finite)."""
    return (torch.minimum(torch.minimum(u, v), 1.0 - u - v) >= -tol)


def _unique_rows(ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(row [P], value [P])`` of the distinct positive values of each row of ``ids`` ``[S, K]``."""
    srt = ids.sort(dim=1).values
    keep = srt > 0
    keep[:, 1:] &= srt[:, 1:] != srt[:, :-1]
    row, k = keep.nonzero(as_tuple=True)
    return row, srt[row, k]


def _expand(rptr: torch.Tensor, ring: torch.Tensor, row: torch.Tensor, src: torch.Tensor):
    """CSR expansion: ``(row, face)`` for every face of the rings of faces ``src`` ``[P]``."""
    counts = rptr[src + 1] - rptr[src]
    total = int(counts.sum())
    first = (counts.cumsum(0) - counts).repeat_interleave(counts, output_size=total)
    start = rptr[src].repeat_interleave(counts, output_size=total)
    return row.repeat_interleave(counts, output_size=total), ring[start + torch.arange(total) - first]


def _resolve_edges(arrays: SceneArrays, rays: PrimaryRays, ids: torch.Tensor, tol: float = _TOL):
    """The exact first hit of every pixel centre, from GL's visibility buffer.

    ``ids`` ``[B, H, W]`` int64: GL's front-most global face id + 1 per pixel (0 background). Every
    foreground pixel's ray is intersected with the plane of its GL triangle in float64
    (:class:`PrimaryRays`). GL snaps vertices to a fixed-point grid, so near an edge it may give a
    pixel to the neighbour of the triangle its float64 ray hits, cover a pixel whose ray misses, miss
    one whose ray hits, or lose a sliver at a silhouette to what lies behind it. Suspect pixels are
    re-decided by float64 ray tests against candidate triangles, the front-most candidate containing
    the ray winning (on an exact tie the smallest face id; none: background):

    - a foreground pixel whose float64 barycentrics fall outside GL's triangle (by more than ``tol``);
    - a pixel at a depth discontinuity (a 3x3 neighbour more than 2 % nearer or farther, or
      background) and a background pixel next to the foreground (:func:`_suspects`).

    The candidates (:attr:`SceneArrays.face_rings`: the one-ring of a face, every face sharing a
    welded corner with it) are the faces of the pixel's 3x3 neighbourhood, the one-ring of its own
    GL face (the face across an edge GL misjudged, or across a fold of the surface, shares that edge)
    and the one-rings of the faces of the neighbours more than 2 % nearer than the pixel (all
    foreground neighbours of a background pixel): a silhouette's sliver that no pixel centre got is
    in front, next to a face that a nearer neighbour got; for a pixel outside its GL face, the
    one-rings of all its neighbours' faces.

    Returns ``(mask [B, H, W], fg [N], face [N], t [N], bary [N, 3])``: the final foreground, its flat
    indices (sorted), global faces, float64 distances along the unit rays and barycentrics, every one
    computed by :meth:`PrimaryRays.hits` of its (pixel, face), as :meth:`GBuffer.assemble` would.
    """
    b, h, w = ids.shape
    flat = ids.reshape(-1)
    fg_img = ids > 0
    idx = fg_img.reshape(-1).nonzero().squeeze(1)
    face = torch.index_select(flat, 0, idx) - 1
    cam, x, y = rays.coords(idx)
    t, u, v = rays.hits(cam, x, y, face)
    inside = _inside(u, v, tol)
    if idx.numel() == 0:                                   # nothing in view: no rim either
        return fg_img, idx, face, t, _bary(u, v)
    depth = torch.full((b * h * w,), 1e30, dtype=torch.float32).index_copy_(0, idx, t.float())
    s = _suspects(depth.reshape(b, h, w), fg_img)
    out_side = idx[~inside]
    if out_side.numel():
        s = torch.unique(torch.cat([s, out_side]))
    if s.numel() == 0:
        return fg_img, idx, face, t, _bary(u, v)
    # the 3x3 neighbourhood of each suspect (0: background or outside the image)
    srest = s % (h * w)
    srow = srest // w
    scol = srest - srow * w
    rr, cc = srow[:, None] + _NEIGHBOURS[:, 0], scol[:, None] + _NEIGHBOURS[:, 1]
    inb = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    nb = (s - srest)[:, None] + rr.clamp(0, h - 1) * w + cc.clamp(0, w - 1)
    nbs = torch.where(inb, flat[nb], 0)                                           # [S, 9], id + 1
    own = flat[s]
    nearer = nbs * ((depth[nb] < 0.98 * depth[s][:, None]) | torch.isin(s, out_side)[:, None])
    ring_src = torch.cat([own[:, None], nearer], 1)                               # [S, 10]
    rptr, ring = arrays.face_rings
    direct = torch.where(nearer > 0, 0, nbs)                                      # rings hold their own face
    direct[:, 4] = 0                                                              # the centre: own, a ring source
    d_s, d_f = _unique_rows(direct)
    r_row, r_src = _unique_rows(ring_src)
    r_s, r_f = _expand(rptr, ring, r_row, r_src - 1)
    cand_s, cand_f = torch.cat([d_s, r_s]), torch.cat([d_f - 1, r_f])
    scam, sx, sy = rays.coords(s)
    ct, cu, cv = rays.hits(scam[cand_s], sx[cand_s], sy[cand_s], cand_f)
    ok = _inside(cu, cv, tol) & (ct > 0)
    ct = torch.where(ok, ct, float("inf"))
    best = torch.full((s.numel(),), float("inf"), dtype=ct.dtype).scatter_reduce(0, cand_s, ct, "amin")
    tie = ok & (ct == best[cand_s])
    nface = int(arrays.faces.shape[0])
    choice = torch.full((s.numel(),), nface, dtype=torch.int64).scatter_reduce(0, cand_s[tie], cand_f[tie], "amin")
    hit = choice < nface
    # merge: suspects that were foreground are updated or dropped, the others inserted
    was_fg = own > 0
    pos = torch.searchsorted(idx, s[was_fg])
    upd = hit[was_fg]
    wf = choice[hit]
    wt, wu, wv = rays.hits(scam[hit], sx[hit], sy[hit], wf)
    fg_hit = was_fg[hit]
    at = pos[upd]
    face = face.clone()
    face[at], t[at], u[at], v[at] = wf[fg_hit], wt[fg_hit], wu[fg_hit], wv[fg_hit]
    bary = _bary(u, v)
    mask = fg_img.clone()
    mask.reshape(-1)[s] = hit
    dropped, added = pos[~upd], (~fg_hit).nonzero().squeeze(1)
    if dropped.numel() or added.numel():
        # one gather from [kept own pixels..., added suspects...] into flat (sorted) order
        n_own, n_add = idx.numel(), added.numel()
        keep_n = torch.ones(n_own, dtype=torch.bool)
        keep_n[dropped] = False
        kept = keep_n.nonzero().squeeze(1)
        ai = s[hit][added]
        pa = torch.searchsorted(idx[kept], ai) + torch.arange(n_add)          # places of the added
        order = torch.empty(kept.numel() + n_add, dtype=torch.int64)
        slot = torch.ones(order.numel(), dtype=torch.bool)
        slot[pa] = False
        order[slot] = kept
        order[pa] = n_own + torch.arange(n_add)
        idx = torch.index_select(torch.cat([idx, ai]), 0, order)
        face = torch.index_select(torch.cat([face, wf[added]]), 0, order)
        t = torch.index_select(torch.cat([t, wt[added]]), 0, order)
        bary = torch.index_select(torch.cat([bary, _bary(wu[added], wv[added])]), 0, order)
    return mask, idx, face, t, bary


def _bary(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return torch.stack([1.0 - u - v, u, v], dim=-1)


def rasterize(scene: Scene, width: int, height: int, dtype: torch.dtype = torch.float32) -> GBuffer:
    """Rasterise ``scene`` from each of its cameras into a :class:`GBuffer` of ``[B, H, W]`` pixels."""
    if int(width) <= 0 or int(height) <= 0:
        raise ValueError(f"image size must be positive, got [{width}, {height}]")
    width, height = int(width), int(height)
    ids = _visibility(scene, width, height)
    arrays = SceneArrays.of(scene)
    rays = PrimaryRays.of(scene.cameras, width, height, arrays.vertices, arrays.faces)
    mask, fg, face, t, bary = _resolve_edges(arrays, rays, ids)
    return GBuffer.from_hits(scene, width, height, mask, fg, face, t, bary, dtype, arrays, rays)


def _visibility(scene: Scene, width: int, height: int) -> torch.Tensor:
    """GL's visibility buffer: global face id + 1 per pixel ``[B, H, W]`` int64 (0 background)."""
    meshes = [(o.mesh.vertices.numpy(), o.mesh.faces.numpy()) for o in scene.objects]
    poses = [c.world_from_camera().numpy() for c in scene.cameras]
    yfovs = [float(np.radians(c.fov_deg)) for c in scene.cameras]
    return torch.from_numpy(_gl.renderer().visibility(meshes, poses, yfovs, width, height, _near_far(scene)))
