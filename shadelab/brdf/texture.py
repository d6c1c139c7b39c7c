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

The texture unit (one sampler for every texel grid of shadelab and the techniques: material textures,
lookup tables, horizon maps, parabolic and environment maps):

- texel space: texel i of a grid of R texels has its centre at the continuous index i
  (:func:`texel_coordinate` maps a coordinate whose range [lo, hi] spans the grid's edges there;
  :func:`texel_centres` is the inverse at the centres);
- ``wrap``: ``clamp`` (GL_CLAMP_TO_EDGE: an index outside [0, R - 1] takes the edge texel, and the
  filter holds the edge value over the outer half texels; NaN reads texel 0) or ``repeat``
  (GL_REPEAT);
- ``filter``: ``nearest`` (the texel whose cell holds the index) or ``linear`` (GL_LINEAR: linear
  between the two nearest texel centres in 1D, bilinear in 2D, as ``a + w (b - a)`` along the
  columns, then along the rows), in the dtype of the coordinates;
- ``precision`` (:data:`PRECISIONS`): how texels are stored, :func:`quantize` and
  :func:`dequantize`. ``8bit``: a unorm code round(255 t) (uint8) of t = (value - offset) / scale
  clamped to [0, 1]; ``fp16``: t as IEEE half; ``fp32``: t as float32. Read back as
  t scale + offset ("range scaling": the caller picks scale and offset, e.g. scale = max |value|
  against fp16 overflow, or [offset, offset + scale] = the range of the values for 8 bit).
  The samplers take the stored texels with their ``scale`` and ``offset`` and filter the values
  they stand for.

