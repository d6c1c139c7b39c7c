"""Environment maps: HDR radiance in Mitsuba 3's lat-long layout, its exact reading, sampling and
conversions.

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

Importance sampling: piecewise constant over the cells, a cell's probability proportional to the
exact integral over the cell of the luminance of :meth:`EnvMap.lookup` (its luminance times solid
angle, the sin-theta weighting included; a 3 x 3 texel footprint, because the bilinear reading spreads
each texel over its neighbours' cells). Hence the density is > 0 wherever ``lookup`` is > 0: a cell's
integral vanishes only if ``lookup`` is zero on all of it. Within a cell, directions are uniform in
solid angle (uniform in phi and cos theta). Marginal CDF over rows, conditional CDFs over columns,
in float64; an all-zero row has a uniform conditional (never chosen); an all-zero map is sampled
uniformly over the sphere (pdf 1 / (4 pi)).

Conversions, all in the world frame (the map's rotation applied), each returning the image and the
exact solid angle of every texel: cube map (OpenGL's convention), sphere map (OpenGL's
``GL_SPHERE_MAP``, a mirror ball seen from +Z), dual paraboloid (Heidrich and Seidel 1998, "View-
independent environment maps", [28] of the survey). A texel holds the solid-angle-weighted average of
``lookup`` over the texel, from ``supersample x supersample`` stratified sub-samples weighted by the
parameterisation's Jacobian (``supersample=1``: point sampled at the texel centre). Image positions
``st`` are ``((col + 1/2) / R, (row + 1/2) / R)`` in [0, 1]^2, s to the right, t downwards (row 0 at
the top, as every image in shadelab).

* Cube: faces in OpenGL's order +X, -X, +Y, -Y, +Z, -Z; ``faces[f, row, col]`` is the data of
  ``GL_TEXTURE_CUBE_MAP_POSITIVE_X + f`` in memory order, so ``st`` is GL's (s, t). With
  ``sc = 2s - 1``, ``tc = 2t - 1`` (OpenGL 4.6 spec, Table 8.19) the face directions are
  +X: (1, -tc, -sc), -X: (-1, -tc, sc), +Y: (sc, 1, tc), -Y: (sc, -1, -tc), +Z: (sc, -tc, 1),
  -Z: (-sc, -tc, -1). Solid angle of a texel from the closed form
  ``F(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))`` (the solid angle of [0, x] x [0, y] on the face
  plane at distance 1): ``F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)``. Lookup: bilinear within a
  face, clamped to its edge texels (no filtering across faces).
* Sphere map: the image of a mirror ball seen orthographically by a viewer on the +Z axis looking
  down -Z, +X to the right and +Y up: with ``x = 2s - 1``, ``y = 1 - 2t`` (``t`` here is GL's
  ``1 - t``), the ball's normal ``n = (x, y, sqrt(1 - x^2 - y^2))`` reflects the view ray into
  ``r = (2 n_z x, 2 n_z y, 2 n_z^2 - 1)``; the centre shows +Z, the rim -Z. ``dw = 4 dx dy``, so a
  texel's solid angle is 4 times its exact area inside the unit disc; texels outside the disc have
  zero solid angle and hold the rim's radiance (-Z), so that bilinear lookups near the rim are not
  darkened. Inverse: ``m = 2 sqrt(r_x^2 + r_y^2 + (r_z + 1)^2)``, ``x = 2 r_x / m``, ``y = 2 r_y / m``.
* Dual paraboloid: image 0 ("front") holds the hemisphere d.z >= 0, image 1 ("back") d.z < 0, both
  with ``x = d.x / (1 + |d.z|)``, ``y = d.y / (1 + |d.z|)``, ``x = 2s - 1``, ``y = 1 - 2t``: the
  same (x, y) frame for both (the back image is not mirrored), so the two agree along their rims.
  ``d = (2x, 2y, +-(1 - rho^2)) / (1 + rho^2)``, ``dw = 4 / (1 + rho^2)^2 dx dy`` (2 pi per image).
  Texels outside the unit disc have zero solid angle and hold the radiance of the rim point on their
  ray from the centre.

Disc texels' solid angles are exact: by Green's theorem on the radial density, the solid angle of
``[0, a] x [0, b]`` inside the disc is ``e(a, y_r) + e(b, x_t) + Phi(1) (atan2(b, x_t) - atan2(y_r, a))``
with ``y_r = min(b, sqrt(1 - a^2))``, ``x_t = min(a, sqrt(1 - b^2))`` (a, b clipped to 1), the edge
integral ``e(c, t) = 2 c t`` (sphere map, ``Phi(1) = 2``) or ``2 c / sqrt(1 + c^2) atan(t / sqrt(1 +
c^2))`` (paraboloid, ``Phi(1) = 1``), and texels by inclusion-exclusion of their signed corners.

Procedural maps (:meth:`EnvMap.from_spec`, directions in the map frame): ``constant``; ``sky``, the
Preetham, Shirley and Smits 1999 "A Practical Analytic Model for Daylight" clear sky (zenith
luminance and chromaticity, Appendix A.2; Perez distribution with their Table of coefficients) plus a
sun disc (:func:`preetham_sky` times ``sky_scale``, plus ``sun_radiance`` added inside the cone of
``sun_radius_deg`` about :func:`sun_direction`, drawn even when below the horizon, where the sky is 0);
``studio``, rectangular area lights over a background (:func:`studio_radiance`); ``sh_random``, an
exactly band-limited field: coefficients N(0, 1) per coefficient and channel from
``torch.Generator().manual_seed(seed)``, plus the constant that makes its minimum over the nodes and a
fine quadrature grid 0, times ``scale``, point-sampled at the nodes (``EnvMap.sh_coeffs`` keeps the
exact coefficients); ``texel``, ``radiance`` in the one texel whose cell holds ``direction``, 0
elsewhere. Sky and studio texels hold the average of the function over
their cell, from sub-samples uniform in solid angle: 16 x 16 in the cells within reach of the sun
disc, of a light or (sky) straddling the horizon, elsewhere 2 x 2 (the smooth sky) or 1 (the studio's
uniform background); ``sh_random`` and ``texel`` are point values at the nodes.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
import torch

from .errors import ConfigError

__all__ = [
    "EnvMap", "rotation_y", "direction_to_uv", "uv_to_direction", "latlong_node_directions",
    "latlong_solid_angles", "latlong_lookup", "latlong_lookup_nearest", "luminance", "LUMINANCE",
    "CUBE_FACES", "cube_direction", "cube_coords", "cube_texel_directions", "cube_solid_angles",
    "cube_lookup", "sphere_map_direction", "sphere_map_coords", "sphere_map_solid_angles",
    "sphere_map_lookup", "paraboloid_direction", "paraboloid_coords", "paraboloid_solid_angles",
    "paraboloid_lookup", "preetham_sky", "studio_radiance", "sun_direction", "XYZ_TO_LINEAR_SRGB",
]

F64 = torch.float64

#: Rec. 709 / linear sRGB luminance weights (Mitsuba 3's ``luminance()``), RGB -> Y.
LUMINANCE = (0.212671, 0.715160, 0.072169)

#: CIE XYZ -> linear sRGB (Rec. 709 primaries, D65 white), Lindbloom's matrix.
XYZ_TO_LINEAR_SRGB = ((3.2404542, -1.5371385, -0.4985314),
                      (-0.9692660, 1.8760108, 0.0415560),
                      (0.0556434, -0.2040259, 1.0572252))

#: Cube face order (OpenGL's GL_TEXTURE_CUBE_MAP_POSITIVE_X + f).
CUBE_FACES = ("+x", "-x", "+y", "-y", "+z", "-z")

_BASE_SUB = 4          # procedural texels: sub-samples per axis (sky 2, studio 1) ...
_FINE_SUB = 16         # ... and near a sun, a light or the horizon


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


# ------------------------------------------------------------------------- image helpers

def _texel_grid(resolution: int, sub: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Sub-sample positions ``st`` ``[R, R, sub*sub, 2]`` (stratified centres) of every texel."""
    k = (torch.arange(sub, dtype=F64) + 0.5) / sub
    base = torch.arange(resolution, dtype=F64)
    s = (base[None, :, None, None] + k[None, None, None, :]) / resolution        # col
    t = (base[:, None, None, None] + k[None, None, :, None]) / resolution        # row
    s, t = torch.broadcast_tensors(s, t)
    return torch.stack([s, t], dim=-1).reshape(resolution, resolution, sub * sub, 2), k


