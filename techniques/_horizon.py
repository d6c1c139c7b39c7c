"""Helpers of the "horizon" family (configs/sweeps/local_horizon.yaml; survey §6.4.2-6.4.3): horizon_map,
horizon_ellipse, heightfield_interreflection, the techniques whose subject is a height field.

The height field
----------------
A technique of this group serves two kinds of objects:

1. a ``heightfield`` geometry object (shadelab/geometry/shapes.py): local point
   (x, y, z) = (size (u - 1/2), amplitude h(u, v), size (1/2 - v)), world = M (x, y, z, 1) with M the
   object's transform. Its height texture is the mesh itself: the heights of its (n+1) x (n+1) vertex
   grid, n = 4 * 2^subdivisions, interpolated on the mesh's own triangles (cell diagonal from (i, j)
   to (i+1, j+1), shapes.parametric_mesh), so the height field the techniques march is exactly the
   geometry Embree traces for the reference;
2. a ``plane`` whose material has a ``height_map`` (bump mapping, the survey's case; shadelab/brdf/bump.py):
   the surface the bump map stands for is P(u, v) + A h(u, v) n (A the map's amplitude, n the plane's
   unit world normal); its height texture samples the map (bilinear, repeating, as bump.py reads it)
   on an (n+1) x (n+1) grid with n the map's larger side, and the plane's own (flat) mesh serves the
   surface points.

Both are held as :class:`HeightField`: heights ``[n+1, n+1]`` (row j = v index, column i = u index) in
local height units, the side ``size``, and the affine map local -> world ``L`` (3 x 3, columns the world
images of local x, y (height) and z) with ``origin``. Visibility questions are asked in local
coordinates (a straight ray stays straight under an affine map, so the answer is the world's).

Texture space ("uv-height"): a texel grid of ``R x R`` texels over [0, 1]^2, texel (i, j) centred at
((i + 1/2)/R, (j + 1/2)/R), stored ``[R, R, ...]`` with row j; lookups are bilinear with clamp to edge
(:func:`bilinear`: :func:`shadelab.brdf.texture.sample_2d`), the filtering the hardware had, and texels
are stored at a ``precision`` (:func:`stored`). The per-frame kernels read their tables through
:class:`Taps` (a point's texel and weights, computed once for every light) and :func:`quad_texels`
(each texel's bilinear footprint as one row), so a lookup is one gather per point with
:func:`bilinear`'s arithmetic (issue 14: the four separate gathers were most of the horizon kernels'
time); a directional light, one direction for every pixel, blends its azimuths over the texels first.

Azimuths are measured in the (u, v) plane (0 along +u, pi/2 along +v); elevations above the base plane
(local y = 0), in the local metric: tan(elevation) = dy / sqrt(dx^2 + dz^2).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from shadelab.brdf import texture

from .common import delta_light_reason
from .registry import SHADING_CHANNELS, Technique

F64 = torch.float64

__all__ = ["HeightField", "height_fields", "support_reason", "bilinear", "Taps", "texel_taps", "quad_texels",
           "lerp_taps",
           "texel_uv", "march_horizons", "light_local", "horizon_visibility", "stored", "halton", "grid_height",
           "texel_surface", "horizon_tables", "visibility_fn", "horizon_visibility_fn"]


# ------------------------------------------------------------------------------- the height field

@dataclass(frozen=True, eq=False)
class HeightField:
    """One object's height field (see the module docstring); all tensors float64."""

    obj: int                   # the scene object's index
    kind: str                  # "geometry" (displaced mesh) or "bump" (plane with a height map)
    heights: torch.Tensor      # [n+1, n+1] local height units, row j = v index, column i = u index
    size: float                # local side of the square
    L: torch.Tensor            # [3, 3] local -> world linear part (columns: local x, y, z)
    origin: torch.Tensor       # [3] world image of the local origin
    mesh_n: int                # cells per side of the object's mesh grid (for surface points)

    @property
    def n(self) -> int:
        return int(self.heights.shape[0]) - 1

    @property
    def h_range(self) -> tuple[float, float]:
        return float(self.heights.min()), float(self.heights.max())

    def height(self, uv: torch.Tensor) -> torch.Tensor:
        """Height ``[M]`` at ``uv`` ``[M, 2]`` (clamped to [0, 1]^2), on the grid's triangles."""
        return grid_height(self.heights, uv)

    @functools.cached_property
    def L_inv_T(self) -> torch.Tensor:
        """``[3, 3]`` float64: world directions ``[N, 3] @ L_inv_T`` are local (x, y, z) ones (L^-T)."""
        return torch.linalg.inv(self.L).T.contiguous()