The samplers read texels as rows of the flattened image with one ``index_select`` for all taps (an image
with at most a quarter as many texel rows as points is first laid out as texel quads, each texel with
its right, lower and lower-right neighbours, so that a point's four taps are one row; issue 14) and
filter in place; the arithmetic is the one above, so the values are the same bits whichever gather
reads them (tests/shadelab/brdf/test_texture_sampler.py checks them against the per-tap sampler).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from shadelab.imageio import read_image

__all__ = ["Texture", "ImageTexture", "CheckerTexture", "ConstantTexture", "make_texture", "value_range", "WRAPS",
           "FILTERS", "PRECISIONS", "texel_centres", "texel_coordinate", "taps_1d", "bilinear_taps", "sample_1d",
           "sample_2d", "quantize", "dequantize"]

#: Texture addressing modes (GL_CLAMP_TO_EDGE, GL_REPEAT).
WRAPS = ("clamp", "repeat")
#: Texture filters (GL_NEAREST, GL_LINEAR).
FILTERS = ("nearest", "linear")
#: Texel storage precisions, the ``precision`` knob of every technique that stores a texture.
PRECISIONS = ("8bit", "fp16", "fp32")


# ------------------------------------------------------------------------------- the texture unit

def texel_centres(count: int, lo: float = 0.0, hi: float = 1.0, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``[count]`` coordinates of the texel centres of a grid spanning [lo, hi]: lo + (i + 1/2)/R (hi - lo)."""
    i = torch.arange(count, dtype=dtype)
    return lo + (i + 0.5) / count * (hi - lo)


def texel_coordinate(coord: torch.Tensor, count: int, lo: float = 0.0, hi: float = 1.0) -> torch.Tensor:
    """The continuous texel index of ``coord`` on a grid of ``count`` texels spanning [lo, hi] (the
    centre of texel i at i): (coord - lo) / (hi - lo) R - 1/2."""
    return (coord - lo) / (hi - lo) * count - 0.5


def _check(wrap: str, filter: str) -> None:
    if wrap not in WRAPS:
        raise ValueError(f"wrap: expected one of {', '.join(WRAPS)}, got {wrap!r}")
    if filter not in FILTERS:
        raise ValueError(f"filter: expected one of {', '.join(FILTERS)}, got {filter!r}")


def taps_1d(x: torch.Tensor, count: int, wrap: str = "clamp", filter: str = "linear"):
    """The texels and weight of a lookup at continuous texel indices ``x`` ``[...]`` on an axis of
    ``count`` texels: ``(i0, i1, w)``, the value being ``v[i0] + w (v[i1] - v[i0])`` (nearest: i0 = i1,
    w = 0). Linear filtering always has ``i1 = i0 + 1`` (mod ``count`` with ``repeat``; ``i1 = i0`` on an
    axis of one texel), which :func:`sample_2d`'s gathers rely on."""
    _check(wrap, filter)
    i0, w = _taps(x, count, wrap, filter)
    if filter == "nearest":
        return i0, i0, w
    if wrap == "repeat":
        return i0, (i0 + 1) % count, w
    return i0, (i0 + 1).clamp_(max=count - 1) if count < 2 else i0 + 1, w


def _taps(x: torch.Tensor, count: int, wrap: str, filter: str) -> tuple[torch.Tensor, torch.Tensor]:
    """``(i0 [...] long, w [...])`` of :func:`taps_1d`: the first texel and the second's weight."""
    if filter == "nearest":
        i = torch.floor(torch.nan_to_num(x, nan=0.0).add_(0.5))
        i = i.long() % count if wrap == "repeat" else i.clamp_(0, count - 1).long()
        return i, torch.zeros_like(x)
    if wrap == "repeat":
        f = torch.floor(x)
        return f.long() % count, x - f
    s = torch.nan_to_num(x, nan=0.0).clamp_(0.0, float(count - 1))
    i0 = torch.floor(s).clamp_(max=max(count - 2, 0))                # integral values: s - i0 is exact
    return i0.long(), s.sub_(i0)


def bilinear_taps(x: torch.Tensor, y: torch.Tensor, width: int, height: int, wrap: str = "clamp"):
    """The four texels and weights of a bilinear lookup at continuous indices (column ``x``, row ``y``)
    ``[N]``: ``(index [N, 4] flat row-major into [height * width], weights [N, 4])``, in the order
    (y0, x0), (y0, x1), (y1, x0), (y1, x1); for a linear operator on the texels (least squares)."""
    x0, x1, wx = taps_1d(x, width, wrap)
    y0, y1, wy = taps_1d(y, height, wrap)
    idx = torch.stack([y0 * width + x0, y0 * width + x1, y1 * width + x0, y1 * width + x1], dim=-1)
    w = torch.stack([(1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy], dim=-1)
    return idx, w


def quantize(values: torch.Tensor, precision: str, scale=1.0, offset=0.0) -> torch.Tensor:
    """The texels that store ``values`` at ``precision`` with range scaling (``scale``, ``offset``:
    floats, or tensors broadcasting over ``values``; module docstring)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision: expected one of {', '.join(PRECISIONS)}, got {precision!r}")
    t = values
    if not _is_zero(offset):
        t = t - offset
    if torch.is_tensor(scale):
        t = t / scale.clamp_min(1e-300)
    elif scale != 1.0:
        t = t / max(float(scale), 1e-300)
    if precision == "fp32":
        return t.to(torch.float32)
    if precision == "fp16":
        return t.to(torch.float16)
    return torch.round(t.clamp(0.0, 1.0) * 255.0).to(torch.uint8)


def dequantize(texels: torch.Tensor, dtype: torch.dtype, scale=1.0, offset=0.0) -> torch.Tensor:
    """The values stored ``texels`` stand for, in ``dtype`` (:func:`quantize`'s inverse up to its rounding)."""
    v = texels.to(dtype)
    if texels.dtype == torch.uint8:
        v = v / 255.0
    if torch.is_tensor(scale):
        v = v * scale.clamp_min(1e-300).to(dtype)
    elif scale != 1.0:
        v = v * max(float(scale), 1e-300)
    if not _is_zero(offset):
        v = v + (offset.to(dtype) if torch.is_tensor(offset) else offset)
    return v


def _is_zero(x) -> bool:
    return not torch.is_tensor(x) and x == 0.0


def _weight(w: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return w.reshape(w.shape + (1,) * (like.dim() - w.dim()))


def sample_1d(table: torch.Tensor, x: torch.Tensor, wrap: str = "clamp", filter: str = "linear",
              scale=1.0, offset=0.0, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Lookup of a 1D texture ``table`` ``[R, ...]`` (stored texels, read with ``scale``, ``offset``) at
    continuous texel indices ``x`` ``[N]`` -> ``[N, ...]``, filtered in ``dtype`` (default: ``x``'s)."""
    _check(wrap, filter)
    dtype = dtype or x.dtype
    count = table.shape[0]
    i0, w = _taps(x, count, wrap, filter)
    shape, tail = i0.shape, tuple(table.shape[1:])
    i0 = i0.reshape(-1)
    if filter == "nearest":
        return dequantize(table.index_select(0, i0), dtype, scale, offset).reshape(shape + tail)
    if wrap == "repeat":
        i1 = torch.where(i0 == count - 1, i0 + (1 - count), i0 + 1)
    else:
        i1 = i0 + 1 if count > 1 else i0
    m = i0.numel()
    v = dequantize(table.index_select(0, torch.cat([i0, i1])), dtype, scale, offset)
    a, b = v[:m], v[m:]
    return b.sub_(a).mul_(_weight(w.to(dtype).reshape(-1), a)).add_(a).reshape(shape + tail)   # a + w (b - a)


def sample_2d(image: torch.Tensor, x: torch.Tensor, y: torch.Tensor, wrap: str = "clamp", filter: str = "linear",
              scale=1.0, offset=0.0, layer: torch.Tensor | None = None,
              channel: torch.Tensor | None = None, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Lookup of a 2D texture at continuous texel indices: column ``x``, row ``y`` ``[N]``.

    Args:
        image: stored texels ``[H, W, ...]``, or ``[L, H, W, ...]`` with ``layer`` (cube faces, the
            images of a dual paraboloid, one map per view).
        scale, offset: the range scaling of the stored texels (:func:`dequantize`).
        layer: ``[N]`` long, the image each point reads (None: a single image).
        channel: ``[N]`` long, the index into the axis after W each point reads (None: all of them).
        dtype: the dtype the filter computes in (default: ``x``'s; the weights are ``x``'s, cast).

    Returns:
        ``[N, ...]`` in ``dtype`` (``[N]`` with ``channel`` on a ``[H, W, C]`` image).

    ``x``, ``y``, ``layer`` and ``channel`` may have any shapes that broadcast together (``[...]``; the
    result is ``[..., tail]``). The texels are read as rows of the flattened image, one gather for all
    four taps (:func:`_quads`: a small image's texel quads, one row per point), and filtered as
    ``a + w (b - a)`` along the columns, then along the rows: the module docstring's GL_LINEAR, the
    same bits whichever gather reads them.
    """
    _check(wrap, filter)
    dtype = dtype or x.dtype
    img = image if layer is not None else image.unsqueeze(0)                   # [L, H, W, ...]
    h, w = img.shape[1], img.shape[2]
    tail = tuple(img.shape[3:])
    k = 1
    if channel is not None:
        k, tail = tail[0], tail[1:]
    img = img.reshape((img.shape[0], h, w, k) + tail)                          # [L, H, W, K, *tail]
    x0, wx = _taps(x, w, wrap, filter)
    y0, wy = _taps(y, h, wrap, filter)
    base = y0 * w if layer is None else (layer.long() * h + y0) * w
    base = base + x0
    if channel is not None:
        base = base * k + channel.long()
    shape = base.shape
    base = base.reshape(-1)
    m = base.numel()
    t = 1
    for n in tail:
        t *= n
    rows = img.reshape(-1, t)                                                  # [L H W K, prod(tail)]
    if filter == "nearest":
        return dequantize(rows.index_select(0, base), dtype, scale, offset).reshape(shape + tail)
    if 4 * rows.shape[0] <= m:                                                 # small image: a quad row a point
        v = dequantize(_quads(img, wrap).reshape(-1, 4 * t), dtype, scale, offset).index_select(0, base)
    else:
        if wrap == "repeat":
            dx = torch.where(x0.expand(shape).reshape(-1) == w - 1, 1 - w, 1) * k
            dy = torch.where(y0.expand(shape).reshape(-1) == h - 1, 1 - h, 1) * (w * k)
            idx = torch.stack([base, base + dx, base + dy, base + dx + dy], dim=1)
        else:                                                                  # clamp: i1 = i0 + 1 (or i0)
            dx, dy = (k if w > 1 else 0), (w * k if h > 1 else 0)
            idx = torch.stack([base, base + dx, base + dy, base + (dx + dy)], dim=1)
        v = dequantize(rows.index_select(0, idx.reshape(-1)), dtype, scale, offset)
    v = v.view(m, 2, 2, t)                                                     # [m, (y0, y1), (x0, x1), t]
    wx = wx.to(dtype).expand(shape).reshape(m, 1, 1)
    wy = wy.to(dtype).expand(shape).reshape(m, 1)
    left = v[:, :, 0]
    rows2 = torch.sub(v[:, :, 1], left).mul_(wx).add_(left)                   # (top, bottom) = a + wx (b - a), ...
    top = rows2[:, 0]
    return torch.sub(rows2[:, 1], top).mul_(wy).add_(top).reshape(shape + tail)


def _quads(img: torch.Tensor, wrap: str) -> torch.Tensor:
    """``[L H W K, 4, *tail]`` from ``img`` ``[L, H, W, K, *tail]``: for every texel and slice k the
    texel, its right, lower and lower-right neighbours (the taps :func:`taps_1d` pairs with it: clamped
    at the last column and row, or wrapped with ``repeat``), in :func:`bilinear_taps`' order."""
    if wrap == "repeat":
        right = torch.roll(img, -1, dims=2)
    else:
        right = torch.cat([img[:, :, 1:], img[:, :, -1:]], dim=2) if img.shape[2] > 1 else img
    pair = torch.stack([img, right], dim=4)                                    # [L, H, W, K, 2, *tail]
    if wrap == "repeat":
        down = torch.roll(pair, -1, dims=1)
    else:
        down = torch.cat([pair[:, 1:], pair[:, -1:]], dim=1) if img.shape[1] > 1 else pair
    quad = torch.cat([pair, down], dim=4)                                      # [L, H, W, K, 4, *tail]
    return quad.reshape((-1,) + tuple(quad.shape[4:]))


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
    """Bilinear, repeating lookup (:func:`sample_2d`) into ``image`` ``[H, W, C]`` (row 0 the top, i.e. v = 1)."""

    image: torch.Tensor
    tiling: tuple[float, float] = (1.0, 1.0)

    @property
    def channels(self) -> int:
        return int(self.image.shape[-1])

    def sample(self, uv: torch.Tensor) -> torch.Tensor:
        h, w, _ = self.image.shape
        x = texel_coordinate(uv[:, 0] * self.tiling[0], w)
        y = texel_coordinate(1.0 - uv[:, 1] * self.tiling[1], h)
        return sample_2d(self.image, x, y, wrap="repeat")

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


def value_range(value) -> tuple[float, float]:
    """(min, max) of a material parameter's values: a constant (tensor or number) or a :class:`Texture`
    (an image's texels, a checker's two values)."""
    if isinstance(value, CheckerTexture):
        v = torch.cat([value.a.reshape(-1), value.b.reshape(-1)])
    elif isinstance(value, ImageTexture):
        v = value.image.reshape(-1)
    elif isinstance(value, ConstantTexture):
        v = value.value.reshape(-1)
    elif isinstance(value, Texture):
        raise TypeError(f"cannot bound the values of a {type(value).__name__}")
    else:
        v = torch.as_tensor(value).reshape(-1)
    v = v.to(torch.float64)
    return float(v.min()), float(v.max())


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
