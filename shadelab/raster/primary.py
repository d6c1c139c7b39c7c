"""Pixel-centre ray hits in closed form: three affine forms per (camera, triangle) over the image plane.

The G-buffer's barycentrics are those of the pixel's centre ray against its triangle, in float64
(Moller and Trumbore's test, whose terms are triple products). For a pinhole camera every primary ray
leaves the same origin ``o``, and its direction through the pixel centre is, unnormalised, the point
``d' = x r + y u + f`` of the image plane one unit in front of the eye (``(r, u, f)`` the camera's
world-space right, up and forward; ``x, y`` the centre's image-plane coordinates, exactly as
:meth:`shadelab.geometry.camera.Camera.ray_directions` computes them). With ``e1 = v1 - v0``,
``e2 = v2 - v0`` and ``s = o - v0``, Moller-Trumbore's terms are linear in the direction:

    det = d' . (e2 x e1),   det u = d' . (e2 x s),   det v = d' . (s x e1),   det t' = e2 . (s x e1),

so a camera and a triangle fix ten float64 numbers, the coefficients of three affine forms in
``(x, y)`` (``r . W``, ``u . W``, ``f . W`` for each of the three vectors W) and one constant. A pixel
then costs three affine evaluations and three divisions: ``u``, ``v`` as above, ``t' = c / det``, the
distance along the unit ray ``t = t' |d'|`` with ``|d'| = sqrt(x^2 + y^2 + 1)``. This is the
perspective-correct edge-function form of the rasterisation literature (Olano and Greer 1997,
homogeneous 2D rasterisation), evaluated in float64. The forms are stored as structure of arrays,
``[10, B F]``, and a pixel batch gathers each coefficient row with a 1D ``index_select`` into a
contiguous ``[M]`` vector: the arithmetic then streams through contiguous memory (gathering
``[M, 10]`` rows and reading their strided columns, or advanced indexing ``forms[:, key]``, measured
several times slower on the 1024^2 teapot).

All functions are deterministic per pixel: a pixel's values depend on its camera, its image size,
its flat index and its triangle only, never on which other pixels are evaluated with it (the
G-buffer rebuilt from cached ids equals the one rasterised).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.geometry.frames import F64

__all__ = ["PrimaryRays", "image_plane", "barycentrics"]


def image_plane(camera, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Image-plane coordinates of the pixel centres: ``x`` ``[W]`` (columns) and ``y`` ``[H]`` (rows),
    float64, camera frame at unit distance, the same arithmetic as ``Camera.ray_directions``."""
    t = math.tan(math.radians(camera.fov_deg) / 2.0)
    aspect = width / height
    x = ((torch.arange(width, dtype=F64) + 0.5) / width * 2.0 - 1.0) * t * aspect
    y = (1.0 - (torch.arange(height, dtype=F64) + 0.5) / height * 2.0) * t
    return x, y


