"""Cube maps, sphere maps and dual paraboloids: directions, coordinates, exact texel solid angles, lookups.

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
  ray from the centre. The map itself, (x, y) <-> d, is :func:`paraboloid_project` and
  :func:`paraboloid_unproject`, the one implementation of the parabolic map in shadelab: the parabolic
  BRDF factor maps of ``techniques._factor`` (one hemisphere in the local shading frame, row index
  along +y, texels outside the disc holding the lower-hemisphere continuation of the inverse instead of
  the rim, so that a tabulated BRDF extends smoothly past the horizon) use it too.

Lookups (``cube_lookup``, ``sphere_map_lookup``, ``paraboloid_lookup``) compute their coordinates and filter
in float64 (their results' bits), or in float32 where the caller passes ``dtype=torch.float32`` and neither
map nor directions are float64 (:func:`lookup_dtype`; the shading kernels' case, equal up to float32
rounding); :func:`image_coords` gives a layout's (image, s, t) in the directions' own dtype for kernels
that read several maps at once.

Disc texels' solid angles are exact: by Green's theorem on the radial density, the solid angle of
``[0, a] x [0, b]`` inside the disc is ``e(a, y_r) + e(b, x_t) + Phi(1) (atan2(b, x_t) - atan2(y_r, a))``
with ``y_r = min(b, sqrt(1 - a^2))``, ``x_t = min(a, sqrt(1 - b^2))`` (a, b clipped to 1), the edge
integral ``e(c, t) = 2 c t`` (sphere map, ``Phi(1) = 2``) or ``2 c / sqrt(1 + c^2) atan(t / sqrt(1 +
c^2))`` (paraboloid, ``Phi(1) = 1``), and texels by inclusion-exclusion of their signed corners.

"""

from __future__ import annotations


import torch

from shadelab.brdf.texture import sample_2d, texel_coordinate
from shadelab.lighting.latlong import F64, _f64, _normalize

__all__ = ["CUBE_FACES", "cube_direction", "cube_coords", "cube_texel_directions", "cube_solid_angles",
           "cube_lookup", "sphere_map_direction", "sphere_map_coords", "sphere_map_solid_angles",
           "sphere_map_lookup", "paraboloid_project", "paraboloid_unproject", "paraboloid_direction",
           "paraboloid_coords", "paraboloid_solid_angles", "paraboloid_lookup", "image_coords", "lookup_dtype"]

#: Cube face order (OpenGL's GL_TEXTURE_CUBE_MAP_POSITIVE_X + f).
CUBE_FACES = ("+x", "-x", "+y", "-y", "+z", "-z")


# ------------------------------------------------------------------------- image helpers

