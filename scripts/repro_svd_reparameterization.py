#!/usr/bin/env python
"""Reproduce the reparameterisation gain of separable_svd (survey §6.2.3, [36] Kautz & McCool 1999).

The survey: "Separating the BRDF along l and v often does not lead to satisfying results.
Reparameterizing the original 4D reflectance model in a better way, increases the approximation
quality." [36] shows that the Gram-Schmidt half-vector/difference-vector parameterisation needs far
fewer terms than the standard (v, l) one for glossy and specular BRDFs.

For Blinn-Phong (N = 20, 100), Cook-Torrance (m = 0.1, 0.3) and an anisotropic Ward (alpha 0.1 x 0.4),
each on a sphere under a point and a directional light (no shadows, so the path-traced reference is the
exact BRDF times E cos with zero variance), this prints relMSE against the exact per-pixel evaluation
(techniques.common.direct_delta) and against shadelab.render_reference, for J = 1, 2, 4, 8 terms, both
reparameterisations and two resolutions, with the weighted table error of the SVD and the precompute
time of each factorisation (one per material, resolution, parameterisation and J: the half/difference
fit's EM re-filling of unreachable cells depends on J, so J terms are not a prefix of the J = 8 fit).

Usage: OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_svd_reparameterization.py [--res 16 32] [--size 64 48]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time

import torch

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from techniques.common import direct_delta
from techniques.registry import technique

MATERIALS = {
    "blinn_phong N=20": {"type": "blinn_phong", "kd": [0.1, 0.15, 0.3], "ks": [0.6, 0.6, 0.6], "exponent": 20},
    "blinn_phong N=100": {"type": "blinn_phong", "kd": [0.1, 0.15, 0.3], "ks": [0.6, 0.6, 0.6], "exponent": 100},
    "cook_torrance m=0.1": {"type": "cook_torrance", "kd": [0.05, 0.05, 0.05], "ks": [0.9, 0.8, 0.6],
                            "roughness": 0.1, "f0": [0.9, 0.9, 0.9]},
    "cook_torrance m=0.3": {"type": "cook_torrance", "kd": [0.05, 0.05, 0.05], "ks": [0.9, 0.8, 0.6],
                            "roughness": 0.3, "f0": [0.9, 0.9, 0.9]},
    "ward 0.1x0.4": {"type": "ward", "kd": [0.15, 0.1, 0.05], "ks": [0.5, 0.45, 0.4], "alpha_x": 0.1, "alpha_y": 0.4},
}
TERMS = (1, 2, 4, 8)


def scene_for(material: dict) -> dict:
    return {"name": "svd_repro_sphere",
            "objects": [{"geometry": {"type": "sphere", "subdivisions": 4}, "transform": {"rotate_deg": [70, 0, 20]},
                         "material": material}],
            "lights": [{"type": "point", "position": [2, 2.5, 3], "intensity": [15, 15, 15]},
                       {"type": "directional", "direction": [0.6, -0.2, -1], "irradiance": [0.5, 0.5, 0.5]}],
            "cameras": [{"position": [0, 0.3, 3.0], "fov_deg": 45}], "shadows": False}


def relmse(x: torch.Tensor, y: torch.Tensor, var: torch.Tensor | None = None) -> float:
    x, y = x.double(), y.double()
    w = 1.0 / (y * y + 0.01)
    out = ((x - y) ** 2 * w).mean()
    if var is not None:
        out = out - (var.double() * w).mean()
    return float(out)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--res", type=int, nargs="+", default=[16, 32])
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--terms", type=int, nargs="+", default=list(TERMS))
    ap.add_argument("--materials", nargs="+", default=list(MATERIALS), choices=list(MATERIALS), metavar="NAME")
    return ap


COMPACT = ["--res", "16", "--size", "32", "24", "--spp", "16", "--terms", "1", "2", "--materials",
           "blinn_phong N=100", "cook_torrance m=0.1", "ward 0.1x0.4"]


def collect(args, echo=print) -> list:
    """One tuple per material, resolution, reparameterisation and J: (name, R, rep, J, relMSE vs exact,
    relMSE vs reference, precompute s, shade s, table error)."""
    torch.set_num_threads(1)
    terms = tuple(args.terms)
    j1, jmax = min(terms), max(terms)

    rows = []
    for name, material in ((n, MATERIALS[n]) for n in args.materials):
        scene = sl.load_scene(scene_for(material))
        gb = sl.rasterize(scene, *args.size)
        exact = direct_delta(gb, scene)
        ref = sl.render_reference(scene, gb, spp=args.spp, replicas=8, cache=False)   # nothing written to the tree
        m = gb.mask
        y_exact = gb.pixels().scatter(exact)
        y_ref, v_ref = ref.radiance[m], ref.variance[m]
        for res in args.res:
            for rep in ("standard", "half_difference"):
                for j in terms:
                    tech = technique("separable_svd", terms=j, resolution=res, reparameterization=rep)
                    t0 = time.perf_counter()
                    st = tech.precompute(scene)
                    pre = time.perf_counter() - t0
                    tech.shade(gb, scene, st)                           # warm-up
                    t0 = time.perf_counter()
                    img = tech.shade(gb, scene, st)
                    shade = time.perf_counter() - t0
                    x = img[m]
                    rows.append((name, res, rep, j, relmse(x, y_exact[m]), relmse(x, y_ref, v_ref), pre, shade,
                                 st["table_relerr_0"]))
                    echo(f"{name:20s} R={res:3d} {rep:15s} J={j}: vs exact {rows[-1][4]:.3e}  "
                          f"vs reference {rows[-1][5]:.3e}  table error {rows[-1][8]:.3e}  "
                          f"precompute {pre:.2f} s", flush=True)
    echo()
    echo("| material | R | J | standard vs exact | standard vs ref | half/diff vs exact | half/diff vs ref | "
          "gain (std/hd) |")
    echo("|---|---|---|---|---|---|---|---|")
    index = {(r[0], r[1], r[2], r[3]): r for r in rows}
    for name in args.materials:
        for res in args.res:
            for j in terms:
                s, h = index[(name, res, "standard", j)], index[(name, res, "half_difference", j)]
                echo(f"| {name} | {res} | {j} | {s[4]:.3e} | {s[5]:.3e} | {h[4]:.3e} | {h[5]:.3e} | "
                      f"{s[4] / max(h[4], 1e-300):.1f}x |")
    echo()
    echo(f"| material | R | precompute J={j1} / {jmax} std (s) | precompute J={j1} / {jmax} hd (s) | shade J={jmax} std / hd (ms) | "
         f"table error J={j1} / {jmax} std | table error J={j1} / {jmax} hd |")
    echo("|---|---|---|---|---|---|---|")
    for name in args.materials:
        for res in args.res:
            s1, s8 = index[(name, res, "standard", j1)], index[(name, res, "standard", jmax)]
            h1, h8 = index[(name, res, "half_difference", j1)], index[(name, res, "half_difference", jmax)]
            echo(f"| {name} | {res} | {s1[6]:.2f} / {s8[6]:.2f} | {h1[6]:.2f} / {h8[6]:.2f} | "
                  f"{1e3 * s8[7]:.1f} / {1e3 * h8[7]:.1f} | {s1[8]:.3f} / {s8[8]:.3f} | {h1[8]:.3f} / {h8[8]:.3f} |")
    # the survey's claim, as numbers: terms the standard form needs to match half/difference at J = 1
    echo()
    for name in args.materials:
        for res in args.res:
            target = index[(name, res, "half_difference", j1)][4]
            need = next((j for j in terms if index[(name, res, "standard", j)][4] <= target), None)
            echo(f"{name}, R={res}: half/difference J=1 relMSE {target:.3e}; standard reaches it at "
                  f"J={need if need is not None else f'>{jmax}'}")

    return rows


def claims_of(rows: list, args) -> list[Claim]:
    index = {(r[0], r[1], r[2], r[3]): r for r in rows}
    res, j = max(args.res), min(args.terms)
    return [make_claim(
        "svd-reparameterization", "§6.2.3, [36]", "reparameterising the BRDF (half/difference vectors) improves the "
        "separable approximation", config=f"separable_svd, R = {res}, J = {j}, sphere under a point and a directional "
        f"light, {args.size[0]}x{args.size[1]}; relMSE against the exact per-pixel BRDF",
        rule=f"holds if half/difference's relMSE at J = {j} is below the standard (v, l) form's, for every material",
        cases={name: (index[(name, res, "standard", j)][4], index[(name, res, "half_difference", j)][4])
               for name in args.materials},
        test=lambda x: x[1] < x[0], figure=lambda k, x: f"{k}: {x[0]:.3g} -> {x[1]:.3g} ({x[0] / max(x[1], 1e-300):.1f}x)")]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
