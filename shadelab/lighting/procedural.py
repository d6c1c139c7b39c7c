"""Procedural environment maps: the Preetham clear sky with a sun, studio lights, exact band-limited SH fields.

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
from typing import Mapping, Sequence

import numpy as np
import torch

from shadelab.lighting.latlong import F64, _cell_theta_bounds, _f64, _normalize, latlong_node_directions
from shadelab.lighting.sh import sh_eval, sphere_quadrature

__all__ = ["preetham_sky", "studio_radiance", "sun_direction", "XYZ_TO_LINEAR_SRGB"]

#: CIE XYZ -> linear sRGB (Rec. 709 primaries, D65 white), Lindbloom's matrix.
XYZ_TO_LINEAR_SRGB = ((3.2404542, -1.5371385, -0.4985314),
                      (-0.9692660, 1.8760108, 0.0415560),
                      (0.0556434, -0.2040259, 1.0572252))

#: Cube face order (OpenGL's GL_TEXTURE_CUBE_MAP_POSITIVE_X + f).
_BASE_SUB = 4          # procedural texels: sub-samples per axis (sky 2, studio 1) ...
_FINE_SUB = 16         # ... and near a sun, a light or the horizon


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