def _texel_grid(resolution: int, sub: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Sub-sample positions ``st`` ``[R, R, sub*sub, 2]`` (stratified centres) of every texel."""
    k = (torch.arange(sub, dtype=F64) + 0.5) / sub
    base = torch.arange(resolution, dtype=F64)
    s = (base[None, :, None, None] + k[None, None, None, :]) / resolution        # col
    t = (base[:, None, None, None] + k[None, None, :, None]) / resolution        # row
    s, t = torch.broadcast_tensors(s, t)
    return torch.stack([s, t], dim=-1).reshape(resolution, resolution, sub * sub, 2), k


def _bilinear_images(images: torch.Tensor, index: torch.Tensor, s: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup (:func:`shadelab.brdf.texture.sample_2d`), clamped to the edge texels, in
    ``images[index]`` (``[F, R, R, C]``) at image positions ``(s, t)`` ``[...]``, filtered in the
    positions' dtype (:func:`lookup_dtype`), returned ``[..., C]`` in the images' dtype."""
    r = images.shape[1]
    x, y = texel_coordinate(s, r), texel_coordinate(t, r)
    return sample_2d(images, x, y, layer=index).to(images.dtype)


def lookup_dtype(images: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.dtype:
    """The dtype a lookup computes its coordinates and filter in: float64 (the default, whatever the
    map's and the directions' dtypes: the lookups' bits), or ``dtype`` where a caller asks for float32
    and neither the map nor the directions are float64 (the shading kernels' case: the same values up
    to float32 rounding of the coordinates)."""
    if dtype is None or dtype == F64 or images.dtype == F64 or dirs.dtype == F64:
        return F64
    return dtype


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
    face, s, t = _cube_face_st(_f64(dirs))
    return face, torch.stack([s, t], dim=-1)


def _cube_face_st(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`cube_coords` in ``d``'s dtype, the coordinates apart: ``(face [...] long, s [...], t [...])``.
    The face's (sc, tc, ma) are selected by ``torch.where`` (the same values as the table of the OpenGL
    spec, so float64 input gives :func:`cube_coords`' bits)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = x.abs(), y.abs(), z.abs()
    is_x = (ax >= ay) & (ax >= az)
    is_y = ~is_x & (ay >= az)
    px, py, pz = x >= 0, y >= 0, z >= 0
    face = torch.where(is_x, (~px).long(), torch.where(is_y, 2 + (~py).long(), 4 + (~pz).long()))
    nx, nz = -x, -z
    sc = torch.where(is_x, torch.where(px, nz, z), torch.where(is_y | pz, x, nx))
    tc = torch.where(is_y, torch.where(py, z, nz), -y)
    ma = torch.where(is_x, ax, torch.where(is_y, ay, az))
    ma = ma.clamp_(min=1e-300 if d.dtype == F64 else torch.finfo(d.dtype).tiny)
    return face, (sc / ma + 1) / 2, (tc / ma + 1) / 2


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


def cube_lookup(faces: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Bilinear cube-map lookup (within a face, clamped to its edge texels).

    Args:
        faces: ``[6, R, R, C]`` in :data:`CUBE_FACES` order (as :meth:`EnvMap.to_cube` returns).
        dirs: ``[..., 3]`` world directions.
        dtype: None (float64 arithmetic) or float32 (:func:`lookup_dtype`).

    Returns:
        ``[..., C]`` in the dtype of ``faces``.
    """
    dirs = torch.as_tensor(dirs)
    face, s, t = _cube_face_st(dirs.to(lookup_dtype(faces, dirs, dtype)))
    return _bilinear_images(faces, face, s, t)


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
    return torch.stack(_sphere_map_st(_f64(dirs)), dim=-1)


def _sphere_map_st(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`sphere_map_coords` in ``d``'s dtype, ``(s [...], t [...])``."""
    d = _normalize(d)
    m = 2 * torch.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + (d[..., 2] + 1) ** 2)
    back = m < 1e-12
    m = torch.where(back, torch.ones_like(m), m)
    x = torch.where(back, torch.ones_like(m), 2 * d[..., 0] / m)
    y = torch.where(back, torch.zeros_like(m), 2 * d[..., 1] / m)
    return (x + 1) / 2, (1 - y) / 2


def sphere_map_solid_angles(resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[R, R]`` exact texel solid angles of the sphere map (0 outside the disc), summing to 4 pi."""
    return _disc_solid_angles(resolution, "sphere").to(dtype)


def sphere_map_lookup(image: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Bilinear (edge-clamped) sphere-map lookup: ``image [R, R, C]``, world ``dirs [..., 3]`` ->
    ``[..., C]`` (``dtype``: :func:`lookup_dtype`)."""
    dirs = torch.as_tensor(dirs)
    s, t = _sphere_map_st(dirs.to(lookup_dtype(image, dirs, dtype)))
    return _bilinear_images(image[None], torch.zeros((), dtype=torch.long).expand(s.shape), s, t)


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
    return _normalize(paraboloid_unproject(xi, yi, sign, r2)), inside


def paraboloid_project(d: torch.Tensor) -> torch.Tensor:
    """The parabolic map of Heidrich and Seidel [28]: unit directions ``[..., 3]`` -> ``(x, y) = (d_x, d_y) /
    (1 + |d_z|)`` ``[..., 2]`` in the unit disc (the front image for d_z >= 0, the back one for d_z < 0),
    in ``d``'s dtype."""
    return d[..., :2] * (1.0 / (1.0 + d[..., 2].abs())).unsqueeze(-1)


def paraboloid_unproject(x: torch.Tensor, y: torch.Tensor, sign: float | torch.Tensor = 1.0,
                         r2: torch.Tensor | None = None) -> torch.Tensor:
    """The inverse of :func:`paraboloid_project`: ``(2x, 2y, sign (1 - rho^2)) / (1 + rho^2)`` ``[..., 3]``
    (``sign`` +1 front, -1 back; ``r2`` = rho^2 = x^2 + y^2 unless given), unit inside the unit disc;
    outside it the formula continues onto the other hemisphere. In ``x``'s dtype."""
    if r2 is None:
        r2 = x * x + y * y
    z = 1.0 - r2
    if torch.is_tensor(sign) or sign != 1.0:
        z = sign * z
    return torch.stack([2.0 * x, 2.0 * y, z], dim=-1) / (1.0 + r2).unsqueeze(-1)


def paraboloid_coords(dirs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``[..., 3]`` world directions -> ``(side [...] long, st [..., 2] float64)``."""
    side, s, t = _paraboloid_side_st(_f64(dirs))
    return side, torch.stack([s, t], dim=-1)


def _paraboloid_side_st(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`paraboloid_coords` in ``d``'s dtype, ``(side [...] long, s [...], t [...])``."""
    d = _normalize(d)
    side = (d[..., 2] < 0).long()
    xy = paraboloid_project(d)
    return side, (xy[..., 0] + 1) / 2, (1 - xy[..., 1]) / 2


def paraboloid_solid_angles(resolution: int, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[2, R, R]`` exact texel solid angles of the front and back images (0 outside the disc),
    2 pi each, 4 pi together."""
    return _disc_solid_angles(resolution, "paraboloid").expand(2, resolution, resolution).to(dtype).contiguous()


def paraboloid_lookup(images: torch.Tensor, dirs: torch.Tensor, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Bilinear (edge-clamped) dual-paraboloid lookup: ``images [2, R, R, C]``, world
    ``dirs [..., 3]`` -> ``[..., C]`` (``dtype``: :func:`lookup_dtype`)."""
    dirs = torch.as_tensor(dirs)
    side, s, t = _paraboloid_side_st(dirs.to(lookup_dtype(images, dirs, dtype)))
    return _bilinear_images(images, side, s, t)



def _radial_clip(st: torch.Tensor) -> torch.Tensor:
    """Image positions outside the unit disc moved onto its rim along their ray from the centre."""
    x, y = _st_to_xy(st)
    rho = torch.sqrt(x * x + y * y)
    f = torch.where(rho > 1.0, 1.0 / rho.clamp(min=1e-300), torch.ones_like(rho))
    x, y = x * f, y * f
    return torch.stack([(x + 1) / 2, (1 - y) / 2], dim=-1)


def image_coords(kind: str, dirs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The image, column and row positions of world directions ``[..., 3]`` in a ``cube``, ``sphere``
    (map) or ``paraboloid`` layout, in ``dirs``' dtype (no float64 copy): ``(layer [...] long, s [...],
    t [...])`` with ``(s, t)`` as :func:`cube_coords`, :func:`sphere_map_coords` and
    :func:`paraboloid_coords` give them (their bits for float64 ``dirs``); ``layer`` is the cube face,
    the paraboloid side, or 0 for the sphere map (one image: index ``image[None]``)."""
    if kind == "cube":
        return _cube_face_st(dirs)
    if kind == "sphere":
        s, t = _sphere_map_st(dirs)
        return torch.zeros((), dtype=torch.long).expand(s.shape), s, t
    if kind == "paraboloid":
        return _paraboloid_side_st(dirs)
    raise ValueError(f"image_coords: expected cube, sphere or paraboloid, got {kind!r}")
