"""Measures the G-buffer against Embree ray casting at pixel centres, at any size.

    .venv/bin/python scripts/raster_vs_embree.py [SIZE]

Prints, for a teapot + ground + ball scene seen by three cameras: mask mismatches, the share of
pixels whose triangle is Embree's, and the largest relative position error (the tests enforce the
same at 96 x 72; this reaches sizes the default suite cannot afford).
"""

import sys

import torch

import shadelab as sl
from shadelab.geometry.rays import RayScene

SCENE = {
    "objects": [
        {"geometry": {"type": "teapot", "subdivisions": 2}},
        {"geometry": {"type": "plane", "size": 5}, "transform": {"translate": [0, -0.49, 0]}},
        {"geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 2}, "transform": {"translate": [0.3, 0.0, 1.1]}},
    ],
    "cameras": [{"position": [0, 1, 3]}, {"position": [2, 1, 2]}, {"position": [-3, 0.3, 0.2]}],
}


def main(size: int) -> None:
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, size, size, dtype=torch.float64)
    b = scene.num_cameras
    o = torch.stack([c.origin() for c in scene.cameras])[:, None, None].expand(b, size, size, 3).reshape(-1, 3)
    d = torch.stack([c.ray_directions(size, size) for c in scene.cameras]).reshape(-1, 3)
    hits = RayScene([obj.mesh for obj in scene.objects]).intersect(o, d)
    fg = gb.mask.reshape(-1)
    both = fg & hits.hit
    same = both & (gb.instance_id.reshape(-1) == hits.instance) & (gb.triangle_id.reshape(-1) == hits.triangle)
    rel = (gb.position.reshape(-1, 3)[both] - (o + hits.t[:, None] * d)[both]).norm(dim=-1) / hits.t[both]
    print(f"{b} cameras x {size}^2 = {fg.numel()} pixels, {int(fg.sum())} foreground")
    print(f"mask mismatches: {int((fg != hits.hit).sum())}")
    print(f"triangle = Embree's on {float(same.sum()) / float(both.sum()):.6%} of foreground pixels")
    print(f"largest relative position error: {float(rel.max()):.3g}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 512)
