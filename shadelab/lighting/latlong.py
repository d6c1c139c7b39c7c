"""The lat-long layout: Mitsuba 3's orientation, texel nodes and cells, exact lookups.

Frames. World: right-handed, +Y up. An :class:`EnvMap` stores its texels in the *map frame*; a map
rotated by ``rotate_deg`` about world +Y (right-handed) shows, in world direction ``R_y(theta) d0``,
what the unrotated map shows at ``d0``: ``map direction = R_y(-rotate_deg) . world direction``
(``R_y`` is :func:`rotation_y`). This is Mitsuba's ``to_world = rotate([0, 1, 0], rotate_deg)`` on its
``envmap`` emitter (checked in tests). Every public function below says which frame it takes.

Lat-long orientation (DESIGN.md, "Lighting conventions"; the one place it is written down):
:func:`direction_to_uv` / :func:`uv_to_direction`, Mitsuba 3's own functions::

    u = atan2(d.x, -d.z) / (2 pi)  wrapped to [0, 1)     (u = 0 is the direction -Z, u = 1/4 is +X)
    v = acos(d.y) / pi                                   (v = 0 is +Y, row 0 of the image)
    d = (sin(2 pi u) sin(pi v), cos(pi v), -cos(2 pi u) sin(pi v))

Mitsuba 3.9.1's ``envmap`` rule, exactly (``src/emitters/envmap.cpp`` of mitsuba-renderer/mitsuba3,
``EnvironmentMapEmitter``; the constructor and ``eval_spectrum``, read in the repository and confirmed
against the installed 3.9.1 by evaluating its emitter and by rendering it, see
``tests/shadelab/test_envmap.py``):

* the constructor copies the W x H bitmap into a ``(W + 1) x H`` one whose last column repeats
  column 0 ("Allocate a larger image including an extra column to account for the periodic
  boundary" ... "Last column of pixels mirrors first to enforce periodicity");
* ``half_texel() = .5f / (m_data.shape(1) - 1)`` = 1 / (2W), and ``eval_spectrum`` does::

      uv.x() -= half_texel();  uv -= dr::floor(uv);  uv *= Vector2f(res - 1u);   // res = (W + 1, H)
      Point2u pos = dr::minimum(Point2u(uv), res - 2u);
      Point2f w1 = uv - Point2f(pos), w0 = 1.f - w1;     // then bilinear in v00, v10, v01, v11

  so with ``x = frac(u - 1/(2W)) W`` and ``y = v (H - 1)`` the value is the bilinear interpolation
  of texels ``(floor y, floor x)`` .. ``(floor y + 1, floor x + 1)``, column W being column 0,
  ``floor x`` clamped to W - 1 and ``floor y`` to H - 2.

What this means, and what this module therefore calls a texel: **column i sits at u = (i + 1/2) / W**
(the ``half_texel`` shift; the extra column only carries the interpolation between column W - 1 and
column 0 across the seam at u = 0, the direction -Z), but **row j sits at v = j / (H - 1)**: row 0 is
the +Y pole itself, row H - 1 the -Y pole, and the rows are H - 1 intervals apart, *not* at
(j + 1/2) / H. Against the texel-centre convention the rows are stretched from the equator towards
the poles, by up to half a row (pi / (2H)) at the poles; the u convention *is* texel-centred (DESIGN.md's
note of "about half a texel away in u" does not hold for the installed 3.9.1: the offset is in v).
Along a pole row the value keeps its u dependence (the value at the pole depends on the azimuth it is
approached from, as in Mitsuba); at exactly d = (0, +-1, 0) drjit's ``atan2(0, 0) = 0`` gives u = 0,
reproduced here. Verification against the installed mitsuba 3.9.1 (scalar_rgb): its emitter's
``eval`` matched this rule to 6e-7 (float32 rounding) at 3,000 random directions, the poles and the
seam, for 8x6, 7x5 and 16x9 maps; and renders of a 12x7 map seen directly through a ``perspective``
sensor with a box filter (7 views, 256 spp, also with ``to_world = rotate([0, 1, 0], 30)``) agree with
``lookup`` averaged over each pixel within noise (largest z 3.1 over 2,688 pixel channels, Sidak
threshold 4.6), while the texel-centre reading is rejected at z > 1000 (the ``slow`` test).

Texels, cells and weights. Texel (row j, column i) is the grid node
``(u, v) = ((i + 1/2) / W, j / (H - 1))``; :meth:`EnvMap.texel_directions` are those directions, and
``lookup(texel_directions()) == latlong`` exactly except on the two pole rows, whose nodes all are the
pole itself (where Mitsuba reads u = 0; row j = 0's texels are reached as limits towards the pole from
their azimuths). Its *cell* is the set of directions nearer to it
than to any other node in (u, v): ``u in [i / W, (i + 1) / W]``,
``theta in [(j - 1/2), (j + 1/2)] pi / (H - 1)`` clipped to [0, pi] (the pole rows have half-height
cells); :meth:`EnvMap.texel_solid_angles` are the exact cell solid angles
``(cos theta0 - cos theta1) 2 pi / W``, summing to 4 pi; :meth:`EnvMap.lookup_nearest` and the
sampling density are piecewise constant over these cells. :meth:`EnvMap.integration_weights` are the
exact weights of the bilinear reading, ``integral lookup dw = sum latlong * weights``.

"""

from __future__ import annotations

import math
from typing import Any

import torch

__all__ = ["F64", "LUMINANCE", "rotation_y", "luminance", "direction_to_uv", "uv_to_direction",
           "latlong_node_directions", "latlong_solid_angles", "latlong_lookup", "latlong_lookup_nearest"]

F64 = torch.float64

