"""Reproduction figures of split_sum (Karis 2013, "Real Shading in Unreal Engine 4"; Filament's IBL;
Fdez-Aguera 2019 for the multiscatter variant): issue 17's two errors, and the white furnace.

A. The two errors of split-sum IBL, measured apart on the same pixels against the path-traced reference
   (relMSE, the reference's own noise subtracted), on a GGX sphere in the studio (alpha 0.3, the
   protocol probe ggx_sphere_studio) and on the GGX spheres of configs/scenes/ggx_spheres_sky.yaml
   (alpha 0.05 to 0.6 under sun and sky; no ground, unshadowed, the map at 64 x 32 as the probe):
   (a) the exact integral (per-pixel quasi-Monte Carlo over visible normals: the oracle checked),
   (b) the split with a per-pixel exact prefilter (the pixel's true n and v: the split's own error),
   (b') the same with n = v = r (the chain's kernel, exact: adds the n = v = r assumption),
   (c) split_sum itself (its chain, DFG table and SH diffuse at the default knobs),
   all with the same k_d/pi E(n) (exact) but (c) (SH). Karis's notes: the n = v = r assumption (no
   stretched reflections at grazing view) is a larger error than the split itself.
   Also the technique's precompute (DFG table) and reaction (chain and SH) times, and the multiscatter
   variant's bias against the single-scattering reference.
B. White furnace (L = 1, k_s = 1, f0 = 1, k_d = 0) on a sphere: the single-scattering split sum returns
   the model's albedo A + B < 1 at high alpha; multiscatter (Fdez-Aguera 2019) returns 1.

Run:
    OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_split_sum.py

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
from shadelab.lab.claims import Claim, fmt, main_from, make_claim, measure_from
from shadelab.reference.renderer import render_reference
from shadelab.scene import read_yaml
from techniques import split_sum as SS
from techniques.registry import technique

ROOT = Path(__file__).resolve().parents[1]
STUDIO = {"type": "studio", "resolution": [64, 32], "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}
GGX = {"type": "ggx", "kd": [0.2, 0.12, 0.08], "ks": [0.8, 0.8, 0.8], "alpha": 0.3, "f0": [0.9, 0.8, 0.6]}
CAMERAS = [{"position": [0, 0.8, 3.0], "look_at": [0, 0, 0], "fov_deg": 40},
           {"position": [-2.4, 0.5, 1.4], "look_at": [0, 0, 0], "fov_deg": 40}]


def scenes() -> dict:
    """The two scenes of part A, as dicts (the protocol's probes ggx_sphere_studio and ggx_spheres_sky)."""
    studio = {"objects": [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.8, "subdivisions": 3},
                           "material": copy.deepcopy(GGX)}],
              "lights": [{"type": "environment", "map": copy.deepcopy(STUDIO)}],
              "cameras": copy.deepcopy(CAMERAS), "shadows": False}
    sky = read_yaml(ROOT / "configs" / "scenes" / "ggx_spheres_sky.yaml")
    sky["shadows"] = False
    sky["objects"] = [o for o in sky["objects"] if o["material"]["type"] == "ggx"]
    for o in sky["objects"]:
        o["geometry"]["subdivisions"] = min(int(o["geometry"].get("subdivisions", 2)), 2)
    sky["lights"][0]["map"]["resolution"] = [64, 32]
    return {"ggx_sphere_studio": studio, "ggx_spheres_sky": sky}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[40, 32], help="[width, height]")
    ap.add_argument("--spp", type=int, default=512)
    ap.add_argument("--pixels", type=int, default=0, help="oracle pixels per scene (0: every foreground pixel)")
    ap.add_argument("--oracle-samples", type=int, default=2048)
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.5, 1.0], help="furnace roughness values")
    return ap


COMPACT = ["--size", "32", "24", "--spp", "64", "--pixels", "96", "--oracle-samples", "1024", "--alphas", "1.0"]


def _relmse_at(values, ref, gb, index) -> tuple[float, float]:
    px = gb.pixels()
    y = ref.radiance.reshape(-1, 3)[px.index][index].to(torch.float64)
    var = ref.variance.reshape(-1, 3)[px.index][index].to(torch.float64)
    w = 1.0 / (y * y + 0.01)
    return float(((values - y) ** 2 * w).mean() - (var * w).mean()), float((var * w).mean())


def part_a(args, echo=print) -> dict:
    out = {}
    echo(f"A. two errors (relMSE against the reference, noise subtracted), {args.size[0]}x{args.size[1]}, "
         f"{args.spp} spp, oracle {args.oracle_samples} samples per pixel")
    echo(f"{'scene':>18} {'pixels':>6} {'(a) exact':>10} {'(b) split':>10} {'(b) n=v=r':>10} {'(c) tech':>10} "
         f"{'noise':>8} {'image':>8} {'multi':>8} {'bias':>7} {'bias_ms':>7} {'pre_s':>6} {'react_s':>7}")
    for name, spec in scenes().items():
        scene = sl.load_scene(spec)
        gb = sl.rasterize(scene, *args.size)
        ref = render_reference(scene, gb, spp=args.spp, seed=0)
        tech = technique("split_sum")
        t0 = time.perf_counter()
        state = tech.precompute(scene)
        t1 = time.perf_counter()
        state = tech.react(scene, state)
        t2 = time.perf_counter()
        img = tech.shade(gb, scene, state)
        multi = technique("split_sum", variant="multiscatter")
        img_ms = multi.shade(gb, scene, state)
        pixels = args.pixels or gb.pixels().count
        vals = SS.two_error_values(scene, gb, img, pixels=pixels, samples=args.oracle_samples)
        errs = {k: _relmse_at(vals[k], ref, gb, vals["index"]) for k in ("exact", "split", "split_nvr", "split_sum")}
        s1 = compare(img, ref, gb.mask, metrics=["relmse", "bias"])
        s2 = compare(img_ms, ref, gb.mask, metrics=["relmse", "bias"])
        row = {"pixels": int(vals["index"].numel()), "noise": errs["exact"][1],
               **{k: v[0] for k, v in errs.items()}, "image": s1["relmse"], "multi": s2["relmse"],
               "bias": s1["bias"], "bias_ms": s2["bias"], "precompute_s": t1 - t0, "react_s": t2 - t1}
        out[name] = row
        echo(f"{name:>18} {row['pixels']:6d} {row['exact']:10.2e} {row['split']:10.2e} {row['split_nvr']:10.2e} "
             f"{row['split_sum']:10.2e} {row['noise']:8.1e} {row['image']:8.4f} {row['multi']:8.4f} "
             f"{row['bias']:+7.3f} {row['bias_ms']:+7.3f} {row['precompute_s']:6.2f} {row['react_s']:7.2f}")
    return out


