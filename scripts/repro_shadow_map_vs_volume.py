"""Reproduce §6.4.1's comparison: Williams' shadow maps [79] approach Crow's exact shadow volumes [14]
as the map's resolution grows; PCF [Reeves 1987] softens the boundary's texel staircase.

On the shadow probes (configs/scenes/shadow_probe_point.yaml: a cube map for the point light;
shadow_probe_sun.yaml: a fitted orthographic map for the directional light), for map resolutions
64..2048 and the filters ``nearest`` and ``pcf2`` (bilinear 2x2, as the hardware did), each at its
best constant bias from a grid (0.003 .. 0.3 world units; the map itself does not depend on the bias
or the filter, so it is rendered once per resolution), prints relMSE = mean((x - y)^2 / (y^2 + 0.01))
against the shadowed reference (delta lights only: deterministic, its noise is 0), the fraction of
misclassified pixels (lit-side foreground pixels whose visibility, thresholded at 1/2 for PCF, differs
from the reference's own shadow ray), the precompute time (one run) and the median shading time
(5 runs after a warm-up), beside ``shadow_volume``'s row.

Run:  OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_shadow_map_vs_volume.py [--size 96 72]
      [--resolutions 64 128 256 512 1024 2048] [--scenes point sun]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

import shadelab as sl
import metrics
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from shadelab.lighting.lights import incident
from shadelab.geometry.rays import RayScene
from shadelab.reference.renderer import render_reference
from techniques.common import delta_lights
from techniques.registry import technique

ROOT = Path(__file__).resolve().parent.parent
SCENES = {"point": ROOT / "configs/scenes/shadow_probe_point.yaml", "sun": ROOT / "configs/scenes/shadow_probe_sun.yaml"}
BIASES = (0.003, 0.01, 0.02, 0.05, 0.1, 0.3)


def relmse(img, ref, mask) -> float:
    """relMSE of ``img`` against the reference ``ref``, its noise subtracted (:func:`metrics.relmse`)."""
    return metrics.relmse(img, ref.radiance, mask, ref.variance)


def ray_visibility(scene, gb):
    """The reference's shadow-ray visibility of the first light ``[N]`` and the pixels it decides
    (lit side of the geometric normal and front-facing to the eye)."""
    px = gb.pixels()
    x, ng = px.position.double(), px.geometric_normal.double()
    rs = RayScene([o.mesh for o in scene.objects])
    eps = 2e-5 * rs.extent
    wi, _, dist = incident(delta_lights(scene)[0], x)
    vis = ~rs.occluded(x + eps * ng, wi, dist - 2 * eps)
    decided = ((ng * wi).sum(-1) > 0) & ((ng * px.view.double()).sum(-1) > 0)
    return vis, decided


def timed_shade(tech, gb, scene, state, repeats: int = 5) -> tuple[torch.Tensor, float]:
    img = tech.shade(gb, scene, state)                                   # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        tech.shade(gb, scene, state)
        times.append(time.perf_counter() - t)
    return img, statistics.median(times)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, nargs=2, default=[96, 72], metavar=("W", "H"))
    ap.add_argument("--resolutions", type=int, nargs="+", default=[64, 128, 256, 512, 1024, 2048])
    ap.add_argument("--scenes", nargs="+", default=["point", "sun"], choices=sorted(SCENES))
    return ap


COMPACT = ["--size", "48", "36", "--resolutions", "64", "256"]


def collect(args, echo=print) -> list[dict]:
    """One row per scene and technique setting (shadow_volume first per scene)."""
    torch.set_num_threads(1)
    w, h = args.size
    rows = []
    for name in args.scenes:
        scene = sl.load_scene(SCENES[name])
        gb = sl.rasterize(scene, w, h)
        ref = render_reference(scene, gb, spp=8, replicas=8, cache=False)
        vis, decided = ray_visibility(scene, gb)
        px = gb.pixels()
        echo(f"\n## {scene.name} ({w}x{h}, {scene.num_cameras} cameras, {px.count} foreground pixels, "
             f"{int((~vis & decided).sum())} shadowed by the reference)\n")
        echo("| technique | resolution | filter | best bias | relMSE | misclassified | precompute s | shade s |")
        echo("|---|---:|---|---:|---:|---:|---:|---:|")
        vol = technique("shadow_volume")
        t = time.perf_counter()
        st = vol.precompute(scene)
        pre = time.perf_counter() - t
        img, shade = timed_shade(vol, gb, scene, st)
        mis = ((vol.counts(gb, st)[0] > 0) != ~vis) & decided
        r = {"scene": name, "technique": "shadow_volume", "resolution": None, "filter": None, "bias": None,
             "relmse": relmse(img, ref, gb.mask), "misclassified": float(mis.float().mean()), "precompute_s": pre,
             "shade_s": shade}
        rows.append(r)
        echo(f"| shadow_volume | - | - | - | {r['relmse']:.3e} | {r['misclassified']:.4%} "
             f"| {pre:.3f} | {shade:.4f} |")
        for res in args.resolutions:
            t = time.perf_counter()
            st = technique("shadow_map", resolution=res).precompute(scene)
            pre = time.perf_counter() - t
            for filt in ("nearest", "pcf2"):
                best = None
                for b in BIASES:
                    tech = technique("shadow_map", resolution=res, filter=filt, bias=b)
                    e = relmse(tech.shade(gb, scene, st), ref, gb.mask)
                    if best is None or e < best[0]:
                        best = (e, b, tech)
                e, b, tech = best
                _, shade = timed_shade(tech, gb, scene, st)
                v = tech.visibility(st["lights"][0], px.position)
                mis = ((v >= 0.5) != vis) & decided
                r = {"scene": name, "technique": "shadow_map", "resolution": res, "filter": filt, "bias": b,
                     "relmse": e, "misclassified": float(mis.float().mean()), "precompute_s": pre, "shade_s": shade}
                rows.append(r)
                echo(f"| shadow_map | {res} | {filt} | {b:g} | {e:.3e} | {r['misclassified']:.4%} "
                     f"| {pre:.3f} | {shade:.4f} |")
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    lo, hi = min(args.resolutions), max(args.resolutions)
    sm = {(r["scene"], r["resolution"], r["filter"]): r for r in rows if r["technique"] == "shadow_map"}
    vol = {r["scene"]: r for r in rows if r["technique"] == "shadow_volume"}
    config = (f"shadow probes ({', '.join(args.scenes)}), {args.size[0]}x{args.size[1]}, map resolutions "
              f"{', '.join(map(str, args.resolutions))}, best bias of {BIASES}")
    return [
        make_claim("shadowmap-converges", "§6.4.1, [79, 14]", "shadow maps approach the exact shadow volumes as the "
                   "map's resolution grows", config=config + "; nearest filter",
                   rule=f"holds if, from resolution {lo} to {hi}, both the misclassified fraction and the relMSE fall, "
                        "on every scene", cases={s: (sm[(s, lo, "nearest")], sm[(s, hi, "nearest")], vol[s])
                                                 for s in args.scenes},
                   test=lambda x: x[1]["misclassified"] < x[0]["misclassified"] and x[1]["relmse"] < x[0]["relmse"],
                   figure=lambda k, x: f"{k}: misclassified {100 * x[0]['misclassified']:.2f} % -> "
                                       f"{100 * x[1]['misclassified']:.2f} % (volume "
                                       f"{100 * x[2]['misclassified']:.2f} %), relMSE {x[0]['relmse']:.3g} -> "
                                       f"{x[1]['relmse']:.3g} (volume {x[2]['relmse']:.3g})"),
        make_claim("pcf-softens", "§6.4.1, [Reeves 1987]", "percentage-closer filtering softens the shadow "
                   "boundary's texel staircase", config=config,
                   rule="holds if pcf2's relMSE is at most nearest's at every scene and resolution",
                   cases={f"{s} {r}": (sm[(s, r, "pcf2")]["relmse"], sm[(s, r, "nearest")]["relmse"])
                          for s in args.scenes for r in args.resolutions},
                   test=lambda x: x[0] <= x[1], figure=lambda k, x: f"{k}: {x[0]:.3g} vs {x[1]:.3g}"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
