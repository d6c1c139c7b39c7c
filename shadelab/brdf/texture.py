"""Textures: spatially varying material parameters, looked up by UV.

``Texture.sample(uv)`` maps ``[N, 2]`` texture coordinates to ``[N, C]`` values. UV convention: u to
the right, v up, (0, 0) the bottom-left corner of the image (OpenGL's and OBJ's convention), texel
centres at ((i + 0.5)/W, (j + 0.5)/H); wrapping repeats. Lookups are bilinear, the filtering every
real-time technique of the survey assumes.

Scene-file forms (any material parameter, ``height_map`` or ``normal_map``):

- ``{type: texture, path: wood.png, scale: 1.0, tiling: [1, 1], srgb: true}``: an image file (PNG,
  JPEG, EXR, HDR). 8-bit colour images are sRGB-decoded unless ``srgb: false`` (use false for data:
  roughness, exponents, heights, normals); the values are multiplied by ``scale``.
- ``{type: checker, values: [a, b], tiling: [8, 8]}``: a procedural checkerboard of two values
  (numbers or colours), exact (no filtering across squares).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from shadelab.imageio import read_image

__all__ = ["Texture", "ImageTexture", "CheckerTexture", "ConstantTexture", "make_texture"]


class Texture:
    """A function of UV. ``channels`` is C; ``sample(uv [N, 2]) -> [N, C]`` in uv's dtype."""

    channels: int

    def sample(self, uv: torch.Tensor) -> torch.Tensor:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass(eq=False)
class ConstantTexture(Texture):
    value: torch.Tensor            # [C]

    @property
    def channels(self) -> int:
        return int(self.value.shape[-1])

    def sample(self, uv: torch.Tensor) -> torch.Tensor:
        return self.value.to(uv.dtype).expand(uv.shape[0], -1)


@dataclass(eq=False)
class ImageTexture(Texture):
    """Bilinear, repeating lookup into ``image`` ``[H, W, C]`` (row 0 the top, i.e. v = 1)."""

    image: torch.Tensor
    tiling: tuple[float, float] = (1.0, 1.0)

    @property
    def channels(self) -> int:
        return int(self.image.shape[-1])

    def sample(self, uv: torch.Tensor) -> torch.Tensor:
        h, w, _ = self.image.shape
        img = self.image.to(uv.dtype)
        x = uv[:, 0] * self.tiling[0] * w - 0.5
        y = (1.0 - uv[:, 1] * self.tiling[1]) * h - 0.5
        x0, y0 = torch.floor(x), torch.floor(y)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]
        x0, y0 = x0.long(), y0.long()
        x1, y1 = (x0 + 1) % w, (y0 + 1) % h
        x0, y0 = x0 % w, y0 % h
        return ((1 - fy) * ((1 - fx) * img[y0, x0] + fx * img[y0, x1])
                + fy * ((1 - fx) * img[y1, x0] + fx * img[y1, x1]))

    def texel_gradient(self) -> "tuple[ImageTexture, ImageTexture]":
        """Central-difference d/du and d/dv of the image, as textures (for bump mapping)."""
        h, w, _ = self.image.shape
        img = self.image
        ddu = (torch.roll(img, -1, dims=1) - torch.roll(img, 1, dims=1)) * (0.5 * w * self.tiling[0])
        ddv = (torch.roll(img, 1, dims=0) - torch.roll(img, -1, dims=0)) * (0.5 * h * self.tiling[1])
        return ImageTexture(ddu, self.tiling), ImageTexture(ddv, self.tiling)


@dataclass(eq=False)
class CheckerTexture(Texture):
    a: torch.Tensor               # [C]
    b: torch.Tensor               # [C]
    tiling: tuple[float, float] = (8.0, 8.0)

    @property
    def channels(self) -> int:
        return int(self.a.shape[-1])

    def sample(self, uv: torch.Tensor) -> torch.Tensor:
        i = torch.floor(uv[:, 0] * self.tiling[0]) + torch.floor(uv[:, 1] * self.tiling[1])
        odd = (torch.remainder(i, 2.0) == 1.0)[:, None]
        return torch.where(odd, self.b.to(uv.dtype), self.a.to(uv.dtype))


def _as_vec(x, channels: int) -> torch.Tensor:
    v = torch.as_tensor(x, dtype=torch.float64).reshape(-1)
    if channels == 1:
        return v[:1]
    return v.repeat(3) if v.numel() == 1 else v


def make_texture(spec: dict, channels: int) -> Texture:
    """A Texture from a validated scene-file spec (see the module docstring)."""
    kind = spec["type"]
    if kind == "texture":
        img = read_image(spec["path"], srgb=spec.get("srgb"))
        img = img[..., :3] if img.shape[-1] >= 3 else img[..., :1]
        if channels == 1:
            img = img[..., :1]
        elif img.shape[-1] == 1:
            img = np.repeat(img, 3, axis=-1)
        t = torch.from_numpy(np.ascontiguousarray(img)).to(torch.float64) * float(spec.get("scale", 1.0))
        return ImageTexture(t, tuple(spec.get("tiling", (1.0, 1.0))))
    if kind == "checker":
        a, b = spec["values"]
        return CheckerTexture(_as_vec(a, channels), _as_vec(b, channels), tuple(spec["tiling"]))
    raise ValueError(f"unknown texture type {kind!r}")
