"""Pictures of G-buffers and images: false-colour channel views and labelled contact sheets (PNG).

All functions take ``[H, W, C]`` or ``[B, H, W, C]`` tensors and return float32 numpy images in [0, 1],
display-ready (no further encoding).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from shadelab.imageio import write_png

__all__ = ["gbuffer_views", "contact_sheet", "write_gbuffer_images", "id_colors"]


def id_colors(ids: torch.Tensor) -> np.ndarray:
    """A distinct colour per integer id ``[...]`` -> ``[..., 3]`` (black for -1)."""
    x = ids.to(torch.int64).numpy()
    h = (x * 2654435761) & 0xFFFFFF
    rgb = np.stack([(h >> 16) & 255, (h >> 8) & 255, h & 255], axis=-1).astype(np.float32) / 255.0
    rgb = 0.25 + 0.75 * rgb
    rgb[x < 0] = 0.0
    return rgb


def _normalise(x: torch.Tensor, mask: torch.Tensor) -> np.ndarray:
    x = x.double()
    fg = x[mask]
    if fg.numel() == 0:
        return np.zeros(x.shape, dtype=np.float32)
    lo, hi = fg.min(dim=0).values, fg.max(dim=0).values
    out = (x - lo) / (hi - lo).clamp_min(1e-12)
    out[~mask] = 0.0
    return out.float().numpy()


def gbuffer_views(gb, channels: tuple[str, ...] = ("normal", "shading_normal", "position", "tangent", "uv",
                                                   "depth")) -> dict[str, np.ndarray]:
    """``{name: [B, H, W, 3]}`` pictures: unit vectors as 0.5 + 0.5 v, positions and depth normalised
    over the foreground, uv as (u, v, 0), ids in false colour."""
    mask = gb.mask
    views: dict[str, np.ndarray] = {"instance_id": id_colors(gb.instance_id),
                                    "triangle_id": id_colors(torch.where(mask, gb.triangle_id + 7919 * gb.instance_id, -1))}
    for name in channels:
        x = gb.channel(name)
        if name in ("normal", "shading_normal", "geometric_normal", "tangent", "bitangent", "view"):
            img = (0.5 + 0.5 * x.double()).float().numpy()
            img[~mask.numpy()] = 0.0
        elif name == "uv":
            img = np.concatenate([np.mod(x.double().numpy(), 1.0), np.zeros((*x.shape[:-1], 1))], -1)
            img[~mask.numpy()] = 0.0
        elif name == "depth":
            img = np.repeat(1.0 - _normalise(x, mask), 3, axis=-1)
            img[~mask.numpy()] = 0.0
        else:
            img = _normalise(x, mask)
        views[name] = img.astype(np.float32)
    return views


def _label(img: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    pil = Image.fromarray((np.clip(img, 0, 1) * 255).astype(np.uint8))
    draw = ImageDraw.Draw(pil)
    draw.rectangle([0, 0, 7 * len(text) + 6, 14], fill=(0, 0, 0))
    draw.text((3, 1), text, fill=(255, 255, 255))
    return np.asarray(pil, dtype=np.float32) / 255.0


def contact_sheet(images: dict[str, np.ndarray], columns: int = 4, pad: int = 4) -> np.ndarray:
    """Tile ``{label: [H, W, 3]}`` images (same size) into one labelled sheet ``[H', W', 3]``."""
    items = list(images.items())
    h, w = items[0][1].shape[:2]
    rows = (len(items) + columns - 1) // columns
    sheet = np.full((rows * (h + pad) + pad, min(columns, len(items)) * (w + pad) + pad, 3), 0.15, np.float32)
    for k, (label, img) in enumerate(items):
        r, c = divmod(k, columns)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        sheet[y:y + h, x:x + w] = _label(img[..., :3], label)
    return sheet


def write_gbuffer_images(gb, out_dir: str | Path, prefix: str) -> list[Path]:
    """Write one PNG per channel and camera plus a contact sheet per camera; returns the paths."""
    out_dir = Path(out_dir)
    views = gbuffer_views(gb)
    paths = []
    for b in range(gb.batch_size):
        for name, img in views.items():
            p = out_dir / f"{prefix}_cam{b}_{name}.png"
            write_png(p, img[b])
            paths.append(p)
        p = out_dir / f"{prefix}_cam{b}_sheet.png"
        write_png(p, contact_sheet({k: v[b] for k, v in views.items()}))
        paths.append(p)
    return paths
