"""Measure ltc_area (Heitz, Dupuy, Hill, Neubelt 2016) against its 2003 stand-in, and its fit (issue 17).

A. The images: ``ltc_area`` (the LTC table at ``--lut``) and ``ltc_area`` with ``variant: point`` (the
   same ggx model, exact, under one isotropic point light at the rectangle's centre with the rect's
   power, I = Phi / (4 pi) = L A / 4), relMSE and bias against the reference, on two scenes:
   ``rect_ground`` (configs/scenes/rect_ground.yaml: a GGX teapot over a Lambertian ground; its own
   shadows: true, so the error there includes the shadow that neither casts, and again with
   shadows: false, the approximation alone) and ``ggx_sphere_rect`` (the technique tests' probe: a GGX
   sphere, alpha 0.3, f0 (0.9, 0.8, 0.6), under one rect light, unshadowed). Beside them the other
   intensity one could pick for the point light, I = L A (the panel's on-axis intensity: its far
   field along the normal, at 4x the power).
B. The fit: the table's relative L1 error per cell (integral |f - n_D D| / n_D: max, mean, and the max
   within theta_v <= 60 degrees), the authors' L3 error (max, mean), Nelder-Mead iterations, and the
   fit's time (one thread).

Run: OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_ltc_area.py [--lut 64] [--size 64 48] [--spp 256]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import torch

import shadelab as sl
from metrics import compare
from shadelab.lab.claims import Claim, fmt, main_from, make_claim
from shadelab.reference.renderer import render_reference
from techniques import _ltc
from shadelab.lighting.lights import PointLight
from techniques.common import delta_lights, direct_delta
from techniques.ltc_area import point_intensity, rect_lights
from techniques.registry import technique

ROOT = Path(__file__).resolve().parents[1]

#: The technique tests' probe ggx_sphere_rect (tests/techniques/conftest.py), written out here.
GGX_SPHERE_RECT = {
    "objects": [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.8, "subdivisions": 3},
                 "material": {"type": "ggx", "kd": [0.2, 0.12, 0.08], "ks": [0.8, 0.8, 0.8], "alpha": 0.3,
                              "f0": [0.9, 0.8, 0.6]}}],
    "lights": [{"type": "rect", "position": [-0.6, 1.8, -0.2], "u": [1.2, 0.0, 0.0], "v": [0.0, 0.3, 0.52],
                "radiance": [6.0, 6.0, 6.0]}],
    "cameras": [{"position": [0, 0.8, 3.0], "look_at": [0, 0, 0], "fov_deg": 40},
                {"position": [-2.4, 0.5, 1.4], "look_at": [0, 0, 0], "fov_deg": 40}],
    "shadows": False}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lut", type=int, default=64, help="lut_resolution of the LTC table")
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48], metavar=("W", "H"))
    ap.add_argument("--spp", type=int, default=256, help="reference samples per pixel")
    return ap


COMPACT = ["--lut", "16", "--size", "32", "24", "--spp", "32"]


def _scenes() -> dict:
    ground = sl.load_scene(ROOT / "configs" / "scenes" / "rect_ground.yaml")
    return {"rect_ground": ground, "rect_ground (no shadows)": ground.with_spec(shadows=False),
            "ggx_sphere_rect": sl.load_scene(copy.deepcopy(GGX_SPHERE_RECT))}


def _on_axis(gb, scene) -> torch.Tensor:
    """The point stand-in with I = L A (the panel's on-axis intensity): the exact BRDF, unshadowed."""
    points = [PointLight(light.center, point_intensity(light, "on_axis")) for light in rect_lights(scene)]
    return gb.pixels().scatter(direct_delta(gb, scene, lights=points + delta_lights(scene)))


def collect(args, echo=print) -> dict:
    """``{"fit": the table's figures, "rows": one per scene and variant}``."""
    t0 = time.perf_counter()
    table = _ltc.cached_table(args.lut)
    fit_wall = time.perf_counter() - t0
    _, cos_t, _ = _ltc.table_axes(args.lut)
    l1, l3 = table["l1"], table["error"]
    fit = {"lut": args.lut, "fit_s": float(table["fit_s"]), "wall_s": fit_wall, "l1_max": float(l1.max()),
           "l1_mean": float(l1.mean()), "l1_max_60": float(l1[:, cos_t >= 0.5].max()), "l3_max": float(l3.max()),
           "l3_mean": float(l3.mean()), "iterations": float(table["iterations"].double().mean())}
    echo(f"B  fit {args.lut}^2: {fit['fit_s']:.1f} s; relative L1 max {fit['l1_max']:.3f}, mean {fit['l1_mean']:.3f}, "
         f"max within 60 deg {fit['l1_max_60']:.3f}; L3 max {fit['l3_max']:.3g}, mean {fit['l3_mean']:.3g}; "
         f"{fit['iterations']:.0f} Nelder-Mead iterations per cell")
    rows = []
    w, h = args.size
    for name, scene in _scenes().items():
        gb = sl.rasterize(scene, w, h)
        ref = render_reference(scene, gb, spp=args.spp, seed=0)
        images = {}
        for variant in ("ltc", "point"):
            tech = technique("ltc_area", lut_resolution=args.lut, variant=variant)
            state = tech.prepare(scene)
            images[variant] = tech.shade(gb, scene, state)
            t1 = time.perf_counter()
            tech.shade(gb, scene, state)
            images[variant + "_ms"] = 1e3 * (time.perf_counter() - t1)
        images["point (I = L A)"] = _on_axis(gb, scene)
        for variant in ("ltc", "point", "point (I = L A)"):
            s = compare(images[variant], ref, gb.mask, metrics=["relmse", "bias", "ref_noise"])
            row = {"scene": name, "variant": variant, "relmse": s["relmse"], "bias": s["bias"],
                   "ref_noise": s["ref_noise"], "shade_ms": images.get(variant + "_ms", float("nan"))}
            rows.append(row)
            echo(f"A  {name:>25}  {variant:>15}  relMSE {row['relmse']:.4g}  bias {row['bias']:+.3f}  "
                 f"(ref_noise {row['ref_noise']:.1e})  shade {row['shade_ms']:.1f} ms")
    return {"fit": fit, "rows": rows}


def claims_of(res: dict, args) -> list[Claim]:
    by = {(r["scene"], r["variant"]): r for r in res["rows"]}
    scenes = sorted({r["scene"] for r in res["rows"]})
    fit = res["fit"]
    config = (f"ltc_area lut_resolution {args.lut} against variant point (I = Phi/(4 pi)), {args.size[0]}x{args.size[1]}, "
              f"reference {args.spp} spp")
    return [
        make_claim("ltc-beats-point-light", "Heitz et al. 2016", "LTC shades a rect light on GGX far better than the "
                   "2003 stand-in, one point light of the same power at the rectangle's centre", config=config,
                   rule="holds if LTC's relMSE is at least 5x below the point stand-in's on every scene",
                   cases={s: (by[(s, "ltc")]["relmse"], by[(s, "point")]["relmse"]) for s in scenes},
                   test=lambda x: x[0] * 5 <= x[1],
                   figure=lambda k, x: f"{k}: ltc {fmt(x[0])}, point {fmt(x[1])}"),
        make_claim("ltc-fit-error", "Heitz et al. 2016", "a linearly transformed cosine (3 parameters, fitted by "
                   "Nelder-Mead per cell) follows the GGX lobe", config=f"{args.lut}^2 table over (cos theta_v, alpha), "
                   f"32^2 samples per lobe per cell, {fit['iterations']:.0f} iterations per cell, fit {fit['fit_s']:.1f} s",
                   rule="holds if the relative L1 error integral |f - n_D D| / n_D is below 0.3 on every cell within "
                        "theta_v <= 60 degrees and below 0.15 on average over the table (it grows towards grazing: "
                        "the table's last column, theta_v = 1.57, is not bounded)",
                   cases={"max within 60 deg": (fit["l1_max_60"], 0.3), "table mean": (fit["l1_mean"], 0.15)},
                   test=lambda x: x[0] < x[1], figure=lambda k, x: f"{k}: {x[0]:.3f} (bound {x[1]:g})"),
    ]


def measure(compact: bool = False, echo=None) -> list[Claim]:
    """The claim rows of this script (``compact``: small sizes)."""
    torch.set_num_threads(1)
    args = parser().parse_args(COMPACT if compact else [])
    return claims_of(collect(args, echo or (lambda *a, **k: None)), args)


main = main_from(parser, collect, claims_of)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