def _cross0(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Cross products of ``[3, M]`` vectors along dim 0."""
    return torch.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True, eq=False)
class PrimaryRays:
    """The primary rays of ``B`` cameras at ``[H, W]`` pixel centres, and their affine triangle forms.

    ``forms`` ``[10, B F]`` float64 (camera b's triangle f in column ``b F + f``: rows 0-2 the
    coefficients of ``det`` over (x, y, 1), rows 3-5 of ``det u``, rows 6-8 of ``det v``, row 9
    ``det t'``); ``xs`` ``[B W]`` and ``ys`` ``[B H]`` the pixel centres' image-plane coordinates;
    ``basis`` ``[B, 3, 3]`` world-space (right, up, forward) rows; ``origins`` ``[B, 3]``.
    """

    width: int
    height: int
    faces: int
    forms: torch.Tensor
    xs: torch.Tensor
    ys: torch.Tensor
    basis: torch.Tensor
    origins: torch.Tensor

    @classmethod
    def of(cls, cameras, width: int, height: int, vertices: torch.Tensor, faces: torch.Tensor) -> "PrimaryRays":
        """The rays of ``cameras`` and the forms of triangles ``faces`` ``[F, 3]`` over ``vertices`` ``[V, 3]``
        (world frame, float64)."""
        vt = vertices.to(F64).t()                                           # [3, V]
        v0, v1, v2 = vt[:, faces[:, 0]], vt[:, faces[:, 1]], vt[:, faces[:, 2]]
        e1, e2 = v1 - v0, v2 - v0
        n = _cross0(e2, e1)                                                 # [3, F]
        forms, xs, ys, bases, origins = [], [], [], [], []
        for cam in cameras:
            o = cam.origin()
            basis = torch.stack(cam.basis())                                # [3, 3] rows r, u, f
            s = o[:, None] - v0
            a, q = _cross0(e2, s), _cross0(s, e1)
            c = (e2 * q).sum(0)
            forms.append(torch.cat([basis @ n, basis @ a, basis @ q, c[None]]))
            x, y = image_plane(cam, width, height)
            xs.append(x)
            ys.append(y)
            bases.append(basis)
            origins.append(o)
        return cls(width, height, int(faces.shape[0]), torch.cat(forms, 1).contiguous(), torch.cat(xs),
                   torch.cat(ys), torch.stack(bases), torch.stack(origins))

    def coords(self, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(camera [M], x [M], y [M])`` of flat pixel indices ``[M]`` into ``[B * H * W]``."""
        w, h = self.width, self.height
        if self.origins.shape[0] == 1:                                      # one camera: no division by H W
            row = flat // w
            return (torch.zeros((), dtype=torch.int64).expand(flat.shape),
                    torch.index_select(self.xs, 0, flat - row * w), torch.index_select(self.ys, 0, row))
        cam = flat // (h * w)
        rest = flat - cam * (h * w)
        row = rest // w
        col = rest - row * w
        return cam, torch.index_select(self.xs, 0, cam * w + col), torch.index_select(self.ys, 0, cam * h + row)

    def hits(self, cam: torch.Tensor, x: torch.Tensor, y: torch.Tensor, face: torch.Tensor,
             distance: bool = True) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Float64 ``(t [M], u [M], v [M])`` of the pixel rays at ``(cam, x, y)`` against global faces
        ``face`` ``[M]``: the distance along the unit ray (``t'`` along ``d'`` when not ``distance``)
        and the barycentrics of corners 1 and 2 (corner 0's is ``1 - u - v``); planes, so ``u, v`` may
        fall outside [0, 1]; a ray parallel to the plane gives non-finite values."""
        key = face if self.forms.shape[1] == self.faces else cam * self.faces + face
        c = [torch.index_select(row, 0, key) for row in self.forms]        # 10 x [M], contiguous
        det = _affine(c[0], c[1], c[2], x, y)
        u = _affine(c[3], c[4], c[5], x, y).div_(det)
        v = _affine(c[6], c[7], c[8], x, y).div_(det)
        t = c[9].div_(det)
        if distance:
            t = t * torch.sqrt(x * x + y * y + 1.0)
        return t, u, v

    def directions(self, cam: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Unit world-space directions ``[M, 3]`` float64 of the pixel rays at ``(cam, x, y)``."""
        if self.basis.shape[0] == 1:
            right, up, forward = self.basis[0]
        else:
            right, up, forward = self.basis[cam, 0], self.basis[cam, 1], self.basis[cam, 2]
        d = x[:, None] * right + y[:, None] * up + forward
        return d / d.norm(dim=-1, keepdim=True)


def _affine(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``a x + b y + c`` elementwise, each operation rounded on its own (no fused multiply-add, so a
    value never depends on where in a vector it sits)."""
    out = a * x
    out += b * y
    out += c
    return out


def barycentrics(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``[M, 3]`` barycentrics ``(1 - u - v, u, v)``."""
    return torch.stack([1.0 - u - v, u, v], dim=-1)
