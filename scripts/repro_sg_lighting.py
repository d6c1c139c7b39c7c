"""Spherical Gaussians against SH at equal storage on Lambertian spheres (issue 17: sg_lighting "compared
with sh_irradiance at equal storage"; Probulator compares them by error alone, here with the time too).

Storage a shader must hold per environment: ``sg_lighting`` K x 3 amplitudes (the K axes and the one
sharpness are fixed by the layout, constants shared by every environment: 3 K + 1 numbers per layout,
none per environment); ``sh_irradiance`` n^2 x 3 coefficients (n bands). Equal storage: K = n^2, so
K = 9, 16, 25 lobes (sharpness K / 2, Probulator's rule) against 3, 4, 5 bands (4 bands store 16
coefficients but band 3 contributes nothing to irradiance).

Per map (the probes' studio and the sun-and-sky, lat-long ``--map-res``), a Lambertian sphere (k_d 0.7,
0.6, 0.5) at ``--size``, two cameras: the relative squared error of the irradiance E(n) at the pixels'
normals against brute force (the full sum over the map's nodes with its exact bilinear weights,
techniques._envspec.prefilter_bruteforce), the relMSE of the image against the reference (``--spp``,
its noise subtracted), and the shade time (the fastest of 7 after a warm-up, this machine's torch threads: the least disturbed by
other load on a shared machine).
SG for each fit (naive, least_squares, nnls); SH without a window.

Run: ``.venv/bin/python scripts/repro_sg_lighting.py`` (a few minutes on 2 shared cores).

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (shadelab/lab/claims.py);
``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import copy

import torch

import shadelab as sl
from shadelab.lab.bench import best_time
from metrics import relmse
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from techniques import _envspec as P
from techniques import sg_lighting as SGT
from techniques import sh_irradiance as SHT
from techniques.common import environment_of, pixel_frame
from techniques.registry import technique

STUDIO = {"type": "studio", "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}
SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 6,
       "sun_radiance": [60, 57, 52], "turbidity": 3}
MAPS = {"studio": STUDIO, "sky": SKY}
STORAGE = ((9, 3), (16, 4), (25, 5))            # (K lobes, n bands): K = n^2


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48])
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--map-res", type=int, nargs=2, default=[128, 64])
    return ap


COMPACT = ["--size", "32", "24", "--spp", "16", "--map-res", "64", "32"]


def scene_of(map_spec: dict, res) -> "sl.Scene":
    spec = dict(copy.deepcopy(map_spec), resolution=list(res))
    return sl.load_scene({"objects": [{"geometry": {"type": "sphere", "radius": 0.8, "subdivisions": 3},
                                       "material": {"type": "lambert", "kd": [0.7, 0.6, 0.5]}}],
                          "lights": [{"type": "environment", "map": spec}],
                          "cameras": [{"position": [0, 0.8, 3.0], "fov_deg": 40},
                                      {"position": [-2.4, 0.5, 1.4], "fov_deg": 40}],
                          "shadows": False})




def collect(args, echo=print) -> list[dict]:
    """One row per map, storage and method: irradiance error, image relMSE, shade time."""
    echo(f"torch threads {torch.get_num_threads()}; {args.size[0]}x{args.size[1]} px, reference {args.spp} spp, "
         f"maps {args.map_res[0]}x{args.map_res[1]}\n")
    echo("| map | floats / environment | method | E rel. sq. error | image relMSE | shade ms |")
    echo("|---|---|---|---|---|---|")
    rows = []
    for name, spec in MAPS.items():
        scene = scene_of(spec, args.map_res)
        gb = sl.rasterize(scene, *args.size)
        ref = sl.render_reference(scene, gb, spp=args.spp, seed=0)
        n = pixel_frame(gb.pixels()).n.double()
        bf = P.prefilter_bruteforce(environment_of(scene), n, P.cosine_kernel())
        for K, bands in STORAGE:
            cases = [("sh", f"SH {bands} bands", technique("sh_irradiance", bands=bands), SHT.irradiance)]
            cases += [("sg_" + fit, f"SG {K} lobes {fit}", technique("sg_lighting", lobes=K, fit=fit), SGT.irradiance)
                      for fit in ("least_squares", "naive", "nnls")]
            for kind, label, tech, irr in cases:
                state = tech.prepare(scene)
                E = irr(state, n)
                err = float(((E - bf) ** 2).mean() / (bf ** 2).mean())
                img = tech.shade(gb, scene, state)
                r = relmse(img, ref.radiance, gb.mask, ref.variance)
                t = best_time(lambda tech=tech, state=state: tech.shade(gb, scene, state), repeats=7)
                row = {"map": name, "floats": 3 * K, "kind": kind, "label": label, "E_err": err, "relmse": r,
                       "shade_s": t}
                rows.append(row)
                echo(f"| {name} | {3 * K} | {label} | {err:.3g} | {r:.3g} | {1000 * t:.2f} |")
    echo()
    return rows


def _pairs(rows, kind="sg_least_squares") -> dict:
    """``"map, floats" -> (SG row, SH row)`` at equal storage."""
    out = {}
    for r in rows:
        if r["kind"] == kind:
            sh = next(s for s in rows if s["kind"] == "sh" and s["map"] == r["map"] and s["floats"] == r["floats"])
            out[f"{r['map']}, {r['floats']} floats"] = (r, sh)
    return out


def claims_of(rows: list[dict], args) -> list[Claim]:
    config = (f"Lambertian sphere, studio and sky maps {args.map_res[0]}x{args.map_res[1]}; sg_lighting (least squares, "
              f"sharpness K/2, cosine exact) K = 9, 16, 25 against sh_irradiance 3, 4, 5 bands; {args.size[0]}x"
              f"{args.size[1]} px, reference {args.spp} spp; threads {torch.get_num_threads()}")
    pairs = _pairs(rows)
    triples = {}                                             # (SG least squares, SH, the best SG fit)
    for key, (sg, sh) in pairs.items():
        sgs = [r for r in rows if r["kind"].startswith("sg_") and f"{r['map']}, {r['floats']} floats" == key]
        triples[key] = (sg, sh, min(sgs, key=lambda r: r["E_err"]))
    return [
        make_claim("sg-vs-sh-irradiance", "issue 17 (Probulator)", "at equal storage, K spherical Gaussians light a "
                   "Lambertian surface at least as accurately as SH with K = n^2 coefficients", config=config,
                   rule="holds if the least-squares SG irradiance error is <= SH's at every map and storage; the "
                        "relaxed rule takes the best of the three fits",
                   cases=triples, test=lambda p: p[0]["E_err"] <= p[1]["E_err"],
                   relaxed=lambda p: p[2]["E_err"] <= p[1]["E_err"], relaxed_text="with the best of the three fits",
                   figure=lambda k, p: f"{k}: SG {p[0]['E_err']:.2g} vs SH {p[1]['E_err']:.2g} "
                                       f"(best fit {p[2]['label'].split()[-1]} {p[2]['E_err']:.2g})"),
        make_claim("sg-vs-sh-time", "issue 17", "at equal storage, SG irradiance shades within 2x of SH's time",
                   config=config, rule="holds if the SG shade time is at most 2x SH's at every map and storage",
                   cases=pairs, test=lambda p: p[0]["shade_s"] <= 2.0 * p[1]["shade_s"],
                   figure=lambda k, p: f"{k}: SG {1000 * p[0]['shade_s']:.2f} ms vs SH {1000 * p[1]['shade_s']:.2f} ms"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect, claims_of)


if __name__ == "__main__":
    main()