def _bilinear_images(images: torch.Tensor, index: torch.Tensor, st: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup, clamped to the edge texels, in ``images[index]`` (``[F, R, R, C]``) at image
    positions ``st`` ``[..., 2]``; returns ``[..., C]`` in the images' dtype."""
    f, r = images.shape[0], images.shape[1]
    st = _f64(st)
    x = (st[..., 0] * r - 0.5).clamp(0.0, r - 1.0)
    y = (st[..., 1] * r - 0.5).clamp(0.0, r - 1.0)
    x0 = torch.floor(x).long().clamp(max=r - 1)
    y0 = torch.floor(y).long().clamp(max=r - 1)
    x1, y1 = (x0 + 1).clamp(max=r - 1), (y0 + 1).clamp(max=r - 1)
    wx, wy = (x - x0).unsqueeze(-1), (y - y0).unsqueeze(-1)
    flat = images.reshape(f * r * r, -1).to(F64)
    base = index.long() * (r * r)
    g = lambda yy, xx: flat[base + yy * r + xx]                                   # noqa: E731
    out = (1 - wy) * ((1 - wx) * g(y0, x0) + wx * g(y0, x1)) + wy * ((1 - wx) * g(y1, x0) + wx * g(y1, x1))
    return out.to(images.dtype)


# ------------------------------------------------------------------------------------- cube

def cube_direction(face: torch.Tensor | int, st: torch.Tensor) -> torch.Tensor:
    """World directions of cube-map positions.

    Args:
        face: ``[...]`` (or an int) face index in :data:`CUBE_FACES` order.
        st: ``[..., 2]`` GL (s, t) in [0, 1] (column and row fractions of the face image).

    Returns:
        ``[..., 3]`` float64 unit world directions.
    """
    st = _f64(st)
    sc, tc = 2 * st[..., 0] - 1, 2 * st[..., 1] - 1
    one = torch.ones_like(sc)
    table = torch.stack([
        torch.stack([one, -tc, -sc], -1), torch.stack([-one, -tc, sc], -1),
        torch.stack([sc, one, tc], -1), torch.stack([sc, -one, -tc], -1),
        torch.stack([sc, -tc, one], -1), torch.stack([-sc, -tc, -one], -1)], dim=0)   # [6, ..., 3]
    face = torch.as_tensor(face, dtype=torch.long).expand(sc.shape)
    d = torch.gather(table, 0, face.unsqueeze(0).unsqueeze(-1).expand((1,) + sc.shape + (3,)))[0]
    return _normalize(d)


def cube_coords(dirs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Face and GL (s, t) of world directions ``[..., 3]``: ``(face [...] long, st [..., 2] float64)``.

    The major axis is the largest |component| (ties go to x, then y, then z)."""
    d = _f64(dirs)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = x.abs(), y.abs(), z.abs()
    is_x = (ax >= ay) & (ax >= az)
    is_y = ~is_x & (ay >= az)
    face = torch.where(is_x, torch.where(x >= 0, 0, 1),
                       torch.where(is_y, torch.where(y >= 0, 2, 3), torch.where(z >= 0, 4, 5)))
    sc = torch.stack([-z, z, x, x, x, -x], -1)
    tc = torch.stack([-y, -y, z, -z, -y, -y], -1)
    ma = torch.stack([ax, ax, ay, ay, az, az], -1)
    idx = face.unsqueeze(-1)
    sc, tc, ma = (torch.gather(a, -1, idx)[..., 0] for a in (sc, tc, ma))
    ma = ma.clamp(min=1e-300)
    st = torch.stack([(sc / ma + 1) / 2, (tc / ma + 1) / 2], dim=-1)
    return face.long(), st


def cube_texel_directions(resolution: int) -> torch.Tensor:
    """``[6, R, R, 3]`` float64 world directions of the cube texel centres."""
    st, _ = _texel_grid(resolution, 1)
    st = st[:, :, 0]
    return torch.stack([cube_direction(f, st) for f in range(6)], dim=0)


def cube_solid_angles(resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[6, R, R]`` exact texel solid angles (the same on every face), summing to 4 pi."""
    e = torch.linspace(-1.0, 1.0, resolution + 1, dtype=F64)
    F = lambda x, y: torch.atan2(x * y, torch.sqrt(x * x + y * y + 1))             # noqa: E731
    x0, x1 = e[None, :-1], e[None, 1:]
    y0, y1 = e[:-1, None], e[1:, None]
    face = F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)
    return face.expand(6, resolution, resolution).to(dtype).contiguous()


def cube_lookup(faces: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """Bilinear cube-map lookup (within a face, clamped to its edge texels).

    Args:
        faces: ``[6, R, R, C]`` in :data:`CUBE_FACES` order (as :meth:`EnvMap.to_cube` returns).
        dirs: ``[..., 3]`` world directions.

    Returns:
        ``[..., C]`` in the dtype of ``faces``.
    """
    face, st = cube_coords(dirs)
    return _bilinear_images(faces, face, st)


# ------------------------------------------------------------------------------ disc helpers

def _disc_corner(a: torch.Tensor, b: torch.Tensor, kind: str) -> torch.Tensor:
    """Signed solid angle of [0, a] x [0, b] inside the unit disc (module docstring)."""
    sa, sb = torch.sign(a), torch.sign(b)
    a, b = a.abs().clamp(max=1.0), b.abs().clamp(max=1.0)
    y_r = torch.minimum(b, torch.sqrt((1 - a * a).clamp(min=0.0)))
    x_t = torch.minimum(a, torch.sqrt((1 - b * b).clamp(min=0.0)))
    if kind == "sphere":
        edge = lambda c, t: 2 * c * t                                               # noqa: E731
        arc = 2.0
    else:
        edge = lambda c, t: 2 * c / torch.sqrt(1 + c * c) * torch.atan(t / torch.sqrt(1 + c * c))  # noqa: E731
        arc = 1.0
    k = edge(a, y_r) + edge(b, x_t) + arc * (torch.atan2(b, x_t) - torch.atan2(y_r, a))
    return sa * sb * k


def _disc_solid_angles(resolution: int, kind: str) -> torch.Tensor:
    e = torch.linspace(-1.0, 1.0, resolution + 1, dtype=F64)
    x0, x1 = e[None, :-1], e[None, 1:]
    y1, y0 = -e[:-1, None], -e[1:, None]             # row 0 at the top: y decreases with the row
    K = lambda x, y: _disc_corner(*torch.broadcast_tensors(x, y), kind)              # noqa: E731
    out = K(x1, y1) - K(x0, y1) - K(x1, y0) + K(x0, y0)
    return out.clamp(min=0.0)


def _st_to_xy(st: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    st = _f64(st)
    return 2 * st[..., 0] - 1, 1 - 2 * st[..., 1]


def sphere_map_direction(st: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World directions of sphere-map image positions.

    Args:
        st: ``[..., 2]`` image positions (s right, t down, in [0, 1]).

    Returns:
        ``(dirs [..., 3] float64 unit world, inside [...] bool)``; outside the disc the direction is
        the rim's, -Z.
    """
    x, y = _st_to_xy(st)
    rho2 = x * x + y * y
    inside = rho2 <= 1.0
    nz = torch.sqrt((1 - rho2).clamp(min=0.0))
    d = torch.stack([2 * nz * x, 2 * nz * y, 2 * nz * nz - 1], dim=-1)
    return _normalize(d), inside


def sphere_map_coords(dirs: torch.Tensor) -> torch.Tensor:
    """``[..., 3]`` world directions -> ``[..., 2]`` float64 sphere-map image positions (s, t)."""
    d = _normalize(_f64(dirs))
    m = 2 * torch.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + (d[..., 2] + 1) ** 2)
    back = m < 1e-12
    m = torch.where(back, torch.ones_like(m), m)
    x = torch.where(back, torch.ones_like(m), 2 * d[..., 0] / m)
    y = torch.where(back, torch.zeros_like(m), 2 * d[..., 1] / m)
    return torch.stack([(x + 1) / 2, (1 - y) / 2], dim=-1)


def sphere_map_solid_angles(resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[R, R]`` exact texel solid angles of the sphere map (0 outside the disc), summing to 4 pi."""
    return _disc_solid_angles(resolution, "sphere").to(dtype)


def sphere_map_lookup(image: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """Bilinear (edge-clamped) sphere-map lookup: ``image [R, R, C]``, world ``dirs [..., 3]`` ->
    ``[..., C]``."""
    st = sphere_map_coords(dirs)
    return _bilinear_images(image[None], torch.zeros(st.shape[:-1], dtype=torch.long), st)


def paraboloid_direction(side: torch.Tensor | int, st: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World directions of dual-paraboloid image positions.

    Args:
        side: ``[...]`` or int, 0 = front (d.z >= 0), 1 = back (d.z < 0).
        st: ``[..., 2]`` image positions (s right, t down, in [0, 1]).

    Returns:
        ``(dirs [..., 3] float64 unit world, inside [...] bool)``; outside the disc, the rim direction
        on the same ray from the image centre.
    """
    x, y = _st_to_xy(st)
    rho2 = x * x + y * y
    inside = rho2 <= 1.0
    sign = 1.0 - 2.0 * torch.as_tensor(side, dtype=F64).expand(x.shape)
    rim = torch.sqrt(rho2.clamp(min=1e-300))
    xi = torch.where(inside, x, x / rim)
    yi = torch.where(inside, y, y / rim)
    r2 = torch.where(inside, rho2, torch.ones_like(rho2))
    d = torch.stack([2 * xi, 2 * yi, sign * (1 - r2)], dim=-1) / (1 + r2).unsqueeze(-1)
    return _normalize(d), inside


def paraboloid_coords(dirs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``[..., 3]`` world directions -> ``(side [...] long, st [..., 2] float64)``."""
    d = _normalize(_f64(dirs))
    side = (d[..., 2] < 0).long()
    den = 1 + d[..., 2].abs()
    x, y = d[..., 0] / den, d[..., 1] / den
    return side, torch.stack([(x + 1) / 2, (1 - y) / 2], dim=-1)


def paraboloid_solid_angles(resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[2, R, R]`` exact texel solid angles of the front and back images (0 outside the disc),
    2 pi each, 4 pi together."""
    return _disc_solid_angles(resolution, "paraboloid").expand(2, resolution, resolution).to(dtype).contiguous()


def paraboloid_lookup(images: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """Bilinear (edge-clamped) dual-paraboloid lookup: ``images [2, R, R, C]``, world
    ``dirs [..., 3]`` -> ``[..., C]``."""
    side, st = paraboloid_coords(dirs)
    return _bilinear_images(images, side, st)


# ----------------------------------------------------------------------------- procedural

def sun_direction(elevation_deg: float, azimuth_deg: float) -> torch.Tensor:
    """``[3]`` float64 map-frame unit direction: elevation above the horizon (the XZ plane), azimuth
    measured from +Z towards +X about +Y: ``(cos e sin a, sin e, cos e cos a)``."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return torch.tensor([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)], dtype=F64)


def _perez(cos_theta: torch.Tensor, gamma: torch.Tensor, coef: Sequence[float]) -> torch.Tensor:
    A, B, C, D, E = coef
    return (1 + A * torch.exp(B / cos_theta)) * (1 + C * torch.exp(D * gamma) + E * torch.cos(gamma) ** 2)


def preetham_sky(dirs: torch.Tensor, sun_dir: torch.Tensor, turbidity: float) -> torch.Tensor:
    """Preetham-Shirley-Smits 1999 clear-sky radiance as linear sRGB.

    ``Y`` is their absolute zenith luminance formula (Appendix A.2) in kcd/m^2, distributed by the
    Perez function ``F(theta, gamma) = (1 + A e^(B / cos theta))(1 + C e^(D gamma) + E cos^2 gamma)``
    as ``Y = Y_z F(theta, gamma) / F(0, theta_s)``, likewise the chromaticity x, y from their zenith
    polynomials; then ``X = x Y / y``, ``Z = (1 - x - y) Y / y`` and :data:`XYZ_TO_LINEAR_SRGB`.
    Absolute scale: one unit of radiance = 1 kcd/m^2 of luminance (RGB clamped at 0). The sun's
    zenith angle is clamped to 90 deg for the sky (no twilight model). Below the horizon: 0.

    Args:
        dirs: ``[..., 3]`` map-frame unit directions (+Y the zenith).
        sun_dir: ``[3]`` map-frame unit direction to the sun.
        turbidity: T in [1.7, 10].

    Returns:
        ``[..., 3]`` float64.
    """
    T = float(turbidity)
    d = _f64(dirs)
    s = _f64(sun_dir)
    theta_s = min(math.acos(max(-1.0, min(1.0, float(s[1])))), math.pi / 2)
    chi = (4.0 / 9.0 - T / 120.0) * (math.pi - 2 * theta_s)
    Yz = (4.0453 * T - 4.9710) * math.tan(chi) - 0.2155 * T + 2.4192
    th = np.array([theta_s ** 3, theta_s ** 2, theta_s, 1.0])
    tv = np.array([T * T, T, 1.0])
    mx = np.array([[0.00166, -0.00375, 0.00209, 0.0],
                   [-0.02903, 0.06377, -0.03202, 0.00394],
                   [0.11693, -0.21196, 0.06052, 0.25886]])
    my = np.array([[0.00275, -0.00610, 0.00317, 0.0],
                   [-0.04214, 0.08970, -0.04153, 0.00516],
                   [0.15346, -0.26756, 0.06670, 0.26688]])
    xz, yz = float(tv @ mx @ th), float(tv @ my @ th)
    cY = (0.1787 * T - 1.4630, -0.3554 * T + 0.4275, -0.0227 * T + 5.3251, 0.1206 * T - 2.5771, -0.0670 * T + 0.3703)
    cx = (-0.0193 * T - 0.2592, -0.0665 * T + 0.0008, -0.0004 * T + 0.2125, -0.0641 * T - 0.8989, -0.0033 * T + 0.0452)
    cy = (-0.0167 * T - 0.2608, -0.0950 * T + 0.0092, -0.0079 * T + 0.2102, -0.0441 * T - 1.6537, -0.0109 * T + 0.0529)
    cos_t = d[..., 1].clamp(min=1e-6)
    gamma = torch.acos((d @ s).clamp(-1.0, 1.0))
    one, ts = torch.ones((), dtype=F64), torch.tensor(theta_s, dtype=F64)
    Y = Yz * _perez(cos_t, gamma, cY) / _perez(one, ts, cY)
    x = xz * _perez(cos_t, gamma, cx) / _perez(one, ts, cx)
    y = yz * _perez(cos_t, gamma, cy) / _perez(one, ts, cy)
    XYZ = torch.stack([x * Y / y, Y, (1 - x - y) * Y / y], dim=-1)
    rgb = (XYZ @ torch.tensor(XYZ_TO_LINEAR_SRGB, dtype=F64).T).clamp(min=0.0)
    return torch.where((d[..., 1] > 0).unsqueeze(-1), rgb, torch.zeros_like(rgb))


def _light_frame(direction: Sequence[float]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    c = _normalize(_f64(direction))
    up = torch.tensor([0.0, 1.0, 0.0], dtype=F64)
    e1 = torch.linalg.cross(up, c)
    if float(e1.norm()) < 1e-9:
        e1 = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
    e1 = _normalize(e1)
    e2 = torch.linalg.cross(c, e1)
    return c, e1, e2


def studio_radiance(dirs: torch.Tensor, lights: Sequence[Mapping], background: Sequence[float]) -> torch.Tensor:
    """Rectangular area lights over a constant background.

    A light ``{direction, size_deg: [w, h], radiance}`` is the planar rectangle perpendicular to its
    (map-frame) direction c at unit distance, of half-sides ``tan(w/2)`` along
    ``e1 = normalize(+Y x c)`` (horizontal; +X when c is vertical) and ``tan(h/2)`` along
    ``e2 = c x e1``: direction d is inside iff ``d.c > 0``, ``|atan2(d.e1, d.c)| <= w/2`` and
    ``|atan2(d.e2, d.c)| <= h/2``. Its solid angle is ``4 asin(sin(w/2) sin(h/2))``. Inside a light
    the radiance is the light's (overlapping lights add) instead of the background.

    Args:
        dirs: ``[..., 3]`` map-frame unit directions.

    Returns:
        ``[..., 3]`` float64.
    """
    d = _f64(dirs)
    out = torch.zeros(d.shape[:-1] + (3,), dtype=F64)
    covered = torch.zeros(d.shape[:-1], dtype=torch.bool)
    for light in lights:
        c, e1, e2 = _light_frame(light["direction"])
        w, h = (math.radians(float(a)) for a in light["size_deg"])
        dc, d1, d2 = d @ c, d @ e1, d @ e2
        inside = (dc > 0) & (d1.abs() <= math.tan(w / 2) * dc) & (d2.abs() <= math.tan(h / 2) * dc)
        out = out + inside.unsqueeze(-1) * _f64(light["radiance"])
        covered |= inside
    return torch.where(covered.unsqueeze(-1), out, _f64(background).expand_as(out))


def _cell_subsamples(width: int, height: int, sub: int, rows: torch.Tensor, cols: torch.Tensor) -> torch.Tensor:
    """Map-frame directions uniform in solid angle (stratified in phi and cos theta) inside the cells
    ``(rows[k], cols[k])``: ``[K, sub*sub, 3]``."""
    lo, hi = _cell_theta_bounds(height)
    k = (torch.arange(sub, dtype=F64) + 0.5) / sub
    shape = (rows.shape[0],)
    z0, z1 = torch.cos(lo[rows]), torch.cos(hi[rows])
    z = z0[:, None, None] + (z1 - z0)[:, None, None] * k[None, :, None]            # [K, sub, 1]
    u = (cols.to(F64)[:, None, None] + k[None, None, :]) / width                  # [K, 1, sub]
    z, u = torch.broadcast_tensors(z, u)
    s = torch.sqrt((1 - z * z).clamp(min=0.0))
    phi = 2 * math.pi * u
    d = torch.stack([torch.sin(phi) * s, z, -torch.cos(phi) * s], dim=-1)
    return d.reshape(shape + (sub * sub, 3))


def _procedural(fn, width: int, height: int, features: Sequence[tuple[torch.Tensor, float]],
                base: int = _BASE_SUB, horizon: bool = False) -> torch.Tensor:
    """Cell averages of ``fn`` (``[..., 3] -> [..., 3]``, map frame) from ``base x base``
    sub-samples; the cells within reach of a feature ``(direction, angular radius)``, and with
    ``horizon`` those whose theta range straddles the horizon, from ``_FINE_SUB x _FINE_SUB``."""
    out = torch.empty(height, width, 3, dtype=F64)
    block = max(1, (1 << 20) // (width * base * base))             # rows per block: ~1M sub-samples
    for r0 in range(0, height, block):
        rows = torch.arange(r0, min(height, r0 + block)).repeat_interleave(width)
        cols = torch.arange(width).repeat(rows.shape[0] // width)
        out[rows, cols] = fn(_cell_subsamples(width, height, base, rows, cols)).mean(dim=-2)
    near = torch.zeros(height, width, dtype=torch.bool)
    if features:
        nodes = latlong_node_directions(width, height)
        reach = math.hypot(math.pi / (height - 1), 2 * math.pi / width)
        for direction, radius in features:
            ang = torch.acos((nodes @ _normalize(_f64(direction))).clamp(-1.0, 1.0))
            near |= ang <= radius + reach
    if horizon:
        lo, hi = _cell_theta_bounds(height)
        near |= ((lo < math.pi / 2) & (hi > math.pi / 2))[:, None]
    rows, cols = torch.nonzero(near, as_tuple=True)
    step = max(1, (1 << 20) // (_FINE_SUB * _FINE_SUB))
    for start in range(0, rows.shape[0], step):
        r, c = rows[start:start + step], cols[start:start + step]
        out[r, c] = fn(_cell_subsamples(width, height, _FINE_SUB, r, c)).mean(dim=-2)
    return out


def _sh_random_field(bands: int, seed: int, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Node values ``[H, W, 3]`` and coefficients ``[bands**2, 3]`` (map frame) of a random field,
    shifted by a constant so that its minimum over the nodes and a fine quadrature grid is 0."""
    from .sh import sh_eval, sphere_quadrature

    gen = torch.Generator().manual_seed(int(seed))
    coeffs = torch.randn(bands * bands, 3, generator=gen, dtype=F64)
    nodes = latlong_node_directions(width, height)
    values = sh_eval(nodes, bands) @ coeffs
    check, _ = sphere_quadrature(4 * bands + 16)
    lowest = torch.minimum(values.reshape(-1, 3).min(0).values, (sh_eval(check, bands) @ coeffs).min(0).values)
    y00 = 1.0 / math.sqrt(4 * math.pi)
    coeffs[0] -= lowest / y00
    values = values - lowest
    return values.clamp(min=0.0), coeffs


# --------------------------------------------------------------------------------- the class

class EnvMap:
    """HDR radiance on the sphere in Mitsuba 3's lat-long layout (module docstring).

    Attributes:
        latlong: ``[H, W, 3]`` map-frame texels, radiance with ``scale`` already applied (float32
            unless built from a float64 tensor or asked for).
        rotate_deg: rotation about world +Y (map -> world is :func:`rotation_y` of it).
        scale: the factor that was applied.
        sh_coeffs: ``[L**2, 3]`` world-frame SH coefficients for an ``sh_random`` map (exact for its
            node values), else None.
        spec: the map spec it was built from, if any.
    """

    def __init__(self, latlong: torch.Tensor | np.ndarray, rotate_deg: float = 0.0, scale: float = 1.0,
                 dtype: torch.dtype | None = None):
        """Args:
            latlong: ``[H, W, 3]`` map-frame texels (H >= 2, W >= 2; Mitsuba needs H >= 3), finite
                and non-negative, row 0 the +Y pole.
            rotate_deg: rotation about world +Y, right-handed.
            scale: radiance multiplier (>= 0).
            dtype: storage dtype; default float32, or float64 for a float64 tensor.
        """
        t = torch.as_tensor(latlong)
        if dtype is None:
            dtype = torch.float64 if (isinstance(latlong, torch.Tensor) and t.dtype == torch.float64) else torch.float32
        if t.ndim != 3 or t.shape[-1] != 3:
            raise ConfigError("", f"an environment map must be [H, W, 3], got {list(t.shape)}")
        if t.shape[0] < 2 or t.shape[1] < 2:
            raise ConfigError("", f"an environment map needs at least 2 x 2 texels, got "
                                  f"{t.shape[1]} x {t.shape[0]} (W x H)")
        t = t.to(F64)
        if not bool(torch.isfinite(t).all()):
            raise ConfigError("", f"environment map: {int((~torch.isfinite(t)).sum())} NaN or infinite value(s)")
        if bool((t < 0).any()):
            raise ConfigError("", f"environment map: {int((t < 0).sum())} negative radiance value(s), "
                                  f"the smallest {float(t.min()):g}")
        scale = float(scale)
        if not math.isfinite(scale) or scale < 0:
            raise ConfigError("scale", f"expected a finite scale >= 0, got {scale}")
        self.latlong = (t * scale).to(dtype).contiguous()
        self.rotate_deg = float(rotate_deg)
        self.scale = scale
        self.sh_coeffs: torch.Tensor | None = None
        self.spec: dict | None = None
        self._dist: dict | None = None

    # ---- construction from specs

    @classmethod
    def from_spec(cls, map_spec: Mapping, rotate_deg: float = 0.0, scale: float = 1.0) -> "EnvMap":
        """Build from an environment map spec (scene.py's ENVMAP: ``file``, ``constant``, ``sky``,
        ``studio``, ``sh_random``, ``texel``; validated here again, so defaults may be left out;
        relative paths resolve against the working directory). Directions in the spec are in the
        map frame. Procedural maps have ``resolution`` ``[W, H]``.

        Returns:
            an EnvMap with ``rotate_deg`` and ``scale`` (for ``sh_random`` also ``sh_coeffs``).
        """
        from .scene import ENVMAP
        from .schema import Ctx

        spec = ENVMAP.check(dict(map_spec), Ctx("map"))
        kind = spec["type"]
        if kind == "file":
            from .imageio import read_image
            try:
                img = read_image(spec["path"])
            except ConfigError as exc:
                raise ConfigError("map.path", exc.message) from exc
            env = cls(torch.from_numpy(np.ascontiguousarray(img)), rotate_deg, scale)
            env.spec = spec
            return env
        w, h = (int(r) for r in spec["resolution"])
        if h < 2 or w < 2:
            raise ConfigError("map.resolution", f"expected at least [2, 2], got {[w, h]}")
        coeffs = None
        if kind == "constant":
            data = _f64(spec["radiance"]).expand(h, w, 3).clone()
        elif kind == "sky":
            sun = sun_direction(spec["sun_elevation_deg"], spec["sun_azimuth_deg"])
            radius = math.radians(spec["sun_radius_deg"])
            cos_r = math.cos(radius)
            sun_rgb, sky_scale, turb = _f64(spec["sun_radiance"]), float(spec["sky_scale"]), spec["turbidity"]

            def fn(d: torch.Tensor) -> torch.Tensor:
                disc = ((d @ sun) >= cos_r).unsqueeze(-1)
                return sky_scale * preetham_sky(d, sun, turb) + disc * sun_rgb

            data = _procedural(fn, w, h, [(sun, radius)], base=2, horizon=True)
        elif kind == "studio":
            lights = spec["lights"]
            corner = lambda w_, h_: math.atan(math.hypot(math.tan(math.radians(w_) / 2),      # noqa: E731
                                                         math.tan(math.radians(h_) / 2)))
            features = [(_f64(lt["direction"]), corner(*lt["size_deg"])) for lt in lights]
            # outside the lights' reach a cell is all background: one sub-sample is exact there
            data = _procedural(lambda d: studio_radiance(d, lights, spec["background"]), w, h, features, base=1)
        elif kind == "sh_random":
            data, coeffs = _sh_random_field(spec["bands"], spec["seed"], w, h)
            data, coeffs = data * spec["scale"], coeffs * spec["scale"]
        elif kind == "texel":
            data = torch.zeros(h, w, 3, dtype=F64)
            j, i = _cell_index(direction_to_uv(_f64(spec["direction"])), w, h)
            data[j, i] = _f64(spec["radiance"])
        else:  # pragma: no cover - the schema rejects it first
            raise ConfigError("map.type", f"unknown environment map type {kind!r}")
        env = cls(data.to(torch.float32), rotate_deg, scale)
        if coeffs is not None:
            from .sh import rotate
            coeffs = coeffs * env.scale
            env.sh_coeffs = rotate(coeffs, env.rotation) if env.rotate_deg % 360.0 != 0.0 else coeffs
        env.spec = spec
        return env

    @classmethod
    def from_light(cls, light_spec: Mapping) -> "EnvMap":
        """From a scene light ``{type: environment, map, scale, rotate_deg}``."""
        if light_spec.get("type", "environment") != "environment":
            raise ConfigError("type", f"expected an environment light, got {light_spec.get('type')!r}")
        return cls.from_spec(light_spec["map"], rotate_deg=float(light_spec.get("rotate_deg", 0.0)),
                             scale=float(light_spec.get("scale", 1.0)))

    # ---- frames and grid

    @property
    def height(self) -> int:
        return self.latlong.shape[0]

    @property
    def width(self) -> int:
        return self.latlong.shape[1]

    @property
    def dtype(self) -> torch.dtype:
        return self.latlong.dtype

    @property
    def rotation(self) -> torch.Tensor:
        """``[3, 3]`` float64 map -> world rotation ``R_y(rotate_deg)``."""
        return rotation_y(self.rotate_deg)

    def to_map(self, dirs: torch.Tensor) -> torch.Tensor:
        """World ``[..., 3]`` -> map-frame ``[..., 3]`` float64 (``R^T d``)."""
        return _f64(dirs) @ self.rotation

    def to_world(self, dirs: torch.Tensor) -> torch.Tensor:
        """Map-frame ``[..., 3]`` -> world ``[..., 3]`` float64 (``R d``)."""
        return _f64(dirs) @ self.rotation.T

    def texel_directions(self) -> torch.Tensor:
        """``[H, W, 3]`` world directions of the texel nodes, in the map's dtype (``lookup`` of them
        is ``latlong`` but on the pole rows, where every node is the pole)."""
        return self.to_world(latlong_node_directions(self.width, self.height)).to(self.dtype)

    def texel_solid_angles(self) -> torch.Tensor:
        """``[H, W]`` exact solid angles of the texel cells, summing to 4 pi (map's dtype)."""
        return latlong_solid_angles(self.width, self.height, self.dtype)

    def integration_weights(self) -> torch.Tensor:
        """``[H, W]`` weights of the bilinear reading: ``integral lookup(w) dw = sum latlong * weights``
        exactly (each texel's tent integrated with sin theta); they sum to 4 pi (map's dtype)."""
        T = self._theta_cell_tent()                                     # [H (cell), H (node)]
        row = T.sum(0) * (2 * math.pi / self.width)
        return row[:, None].expand(self.height, self.width).to(self.dtype).contiguous()

    # ---- evaluation

    def lookup(self, dirs: torch.Tensor) -> torch.Tensor:
        """Radiance seen along world directions, exactly as Mitsuba 3.9.1's ``envmap`` with
        ``to_world = rotate(+Y, rotate_deg)`` and ``scale`` evaluates it (bilinear, module docstring).

        Args:
            dirs: ``[..., 3]`` world directions (normalised here).

        Returns:
            ``[..., 3]`` in the map's dtype.
        """
        return latlong_lookup(self.latlong, self.to_map(dirs))

    def lookup_nearest(self, dirs: torch.Tensor) -> torch.Tensor:
        """``[..., 3]`` world directions -> ``[..., 3]`` the texel whose cell holds each."""
        return latlong_lookup_nearest(self.latlong, self.to_map(dirs))

    # ---- sampling

    def _theta_cell_tent(self) -> torch.Tensor:
        """``T[c, k] = integral over cell c's theta range of node k's tent times sin theta``."""
        h = self.height
        step = math.pi / (h - 1)
        th = _node_theta(h)

        def prim(alpha, beta, t):            # antiderivative of (alpha + beta t) sin t
            return -(alpha + beta * t) * torch.cos(t) + beta * torch.sin(t)

        T = torch.zeros(h, h, dtype=F64)
        a, b = th[:-1], th[1:]
        mid = (a + b) / 2
        k = torch.arange(h - 1)
        # tent of node k on [a, b]: (b - t) / step; of node k + 1: (t - a) / step
        left = ((b / step, -1.0 / step), (-a / step, 1.0 / step))
        for node_shift, (al, be) in enumerate(left):
            T[k, k + node_shift] += prim(al, be, mid) - prim(al, be, a)        # first half: cell k
            T[k + 1, k + node_shift] += prim(al, be, b) - prim(al, be, mid)    # second half: cell k+1
        return T

    def _distribution(self) -> dict:
        if self._dist is not None:
            return self._dist
        h, w = self.height, self.width
        lum = luminance(self.latlong.to(F64))                                  # [H, W]
        dphi = 2 * math.pi / w
        along_phi = (0.75 * lum + 0.125 * (torch.roll(lum, 1, 1) + torch.roll(lum, -1, 1))) * dphi
        weights = self._theta_cell_tent() @ along_phi                          # exact cell integrals
        omega = latlong_solid_angles(w, h)
        if not float(weights.sum()) > 0:
            weights = omega.clone()
        p = weights / weights.sum()
        rows = p.sum(1)
        marg = torch.cumsum(rows, 0)
        marg = marg / marg[-1]
        cond = torch.where(rows[:, None] > 0, p / rows.clamp(min=1e-300)[:, None], torch.full_like(p, 1.0 / w))
        cond = torch.cumsum(cond, 1)
        cond = cond / cond[:, -1:]
        offset = torch.arange(h, dtype=F64)[:, None]
        self._dist = {"p": p, "pdf": p / omega, "marg": marg, "cond_flat": (cond + offset).reshape(-1),
                      "cond": cond}
        return self._dist

    def sample(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Importance-sample directions (module docstring).

        Args:
            u: ``[N, 2]`` uniform numbers in [0, 1): ``u[:, 1]`` picks the row (marginal), ``u[:, 0]``
                the column (conditional); each is then reused for the position within the cell.

        Returns:
            ``(dirs [N, 3] world unit, pdf [N] solid-angle density)`` in the dtype of ``u`` (float32
            for non-float input); ``pdf`` is exactly ``self.pdf(dirs)``. A direction that rounds onto
            the boundary of a zero-density cell would get pdf 0 (a measure-zero event): give such
            samples zero weight.
        """
        out_dtype = u.dtype if torch.is_floating_point(u) else torch.float32
        dist = self._distribution()
        h, w = self.height, self.width
        u = _f64(u).clamp(0.0, 1.0 - 1e-12)
        u_col, u_row = u[:, 0].contiguous(), u[:, 1].contiguous()
        marg = dist["marg"]
        j = torch.searchsorted(marg, u_row, right=True).clamp(max=h - 1)
        lo = torch.where(j > 0, marg[(j - 1).clamp(min=0)], torch.zeros_like(u_row))
        t_row = ((u_row - lo) / (marg[j] - lo).clamp(min=1e-300)).clamp(0.0, 1.0)
        cond = dist["cond"]
        k = torch.searchsorted(dist["cond_flat"], j.to(F64) + u_col, right=True)
        i = (k - j * w).clamp(0, w - 1)
        clo = torch.where(i > 0, cond[j, (i - 1).clamp(min=0)], torch.zeros_like(u_col))
        t_col = ((u_col - clo) / (cond[j, i] - clo).clamp(min=1e-300)).clamp(0.0, 1.0)
        th_lo, th_hi = _cell_theta_bounds(h)
        z0, z1 = torch.cos(th_lo[j]), torch.cos(th_hi[j])
        z = z0 + t_row * (z1 - z0)
        s = torch.sqrt((1 - z * z).clamp(min=0.0))
        phi = 2 * math.pi * (i.to(F64) + t_col) / w
        d_map = torch.stack([torch.sin(phi) * s, z, -torch.cos(phi) * s], dim=-1)
        dirs = self.to_world(d_map).to(out_dtype)
        return dirs, self.pdf(dirs)

    def pdf(self, dirs: torch.Tensor) -> torch.Tensor:
        """Solid-angle density of :meth:`sample` at world directions ``[..., 3]`` -> ``[...]`` (dtype
        of ``dirs``; piecewise constant over the texel cells, > 0 wherever ``lookup`` is > 0)."""
        dist = self._distribution()
        j, i = _cell_index(direction_to_uv(self.to_map(dirs)), self.width, self.height)
        out_dtype = dirs.dtype if torch.is_floating_point(dirs) else torch.float32
        return dist["pdf"][j, i].to(out_dtype)

    # ---- conversions (world frame)

    def _average(self, dirs: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """Weighted mean over the sub-sample axis (-2) of ``lookup``; ``dirs [..., S, 3]``,
        ``weights [..., S]``."""
        vals = self.lookup(dirs).to(F64)
        wsum = weights.sum(-1, keepdim=True)
        return (vals * weights.unsqueeze(-1)).sum(-2) / wsum.clamp(min=1e-300)

    def to_cube(self, resolution: int, supersample: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
        """World-frame cube map (OpenGL convention, module docstring).

        Args:
            resolution: R, texels per face side.
            supersample: n; each texel is the solid-angle-weighted mean of ``lookup`` at n x n
                stratified sub-samples (weights ``(1 + sc^2 + tc^2)^(-3/2)``); 1 = texel centre.

        Returns:
            ``(faces [6, R, R, 3], solid_angles [6, R, R])`` in the map's dtype, faces in
            :data:`CUBE_FACES` order, solid angles exact (sum 4 pi).
        """
        st, _ = _texel_grid(resolution, supersample)
        sc, tc = 2 * st[..., 0] - 1, 2 * st[..., 1] - 1
        jac = (1 + sc * sc + tc * tc) ** -1.5
        faces = torch.stack([self._average(cube_direction(f, st), jac) for f in range(6)], dim=0)
        return faces.to(self.dtype), cube_solid_angles(resolution, self.dtype)

    def _disc_image(self, resolution: int, supersample: int, direction_fn, jacobian_fn) -> torch.Tensor:
        st, _ = _texel_grid(resolution, supersample)
        dirs, inside = direction_fn(st)
        x, y = _st_to_xy(st)
        weights = jacobian_fn(x * x + y * y) * inside
        avg = self._average(dirs, weights)
        centre, _ = _texel_grid(resolution, 1)
        rim_dirs, _ = direction_fn(_radial_clip(centre[:, :, 0]))
        rim = self.lookup(rim_dirs).to(F64)
        return torch.where((weights.sum(-1) > 0).unsqueeze(-1), avg, rim)

    def to_sphere_map(self, resolution: int, supersample: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
        """World-frame OpenGL sphere map, viewing axis +Z (module docstring).

        Args:
            resolution: R (the image is R x R, the disc inscribed).
            supersample: n x n stratified sub-samples per texel, those inside the disc averaged
                (``dw = 4 dx dy`` is uniform); 1 = texel centre.

        Returns:
            ``(image [R, R, 3], solid_angles [R, R])`` in the map's dtype; solid angles exact, 0
            outside the disc, sum 4 pi. Texels without a sub-sample inside the disc hold the radiance
            at -Z (the rim).
        """
        img = self._disc_image(resolution, supersample, sphere_map_direction, lambda r2: torch.ones_like(r2))
        return img.to(self.dtype), sphere_map_solid_angles(resolution, self.dtype)

    def to_paraboloid(self, resolution: int, supersample: int = 4) -> tuple[torch.Tensor, torch.Tensor]:
        """World-frame dual paraboloid (Heidrich-Seidel; module docstring).

        Args:
            resolution: R per image.
            supersample: n x n stratified sub-samples per texel, those inside the disc averaged with
                weights ``4 / (1 + rho^2)^2``; 1 = texel centre.

        Returns:
            ``(images [2, R, R, 3] front (+Z) and back (-Z), solid_angles [2, R, R])`` in the map's
            dtype; solid angles exact, 0 outside the disc, 2 pi per image. Texels without a
            sub-sample inside the disc hold the radiance of the rim point on their ray.
        """
        jac = lambda r2: 4.0 / (1 + r2) ** 2                                        # noqa: E731
        imgs = torch.stack([self._disc_image(resolution, supersample,
                                             lambda st, side=side: paraboloid_direction(side, st), jac)
                            for side in (0, 1)], dim=0)
        return imgs.to(self.dtype), paraboloid_solid_angles(resolution, self.dtype)

    # ---- export

    def mitsuba_dict(self) -> dict:
        """A Mitsuba 3 ``envmap`` emitter dict that shows this map identically (``bitmap`` of
        ``latlong``, scale 1 since ``latlong`` has it, ``to_world`` the +Y rotation). Needs mitsuba
        with a variant set."""
        import mitsuba as mi

        return {"type": "envmap", "bitmap": mi.Bitmap(self.latlong.to(torch.float32).numpy()),
                "scale": 1.0, "to_world": mi.ScalarTransform4f().rotate([0, 1, 0], self.rotate_deg)}

    def __repr__(self) -> str:
        kind = self.spec["type"] if self.spec else "tensor"
        return (f"EnvMap({kind}, {self.width}x{self.height}, rotate_deg={self.rotate_deg:g}, "
                f"scale={self.scale:g}, dtype={self.dtype})")


def _radial_clip(st: torch.Tensor) -> torch.Tensor:
    """Image positions outside the unit disc moved onto its rim along their ray from the centre."""
    x, y = _st_to_xy(st)
    rho = torch.sqrt(x * x + y * y)
    f = torch.where(rho > 1.0, 1.0 / rho.clamp(min=1e-300), torch.ones_like(rho))
    x, y = x * f, y * f
    return torch.stack([(x + 1) / 2, (1 - y) / 2], dim=-1)
