"""Reproduction figure for heidrich_seidel_ct (survey §6.2.2, [29]): table error against the exact Cook-Torrance.

The error (relMSE = mean((x - y)^2/(y^2 + 0.01)) over the foreground, y the exact Cook-Torrance of
shadelab.brdf evaluated per pixel) of the two-table technique as a function of the table resolution
(8 .. 512 texels per axis) and precision (8bit, fp16, fp32), for roughness 0.05, 0.2, 0.5, with D
indexed by sqrt(1 - n.h) (the default), by theta_h, and by the naive n.h: the survey's point that a
sharp lobe needs a parameterisation that resolves it.

Scene: one sphere of pure Cook-Torrance specular (k_d = 0, k_s = 1, f0 = 1) under a point light,
seen head-on with the highlight in view, plus the same at a grazing light so that G matters.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_heidrich_seidel_tables.py [--size 96] [--out table.md]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time


import shadelab as sl
from metrics import relmse
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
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


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--out", default=None, help="also write the Markdown table here")
    ap.add_argument("--res", type=int, nargs="+", default=list(RES), help="table resolutions")
    ap.add_argument("--precisions", nargs="+", default=list(PRECISIONS), choices=PRECISIONS)
    ap.add_argument("--roughness", type=float, nargs="+", default=list(ROUGHNESS))
    return ap


COMPACT = ["--size", "48", "--res", "16", "64", "--precisions", "fp32"]


def collect(args, echo=print) -> dict:
    """``{"errors": {(m, d axis, precision): [relMSE per resolution]}, "lines": the table}``."""
    lines = ["| roughness | D axis | precision | " + " | ".join(f"R={r}" for r in args.res) + " |",
             "|---|---|---|" + "---|" * len(args.res)]
    errors = {}
    t0 = time.perf_counter()
    for m in args.roughness:
        scene = scene_for(m)
        gb = sl.rasterize(scene, args.size, args.size)
        exact = gb.pixels().scatter(direct_delta(gb, scene))
        for d in D_PARAMS:
            for p in args.precisions:
                errs = []
                for r in args.res:
                    tech = technique("heidrich_seidel_ct", resolution=r, precision=p, d_param=d)
                    errs.append(relmse(tech.shade(gb, scene, tech.precompute(scene)), exact, gb.mask))
                errors[(m, d, p)] = errs
                lines.append(f"| {m} | {d} | {p} | " + " | ".join(f"{e:.2e}" for e in errs) + " |")
                echo(lines[-1], flush=True)
    text = "\n".join(lines)
    echo()
    echo(text)
    echo(f"\n({args.size}x{args.size} pixels, {time.perf_counter() - t0:.1f} s)")
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return {"errors": errors, "lines": lines}


def claims_of(res: dict, args) -> list[Claim]:
    p = "fp32" if "fp32" in args.precisions else args.precisions[-1]
    i = max(k for k, r in enumerate(args.res) if r <= 64) if min(args.res) <= 64 else 0
    r = args.res[i]
    e = res["errors"]
    return [make_claim(
        "hs-sharp-lobe-axis", "§6.2.2, [29]", "a sharp Cook-Torrance lobe needs a table parameterisation that resolves "
        "it (D indexed by sqrt(1 - n.h), not n.h)",
        config=f"heidrich_seidel_ct, {p}, R = {r}, Cook-Torrance sphere (k_s = 1, f0 = 1), {args.size}^2, "
               f"roughness {', '.join(f'{m:g}' for m in args.roughness)}",
        rule="holds if the sqrt(1 - n.h) axis's relMSE is below the naive n.h axis's at every roughness",
        cases={f"m={m:g}": (e[(m, "sqrt", p)][i], e[(m, "cos", p)][i]) for m in args.roughness},
        test=lambda x: x[0] < x[1], figure=lambda k, x: f"{k}: sqrt {x[0]:.2e} vs n.h {x[1]:.2e}")]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