def part_b(args, echo=print) -> dict:
    echo("\nB. white furnace (L = 1, k_s = 1, f0 = 1, k_d = 0), sphere 24x24")
    echo(f"{'alpha':>6} {'single mean':>11} {'single min':>10} {'multi max |x-1|':>15}")
    out = {}
    for alpha in args.alphas:
        spec = {"objects": [{"geometry": {"type": "sphere", "radius": 1.0, "subdivisions": 4},
                             "material": {"type": "ggx", "kd": [0, 0, 0], "ks": [1, 1, 1], "alpha": alpha,
                                          "f0": [1, 1, 1]}}],
                "lights": [{"type": "environment", "map": {"type": "constant", "radiance": [1, 1, 1],
                                                           "resolution": [32, 16]}}],
                "cameras": [{"position": [0, 0, 3.2], "fov_deg": 40}], "shadows": False}
        scene = sl.load_scene(spec)
        gb = sl.rasterize(scene, 24, 24)
        single = technique("split_sum", resolution=8, samples=16)
        multi = technique("split_sum", resolution=8, samples=16, variant="multiscatter")
        a = single.shade(gb, scene, single.prepare(scene))[gb.mask].double()
        b = multi.shade(gb, scene, multi.prepare(scene))[gb.mask].double()
        out[alpha] = {"single_mean": float(a.mean()), "single_min": float(a.min()),
                      "multi_err": float((b - 1).abs().max())}
        echo(f"{alpha:6.2f} {out[alpha]['single_mean']:11.4f} {out[alpha]['single_min']:10.4f} "
             f"{out[alpha]['multi_err']:15.2e}")
    return out


def collect(args, echo=print) -> dict:
    return {"two_errors": part_a(args, echo), "furnace": part_b(args, echo)}


def claims_of(res: dict, args) -> list[Claim]:
    two, furnace = res["two_errors"], res["furnace"]
    config = (f"split_sum defaults (resolution 32, samples 64, lut 32) on ggx_sphere_studio and ggx_spheres_sky "
              f"(unshadowed, 64x32 maps), {args.size[0]}x{args.size[1]}, reference {args.spp} spp, oracle "
              f"{args.oracle_samples} visible normals per pixel on {args.pixels or 'all'} pixels")
    return [
        make_claim(
            "split-sum-nvr-error", "Karis 2013",
            "the n = v = r assumption (no stretched reflections at grazing view) is a larger error than the "
            "split itself", config=config,
            rule="holds if relMSE of the split with n = v = r exceeds that of the split with the true n, v, "
                 "on each scene, and the exact oracle matches the reference within 3x its noise",
            cases=two, test=lambda r: r["split_nvr"] > r["split"] and abs(r["exact"]) < 3 * r["noise"] + 1e-4,
            figure=lambda k, r: (f"{k}: split {fmt(r['split'])}, n=v=r {fmt(r['split_nvr'])}, split_sum "
                                 f"{fmt(r['split_sum'])} (exact {fmt(r['exact'])}, noise {fmt(r['noise'])})")),
        make_claim(
            "split-sum-multiscatter-furnace", "Fdez-Aguera 2019",
            "energy compensation returns the white furnace to 1 where single scattering loses energy",
            config="white furnace sphere, L = 1, k_s = 1, f0 = 1, k_d = 0, split_sum resolution 8, samples 16",
            rule="holds if multiscatter is within 1e-3 of 1 everywhere and single scattering's mean is below 0.95",
            cases={f"alpha={a:g}": v for a, v in furnace.items()},
            test=lambda v: v["multi_err"] < 1e-3 and v["single_mean"] < 0.95,
            figure=lambda k, v: (f"{k}: single mean {fmt(v['single_mean'])} (min {fmt(v['single_min'])}), "
                                 f"multiscatter max |x - 1| {fmt(v['multi_err'])}")),
        make_claim(
            "split-sum-multiscatter-bias", "Fdez-Aguera 2019; the lab's reference",
            "against the lab's single-scattering ggx reference, multiscatter is brighter than the reference",
            config=config, rule="holds if the multiscatter image's bias is positive and above the single variant's",
            cases=two, test=lambda r: r["bias_ms"] > 0 and r["bias_ms"] > r["bias"],
            figure=lambda k, r: (f"{k}: bias {r['bias']:+.3f} single, {r['bias_ms']:+.3f} multiscatter; relMSE "
                                 f"{fmt(r['image'])} vs {fmt(r['multi'])}")),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect, claims_of)


if __name__ == "__main__":
    main()
