"""shadow_map: Williams' depth-map shadows with percentage-closer filtering (survey §6.4.1, [79]; PCF [Reeves 1987]).

Survey §6.4.1: "A shadow mapping algorithm renders the scene from the light source and stores the depth
values. Then in a second pass, the scene is rendered from the eye point and for every point the
algorithm compares the distance to the light source with the stored value." As done here:

Precompute (reads ``geometry`` and ``lights``: a moving light needs a new map, so this lab does not
count it as dynamic lighting), per point or directional light, a depth map rasterised by pyrender
(:meth:`shadelab.raster.gl.GLRenderer.depth`, OpenGL's 24-bit depth buffer linearised to eye depth, float32):

- point light: a cube map, six ``resolution`` x ``resolution`` faces with 90° field of view on the
  light's position looking along +-X, +-Y, +-Z; a texel holds the depth along its face's axis;
- directional light: one orthographic ``resolution`` x ``resolution`` map whose frustum is fitted to
  the scene's bounding box seen along the light's direction (a square frustum whose half-extent is the
  largest of the box's corners in the light frame, 1 % margin); a texel holds the depth along the
  direction.

Every object is drawn into the map (casters and receivers alike, as Williams). Empty texels hold +inf.
Clip planes: a cube map's far plane just past the farthest corner of the scene's box, its near plane
half the light's distance to the box over sqrt(3) (at least 1e-4 of the box's diagonal, for a light
inside the box, where the 24-bit perspective depth then loses precision, as on the hardware).

Shade: each foreground pixel's world position ``[N, 3]`` is projected into the map (for a cube map,
into the face of its dominant axis, clamped to that face's edge as 2003 cube maps did), and its depth
``z`` along the light's axis is compared with the stored depth ``z_map``: lit iff ``z <= z_map + bias``.
``bias`` is constant, in the light's depth units (world units along the face axis), the paper's
choice; neither slope-scaled nor scaled by the texel footprint. ``filter``:

- ``nearest``: one comparison at the nearest texel (Williams);
- ``pcf2``: the four comparisons of the 2x2 texels around the point, weighted bilinearly, as 2001-era
  hardware shadow maps (GeForce 3 ``ARB_shadow`` with linear filtering) did;
- ``pcf3``, ``pcf5``: the k x k box of comparisons centred on the nearest texel, equal weights
  (Reeves, Salesin and Cook 1987, percentage-closer filtering on a box kernel).

The visibility in [0, 1] multiplies each light's exact direct term (the scene's own BRDFs,
:func:`techniques.common.direct_delta`, the hemisphere rule of :mod:`shadelab.brdf.shading`). Errors against
the shadowed reference are the map's: O(texel) misclassification at shadow boundaries, acne (bias too
small: the map's texel-centre depths lie above the surface between them) and light leaks / peter
panning (bias too large), and the soft, not-exact boundary PCF gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from shadelab.raster import gl as _gl
from shadelab.lighting.lights import PointLight
from shadelab.schema import Integer, Number, String

from ._shadow import ShadowTechnique, light_kind, world_meshes
from .common import delta_lights, direct_delta
from .registry import param, register

FILTERS = ("nearest", "pcf2", "pcf3", "pcf5")

# Cube faces: (axis the face looks along, the camera's up vector) in world coordinates.
_FACES = (((1, 0, 0), (0, 1, 0)), ((-1, 0, 0), (0, 1, 0)), ((0, 1, 0), (0, 0, -1)),
          ((0, -1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))


@dataclass(frozen=True)
class Params:
    resolution: int = param(512, Integer(ge=1, le=8192), "texels per side of each map (cube face or orthographic map)")
    bias: float = param(0.02, Number(ge=0.0), "constant depth bias, world units along the light's axis")
    filter: str = param("pcf2", String(FILTERS), "nearest, pcf2 (2x2 bilinear), pcf3 or pcf5 (box)")


def _pose(origin: np.ndarray, forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world 4x4 of a camera at ``origin`` looking along ``forward`` (pyrender: down -Z)."""
    z = -forward / np.linalg.norm(forward)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, origin
    return m


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def _axes(views: torch.Tensor):
    """For world-to-light matrices ``[F, 4, 4]`` whose rotations are signed permutations (the cube
    faces), per face and light axis (x, y, z) the world axis ``[F, 3]`` int64 and its sign ``[F, 3]``;
    None for any other rotation."""
    rot = views[:, :3, :3]
    axis = rot.abs().argmax(-1)
    sign = torch.gather(rot, 2, axis[..., None])[..., 0]
    exact = (sign.abs() == 1).all() and (rot.abs().sum(-1) == 1).all()
    return (axis, sign) if bool(exact) else None


