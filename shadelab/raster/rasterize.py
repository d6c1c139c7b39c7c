"""Rasterisation into exact G-buffers: pyrender's visibility buffer, then float64 barycentrics in torch.

``rasterize(scene, width, height) -> GBuffer``, batched over the scene's cameras.

1. pyrender over OSMesa renders, per camera, the id of the triangle covering each pixel centre
   (:mod:`shadelab.raster.gl`).
2. torch intersects each foreground pixel's centre ray (:mod:`shadelab.geometry.camera`) with the plane of that
   triangle in float64 (Moller-Trumbore): the barycentrics, and the distance along the ray, are exact
   to float64 for that triangle. At triangle edges GL's fixed-point rasteriser may pick the neighbour
   of the triangle a float64 ray test would pick; the barycentrics then fall a hair outside [0, 1] and
   are kept as they are, so the position stays exactly on the pixel's ray.
3. :meth:`GBuffer.assemble` turns the ids and hits into a :class:`~shadelab.raster.gbuffer.GBuffer`,
   whose channels are derived on first access only.
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.geometry.frames import F64
from shadelab.geometry.rays import moller_trumbore
from shadelab.raster import gl as _gl
from shadelab.raster.gbuffer import GBuffer
from shadelab.raster.surface import SceneArrays
from shadelab.scene import Scene

__all__ = ["rasterize"]


def _near_far(scene: Scene, probe: int = 65) -> list[tuple[float, float]]:
    """Per camera, (near, far) clip distances that keep the 24-bit depth buffer precise.

    The depth buffer's resolution at distance z is about z^2 / (near 2^24), so near must be as large as
    the scene allows: 0.8 of the smallest depth any visible surface can have, the smaller of the
    in-frustum vertices' depths and of the first hits of a ``probe`` x ``probe`` grid of rays spanning
    the image to its borders (a surface entering the frustum from outside reaches its least depth on
    the border or at a vertex). Far encloses the scene's bounding sphere.
    """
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
    return out


def _resolve_edges(arrays: SceneArrays, gid: torch.Tensor, origins: torch.Tensor,
                   dirs: torch.Tensor, tol: float = 1e-9):
    """Make the visibility buffer exact at triangle edges and silhouettes.

    GL snaps vertices to a fixed-point grid, so near an edge it may give a pixel to the neighbour of
    the triangle its float64 ray actually hits, cover a pixel whose ray misses, miss one whose ray
    hits, or lose a sliver at a silhouette to what lies behind it. Suspect pixels are re-decided by
    float64 ray tests against candidate triangles, the front-most candidate containing the ray
    winning (none: background):

    - a foreground pixel whose float64 barycentrics fall outside GL's triangle;
    - a pixel at a depth discontinuity (a neighbour more than 2 % nearer or farther, or background)
      and a background pixel next to the foreground.

    The candidates are the triangles of the pixel's 3x3 neighbourhood and every triangle sharing a
    corner with one of them (a silhouette's sliver that no pixel centre got is next to one that did).

    ``gid``: global face id per pixel ``[B, H, W]`` (-1 background); ``dirs`` ``[B, H, W, 3]``. Returns
    the corrected ids and, for their foreground pixels in flat order, the float64 ray distances ``[N]``
    and barycentrics ``[N, 3]`` (computed here anyway, so the G-buffer need not compute them again).
    """
    b, h, w = gid.shape
    flat = gid.reshape(-1)
    d = dirs.reshape(-1, 3)
    pix_batch = torch.arange(b).repeat_interleave(h * w)
    fg = flat >= 0
    idx = fg.nonzero().squeeze(1)
    t_own, bary_own = moller_trumbore(origins[pix_batch[idx]], d[idx], arrays.vertices[arrays.faces[flat[idx]]])
    inside = torch.ones_like(fg)
    inside[idx] = bary_own.min(-1).values >= -tol
    # depth discontinuities and the background's rim, from float32 max/min pools (background = far)
    depth = torch.full((b * h * w,), 1e30, dtype=torch.float32)
    depth[idx] = t_own.float()
    img = depth.reshape(b, 1, h, w)
    pool = torch.nn.functional.max_pool2d
    far = pool(torch.nn.functional.pad(img, (1, 1, 1, 1), value=1e30), 3, stride=1)
    near = -pool(torch.nn.functional.pad(-img, (1, 1, 1, 1), value=-1e30), 3, stride=1)
    dflat = depth
    jump = ((far.reshape(-1) > 1.02 * dflat) | (near.reshape(-1) < 0.98 * dflat)) & fg
    rim = ~fg & (near.reshape(-1) < 1e29)
    suspect = (fg & ~inside) | jump | rim
    s = suspect.nonzero().squeeze(1)
    if s.numel() == 0:
        return gid, t_own, bary_own
    # the 3x3 neighbourhood's ids of each suspect (-1 outside the image)
    row, col = (s % (h * w)) // w, s % w
    dr = torch.tensor([-1, -1, -1, 0, 0, 0, 1, 1, 1])
    dc = torch.tensor([-1, 0, 1, -1, 0, 1, -1, 0, 1])
    rr, cc = row[:, None] + dr, col[:, None] + dc
    inb = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    nb_index = (s - s % (h * w))[:, None] + rr.clamp(0, h - 1) * w + cc.clamp(0, w - 1)
    nbs = torch.where(inb, flat[nb_index], -1)                                    # [S, 9]
    corner_w, ptr, vfaces = arrays.vertex_faces
    # (suspect, neighbour face) -> (suspect, welded corner), deduplicated -> (suspect, candidate face)
    pair_s, pair_k = (nbs >= 0).nonzero(as_tuple=True)
    sw_s = pair_s.repeat_interleave(3)
    sw_w = corner_w[nbs[pair_s, pair_k]].reshape(-1)
    key = torch.unique(sw_s * (int(ptr.numel()) + 1) + sw_w)
    sw_s, sw_w = key // (int(ptr.numel()) + 1), key % (int(ptr.numel()) + 1)
    counts = ptr[sw_w + 1] - ptr[sw_w]
    cand_s = sw_s.repeat_interleave(counts)
    within = torch.arange(int(counts.sum())) - (counts.cumsum(0) - counts).repeat_interleave(counts)
    cand_f = vfaces[ptr[sw_w].repeat_interleave(counts) + within]
    key = torch.unique(cand_s * arrays.faces.shape[0] + cand_f)
    cand_s, cand_f = key // arrays.faces.shape[0], key % arrays.faces.shape[0]
    pix = s[cand_s]
    t, bary = moller_trumbore(origins[pix_batch[pix]], d[pix], arrays.vertices[arrays.faces[cand_f]])
    ok = (bary.min(-1).values >= -tol) & (t > 0)
    t = torch.where(ok, t, torch.full_like(t, float("inf")))
    best = torch.full((s.numel(),), float("inf"), dtype=F64).scatter_reduce(0, cand_s, t, "amin")
    win = (ok & (t == best[cand_s])).nonzero().squeeze(1)
    # one winner per suspect: candidates are sorted by (suspect, face), so on an exact tie the
    # smallest face id wins, deterministically
    ws = cand_s[win]
    first = torch.ones_like(ws, dtype=torch.bool)
    first[1:] = ws[1:] != ws[:-1]
    win = win[first]
    choice = torch.full((s.numel(),), -1, dtype=torch.int64)
    choice[cand_s[win]] = cand_f[win]
    win_t = torch.zeros(s.numel(), dtype=F64)
    win_b = torch.zeros(s.numel(), 3, dtype=F64)
    win_t[cand_s[win]] = t[win]
    win_b[cand_s[win]] = bary[win]
    out = flat.clone()
    out[s] = choice
    # distances and barycentrics of the final foreground, in its flat order
    t_all = torch.zeros(b * h * w, dtype=F64)
    b_all = torch.zeros(b * h * w, 3, dtype=F64)
    t_all[idx], b_all[idx] = t_own, bary_own
    t_all[s], b_all[s] = win_t, win_b
    final = (out >= 0).nonzero().squeeze(1)
    return out.reshape(b, h, w), t_all[final], b_all[final]


def rasterize(scene: Scene, width: int, height: int, dtype: torch.dtype = torch.float32) -> GBuffer:
    """Rasterise ``scene`` from each of its cameras into a :class:`GBuffer` of ``[B, H, W]`` pixels."""
    if int(width) <= 0 or int(height) <= 0:
        raise ValueError(f"image size must be positive, got [{width}, {height}]")
    width, height = int(width), int(height)
    meshes = [(o.mesh.vertices.numpy(), o.mesh.faces.numpy()) for o in scene.objects]
    poses = [c.world_from_camera().numpy() for c in scene.cameras]
    yfovs = [float(np.radians(c.fov_deg)) for c in scene.cameras]
    ids = torch.from_numpy(_gl.renderer().visibility(meshes, poses, yfovs, width, height, _near_far(scene)))
    arrays = SceneArrays.of(scene)
    origins = torch.stack([c.origin() for c in scene.cameras])
    dirs = torch.stack([c.ray_directions(width, height) for c in scene.cameras])
    gid, t, bary = _resolve_edges(arrays, ids - 1, origins, dirs)
    return GBuffer.assemble(scene, width, height, gid, dtype, arrays, hits=(t, bary))
