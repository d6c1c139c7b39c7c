"""Error images in false colour, and the PNG / EXR files a run writes into ``DIR/images/``.

``error_map(img, ref, mask, kind)`` maps a per-pixel error to matplotlib's *magma* colour map (perceptually
uniform and monotonic in lightness: van der Walt and Smith 2015; the map FLIP's own tools use), on a fixed
scale per kind so that maps of different techniques compare at a glance:

======= ====================================================== ======= ==========================
kind    per-pixel error e (mean over the three channels)        scale   default [vmin, vmax]
======= ====================================================== ======= ==========================
relmse  (x - y)^2 / (y^2 + 0.01)                                log10   [1e-5, 1]: five decades
abs     |x - y| / p99 (p99: the reference's, the display white) log10   [1e-3, 1]: 0.1 % to 100 %
flip    HDR-FLIP (:func:`metrics.scores.flip_map`)              linear  [0, 1]: FLIP's own range
======= ====================================================== ======= ==========================

The colour is ``magma(clip(s, 0, 1))`` with s = (log10 e - log10 vmin) / (log10 vmax - log10 vmin) on the
log scales (e = 0 is magma(0)) and s = (e - vmin) / (vmax - vmin) on the linear one. The background is a
flat mid grey (not a colour of magma), so "no error" and "not the object" never look alike. Error maps show
the plain per-pixel error: the reference's variance is not subtracted per pixel (the estimate would be
negative at half the pixels).

File names: ``{stem}_cam{b}.exr`` (linear radiance), ``{stem}_cam{b}.png`` (the tonemap with the reference's
p99) and ``{stem}_err-{kind}_cam{b}.png``, one per camera ``b`` of the batch; every writer is atomic
(:mod:`shadelab.imageio`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from shadelab.imageio import write_exr, write_png

from .display import reference_p99, tonemap
from .scores import _flip_maps, _prepare

__all__ = ["error_map", "apply_colormap", "write_error_maps", "write_images", "ERROR_MAP_SCALES",
           "ERROR_MAP_BACKGROUND", "COLORMAP"]

#: kind -> (scale, vmin, vmax): the documented default scales.
ERROR_MAP_SCALES = {"relmse": ("log", 1e-5, 1.0), "abs": ("log", 1e-3, 1.0), "flip": ("linear", 0.0, 1.0)}
#: The background colour of error maps (mid grey: not on the magma ramp).
ERROR_MAP_BACKGROUND = (0.5, 0.5, 0.5)
#: The matplotlib colour map of error maps.
COLORMAP = "magma"


def apply_colormap(e: np.ndarray, scale: str, vmin: float, vmax: float) -> np.ndarray:
    """Error values ``[...]`` -> magma colours ``[..., 3]`` float32 in [0, 1] on a ``"log"`` or ``"linear"`` scale."""
    import matplotlib

    e = np.asarray(e, dtype=np.float64)
    if scale == "log":
        if not 0.0 < vmin < vmax:
            raise ValueError(f"a log scale needs 0 < vmin < vmax, got [{vmin}, {vmax}]")
        with np.errstate(divide="ignore"):
            s = (np.log10(np.maximum(e, 0.0)) - np.log10(vmin)) / (np.log10(vmax) - np.log10(vmin))
    elif scale == "linear":
        if not vmin < vmax:
            raise ValueError(f"a linear scale needs vmin < vmax, got [{vmin}, {vmax}]")
        s = (e - vmin) / (vmax - vmin)
    else:
        raise ValueError(f"unknown scale {scale!r}; known: log, linear")
    s = np.clip(np.nan_to_num(s, nan=1.0, neginf=0.0, posinf=1.0), 0.0, 1.0)
    return matplotlib.colormaps[COLORMAP](s)[..., :3].astype(np.float32)


def error_map(img, ref, mask=None, kind: str = "relmse", *, vmin: float | None = None, vmax: float | None = None,
              p99: float | None = None, background: Sequence[float] = ERROR_MAP_BACKGROUND) -> np.ndarray:
    """False-colour error images ``[B, H, W, 3]`` float32 in [0, 1] (display-ready), scales in the module docstring.

    Args:
        img, ref: linear radiance ``[B, H, W, 3]`` or ``[H, W, 3]``.
        mask: bool ``[B, H, W]`` foreground (None: every pixel); the background is painted ``background``.
        kind: ``"relmse"``, ``"abs"`` or ``"flip"``.
        vmin, vmax: override the kind's default scale.
        p99: the white point of ``"abs"`` (default: the reference's, :func:`metrics.display.reference_p99`).
    """
    if kind not in ERROR_MAP_SCALES:
        raise ValueError(f"unknown error map kind {kind!r}; known: {', '.join(ERROR_MAP_SCALES)}")
    x, y, m, _ = _prepare(img, ref, mask, None)
    scale, lo, hi = ERROR_MAP_SCALES[kind]
    lo = lo if vmin is None else float(vmin)
    hi = hi if vmax is None else float(vmax)
    if kind == "relmse":
        e = ((x - y) ** 2 / (y * y + 0.01)).mean(-1)
    elif kind == "abs":
        e = (x - y).abs().mean(-1) / (reference_p99(y, m) if p99 is None else float(p99))
    else:
        e = _flip_maps(x, y, m, hdr=True).double()
    out = apply_colormap(e.numpy(), scale, lo, hi)
    out[~m.numpy()] = np.asarray(background, dtype=np.float32)
    return out


def _batch(img) -> np.ndarray:
    a = img.detach().cpu().float().numpy() if isinstance(img, torch.Tensor) else np.asarray(img, dtype=np.float32)
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[-1] != 3:
        raise ValueError(f"expected [B, H, W, 3] or [H, W, 3], got {a.shape}")
    return a


def write_images(directory: str | Path, stem: str, img, p99: float, *, exr: bool = True,
                 png: bool = True) -> list[Path]:
    """Write each camera's radiance as EXR and its tonemap (white point ``p99``) as PNG.

    Args:
        directory: the folder (created if missing).
        stem: file-name stem, e.g. ``"teapot_sky__sh_irradiance__bands=3"``.
        img: linear radiance ``[B, H, W, 3]`` or ``[H, W, 3]``.
        p99: the tonemap's white point; pass the *reference's* (``compare(...)["p99"]``) for test images too,
            so that the PNGs of a scene point are comparable.

    Returns:
        The paths written, ``{stem}_cam{b}.exr`` and ``{stem}_cam{b}.png``.
    """
    directory = Path(directory)
    a = _batch(img)
    written: list[Path] = []
    for b in range(a.shape[0]):
        if exr:
            path = directory / f"{stem}_cam{b}.exr"
            write_exr(path, a[b])
            written.append(path)
        if png:
            path = directory / f"{stem}_cam{b}.png"
            write_png(path, tonemap(a[b], p99))
            written.append(path)
    return written


def write_error_maps(directory: str | Path, stem: str, img, ref, mask=None,
                     kinds: Sequence[str] = ("relmse", "abs", "flip"), p99: float | None = None) -> list[Path]:
    """Write ``{stem}_err-{kind}_cam{b}.png`` for each kind and camera (:func:`error_map`); returns the paths."""
    directory = Path(directory)
    written: list[Path] = []
    for kind in kinds:
        maps = error_map(img, ref, mask, kind, p99=p99)
        for b in range(maps.shape[0]):
            path = directory / f"{stem}_err-{kind}_cam{b}.png"
            write_png(path, maps[b])
            written.append(path)
    return written