def grid_height(heights: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Piecewise-linear height on shapes.parametric_mesh's triangulation of the (n+1)^2 grid.

    Cell (i, j) has corners a = (i, j), b = (i+1, j), c = (i+1, j+1), d = (i, j+1) and the triangles
    (a, b, c) where fu >= fv and (a, c, d) where fv > fu. ``uv`` ``[..., 2]`` -> ``[...]``.
    """
    n = heights.shape[0] - 1
    x = uv[..., 0].clamp(0.0, 1.0) * n
    y = uv[..., 1].clamp(0.0, 1.0) * n
    i = torch.floor(x).clamp(0, n - 1)
    j = torch.floor(y).clamp(0, n - 1)
    fu, fv = x - i, y - j
    i, j = i.long(), j.long()
    flat = heights.reshape(-1).to(uv.dtype)
    w = n + 1
    ha = flat[j * w + i]
    hb = flat[j * w + i + 1]
    hc = flat[(j + 1) * w + i + 1]
    hd = flat[(j + 1) * w + i]
    lower = ha + fu * (hb - ha) + fv * (hc - hb)
    upper = ha + fv * (hd - ha) + fu * (hc - hd)
    return torch.where(fu >= fv, lower, upper)


def _geometry_local_mesh(spec: dict):
    from shadelab.scene import build_mesh
    return build_mesh(spec)


def height_fields(scene) -> list[HeightField]:
    """Every height field of the scene (heightfield geometry, or a plane with a height map)."""
    out = []
    for k, o in enumerate(scene.objects):
        g = o.spec["geometry"]
        m = o.transform.to(F64)
        lin, t = m[:3, :3], m[:3, 3]
        if g["type"] == "heightfield":
            local = _geometry_local_mesh(g)
            n = 4 * 2 ** int(g["subdivisions"])
            heights = local.vertices[:, 1].reshape(n + 1, n + 1).to(F64)
            out.append(HeightField(k, "geometry", heights, float(g["size"]), lin.clone(), t.clone(), n))
        elif g["type"] == "plane" and o.material.height_map is not None:
            tex, amplitude = o.material.height_map
            image = getattr(tex, "image", None)
            res = max(int(image.shape[0]), int(image.shape[1])) if image is not None else 256
            u = torch.linspace(0.0, 1.0, res + 1, dtype=F64)
            vv, uu = torch.meshgrid(u, u, indexing="ij")
            heights = amplitude * tex.sample(torch.stack([uu.reshape(-1), vv.reshape(-1)], -1))[:, 0]
            normal = torch.linalg.solve(lin.T, torch.tensor([0.0, 1.0, 0.0], dtype=F64))
            normal = normal / normal.norm()
            L = torch.stack([lin[:, 0], normal, lin[:, 2]], dim=1)
            n = 4 * 2 ** int(g["subdivisions"])
            out.append(HeightField(k, "bump", heights.reshape(res + 1, res + 1).to(F64), float(g["size"]),
                                   L, t.clone(), n))
    return out


def support_reason(scene) -> str | None:
    """None if the family can serve ``scene`` (a height field, lit by point or directional lights), else why not."""
    hfs = height_fields(scene)
    if not hfs:
        bumps = [o.spec["geometry"]["type"] for o in scene.objects if o.material.height_map is not None]
        if bumps:
            return (f"height maps are served on plane geometry only; the scene's height-mapped objects are "
                    f"{', '.join(sorted(set(bumps)))}")
        return "needs a heightfield object or a plane with a height_map material"
    return delta_light_reason(scene)


class HorizonTechnique(Technique):
    """What the horizon techniques (``horizon_map``, ``horizon_ellipse``) declare alike: a height field's
    self-shadowing under point and directional lights, tabulated from the geometry and materials only
    (so the light moves freely), the exact BRDF times the tabulated visibility. Not registered; each
    technique adds its survey row, parameters, knob and kernel."""

    capabilities = frozenset({"bump_mapping", "self_shadowing", "dynamic_lighting"})
    reads = frozenset({"geometry", "materials"})
    needs = SHADING_CHANNELS + ("uv",)
    probes = ("heightfield_grazing", "bump_plane")
    unsupported = ("blinn_phong_teapot", "heightfield_sky")

    def supports(self, scene) -> str | None:
        return support_reason(scene)


# ---------------------------------------------------------------------------------- texture space

def texel_uv(res: int) -> torch.Tensor:
    """Texel centres ``[R, R, 2]`` (row j = v index), float64."""
    c = texture.texel_centres(res)
    vv, uu = torch.meshgrid(c, c, indexing="ij")
    return torch.stack([uu, vv], -1)


def bilinear(table: torch.Tensor, uv: torch.Tensor, channel: torch.Tensor | None = None,
             dtype: torch.dtype | None = None) -> torch.Tensor:
    """Bilinear lookup, clamp to edge, of ``table`` ``[R, R, C...]`` at ``uv`` ``[M, 2]`` -> ``[M, C...]``
    (with ``channel`` ``[M]``: that index of the third axis per point), in ``dtype`` (default the table's)."""
    res = table.shape[0]
    x, y = texture.texel_coordinate(uv[:, 0], res), texture.texel_coordinate(uv[:, 1], res)
    return texture.sample_2d(table, x, y, channel=channel, dtype=dtype or table.dtype)


@dataclass(frozen=True, eq=False)
class Taps:
    """The bilinear taps (clamp to edge) of ``M`` points on an ``R x R`` texel grid, computed once and
    read by every lookup at those points: ``base`` ``[M]`` long, the texel (y0, x0) row-major into
    ``R * R`` (the other three are (y0, x1), (y1, x0), (y1, x1), with x1 = min(x0 + 1, R - 1), as
    :func:`shadelab.brdf.texture.taps_1d` makes them); ``wx``, ``wy`` ``[M]`` the weights of x1 and y1
    (float64)."""

    base: torch.Tensor
    wx: torch.Tensor
    wy: torch.Tensor


def texel_taps(uv: torch.Tensor, res: int) -> Taps:
    """:class:`Taps` of texture points ``uv`` ``[M, 2]`` (float64) on an ``res x res`` grid: the texels
    and weights :func:`bilinear` reads."""
    x0, _, wx = texture.taps_1d(texture.texel_coordinate(uv[:, 0], res), res)
    y0, _, wy = texture.taps_1d(texture.texel_coordinate(uv[:, 1], res), res)
    return Taps(y0 * res + x0, wx, wy)


def quad_texels(table: torch.Tensor) -> torch.Tensor:
    """``[R R, C..., 4]``: for each texel (y0, x0) of ``table`` ``[R, R, C...]`` its bilinear
    footprint's four texels (y0, x0), (y0, x1), (y1, x0), (y1, x1) (clamped to the edge), so that a
    lookup at :class:`Taps` gathers one row of 4 per point (``index_select`` of ``Taps.base``)."""
    res = table.shape[0]
    p = torch.cat([table, table[:, -1:]], dim=1)
    p = torch.cat([p, p[-1:]], dim=0)                                     # [R+1, R+1, C...], edge copied
    quad = torch.stack([p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]], dim=-1)
    return quad.reshape(res * res, *table.shape[2:], 4)


def lerp_taps(corners: torch.Tensor, taps: Taps) -> torch.Tensor:
    """The bilinear blend ``[M, ...]`` of ``corners`` ``[M, ..., 4]`` (the four texels of ``taps``, in
    :func:`quad_texels`' order) in :func:`shadelab.brdf.texture.sample_2d`'s order (the two rows along
    x, then between them along y), so a lookup through it has the bits of :func:`bilinear`'s."""
    shape = (-1,) + (1,) * (corners.dim() - 2)
    wx = taps.wx.to(corners.dtype).reshape(shape)
    wy = taps.wy.to(corners.dtype).reshape(shape)
    a, b, c, d = corners.unbind(-1)
    top = a + wx * (b - a)
    bottom = c + wx * (d - c)
    return top + wy * (bottom - top)


def stored(values: torch.Tensor, precision: str, lo: float | torch.Tensor, hi: float | torch.Tensor) -> torch.Tensor:
    """``values`` stored at ``precision`` (:func:`shadelab.brdf.texture.quantize`; ``8bit``: unorm over
    [lo, hi]; ``fp16``, ``fp32``: the values themselves) and read back as float64 (what a lookup of the
    stored texture returns)."""
    scale, offset = (hi - lo, lo) if precision == "8bit" else (1.0, 0.0)
    return texture.dequantize(texture.quantize(values, precision, scale, offset), F64, scale, offset)


# ----------------------------------------------------------------------------------- horizons

def march_horizons(hf: HeightField, uv: torch.Tensor, azimuths: torch.Tensor,
                   step_cells: float = 0.5, block: int = 16) -> torch.Tensor:
    """Horizon elevation (radians) ``[M, K]`` at points ``uv`` ``[M, 2]`` for azimuths ``[K]``.

    The elevation above the base plane of the highest point of the height field seen from the surface
    point along each azimuth: max over t of atan((h(p + t a) - h(p)) / (t size)), sampled every
    ``step_cells`` grid cells to the edge of the square (-pi/2 where no sample lies inside). A point
    stops marching once no height of the field could raise its horizon further
    ((h_max - h(p)) / (t size) below its current slope) or it has left the square: the result is the
    same as marching every sample, only faster.
    """
    n = hf.n
    dt = step_cells / n
    steps = int(math.ceil(math.sqrt(2.0) / dt))
    t_all = torch.cat([torch.tensor([0.25 * dt], dtype=F64), torch.arange(1, steps + 1, dtype=F64) * dt])
    h0_all = hf.height(uv)                                                 # [M]
    hmax = float(hf.heights.max())
    out = torch.empty(uv.shape[0], azimuths.numel(), dtype=F64)
    for k, phi in enumerate(azimuths.tolist()):
        a = torch.tensor([math.cos(phi), math.sin(phi)], dtype=F64)
        best = torch.full((uv.shape[0],), -float("inf"), dtype=F64)
        active = torch.arange(uv.shape[0])
        for s0 in range(0, t_all.numel(), block):
            if active.numel() == 0:
                break
            t = t_all[s0:s0 + block]
            p, h0 = uv[active], h0_all[active]
            q = p[:, None, :] + t[None, :, None] * a                       # [A, S, 2]
            inside = ((q >= 0.0) & (q <= 1.0)).all(-1)
            slope = (hf.height(q.reshape(-1, 2)).reshape(q.shape[:2]) - h0[:, None]) / (t[None, :] * hf.size)
            slope = torch.where(inside, slope, torch.full_like(slope, -float("inf")))
            cur = torch.maximum(best[active], slope.max(dim=1).values)
            best[active] = cur
            t_next = float(t[-1]) + dt
            left = ~inside[:, -1]
            done = left | ((hmax - h0) / (t_next * hf.size) <= cur)
            active = active[~done]
        out[:, k] = torch.atan(best)                                       # atan(-inf) = -pi/2
    return out


def light_local(hf: HeightField, wi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(azimuth ``[N]`` in [0, 2 pi), sin(elevation) ``[N]``) of world directions ``wi`` ``[N, 3]`` in
    the height field's uv-height frame (float64)."""
    d = wi.to(F64) @ hf.L_inv_T                                            # local (x, y, z)
    du, dv = d[:, 0], -d[:, 2]
    horiz = torch.sqrt(du * du + dv * dv)
    phi = torch.remainder(torch.atan2(dv, du), 2.0 * math.pi)
    s = d[:, 1] / torch.sqrt(horiz * horiz + d[:, 1] ** 2).clamp_min(1e-300)
    return phi, s


def horizon_visibility(table: torch.Tensor, uv: torch.Tensor | Taps, phi: torch.Tensor,
                       sin_light: torch.Tensor) -> torch.Tensor:
    """Sloan & Cohen's test: the stored sin(horizon) ``table`` ``[R, R, K]`` (azimuth k at 2 pi k / K),
    linearly interpolated between the two nearest stored azimuths (their hat basis functions) and
    bilinearly over texels, against sin(light elevation): 1 where the light is above, else 0. ``[N]``.

    ``uv`` ``[N, 2]`` float64, or their :class:`Taps` (computed once for several lights). ``phi``,
    ``sin_light`` ``[N]``, or ``[1]``: one direction for every point (a directional light), where the
    two azimuths are blended over the ``[R, R]`` texels first and each point reads one bilinear lookup
    of that image (the same sum regrouped: equal up to rounding). Per point, the eight texels (four
    for each azimuth, rows of :func:`quad_texels`) are one gather and their blend has :func:`bilinear`'s
    bits."""
    res, count = table.shape[0], table.shape[-1]
    taps = uv if isinstance(uv, Taps) else texel_taps(uv, res)
    k0, k1, w = texture.taps_1d(phi * (count / (2.0 * math.pi)), count, wrap="repeat")
    w = w.to(table.dtype)
    if phi.numel() == 1:
        t0, t1 = table[..., k0[0]], table[..., k1[0]]
        quad = quad_texels(t0 + w * (t1 - t0))                            # [R R, 4] at this azimuth
        horizon = lerp_taps(quad.index_select(0, taps.base), taps)
    else:
        rows = (taps.base[:, None] * count + torch.stack([k0, k1], -1)).reshape(-1)        # [N 2]
        corners = quad_texels(table).reshape(-1, 4).index_select(0, rows).reshape(-1, 2, 4)
        h = lerp_taps(corners, taps)                                        # [N, 2]
        h0 = h[:, 0]
        horizon = h0 + w * (h[:, 1] - h0)
    return (sin_light.to(table.dtype) > horizon).to(table.dtype)


# ------------------------------------------------------------------------------------ sampling

def halton(count: int, base: int) -> torch.Tensor:
    """The first ``count`` points of the radical inverse in ``base`` (index 1..count), float64."""
    out = torch.zeros(count, dtype=F64)
    idx = torch.arange(1, count + 1, dtype=torch.long)
    f = 1.0
    i = idx.clone()
    while bool((i > 0).any()):
        f = f / base
        out += f * (i % base).to(F64)
        i = i // base
    return out


def texel_surface(scene, hf: HeightField, uv: torch.Tensor):
    """shadelab.raster.surface.SurfacePoints at texture points ``uv`` ``[M, 2]`` of the object's own mesh grid
    (the faces of shapes.parametric_mesh: (a, b, c) per cell, then (a, c, d) per cell)."""
    from shadelab.raster.surface import surface_points
    n = hf.mesh_n
    x = uv[:, 0].clamp(0.0, 1.0) * n
    y = uv[:, 1].clamp(0.0, 1.0) * n
    i = torch.floor(x).clamp(0, n - 1)
    j = torch.floor(y).clamp(0, n - 1)
    fu, fv = x - i, y - j
    cell = (j * n + i).long()
    lower = fu >= fv
    face = torch.where(lower, cell, cell + n * n)
    bary = torch.where(lower[:, None], torch.stack([1 - fu, fu - fv, fv], -1),
                       torch.stack([1 - fv, fu, fv - fu], -1))
    offset = int(scene.face_offsets()[hf.obj])
    return surface_points(scene, face + offset, bary)


def horizon_tables(scene, azimuths: int, resolution: int, precision: str) -> dict:
    """``{"objects": [object index...], "horizon_<k>": [R, R, K] stored sin(horizon)}`` (float64)."""
    out = {"objects": []}
    phis = torch.arange(azimuths, dtype=F64) * (2.0 * math.pi / azimuths)
    for hf in height_fields(scene):
        uv = texel_uv(resolution).reshape(-1, 2)
        elev = march_horizons(hf, uv, phis)
        table = stored(torch.sin(elev), precision, -1.0, 1.0).reshape(resolution, resolution, azimuths)
        out["objects"].append(hf.obj)
        out[f"horizon_{hf.obj}"] = table
    return out


def visibility_fn(gb, scene, state: dict, test):
    """``visibility(light_index, wi [N, 3], dist [N]) -> [N]`` for ``common.direct_delta``: on the pixels of
    each height field ``k`` of ``state["objects"]``, ``test(k, hf, uv [n, 2], wi, memo) -> [n]`` (uv
    float64; ``wi`` ``[n, 3]``, or ``[1, 3]`` where one direction serves every pixel, a directional
    light's stride-0 rows; ``memo`` a dict kept per height field across lights, for the test's
    per-pixel values that no light changes, e.g. its :class:`Taps`); 1 elsewhere.

    A height field that covers the foreground is read without indexing; others by index tensors
    computed once."""
    px = gb.pixels()
    hfs = {hf.obj: hf for hf in height_fields(scene)}
    keys = [k for k in state["objects"] if k in hfs]
    uv = px.uv.to(F64)
    sels = []
    for k in keys:
        mask = px.instance == k
        count = int(mask.sum())
        if count == px.count:
            sels.append((k, None, uv, {}))
        elif count:
            idx = mask.nonzero()[:, 0]
            sels.append((k, idx, uv.index_select(0, idx), {}))

    def visibility(i, wi, dist):
        uniform = wi.shape[0] > 0 and wi.stride(0) == 0
        if len(sels) == 1 and sels[0][1] is None:
            k, _, uv_k, memo = sels[0]
            return test(k, hfs[k], uv_k, wi[:1] if uniform else wi, memo).to(gb.dtype).expand(px.count)
        vis = torch.ones(px.count, dtype=gb.dtype)
        for k, idx, uv_k, memo in sels:
            wi_k = wi[:1] if uniform else wi.index_select(0, idx)
            vis.index_copy_(0, idx, test(k, hfs[k], uv_k, wi_k, memo).to(gb.dtype).expand(idx.numel()))
        return vis
    return visibility


def horizon_visibility_fn(gb, scene, state: dict, key: str = "horizon"):
    """:func:`visibility_fn` of the stored horizon tables ``state[f"{key}_{k}"]``."""
    def test(k, hf, uv, wi, memo):
        table = state[f"{key}_{k}"]
        if "taps" not in memo:
            memo["taps"] = texel_taps(uv, table.shape[0])
        phi, s = light_local(hf, wi)
        return horizon_visibility(table, memo["taps"], phi, s)
    return visibility_fn(gb, scene, state, test)
