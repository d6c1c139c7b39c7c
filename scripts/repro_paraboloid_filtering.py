"""Reproduction of survey §7.4.2 ([39], Kautz, Vázquez, Heidrich, Seidel 2000) with paraboloid_filtering.

The survey: "70 fps for the Phong model with an exponent of N = 10 and 11 fps for an exponent N = 500
on an NVIDIA GeForce 4. For smaller exponents (corresponding to larger filter kernels), the authors use
a downsampled version of the parabolic environment map, which explains the difference in speed."

For each exponent N (10, 50, 100, 500) at a paper-like face resolution R (default 128; [39]'s exact
map size is not in the survey: an assumption) on a 256 x 128 studio map, this prints:

* the filtering level R_f the kernel_radius rule picks (the downsampling of wide lobes) and the
  kernel sizes;
* the reaction's time (median of --repeat runs, the CPU torch kernels): the environment's
  resampling into the two extended paraboloid images, the two kernels' filtering with the d^2 blend,
  and in all (``react`` itself, the SH diffuse part included), each as frames per second = 1/time,
  beside [39]'s 70 fps (N = 10) and 11 fps (N = 500);
* the relative RMS error of the filtered map against the exact spherical convolution of the same lobe
  (techniques._envspec.prefilter by quadrature) at 1000 random directions, overall and by distance d
  from the map's centre (toward the rim), for the d^2 blend and each kernel alone.

Run: OMP_NUM_THREADS=2 .venv/bin/python scripts/repro_paraboloid_filtering.py [--resolution 128]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time

import torch

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from shadelab.lighting.envmap import EnvMap
from shadelab.lighting.parameterizations import paraboloid_lookup, paraboloid_project
from techniques import _envspec as PF
from techniques import paraboloid_filtering as PFT
from techniques.registry import technique

STUDIO = {"type": "studio", "resolution": [256, 128], "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}
PAPER_FPS = {10.0: 70.0, 500.0: 11.0}
BINS = (0.0, 0.25, 0.5, 0.75, 1.01)


def _median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def _err(img, dirs, exact, sel):
    got = paraboloid_lookup(img.double(), dirs)[sel]
    ex = exact[sel]
    return float(((got - ex) ** 2).mean().sqrt() / ex.pow(2).mean().sqrt())


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--exponents", type=float, nargs="+", default=[10.0, 50.0, 100.0, 500.0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-accuracy", action="store_true", help="skip part B (the error against quadrature)")
    return ap


COMPACT = ["--resolution", "64", "--exponents", "10", "500", "--repeat", "1", "--skip-accuracy"]


def collect(args, echo=print) -> dict:
    """``{"speed": one row per exponent (times in s), "accuracy": {(N, variant): [rel. RMS overall, by d]}}``."""
    echo(f"torch threads: {torch.get_num_threads()}; face resolution R = {args.resolution}; "
         f"environment: studio {STUDIO['resolution'][0]} x {STUDIO['resolution'][1]}")
    env = EnvMap.from_spec(STUDIO)
    g = torch.Generator().manual_seed(0)
    d = torch.randn(1000, 3, dtype=torch.float64, generator=g)
    d = d / d.norm(dim=-1, keepdim=True)
    rho = paraboloid_project(d).norm(dim=-1)
    sels = [torch.ones_like(rho, dtype=torch.bool)] + [(rho >= a) & (rho < b) for a, b in itertools.pairwise(BINS)]

    echo("\nA. reaction time against the exponent (frames per second = 1 / time)")
    echo(f"{'N':>5} {'R_f':>4} {'m_S':>4} {'m_L':>4} {'resample_s':>10} {'filter_s':>9} {'react_s':>8} "
         f"{'filter_fps':>10} {'react_fps':>9} {'[39]_fps':>8}")
    rows, speed = [], []
    for n in args.exponents:
        lv = PFT.level_plan(n, args.resolution)
        t_res, ext = _median_time(lambda lv=lv: PFT.resample_extended(env, lv["resolution"], lv["margin"]), args.repeat)
        t_fil, _ = _median_time(lambda lv=lv, ext=ext: PFT.filter_level(lv, ext, "blend"), args.repeat)
        spec = {"objects": [{"geometry": {"type": "sphere"}, "material": {"type": "phong", "kd": 0.2, "ks": 0.6,
                                                                           "exponent": n}}],
                "lights": [{"type": "environment", "map": STUDIO}], "cameras": [{"position": [0, 0, 3]}]}
        scene = sl.load_scene(spec)
        tech = technique("paraboloid_filtering", resolution=args.resolution)
        pre = tech.precompute(scene)
        t_react, _ = _median_time(lambda scene=scene, pre=pre, tech=tech: tech.react(scene, pre), args.repeat)
        paper = PAPER_FPS.get(n)
        speed.append({"N": n, "R_f": lv["resolution"], "resample_s": t_res, "filter_s": t_fil, "react_s": t_react,
                      "paper_fps": paper})
        echo(f"{n:5g} {lv['resolution']:4d} {(lv['small'].shape[0] - 1) // 2:4d} {lv['margin']:4d} {t_res:10.4f} "
             f"{t_fil:9.4f} {t_react:8.4f} {1 / t_fil:10.1f} {1 / t_react:9.1f} "
             f"{(f'{paper:g}' if paper else '-'):>8}")
        rows.append((n, lv, ext))
    accuracy = {}
    if args.skip_accuracy:
        return {"speed": speed, "accuracy": accuracy}

    echo("\nB. relative RMS error against the exact spherical convolution (1000 directions), overall and by d")
    echo(f"{'N':>5} {'variant':>7} {'all':>7} " + " ".join(f"{f'd<{b:.2f}':>7}" for b in (0.25, 0.5, 0.75, 1.0)))
    for n, lv, ext in rows:
        kernel = PF.phong_kernel(n)
        rs = min(256, max(32, math.ceil((math.pi / 2) / (kernel.width / 8))))
        exact = PF.prefilter(env, d, kernel, source=PF.make_source(env, kernel.width, cube_resolution=rs))
        for v in PFT.VARIANTS:
            img = PFT.filter_level(lv, ext, v)
            accuracy[(n, v)] = [_err(img, d, exact, s) for s in sels]
            echo(f"{n:5g} {v:>7} " + " ".join(f"{e:7.4f}" for e in accuracy[(n, v)]))
    return {"speed": speed, "accuracy": accuracy}


def claims_of(res: dict, args) -> list[Claim]:
    by = {r["N"]: r for r in res["speed"]}
    lo, hi = min(by), max(by)
    a, b = by[lo], by[hi]
    return [make_claim(
        "paraboloid-speed", "§7.4.2, [39]", "70 fps at N = 10 against 11 fps at N = 500, because wide kernels "
        "(small N) filter a downsampled map", config=f"paraboloid_filtering react (CPU torch), face R = "
        f"{args.resolution}, studio 256x128, N {lo:g} and {hi:g}, median of {args.repeat}",
        rule=f"holds if N = {lo:g} filters a smaller map than N = {hi:g} and its reaction is >= 2x faster "
             "([39]'s ratio: 6.4x; absolute rates are the GeForce 4's)",
        cases={f"N={lo:g} vs N={hi:g}": (a, b)},
        test=lambda x: x[0]["R_f"] < x[1]["R_f"] and x[1]["react_s"] / x[0]["react_s"] >= 2.0,
        figure=(f"react {1 / a['react_s']:.1f} fps (R_f {a['R_f']}) at N={lo:g} vs {1 / b['react_s']:.1f} fps "
                f"(R_f {b['R_f']}) at N={hi:g}: ratio {b['react_s'] / a['react_s']:.1f}x; filter alone "
                f"{b['filter_s'] / a['filter_s']:.1f}x"))]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