#: Rec. 709 / linear sRGB luminance weights (Mitsuba 3's ``luminance()``), RGB -> Y.
LUMINANCE = (0.212671, 0.715160, 0.072169)


def _f64(x: Any) -> torch.Tensor:
    return torch.as_tensor(x).to(F64)


def _normalize(d: torch.Tensor) -> torch.Tensor:
    return d / torch.linalg.vector_norm(d, dim=-1, keepdim=True)


def luminance(rgb: torch.Tensor) -> torch.Tensor:
    """``[..., 3]`` linear RGB -> ``[...]`` luminance (:data:`LUMINANCE`)."""
    return rgb @ torch.tensor(LUMINANCE, dtype=rgb.dtype)


def rotation_y(deg: float) -> torch.Tensor:
    """``[3, 3]`` float64 right-handed rotation about world +Y by ``deg`` degrees (map -> world for
    an :class:`EnvMap` with ``rotate_deg = deg``): +Z goes to +X for 90."""
    a = math.radians(float(deg))
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=F64)

# ---------------------------------------------------------------------------------- lat-long

def direction_to_uv(dirs: torch.Tensor) -> torch.Tensor:
    """Mitsuba 3's lat-long coordinates of map-frame directions.

    Args:
        dirs: ``[..., 3]`` map-frame directions (normalised here).

    Returns:
        ``[..., 2]`` float64 ``(u, v)``, ``u = atan2(x, -z) / 2pi`` wrapped to [0, 1) (0 exactly at
        the poles, drjit's ``atan2(0, 0)``), ``v = acos(y) / pi`` in [0, 1].
    """
    d = _normalize(_f64(dirs))
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    u = torch.atan2(x, -z) / (2 * math.pi)
    u = torch.where((x == 0) & (z == 0), torch.zeros_like(u), u)
    u = u - torch.floor(u)
    v = torch.acos(y.clamp(-1.0, 1.0)) / math.pi
    return torch.stack([u, v], dim=-1)


def uv_to_direction(uv: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`direction_to_uv`: ``[..., 2]`` (u, v) -> ``[..., 3]`` float64 unit map-frame
    directions ``(sin 2pi u sin pi v, cos pi v, -cos 2pi u sin pi v)``."""
    uv = _f64(uv)
    phi, theta = 2 * math.pi * uv[..., 0], math.pi * uv[..., 1]
    st = torch.sin(theta)
    return torch.stack([torch.sin(phi) * st, torch.cos(theta), -torch.cos(phi) * st], dim=-1)


def _node_theta(height: int) -> torch.Tensor:
    return torch.arange(height, dtype=F64) * (math.pi / (height - 1))


def _cell_theta_bounds(height: int) -> tuple[torch.Tensor, torch.Tensor]:
    j = torch.arange(height, dtype=F64)
    step = math.pi / (height - 1)
    return ((j - 0.5) * step).clamp(min=0.0), ((j + 0.5) * step).clamp(max=math.pi)


def latlong_node_directions(width: int, height: int) -> torch.Tensor:
    """``[H, W, 3]`` float64 map-frame directions of the texel nodes ``((i + 1/2) / W, j / (H - 1))``."""
    u = (torch.arange(width, dtype=F64) + 0.5) / width
    v = torch.arange(height, dtype=F64) / (height - 1)
    vv, uu = torch.meshgrid(v, u, indexing="ij")
    return uv_to_direction(torch.stack([uu, vv], dim=-1))


def latlong_solid_angles(width: int, height: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[H, W]`` exact solid angles of the texel cells (see the module docstring); sum 4 pi."""
    lo, hi = _cell_theta_bounds(height)
    row = (torch.cos(lo) - torch.cos(hi)) * (2 * math.pi / width)
    return row[:, None].expand(height, width).to(dtype).contiguous()


def _cell_index(uv: torch.Tensor, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Row and column of the cell holding each (u, v)."""
    i = torch.floor(uv[..., 0] * width).long().clamp(0, width - 1)
    j = torch.floor(uv[..., 1] * (height - 1) + 0.5).long().clamp(0, height - 1)
    return j, i


def latlong_lookup(latlong: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """Mitsuba 3.9.1's ``envmap`` evaluation (module docstring), without scale or rotation.

    Args:
        latlong: ``[H, W, C]`` texels.
        dirs: ``[..., 3]`` map-frame directions.

    Returns:
        ``[..., C]`` in the dtype of ``latlong``.
    """
    h, w = latlong.shape[:2]
    uv = direction_to_uv(dirs)
    up = uv[..., 0] - 0.5 / w
    x = (up - torch.floor(up)) * w
    y = uv[..., 1] * (h - 1)
    ix = torch.floor(x).long().clamp(max=w - 1)
    iy = torch.floor(y).long().clamp(max=h - 2)
    wx = (x - ix).unsqueeze(-1)
    wy = (y - iy).unsqueeze(-1)
    ix1 = torch.remainder(ix + 1, w)
    flat = latlong.reshape(h * w, -1).to(F64)
    v00, v10 = flat[iy * w + ix], flat[iy * w + ix1]
    v01, v11 = flat[(iy + 1) * w + ix], flat[(iy + 1) * w + ix1]
    out = (1 - wy) * ((1 - wx) * v00 + wx * v10) + wy * ((1 - wx) * v01 + wx * v11)
    return out.to(latlong.dtype)


def latlong_lookup_nearest(latlong: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """The texel whose cell holds each map-frame direction ``[..., 3]`` -> ``[..., C]``."""
    h, w = latlong.shape[:2]
    j, i = _cell_index(direction_to_uv(dirs), w, h)
    return latlong.reshape(h * w, -1)[j * w + i]


