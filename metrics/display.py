"""Display transforms shared by every LDR metric and picture: Rec. 709 luminance, the reference's p99, the tonemap.

DESIGN.md ("results.csv" definitions): PSNR, SSIM and LDR-FLIP are computed on the tonemapped image
``sRGB(clip(x / p99, 0, 1))`` with ``p99`` the 99th percentile of the *reference's* luminance over the
foreground pixels of all cameras together; the same ``p99`` is applied to the reference and the test image,
so a test image that is too bright saturates instead of being renormalised.

- Luminance: ITU-R BT.709 (= sRGB primaries) relative luminance, Y = 0.2126 R + 0.7152 G + 0.0722 B, on
  linear radiance.
- Percentile: linear interpolation between order statistics (numpy's default ``method="linear"``, type 7 of
  Hyndman and Fan 1996).
- sRGB: the IEC 61966-2-1 piecewise transfer function, :func:`shadelab.imageio.linear_to_srgb`.

An all-black foreground has ``p99 = 0``; :func:`reference_p99` then falls back to the largest foreground
luminance, and to 1 when that is 0 too, so the tonemap is always defined (and maps black to black).
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.imageio import linear_to_srgb

__all__ = ["REC709", "luminance", "reference_p99", "tonemap"]

#: Rec. 709 luminance weights of linear R, G, B (they sum to 1).
REC709 = (0.2126, 0.7152, 0.0722)


def luminance(img: torch.Tensor | np.ndarray) -> torch.Tensor | np.ndarray:
    """Rec. 709 luminance of linear RGB ``[..., 3]`` -> ``[...]``, same array type (and dtype) as ``img``."""
    if isinstance(img, torch.Tensor):
        w = torch.tensor(REC709, dtype=img.dtype, device=img.device)
        return (img * w).sum(-1)
    img = np.asarray(img)
    return (img * np.asarray(REC709, dtype=img.dtype if img.dtype.kind == "f" else np.float64)).sum(-1)


def reference_p99(ref, mask=None) -> float:
    """The 99th-percentile Rec. 709 luminance of ``ref`` over the foreground of all cameras together.

    Args:
        ref: linear radiance ``[B, H, W, 3]`` or ``[H, W, 3]`` (torch or numpy).
        mask: bool ``[B, H, W]`` / ``[H, W]`` foreground, or None for every pixel.

    Returns:
        p99 as a Python float, > 0 (see the module docstring for the all-black fallback).
    """
    y = torch.as_tensor(np.asarray(ref) if not isinstance(ref, torch.Tensor) else ref).detach().cpu().double()
    if y.shape[-1] != 3:
        raise ValueError(f"reference_p99: ref must be [..., 3], got {tuple(y.shape)}")
    lum = luminance(y)
    if mask is not None:
        m = torch.as_tensor(np.asarray(mask) if not isinstance(mask, torch.Tensor) else mask).detach().cpu()
        if m.shape != lum.shape:
            raise ValueError(f"reference_p99: mask {tuple(m.shape)} does not match ref {tuple(y.shape)}")
        lum = lum[m.bool()]
    lum = lum.reshape(-1).numpy()
    if lum.size == 0:
        raise ValueError("reference_p99: the mask has no foreground pixels")
    p99 = float(np.percentile(lum, 99.0))
    if not p99 > 0.0:
        p99 = float(lum.max())
    if not p99 > 0.0:
        p99 = 1.0
    return p99


def tonemap(img, p99: float):
    """Display sRGB of linear radiance: ``sRGB(clip(img / p99, 0, 1))`` per channel.

    Args:
        img: linear radiance ``[..., 3]`` (torch or numpy).
        p99: the white point, > 0: normally :func:`reference_p99` of the reference, for both images.

    Returns:
        ``[..., 3]`` float32 in [0, 1], display-encoded (sRGB), the same array type as ``img`` (a torch result
        is on ``img``'s device).
    """
    p99 = float(p99)
    if not (p99 > 0.0 and np.isfinite(p99)):
        raise ValueError(f"tonemap: p99 must be a positive finite number, got {p99!r}")
    if isinstance(img, torch.Tensor):
        x = img.detach().cpu().double().numpy() / p99
        return torch.from_numpy(linear_to_srgb(x)).to(img.device)
    return linear_to_srgb(np.asarray(img, dtype=np.float64) / p99)
