"""The procedural shapes of :mod:`shadelab.geometry.shapes` with jvp partials: the oracle of
``test_shape_derivatives.py``.

Each shape's surface P(u, v) ``[N, 2] -> [N, 3]`` (world frame, before the teapot's scaling) is the
library's own evaluation (its ``_*_surface`` functions, the teapot's patches, the plane's and height
field's expressions), tessellated by :func:`shadelab.geometry.shapes.parametric_mesh` *without* the
closed-form partials, so dP/du and dP/dv come from forward-mode automatic differentiation
(``torch.func.jvp``) in float64: an independent check of the closed forms (the meshes' normals and
tangents), not a copy of them. The teapot is tessellated patch by patch and merged (the library batches
its 32 patches), and scaled by bounds sampled here; the torus knot's Frenet frame comes from jvp
derivatives of its curve (the library's from the closed forms c', c''), so the knot's positions are
checked as well. The closed forms must give the same meshes (vertices, normals, tangents, UVs, faces)
to 1e-12. Not a test module (no ``test_`` prefix); nothing in the library imports it.
"""

from __future__ import annotations

import math

import torch
from torch.func import jvp

from shadelab.geometry import shapes
from shadelab.geometry.frames import F64, unit
from shadelab.geometry.mesh import Mesh

__all__ = ["sphere", "torus", "teapot", "torus_knot", "bumpy_sphere", "heightfield", "plane"]


def sphere(radius: float = 1.0, subdivisions: int = 3) -> Mesh:
    n = 2 ** subdivisions
    return shapes.parametric_mesh(shapes._sphere_surface(radius)[0], 8 * n, 4 * n)


def bumpy_sphere(radius: float = 1.0, amplitude: float = 0.08, frequency: float = 6.0,
                 subdivisions: int = 4) -> Mesh:
    n = 2 ** subdivisions
    return shapes.parametric_mesh(shapes._bumpy_sphere_surface(radius, amplitude, frequency)[0], 8 * n, 4 * n)


def torus(major_radius: float = 1.0, minor_radius: float = 0.35, subdivisions: int = 3) -> Mesh:
    n = 2 ** subdivisions
    return shapes.parametric_mesh(shapes._torus_surface(major_radius, minor_radius)[0], 8 * n, 4 * n)


def torus_knot(p: int = 2, q: int = 3, radius: float = 0.7, tube_offset: float = 0.3,
               tube_radius: float = 0.12, subdivisions: int = 3) -> Mesh:
    """The (p, q) torus knot's tube, its Frenet frame from jvp derivatives of the curve."""
    def curve(t: torch.Tensor) -> torch.Tensor:
        a = 2.0 * math.pi * t
        ring = radius + tube_offset * torch.cos(q * a)
        return torch.stack([ring * torch.cos(p * a), tube_offset * torch.sin(q * a),
                            ring * torch.sin(p * a)], -1)

    def d1(t: torch.Tensor) -> torch.Tensor:
        return jvp(curve, (t,), (torch.ones_like(t),))[1]

    def d2(t: torch.Tensor) -> torch.Tensor:
        return jvp(d1, (t,), (torch.ones_like(t),))[1]

    def fn(uv: torch.Tensor) -> torch.Tensor:
        t = uv[:, 0]
        tangent = unit(d1(t))
        acc = d2(t)
        normal = unit(acc - (acc * tangent).sum(-1, keepdim=True) * tangent)
        binormal = torch.linalg.cross(tangent, normal)
        s = 2.0 * math.pi * uv[:, 1]
        radial = torch.cos(s)[:, None] * normal - torch.sin(s)[:, None] * binormal
        return curve(t) + tube_radius * radial

    n = 2 ** subdivisions
    return shapes.parametric_mesh(fn, 32 * n, 4 * n)


def teapot(subdivisions: int = 2) -> Mesh:
    """The 32 patches tessellated one by one and merged, scaled to a bounding box 2 wide along x."""
    n = 2 ** (subdivisions + 1)
    patches = [fn for fn, _partials in shapes._teapot_patches()]
    mesh = shapes.merge([shapes.parametric_mesh(fn, n, n) for fn in patches])
    t = torch.linspace(0.0, 1.0, 129, dtype=F64)
    uv = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)
    pts = torch.cat([fn(uv) for fn in patches])
    lo, hi = pts.min(0).values, pts.max(0).values
    centre, width = 0.5 * (lo + hi), float(hi[0] - lo[0])
    m = torch.eye(4, dtype=F64) * (2.0 / width)
    m[3, 3] = 1.0
    m[:3, 3] = -centre * (2.0 / width)
    return mesh.transformed(m)


def heightfield(size: float = 2.0, amplitude: float = 0.1, function: str = "bumps",
                frequency: float = 4.0, seed: int = 0, subdivisions: int = 4) -> Mesh:
    """The procedural height field (the library's takes jvp partials too: this pins its mesh)."""
    h = shapes.HEIGHT_FUNCTIONS[function]

    def fn(uv: torch.Tensor) -> torch.Tensor:
        u, v = uv[:, 0], uv[:, 1]
        return torch.stack([size * (u - 0.5), amplitude * h(u, v, frequency, seed), size * (0.5 - v)], -1)

    n = 4 * 2 ** subdivisions
    return shapes.parametric_mesh(fn, n, n)


def plane(size: float = 4.0, subdivisions: int = 0) -> Mesh:
    def fn(uv: torch.Tensor) -> torch.Tensor:
        u, v = uv[:, 0], uv[:, 1]
        return torch.stack([size * (u - 0.5), torch.zeros_like(u), size * (0.5 - v)], -1)

    n = 4 * 2 ** subdivisions
    return shapes.parametric_mesh(fn, n, n)
