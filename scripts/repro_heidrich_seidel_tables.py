"""Reproduction figure for heidrich_seidel_ct (survey §6.2.2, [29]): table error against the exact Cook-Torrance.

The error (relMSE = mean((x - y)^2/(y^2 + 0.01)) over the foreground, y the exact Cook-Torrance of
shadelab.brdf evaluated per pixel) of the two-table technique as a function of the table resolution
(8 .. 512 texels per axis) and precision (8bit, fp16, fp32), for roughness 0.05, 0.2, 0.5, with D
indexed by sqrt(1 - n.h) (the default), by theta_h, and by the naive n.h: the survey's point that a
sharp lobe needs a parameterisation that resolves it.

Scene: one sphere of pure Cook-Torrance specular (k_d = 0, k_s = 1, f0 = 1) under a point light,
seen head-on with the highlight in view, plus the same at a grazing light so that G matters.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_heidrich_seidel_tables.py [--size 96] [--out table.md]
"""

from __future__ import annotations

import argparse
import time


import shadelab as sl
from techniques.common import direct_delta
from techniques.registry import technique

RES = (8, 16, 32, 64, 128, 256, 512)
PRECISIONS = ("8bit", "fp16", "fp32")
D_PARAMS = ("sqrt", "theta", "cos")
ROUGHNESS = (0.05, 0.2, 0.5)


def scene_for(m: float):
    return sl.load_scene({
        "objects": [{"geometry": {"type": "sphere", "subdivisions": 5},
                     "material": {"type": "cook_torrance", "kd": 0.0, "ks": 1.0, "roughness": m, "f0": 1.0}}],
        "lights": [{"type": "point", "position": [1.5, 2.0, 3.0], "intensity": [10, 10, 10]},
                   {"type": "directional", "direction": [1.0, -0.15, 0.0], "irradiance": [1, 1, 1]}],
        "cameras": [{"position": [0, 0, 3.2], "fov_deg": 40}], "shadows": False})


def relmse(x, y, mask):
    x, y = x[mask].double(), y[mask].double()
    return float(((x - y) ** 2 / (y * y + 0.01)).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--out", default=None, help="also write the Markdown table here")
    args = ap.parse_args()
    lines = ["| roughness | D axis | precision | " + " | ".join(f"R={r}" for r in RES) + " |",
             "|---|---|---|" + "---|" * len(RES)]
    t0 = time.perf_counter()
    for m in ROUGHNESS:
        scene = scene_for(m)
        gb = sl.rasterize(scene, args.size, args.size)
        exact = gb.pixels().scatter(direct_delta(gb, scene))
        for d in D_PARAMS:
            for p in PRECISIONS:
                errs = []
                for r in RES:
                    tech = technique("heidrich_seidel_ct", resolution=r, precision=p, d_param=d)
                    errs.append(relmse(tech.shade(gb, scene, tech.precompute(scene)), exact, gb.mask))
                lines.append(f"| {m} | {d} | {p} | " + " | ".join(f"{e:.2e}" for e in errs) + " |")
                print(lines[-1], flush=True)
    text = "\n".join(lines)
    print()
    print(text)
    print(f"\n({args.size}x{args.size} pixels, {time.perf_counter() - t0:.1f} s)")
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
