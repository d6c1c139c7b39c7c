"""Lookup tables as 1999-2002 graphics hardware had them (shared by the "tables" group, §6.2.2, §6.3.2).

A table is a function sampled at its texel centres, stored at a ``precision``, and looked up the way a
texture unit does: bilinear (linear in 1D) filtering with texel centres at (i + 0.5)/R of the unit
coordinate range, clamp to edge (a coordinate outside the table takes the edge texels' values; inside
the outer half texels the filter also clamps, so the edge value is held constant there).

Precision (``precision``, :data:`shadelab.brdf.texture.PRECISIONS`), stored with
:func:`shadelab.brdf.texture.quantize` and range scaling by ``scale`` = max |value| (the "range scaling"
of Heidrich and Seidel [29], after the lookup):

- ``"fp32"``: the values as float32 (a floating-point texture; scale 1);
- ``"fp16"``: value/scale as IEEE half (so that a table whose values exceed 65504, e.g. a Beckmann D of
  roughness 1e-3, neither overflows nor loses its top);
- ``"8bit"``: the 8-bit fixed-point texel of the hardware, round(value/scale * 255) as uint8 (a table
  with negative values spans [-scale, scale]: offset -scale, over 2 scale).

A table in a technique's state is a plain dict ``{"data": Tensor [R] or [R0, R1] (+ [C]), "scale": float,
"offset": float, "lo": [..], "hi": [..], "precision": str}`` (tensors and plain values, so the precompute
cache stores it). Lookups are :func:`shadelab.brdf.texture.sample_1d` / ``sample_2d`` (clamp to edge,
linear), filtering in the shading dtype on the dequantised values (the hardware filtered the stored
texels, then the combiner multiplied by the scale: the same up to rounding).
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch

from shadelab.brdf import texture
from shadelab.brdf.texture import PRECISIONS
from shadelab.schema import String

from .registry import SHADING_CHANNELS, Technique, param

__all__ = ["texel_centres", "ends_domain", "build_1d", "build_2d", "lookup_1d", "lookup_2d"]


def texel_centres(resolution: int, lo: float, hi: float) -> torch.Tensor:
    """Coordinates of the ``resolution`` texel centres, lo + (i + 0.5)/R (hi - lo), float64 ``[R]``."""
    return texture.texel_centres(resolution, lo, hi)


def ends_domain(resolution: int, lo: float, hi: float) -> tuple[float, float]:
    """The texture domain [lo', hi'] whose first and last texel centres fall on ``lo`` and ``hi``.

    The texture matrix of the hardware maps the argument into texture space; mapping [lo, hi] onto the
    centres of the first and last texels (lo' = lo - d/2, hi' = hi + d/2, d = (hi - lo)/(R - 1)) makes
    the ends of the domain (a lobe's peak at n.h = 1) exact texels instead of half-texel clamps.
    """
    d = (hi - lo) / max(resolution - 1, 1)
    return lo - 0.5 * d, hi + 0.5 * d


def _table(values: torch.Tensor, precision: str, lo, hi) -> dict:
    """The stored table of float ``values`` (any shape) at ``precision`` (module docstring)."""
    v = values.to(torch.float64)
    if not torch.isfinite(v).all():
        raise ValueError("a table value is not finite")
    scale, offset = 1.0, 0.0
    if precision != "fp32":
        amax = float(v.abs().max()) if v.numel() else 0.0
        scale = amax if amax > 0 else 1.0
        if precision == "8bit" and v.numel() and float(v.min()) < 0:
            scale, offset = 2.0 * scale, -scale
    return {"data": texture.quantize(v, precision, scale, offset), "scale": float(scale), "offset": float(offset),
            "lo": [float(x) for x in lo], "hi": [float(x) for x in hi], "precision": precision}


def build_1d(fn: Callable[[torch.Tensor], torch.Tensor], resolution: int, lo: float, hi: float,
             precision: str = "fp32", ends: bool = False) -> dict:
    """Tabulate ``fn(x [R]) -> [R] or [R, C]`` (float64) at the texel centres of [lo, hi] (of the
    domain :func:`ends_domain` widens [lo, hi] to, when ``ends``)."""
    if ends:
        lo, hi = ends_domain(resolution, lo, hi)
    x = texel_centres(resolution, lo, hi)
    return _table(fn(x), precision, [lo], [hi])


def build_2d(fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], resolution: int | Sequence[int],
             lo: Sequence[float], hi: Sequence[float], precision: str = "fp32",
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


def lookup_1d(table: dict, x: torch.Tensor) -> torch.Tensor:
    """Linear lookup of a 1D table at ``x`` ``[N]`` -> ``[N]`` or ``[N, C]`` in ``x``'s dtype."""
    data = table["data"]
    s = texture.texel_coordinate(x, data.shape[0], table["lo"][0], table["hi"][0])
    return texture.sample_1d(data, s, scale=table["scale"], offset=table["offset"])


def lookup_2d(table: dict, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup of a 2D table at (``x``, ``y``) ``[N]`` (axis 0, axis 1) -> ``[N]`` or ``[N, C]`` in
    ``x``'s dtype."""
    data = table["data"]
    row = texture.texel_coordinate(x, data.shape[0], table["lo"][0], table["hi"][0])
    col = texture.texel_coordinate(y, data.shape[1], table["lo"][1], table["hi"][1])
    return texture.sample_2d(data, col, row, scale=table["scale"], offset=table["offset"])


def precision_param():
    """The tables' ``precision`` parameter (a fresh dataclass field for each technique's Params)."""
    return param("fp32", String(PRECISIONS), "table storage (fp16 and 8bit range-scaled)")


class TableTechnique(Technique):
    """What the table techniques (``heidrich_seidel_ct``, ``heidrich_seidel_banks``, ``kautz_seidel_sv``)
    declare alike: an analytic BRDF evaluated per pixel from lookup tables built from the materials only,
    under point and directional lights, with the table ``resolution`` as the knob. Not registered;
    each technique adds its survey row, parameters (``resolution``, ``precision`` among them) and kernel."""

    knob = "resolution"
    reads = frozenset({"materials"})
    needs = SHADING_CHANNELS
