"""Rasterisation into exact G-buffers: pyrender's visibility buffer, then float64 barycentrics in torch.

``rasterize(scene, width, height) -> GBuffer``, batched over the scene's cameras.

1. pyrender over OSMesa renders, per camera, the id of the triangle covering each pixel centre
   (:mod:`shadelab._gl`).
2. torch intersects each foreground pixel's centre ray (:mod:`shadelab.camera`) with the plane of that
   triangle in float64 (Moller-Trumbore): the barycentrics, and the distance along the ray, are exact
   to float64 for that triangle. At triangle edges GL's fixed-point rasteriser may pick the neighbour
   of the triangle a float64 ray test would pick; the barycentrics then fall a hair outside [0, 1] and
   are kept as they are, so the position stays exactly on the pixel's ray.
3. Every other channel is derived from the meshes on first access only (the ``needs`` of a technique
   decide which are ever computed), and cached.

Channels (all ``[B, H, W, C]``, channel-last, world frame, zero on the background; ``dtype`` float32
unless asked otherwise):

=================== == ====================================================================
position             3 the hit point on the pixel's ray
geometric_normal     3 the triangle's unit normal, on the side of its vertex normals
normal               3 the interpolated vertex normal, renormalised
shading_normal       3 ``normal`` perturbed by the material's height or normal map (= normal without)
tangent              3 the interpolated vertex tangent, orthonormalised against shading_normal
bitangent            3 shading_normal x tangent: (tangent, bitangent, shading_normal) is right-handed
uv                   2 interpolated texture coordinates (0 for meshes without them)
view                 3 unit vector from the surface to the eye
depth                1 distance from the eye along the ray
=================== == ====================================================================

``gb.material(name)`` samples a material parameter at every pixel; ``gb.interpolate(values)``
interpolates per-vertex values with the exact barycentrics (Gouraud); ``gb.pixels()`` compacts the
foreground to ``[N, C]`` with a ``scatter`` back, so kernels never shade the background.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np
import torch

from . import _gl
from .mesh import F64, _unit
from .rays import _moller_trumbore
from .scene import Scene
from .surface import SceneArrays, interpolate, shading_normals, tangent_frame

__all__ = ["rasterize", "GBuffer", "Pixels", "CHANNELS"]

#: Derived channel name -> number of components.
CHANNELS = {"position": 3, "geometric_normal": 3, "normal": 3, "shading_normal": 3, "tangent": 3,
            "bitangent": 3, "uv": 2, "view": 3, "depth": 1}


@dataclass(frozen=True, eq=False)
class Pixels:
    """The foreground of a G-buffer compacted to ``N`` pixels (all cameras together).

    ``index`` ``[N]`` flat indices into ``[B * H * W]``; ``batch`` ``[N]`` the camera of each pixel;
    ``instance`` and ``triangle`` ``[N]``. Channels by attribute or ``px[name]`` are ``[N, C]``.
    """

    gbuffer: "GBuffer"
    index: torch.Tensor
    batch: torch.Tensor
    instance: torch.Tensor
    triangle: torch.Tensor

    @property
    def count(self) -> int:
        return int(self.index.numel())

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.gbuffer._compact(name)

    def __getattr__(self, name: str) -> torch.Tensor:
        if name in CHANNELS:
            return self.gbuffer._compact(name)
        raise AttributeError(name)

    def material(self, name: str) -> torch.Tensor:
        """Material parameter ``name`` per pixel ``[N, C]`` (zeros where an object's model lacks it)."""
        return self.gbuffer._material_compact(name)

    def scatter(self, values: torch.Tensor, fill: float = 0.0) -> torch.Tensor:
        """Put ``[N, C]`` (or ``[N]``) values back into a ``[B, H, W, C]`` (``[B, H, W]``) image."""
        gb = self.gbuffer
        tail = values.shape[1:]
        out = torch.full((gb.batch_size * gb.height * gb.width, *tail), fill, dtype=values.dtype)
        out[self.index] = values
        return out.reshape(gb.batch_size, gb.height, gb.width, *tail)

    def objects(self) -> Iterator[tuple[int, torch.Tensor]]:
        """``(instance id, bool mask [N])`` for each object present in the foreground."""
        for k in torch.unique(self.instance).tolist():
            yield int(k), self.instance == k


@dataclass(frozen=True, eq=False)
class GBuffer:
    """A batched G-buffer (PyTorch3D's ``Fragments`` is the model). See the module docstring.

    Stored: ``mask`` ``[B, H, W]`` bool; ``instance_id``, ``triangle_id`` ``[B, H, W]`` int64 (-1 on the
    background; the triangle index is local to its instance); ``barycentric`` ``[B, H, W, 3]`` float64.
    Derived channels are attributes (``gb.normal``) computed on first access.
    """

    scene: Scene
    width: int
    height: int
    mask: torch.Tensor
    instance_id: torch.Tensor
    triangle_id: torch.Tensor
    barycentric: torch.Tensor
    dtype: torch.dtype = torch.float32
    _fg: torch.Tensor = field(default=None, repr=False)          # flat foreground indices [N]
    _ray_o: torch.Tensor = field(default=None, repr=False)       # [B, 3] float64 camera positions
    _ray_d: torch.Tensor = field(default=None, repr=False)       # [N, 3] float64 unit ray directions
    _ray_t: torch.Tensor = field(default=None, repr=False)       # [N] float64 hit distances
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def batch_size(self) -> int:
        return int(self.mask.shape[0])

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.batch_size, self.height, self.width)

    @property
    def computed(self) -> set[str]:
        """Names of the derived channels computed so far (for tests of laziness)."""
        return {k[1] for k in self._cache if k[0] == "compact64"}

    # ----------------------------------------------------------------------------------- compact

    @functools.cached_property
    def _arrays(self) -> SceneArrays:
        return SceneArrays.of(self.scene)

    @functools.cached_property
    def _pixels(self) -> Pixels:
        flat_inst = self.instance_id.reshape(-1)[self._fg]
        flat_tri = self.triangle_id.reshape(-1)[self._fg]
        batch = self._fg // (self.height * self.width)
        return Pixels(self, self._fg, batch, flat_inst, flat_tri)

    def pixels(self) -> Pixels:
        """The foreground compacted to ``[N, C]``; ``.scatter`` puts results back."""
        return self._pixels

    @functools.cached_property
    def _global_face(self) -> torch.Tensor:
        px = self._pixels
        return self._arrays.face_offsets[px.instance] + px.triangle

    @functools.cached_property
    def _bary(self) -> torch.Tensor:
        return self.barycentric.reshape(-1, 3)[self._fg]

    def _interp64(self, per_vertex: torch.Tensor) -> torch.Tensor:
        return interpolate(self._arrays, self._global_face, self._bary, per_vertex)

    def _derive(self, name: str) -> torch.Tensor:
        """Channel ``name`` on the compacted foreground, float64 ``[N, C]`` (see :mod:`shadelab.surface`)."""
        a = self._arrays
        if name == "position":
            return self._interp64(a.vertices)
        if name == "geometric_normal":
            return a.face_normals[self._global_face]
        if name == "normal":
            return _unit(self._interp64(a.normals))
        if name == "shading_normal":
            if not any(a.has_bump):
                return self._compact64("normal")
            return shading_normals(self.scene, a, self._global_face, self._compact64("normal"),
                                   self._interp64(a.tangents), self._compact64("uv"))
        if name == "tangent":
            return tangent_frame(self._compact64("shading_normal"), self._interp64(a.tangents))[0]
        if name == "bitangent":
            return torch.linalg.cross(self._compact64("shading_normal"), self._compact64("tangent"))
        if name == "uv":
            return self._interp64(a.uvs)
        if name == "view":
            return -self._ray_d
        if name == "depth":
            return self._ray_t[:, None]
        raise KeyError(f"unknown G-buffer channel {name!r}; known: {', '.join(CHANNELS)}")

    def _compact64(self, name: str) -> torch.Tensor:
        key = ("compact64", name)
        if key not in self._cache:
            self._cache[key] = self._derive(name)
        return self._cache[key]

    def _compact(self, name: str) -> torch.Tensor:
        key = ("compact", name)
        if key not in self._cache:
            self._cache[key] = self._compact64(name).to(self.dtype)
        return self._cache[key]

    def _material_compact(self, name: str) -> torch.Tensor:
        key = ("material", name)
        if key not in self._cache:
            px = self._pixels
            uv = self._compact64("uv") if any(o.material.is_textured for o in self.scene.objects) else None
            channels = None
            parts = []
            for k, sel in px.objects():
                mat = self.scene.objects[k].material
                if name in mat.params:
                    vals = mat.sample(name, None if uv is None else uv[sel], int(sel.sum()))
                    channels = vals.shape[-1]
                    parts.append((sel, vals))
            if channels is None:
                raise KeyError(f"no object of the scene has a material parameter {name!r}")
            out = torch.zeros(px.count, channels, dtype=F64)
            for sel, vals in parts:
                out[sel] = vals.to(F64)
            self._cache[key] = out.to(self.dtype)
        return self._cache[key]

    # ------------------------------------------------------------------------------------ images

    def channel(self, name: str) -> torch.Tensor:
        """Derived channel ``name`` as ``[B, H, W, C]`` (zero on the background)."""
        key = ("image", name)
        if key not in self._cache:
            self._cache[key] = self._pixels.scatter(self._compact(name))
        return self._cache[key]

    def __getattr__(self, name: str) -> torch.Tensor:
        if name in CHANNELS:
            return self.channel(name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.channel(name)

    def material(self, name: str) -> torch.Tensor:
        """Material parameter ``name`` at every pixel ``[B, H, W, C]`` (zero where absent)."""
        return self._pixels.scatter(self._material_compact(name))

    def interpolate(self, per_vertex: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
        """Interpolate per-vertex values with the exact barycentrics: ``[B, H, W, C]``.

        ``per_vertex``: one ``[V_k, C]`` tensor per object, or one ``[sum V_k, C]`` tensor of all
        objects' vertices in scene order. The result has ``per_vertex``'s dtype.
        """
        values = per_vertex if isinstance(per_vertex, torch.Tensor) else torch.cat(list(per_vertex))
        if values.shape[0] != self._arrays.vertices.shape[0]:
            raise ValueError(f"expected values for {self._arrays.vertices.shape[0]} vertices, got {values.shape[0]}")
        squeeze = values.ndim == 1
        v = values[:, None] if squeeze else values
        out = self._pixels.scatter(self._interp64(v).to(values.dtype))
        return out[..., 0] if squeeze else out

    def interpolate_compact(self, per_vertex: torch.Tensor) -> torch.Tensor:
        """As :meth:`interpolate`, on the compacted foreground ``[N, C]``."""
        return self._interp64(per_vertex).to(per_vertex.dtype)

    def camera_positions(self) -> torch.Tensor:
        """World-space eye positions ``[B, 3]`` float64."""
        return self._ray_o

    def ray_directions(self) -> torch.Tensor:
        """Unit primary-ray directions of the foreground pixels ``[N, 3]`` float64."""
        return self._ray_d

    def select(self, cameras: Sequence[int]) -> "GBuffer":
        """The G-buffer of a subset of the cameras (same per-camera content)."""
        idx = torch.as_tensor(list(cameras), dtype=torch.long)
        scene = self.scene.with_spec(cameras=[self.scene.spec["cameras"][i] for i in idx.tolist()])
        gid = torch.where(self.mask, self._arrays.face_offsets[self.instance_id.clamp_min(0)]
                          + self.triangle_id, -1)[idx]
        return _assemble(scene, self.width, self.height, gid, self.dtype)


def _near_far(scene: Scene, probe: int = 65) -> list[tuple[float, float]]:
    """Per camera, (near, far) clip distances that keep the 24-bit depth buffer precise.

    The depth buffer's resolution at distance z is about z^2 / (near 2^24), so near must be as large as
    the scene allows: 0.8 of the smallest depth any visible surface can have, the smaller of the
    in-frustum vertices' depths and of the first hits of a ``probe`` x ``probe`` grid of rays spanning
    the image to its borders (a surface entering the frustum from outside reaches its least depth on
    the border or at a vertex). Far encloses the scene's bounding sphere.
    """
    from .rays import RayScene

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


def _welded_vertex_faces(arrays: "SceneArrays") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Faces around each welded vertex, as CSR: (welded id per face corner ``[F, 3]``, row pointers
    ``[Wv + 1]``, face indices ``[3F]``).

    Corners are welded by position (to 1e-9 of the scene's extent), so patch seams and collapsed
    poles, where coincident vertices have separate indices, still count as shared.
    """
    v = arrays.vertices
    extent = float((v.max(0).values - v.min(0).values).norm()) or 1.0
    key = torch.round(v / (1e-9 * extent)).to(torch.int64)
    _, welded = torch.unique(key, dim=0, return_inverse=True)
    corner_w = welded[arrays.faces]                                                # [F, 3]
    flat_w = corner_w.reshape(-1)
    order = torch.argsort(flat_w, stable=True)
    faces_sorted = torch.arange(arrays.faces.shape[0]).repeat_interleave(3)[order]
    counts = torch.bincount(flat_w, minlength=int(welded.max()) + 1)
    ptr = torch.cat([torch.zeros(1, dtype=torch.int64), counts.cumsum(0)])
    return corner_w, ptr, faces_sorted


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
    t_own, bary_own = _moller_trumbore(origins[pix_batch[idx]], d[idx], arrays.vertices[arrays.faces[flat[idx]]])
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
    t, bary = _moller_trumbore(origins[pix_batch[pix]], d[pix], arrays.vertices[arrays.faces[cand_f]])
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


def _assemble(scene: Scene, width: int, height: int, gid: torch.Tensor, dtype: torch.dtype,
              arrays: SceneArrays | None = None, hits: tuple[torch.Tensor, torch.Tensor] | None = None) -> GBuffer:
    """A GBuffer from global face ids per pixel ``[B, H, W]`` (-1 background); ``hits``: the float64
    distances ``[N]`` and barycentrics ``[N, 3]`` of the foreground when already known."""
    b = len(scene.cameras)
    arrays = arrays or SceneArrays.of(scene)
    mask = gid >= 0
    fg = mask.reshape(-1).nonzero().squeeze(1)
    gface = gid.reshape(-1)[fg]
    offsets = arrays.face_offsets
    inst = torch.searchsorted(offsets, gid.clamp_min(0), right=True) - 1
    instance = torch.where(mask, inst, -1)
    triangle = torch.where(mask, gid - offsets[inst.clamp(0, len(scene.objects) - 1)], -1)
    origins = torch.stack([c.origin() for c in scene.cameras])                   # [B, 3]
    dirs = torch.stack([c.ray_directions(width, height) for c in scene.cameras]).reshape(-1, 3)[fg]
    if hits is None:
        o = origins[fg // (height * width)]
        hits = _moller_trumbore(o, dirs, arrays.vertices[arrays.faces[gface]])
    t, bary_fg = hits
    bary = torch.zeros(b * height * width, 3, dtype=F64)
    bary[fg] = bary_fg
    gb = GBuffer(scene=scene, width=width, height=height, mask=mask, instance_id=instance,
                 triangle_id=triangle, barycentric=bary.reshape(b, height, width, 3), dtype=dtype,
                 _fg=fg, _ray_o=origins, _ray_d=dirs, _ray_t=t)
    gb.__dict__["_arrays"] = arrays
    return gb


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
    return _assemble(scene, width, height, gid, dtype, arrays, hits=(t, bary))
