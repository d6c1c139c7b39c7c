"""Reproduce §6.1's observation: per-vertex (Gouraud) Blinn-Phong under-samples highlights on coarse
meshes, and the error falls with tessellation.

For a teapot and a sphere with a sharp ``blinn_phong`` highlight (exponents 20, 100, 500), at
subdivisions 0..4, prints the triangle count, relMSE = mean((x - y)^2 / (y^2 + 0.01)) of
``opengl_gouraud`` against ``phong_per_pixel`` over the whole object and over the highlight pixels
(where the per-pixel specular term alone exceeds 10 % of its maximum), relMSE against the unshadowed
reference (delta lights only: deterministic, its noise is 0), and the median shading time of both
techniques (5 runs after a warm-up, one thread).

Run:  OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_gouraud_tessellation.py [--size 96 72] [--levels 0 1 2 3 4]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import copy

import torch

import shadelab as sl
from metrics import relmse
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from, timed
from shadelab.reference.renderer import render_reference
from techniques.registry import technique

BASE = {"lights": [{"type": "point", "position": [2, 3, 2], "intensity": [20, 20, 20]}],
        "cameras": [{"position": [0, 1.2, 3], "look_at": [0, 0, 0], "fov_deg": 40},
                    {"position": [2.5, 0.8, 1.5], "look_at": [0, 0, 0], "fov_deg": 40}],
        "shadows": False}
SHAPES = {"teapot": {"type": "teapot"}, "sphere": {"type": "sphere", "radius": 0.8}}


def scene_for(shape: str, level: int, exponent: float, kd: float = 0.3) -> sl.Scene:
    spec = copy.deepcopy(BASE)
    spec["objects"] = [{"geometry": dict(SHAPES[shape], subdivisions=level),
                        "material": {"type": "blinn_phong", "kd": [kd, kd * 0.5, kd * 0.25],
                                     "ks": [0.5, 0.5, 0.5], "exponent": exponent}}]
    return sl.load_scene(spec)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, nargs=2, default=[96, 72], metavar=("W", "H"))
    ap.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--exponents", type=float, nargs="+", default=[20.0, 100.0, 500.0])
    return ap


COMPACT = ["--size", "48", "36", "--levels", "0", "3", "--exponents", "100"]


def collect(args, echo=print) -> list[dict]:
    """One row per shape, exponent and subdivision level."""
    torch.set_num_threads(1)
    w, h = args.size
    gouraud, per_pixel = technique("opengl_gouraud"), technique("phong_per_pixel")
    echo(f"# opengl_gouraud vs phong_per_pixel, {w}x{h}, 2 cameras, float32; relMSE over the object and "
         f"over highlight pixels; times are medians of 5 shades")
    echo(f"{'shape':7s} {'N':>5s} {'subdiv':>6s} {'triangles':>9s} {'hl_px':>6s} {'relMSE_obj':>11s} "
         f"{'relMSE_hl':>10s} {'vs_ref':>10s} {'t_gouraud_ms':>12s} {'t_pixel_ms':>10s}")
    rows = []
    for shape in SHAPES:
        for exponent in args.exponents:
            for level in args.levels:
                scene = scene_for(shape, level, exponent)
                gb = sl.rasterize(scene, w, h)
                g, tg = timed(lambda: gouraud.shade(gb, scene, {}))
                p, tp = timed(lambda: per_pixel.shade(gb, scene, {}))
                spec_only = scene_for(shape, level, exponent, kd=0.0)
                s = per_pixel.shade(gb, spec_only, {}).sum(-1)                 # same geometry, same G-buffer
                hl = gb.mask & (s > 0.1 * s.flatten(1).max(1).values[:, None, None])
                ref = render_reference(scene, gb, spp=8, cache=False)
                r = {"shape": shape, "N": exponent, "level": level, "triangles": scene.objects[0].mesh.num_faces,
                     "hl_px": int(hl.sum()), "obj": relmse(g, p, gb.mask), "hl": relmse(g, p, hl),
                     "vs_ref": relmse(g, ref.radiance, gb.mask), "t_gouraud": tg, "t_pixel": tp}
                rows.append(r)
                echo(f"{shape:7s} {exponent:5.0f} {level:6d} {r['triangles']:9d} "
                     f"{r['hl_px']:6d} {r['obj']:11.4e} {r['hl']:10.4e} "
                     f"{r['vs_ref']:10.4e} {1e3 * tg:12.2f} {1e3 * tp:10.2f}", flush=True)
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    lo, hi = min(args.levels), max(args.levels)
    cases = {}
    for shape in SHAPES:
        for n in args.exponents:
            by = {r["level"]: r for r in rows if r["shape"] == shape and r["N"] == n}
            cases[f"{shape} N={n:g}"] = (by[lo], by[hi])
    return [make_claim(
        "gouraud-highlights", "§6.1", "per-vertex Blinn-Phong under-samples highlights unless the mesh is finely "
        "tessellated", config=f"opengl_gouraud against phong_per_pixel, teapot and sphere, subdivisions {lo}..{hi}, "
        f"N in {', '.join(f'{n:g}' for n in args.exponents)}, {args.size[0]}x{args.size[1]}, 2 cameras",
        rule=f"holds if at subdivision {lo} the highlight pixels' relMSE exceeds the whole object's, and it falls at "
             f"least 10x by subdivision {hi}",
        cases=cases, test=lambda x: x[0]["hl"] > x[0]["obj"] and x[1]["hl"] * 10 <= x[0]["hl"],
        figure=lambda k, x: f"{k}: highlight relMSE {x[0]['hl']:.3g} ({x[0]['triangles']} tris) -> "
                            f"{x[1]['hl']:.3g} ({x[1]['triangles']} tris), object {x[0]['obj']:.3g}")]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
