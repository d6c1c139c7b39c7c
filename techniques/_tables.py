"""Lookup tables as 1999-2002 graphics hardware had them (shared by the "tables" group, §6.2.2, §6.3.2).

A table is a function sampled at its texel centres, stored at a ``precision``, and looked up the way a
texture unit does: bilinear (linear in 1D) filtering with texel centres at (i + 0.5)/R of the unit
coordinate range, clamp to edge (a coordinate outside the table takes the edge texels' values; inside
the outer half texels the filter also clamps, so the edge value is held constant there).

Precision (``PRECISIONS``):

- ``"float32"``: the values as float32 (a floating-point texture; scale 1);
- ``"fp16"``: value/scale stored as IEEE half, with scale = max |value| (range scaling, so that a table
  whose values exceed 65504, e.g. a Beckmann D of roughness 1e-3, neither overflows nor loses its top);
- ``"8bit"``: round(value/scale * 255) as uint8 with scale = max value (unsigned tables; a table with
  negative values is stored signed, round(value/scale * 127) in int8 with scale = max |value|), the
  8-bit fixed-point texel of the hardware, rescaled by ``scale`` (a float, the "range scaling" of
  Heidrich and Seidel [29]) after the lookup.

A table in a technique's state is a plain dict ``{"data": Tensor [R] or [R0, R1] (+ [C]), "scale": float,
"lo": [..], "hi": [..], "precision": str}`` (tensors and plain values, so the precompute cache stores it).
Filtering happens in the shading dtype on the dequantised values (the hardware filtered the stored
texels, then the combiner multiplied by the scale: the same up to rounding).
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch

__all__ = ["PRECISIONS", "texel_centres", "ends_domain", "quantize", "dequantize", "build_1d", "build_2d", "lookup_1d",
           "lookup_2d", "check_resolution", "check_precision"]

PRECISIONS = ("float32", "fp16", "8bit")


def check_precision(name: str, value: str) -> None:
    """ValueError naming the field ``name`` if ``value`` is not one of :data:`PRECISIONS`."""
    if value not in PRECISIONS:
        raise ValueError(f"{name}: must be one of {', '.join(PRECISIONS)}, got {value!r}")


def check_resolution(name: str, value, lo: int = 2, hi: int = 1 << 14) -> None:
    """ValueError naming the field ``name`` unless ``value`` is an integer in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{name}: must be an integer in [{lo}, {hi}], got {value!r}")


def texel_centres(resolution: int, lo: float, hi: float) -> torch.Tensor:
    """Coordinates of the ``resolution`` texel centres, lo + (i + 0.5)/R (hi - lo), float64 ``[R]``."""
    i = torch.arange(resolution, dtype=torch.float64)
    return lo + (i + 0.5) / resolution * (hi - lo)


def ends_domain(resolution: int, lo: float, hi: float) -> tuple[float, float]:
    """The texture domain [lo', hi'] whose first and last texel centres fall on ``lo`` and ``hi``.

    The texture matrix of the hardware maps the argument into texture space; mapping [lo, hi] onto the
    centres of the first and last texels (lo' = lo - d/2, hi' = hi + d/2, d = (hi - lo)/(R - 1)) makes
    the ends of the domain (a lobe's peak at n.h = 1) exact texels instead of half-texel clamps.
    """
    d = (hi - lo) / max(resolution - 1, 1)
    return lo - 0.5 * d, hi + 0.5 * d


def quantize(values: torch.Tensor, precision: str) -> tuple[torch.Tensor, float]:
    """(stored texels, scale) of float ``values`` (any shape) at ``precision`` (module docstring)."""
    check_precision("precision", precision)
    v = values.to(torch.float64)
    if not torch.isfinite(v).all():
        raise ValueError("a table value is not finite")
    if precision == "float32":
        return v.to(torch.float32), 1.0
    amax = float(v.abs().max()) if v.numel() else 0.0
    scale = amax if amax > 0 else 1.0
    if precision == "fp16":
        return (v / scale).to(torch.float16), scale
    if float(v.min()) >= 0:
        return torch.round(v / scale * 255.0).clamp(0, 255).to(torch.uint8), scale
    return torch.round(v / scale * 127.0).clamp(-127, 127).to(torch.int8), scale


