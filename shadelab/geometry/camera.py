"""Pinhole cameras: look-at pose, vertical field of view, pixel-centre rays.

World frame right-handed, +Y up; camera space looks down -Z with +Y up and +X to the right (pyrender's
and OpenGL's). Pixel (row i, column j) of a W x H image has its centre at (j + 0.5, i + 0.5), row 0 at
the top, and its primary ray passes through that centre: the same ray for the rasteriser, the
G-buffer, the reference and Mitsuba's ``perspective`` sensor with ``fov_axis: y``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

__all__ = ["Camera"]

F64 = torch.float64


@dataclass(frozen=True)
class Camera:
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov_deg: float = 45.0

    def basis(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """World-space unit (right, up, forward) vectors, float64."""
        eye = torch.tensor(self.position, dtype=F64)
        forward = torch.tensor(self.look_at, dtype=F64) - eye
        forward = forward / forward.norm()
        right = torch.linalg.cross(forward, torch.tensor(self.up, dtype=F64))
        right = right / right.norm()
        up = torch.linalg.cross(right, forward)
        return right, up, forward

    def world_from_camera(self) -> torch.Tensor:
        """4x4 pose (camera to world), the matrix pyrender's camera node takes."""
        right, up, forward = self.basis()
        m = torch.eye(4, dtype=F64)
        m[:3, 0], m[:3, 1], m[:3, 2] = right, up, -forward
        m[:3, 3] = torch.tensor(self.position, dtype=F64)
        return m

    def ray_directions(self, width: int, height: int) -> torch.Tensor:
        """Unit world-space directions ``[H, W, 3]`` float64 through every pixel centre."""
        right, up, forward = self.basis()
        t = math.tan(math.radians(self.fov_deg) / 2.0)
        aspect = width / height
        x = ((torch.arange(width, dtype=F64) + 0.5) / width * 2.0 - 1.0) * t * aspect
        y = (1.0 - (torch.arange(height, dtype=F64) + 0.5) / height * 2.0) * t
        d = x[None, :, None] * right + y[:, None, None] * up + forward
        return d / d.norm(dim=-1, keepdim=True)

    def origin(self) -> torch.Tensor:
        return torch.tensor(self.position, dtype=F64)
