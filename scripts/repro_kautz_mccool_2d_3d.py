"""Reproduce the survey's Fig. 17 claim (§7.3.4, [35]): the 3D Kautz-McCool approximation is visually
indistinguishable from ray tracing, the 2D one shows minor differences.

A sphere of Cook-Torrance copper (roughness m) and of Blinn-Phong (exponent N = 2/m^2 - 2, the usual
Beckmann equivalent) for m in 0.05, 0.1, 0.2, 0.5, under sun-and-sky and under the studio, unshadowed
(a sphere cannot shadow itself). Each is shaded by kautz_mccool_iso 3d and 2d (resolution 32,
paraboloid, 8 slices) and scored against the path-traced reference (spp 512, 8 replicas): relMSE
minus the reference noise, and HDR-FLIP; the fit error of the lobe (state) beside.

Run: SHADELAB_CACHE=/tmp/envfit_cache OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_kautz_mccool_2d_3d.py [--size 64 48] [--spp 512]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from metrics import compare
from techniques.registry import technique

SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 4,
       "sun_radiance": [60, 58, 52], "turbidity": 3, "resolution": [256, 128]}
STUDIO = {"type": "studio", "resolution": [256, 128], "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}


def material(kind: str, m: float) -> dict:
    if kind == "cook_torrance":
        return {"type": "cook_torrance", "kd": [0.0, 0.0, 0.0], "ks": [1, 1, 1], "roughness": m,
                "f0": [0.95, 0.64, 0.54]}
    return {"type": "blinn_phong", "kd": [0.1, 0.25, 0.4], "ks": [0.5, 0.5, 0.5], "exponent": 2 / m ** 2 - 2}


ENVS = {"sky": SKY, "studio": STUDIO}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48])
    ap.add_argument("--spp", type=int, default=512)
    ap.add_argument("--roughness", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.5])
    ap.add_argument("--resolution", type=int, default=32)
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    return ap


COMPACT = ["--size", "32", "24", "--spp", "128", "--roughness", "0.1", "0.3", "--resolution", "16", "--envs", "sky"]


def collect(args, echo=print) -> list[dict]:
    """One row per environment, material and roughness: ``{"3d": (fit error, relMSE, FLIP, noise, s), "2d": ...}``."""
    echo("| env | material | m | fit err 3d | fit err 2d | relMSE 3d | relMSE 2d | FLIP 3d | FLIP 2d | "
         "ref noise | pre 3d s | pre 2d s |")
    echo("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for env_name in args.envs:
        env = ENVS[env_name]
        for kind in ("cook_torrance", "blinn_phong"):
            for m in args.roughness:
                scene = sl.load_scene({
                    "objects": [{"geometry": {"type": "sphere", "subdivisions": 4, "radius": 0.8},
                                 "material": material(kind, m)}],
                    "lights": [{"type": "environment", "map": env, "rotate_deg": 20}],
                    "cameras": [{"position": [0, 0.5, 3.0], "fov_deg": 40}], "shadows": False})
                gb = sl.rasterize(scene, *args.size)
                ref = sl.render_reference(scene, gb, spp=args.spp, seed=0)
                row = {"env": env_name, "material": kind, "m": m}
                for variant in ("3d", "2d"):
                    tech = technique("kautz_mccool_iso", variant=variant, resolution=args.resolution)
                    t0 = time.perf_counter()
                    state = tech.precompute(scene)
                    pre = time.perf_counter() - t0
                    s = compare(tech.shade(gb, scene, state), ref, gb.mask, metrics=["relmse", "flip", "ref_noise"])
                    row[variant] = (float(state["objects"]["0"]["fit_error"].mean()), s["relmse"], s["flip"],
                                    s["ref_noise"], pre)
                rows.append(row)
                a, b = row["3d"], row["2d"]
                echo(f"| {env_name} | {kind} | {m:g} | {a[0]:.3f} | {b[0]:.3f} | {a[1]:.2e} | {b[1]:.2e} | "
                     f"{a[2]:.4f} | {b[2]:.4f} | {a[3]:.1e} | {a[4]:.1f} | {b[4]:.1f} |", flush=True)
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    config = (f"kautz_mccool_iso resolution {args.resolution}, sphere, {', '.join(args.envs)} (turned 20 deg), "
              f"m in {', '.join(f'{m:g}' for m in args.roughness)} (Blinn-Phong N = 2/m^2 - 2), "
              f"{args.size[0]}x{args.size[1]}, reference {args.spp} spp")
    cases = {f"{r['env']} {r['material']} m={r['m']:g}": r for r in rows}
    return [
        make_claim("km-3d-beats-2d", "§7.3.4, Fig. 17, [35]", "the 3D Kautz-McCool approximation is closer to ray "
                   "tracing than the 2D one", config=config, rule="holds if relMSE(3d) < relMSE(2d) in every case",
                   cases=cases, test=lambda r: r["3d"][1] < r["2d"][1],
                   figure=lambda k, r: f"{k}: {r['3d'][1]:.2e} vs {r['2d'][1]:.2e}"),
        make_claim("km-3d-indistinguishable", "§7.3.4, Fig. 17, [35]", "the 3D approximation is visually "
                   "indistinguishable from ray tracing", config=config,
                   rule="holds if relMSE(3d), reference noise removed, < 0.01 in every case (the threshold of "
                        "tests/techniques/test_kautz_mccool_iso.py)",
                   cases=cases, test=lambda r: r["3d"][1] < 0.01,
                   figure=lambda k, r: f"{k}: relMSE {r['3d'][1]:.2e}, FLIP {r['3d'][2]:.3f}"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