def _light_frame(entry: dict, x: torch.Tensor):
    """World points ``x`` ``[N, 3]`` in the light's frame: (face ``[N]`` int64 or None for one map, depth
    ``z`` along the face's axis, ``lx``, ``ly``) ``[N]``, x's dtype.

    The face is the one of greatest depth (a cube map's dominant axis). The old form, every face's
    ``views @ x`` (an ``[N, F, 3]`` product), is kept for maps whose rotations are not signed
    permutations; for cube faces each coordinate is one signed world coordinate plus the translation,
    which is what that product computes (its other terms are exact zeros), so the bits are the same."""
    dtype = x.dtype
    views = entry["views"]
    axes = _axes(views) if views.shape[0] > 1 else None
    if axes is None:
        v = views.to(dtype)
        local = torch.einsum("fij,nj->nfi", v[:, :3, :3], x) + v[:, :3, 3][None]   # [N, F, 3]
        depth = -local[..., 2]
        if views.shape[0] == 1:
            return None, depth[:, 0], local[:, 0, 0], local[:, 0, 1]
        face = depth.argmax(dim=1)
        sel = torch.arange(x.shape[0])
        return face, depth[sel, face], local[sel, face, 0], local[sel, face, 1]
    axis, sign = axes
    sign, shift = sign.to(dtype), views[:, :3, 3].to(dtype)                 # [F, 3]
    depth = x.index_select(1, axis[:, 2]).mul_(sign[:, 2]).add_(shift[:, 2]).neg_()   # [N, F]
    face = depth.argmax(dim=1)
    z = depth.gather(1, face[:, None])[:, 0]
    # the chosen face's x and y axes, signs and translations per point: [N, 2] each
    ax = axis[:, :2].index_select(0, face)
    coef = torch.cat([sign[:, :2], shift[:, :2]], 1).index_select(0, face)
    xy = x.gather(1, ax).mul_(coef[:, :2]).add_(coef[:, 2:])
    return face, z, xy[:, 0], xy[:, 1]