def dequantize(data: torch.Tensor, scale: float, dtype: torch.dtype) -> torch.Tensor:
    """The values the stored texels ``data`` stand for, in ``dtype``."""
    if data.dtype == torch.uint8:
        return data.to(dtype) * (scale / 255.0)
    if data.dtype == torch.int8:
        return data.to(dtype) * (scale / 127.0)
    return data.to(dtype) * scale


def _table(values: torch.Tensor, precision: str, lo, hi) -> dict:
    data, scale = quantize(values, precision)
    return {"data": data, "scale": float(scale), "lo": [float(x) for x in lo], "hi": [float(x) for x in hi],
            "precision": precision}


def build_1d(fn: Callable[[torch.Tensor], torch.Tensor], resolution: int, lo: float, hi: float,
             precision: str = "float32", ends: bool = False) -> dict:
    """Tabulate ``fn(x [R]) -> [R] or [R, C]`` (float64) at the texel centres of [lo, hi] (of the
    domain :func:`ends_domain` widens [lo, hi] to, when ``ends``)."""
    if ends:
        lo, hi = ends_domain(resolution, lo, hi)
    x = texel_centres(resolution, lo, hi)
    return _table(fn(x), precision, [lo], [hi])


def build_2d(fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], resolution: int | Sequence[int],
             lo: Sequence[float], hi: Sequence[float], precision: str = "float32",
             ends: bool = False) -> dict:
    """Tabulate ``fn(x [R0, R1], y [R0, R1]) -> [R0, R1] or [R0, R1, C]`` (float64) at the texel centres
    of [lo0, hi0] x [lo1, hi1] (widened by :func:`ends_domain` when ``ends``); axis 0 is the first
    coordinate."""
    r0, r1 = (resolution, resolution) if isinstance(resolution, int) else tuple(resolution)
    lo, hi = list(lo), list(hi)
    if ends:
        lo[0], hi[0] = ends_domain(r0, lo[0], hi[0])
        lo[1], hi[1] = ends_domain(r1, lo[1], hi[1])
    x = texel_centres(r0, lo[0], hi[0])
    y = texel_centres(r1, lo[1], hi[1])
    xx, yy = torch.meshgrid(x, y, indexing="ij")
    return _table(fn(xx, yy), precision, lo, hi)


def _axis(coord: torch.Tensor, lo: float, hi: float, r: int):
    """Lower texel index ``[N]`` (long), upper index and the linear weight of the upper one ``[N]``."""
    s = (coord - lo) / (hi - lo) * r - 0.5                     # texel space: centre i at s = i
    s = torch.nan_to_num(s, nan=0.0).clamp(0.0, float(r - 1))  # clamp to edge
    i0 = torch.floor(s).clamp(max=max(r - 2, 0)).long()
    w = s - i0.to(s.dtype)
    i1 = (i0 + 1).clamp(max=r - 1)
    return i0, i1, w


def lookup_1d(table: dict, x: torch.Tensor) -> torch.Tensor:
    """Linear lookup of a 1D table at ``x`` ``[N]`` -> ``[N]`` or ``[N, C]`` in ``x``'s dtype."""
    vals = dequantize(table["data"], table["scale"], x.dtype)
    i0, i1, w = _axis(x, table["lo"][0], table["hi"][0], vals.shape[0])
    a, b = vals[i0], vals[i1]
    if vals.dim() > 1:
        w = w[:, None]
    return a + w * (b - a)


def lookup_2d(table: dict, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup of a 2D table at (``x``, ``y``) ``[N]`` -> ``[N]`` or ``[N, C]`` in ``x``'s dtype."""
    vals = dequantize(table["data"], table["scale"], x.dtype)
    r0, r1 = vals.shape[0], vals.shape[1]
    i0, i1, wx = _axis(x, table["lo"][0], table["hi"][0], r0)
    j0, j1, wy = _axis(y, table["lo"][1], table["hi"][1], r1)
    if vals.dim() > 2:
        wx, wy = wx[:, None], wy[:, None]
    top = vals[i0, j0] + wy * (vals[i0, j1] - vals[i0, j0])
    bot = vals[i1, j0] + wy * (vals[i1, j1] - vals[i1, j0])
    return top + wx * (bot - top)