@register("shadow_map")
class ShadowMap(ShadowTechnique):
    """Williams' shadow map: a depth map from each light (cube map for point lights, fitted orthographic map for
    directional ones), depth comparison with a constant bias and percentage-closer filtering; the exact BRDF
    times that visibility"""
    survey = "§6.4.1 [79]"
    Params = Params
    knob = "resolution"
    extremes = ({"resolution": 1, "bias": 0.0, "filter": "nearest"},
                {"resolution": 1024, "bias": 0.5, "filter": "pcf5"},
                {"resolution": 64, "bias": 1e-4, "filter": "pcf3"})

    # ------------------------------------------------------------------------------ precompute

    def precompute(self, scene) -> dict:
        """Per delta light: ``maps`` ``[F, R, R]`` float32 eye depth (+inf empty; F = 6 cube faces or 1),
        ``views`` ``[F, 4, 4]`` float64 world-to-light-camera matrices, ``scale`` ``[F, 2]`` (the
        projection's x, y half-extents: 1 for the 90° faces, xmag/ymag for orthographic maps) and
        ``kind`` ``"point"`` or ``"directional"``."""
        r = _gl.renderer()
        meshes = world_meshes(scene)
        lo, hi = (t.numpy() for t in scene.bounds())
        corners = _corners(lo, hi)
        extent = max(float(np.linalg.norm(hi - lo)), 1e-9)
        res = int(self.params.resolution)
        lights = []
        for light in delta_lights(scene):
            kind = light_kind(light)
            if isinstance(light, PointLight):
                p = light.position.numpy()
                far = 1.01 * float(np.linalg.norm(corners - p, axis=1).max())
                gap = float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi)))   # to the box, 0 inside
                near = max(0.5 * gap / math.sqrt(3.0), 1e-4 * extent)
                poses = [_pose(p, np.array(a, float), np.array(u, float)) for a, u in _FACES]
                maps = [r.depth(meshes, m, res, res, near, far, yfov=math.pi / 2) for m in poses]
                scale = np.ones((6, 2))
            else:
                d = light.direction.numpy()
                c = 0.5 * (lo + hi)
                radius = 0.5 * extent
                up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
                pose = _pose(c - d * 1.1 * radius, d, up)
                local = (corners - pose[:3, 3]) @ pose[:3, :3]                  # light-camera coordinates
                # square texels: pyrender's orthographic camera ignores xmag (it uses width / height * ymag)
                xmag = ymag = 1.01 * float(np.abs(local[:, :2]).max()) + 1e-9
                near, far = 0.05 * radius, 2.3 * radius
                poses = [pose]
                maps = [r.depth(meshes, pose, res, res, near, far, xmag=xmag, ymag=ymag)]
                scale = np.array([[xmag, ymag]])
            m = torch.from_numpy(np.stack(maps)).to(torch.float32)
            m = torch.where(m > 0, m, torch.full_like(m, float("inf")))
            views = torch.from_numpy(np.stack([np.linalg.inv(q) for q in poses]))
            lights.append({"kind": kind, "maps": m, "views": views, "scale": torch.from_numpy(scale)})
        return {"lights": lights, "resolution": res}

    # ----------------------------------------------------------------------------------- shade

    def visibility(self, entry: dict, x: torch.Tensor) -> torch.Tensor:
        """Fraction of the filter's comparisons that find world points ``x`` ``[N, 3]`` lit, ``[N]``
        (x's dtype)."""
        dtype = x.dtype
        face, z, lx, ly = _light_frame(entry, x)
        if entry["kind"] == "point":
            zs = z.clamp_min(torch.finfo(dtype).tiny)
            u, v = lx / zs, ly / zs
        else:
            scale = entry["scale"].to(dtype)[0]
            u, v = lx / scale[0], ly / scale[1]
        maps = entry["maps"]                                                  # [F, R, R] float32
        res = maps.shape[-1]
        col = (u + 1.0) * (0.5 * res) - 0.5                                   # continuous texel coordinates
        row = (1.0 - v) * (0.5 * res) - 0.5                                   # row 0 at the top (+v)
        col = torch.nan_to_num(col, nan=0.0).clamp(-1.0, res)
        row = torch.nan_to_num(row, nan=0.0).clamp(-1.0, res)
        bias = float(self.params.bias)
        flat = maps.reshape(-1)
        base = face * (res * res) if face is not None else None

        def lit(r: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
            """The comparison at texel rows ``r``, columns ``c`` (int64, same shape as ``z`` or with a
            last axis of k), clamped to the face's edge: bool."""
            index = r.clamp(0, res - 1).mul_(res).add_(c.clamp(0, res - 1))
            if base is not None:
                index += base if index.dim() == 1 else base[:, None]
            m = flat.take(index)
            m = m.to(dtype) if dtype != m.dtype else m
            return (z if index.dim() == 1 else z[:, None]) <= m.add_(bias)

        f = self.params.filter
        if f == "pcf2":
            r0, c0 = torch.floor(row), torch.floor(col)
            fr, fc = row - r0, col - c0
            r0, c0 = r0.long(), c0.long()
            r1, c1 = r0 + 1, c0 + 1
            gr, gc = 1 - fr, 1 - fc
            # w00 l00 + w01 l01 + w10 l10 + w11 l11, in this order (the rounding of the sum); w l is w or 0
            total = torch.where(lit(r0, c0), gr * gc, 0.0)
            total += torch.where(lit(r0, c1), gr * fc, 0.0)
            total += torch.where(lit(r1, c0), fr * gc, 0.0)
            total += torch.where(lit(r1, c1), fr * fc, 0.0)
            return total
        rn, cn = torch.round(row).long(), torch.round(col).long()
        if f == "nearest":
            return lit(rn, cn).to(dtype)
        k = {"pcf3": 3, "pcf5": 5}[f]
        h = k // 2
        offsets = torch.arange(-h, h + 1)
        on = lit(rn[:, None] + offsets.repeat_interleave(k), cn[:, None] + offsets.repeat(k))   # [N, k^2]
        return on.sum(1, dtype=dtype) / (k * k)                              # a count: exact in any order

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype: exact direct light times map visibility."""
        px = gbuffer.pixels()
        x = px.position
        entries = state["lights"]
        return px.scatter(direct_delta(gbuffer, scene, visibility=lambda i, wi, dist: self.visibility(entries[i], x)))
