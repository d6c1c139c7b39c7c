"""Survey §6.4.2's comparison, measured: horizon maps [70] against horizon ellipses [25] at equal storage.

The survey: "Both techniques achieve similar results and comparable rendering speed [...] The approximation
quality of Sloan and Cohen's algorithm can be increased more easily by storing more samples of the
horizon." This script prints, on the displaced height-field probe (configs/scenes/heightfield_grazing.yaml,
whose reference is Embree's shadow rays through the real mesh) under its 17-degree sun and under two
more lights (20 and 35 degrees): bytes per texel (horizon_map: K 8-bit horizons; horizon_ellipse: its
5 conic coefficients at 8 bit, fp16 or fp32), relMSE against the shadowed reference, the shadowed-pixel
classification error (fraction of the lit-side foreground pixels whose lit/shadowed state differs from
the reference's), precompute and shade times (one thread, median of 5 shades after a warm-up).

Rows at equal storage: K = 5 against the 8-bit ellipse (5 B), K = 10 against fp16 (10 B), K = 20 against
fp32 (20 B); then each technique along its own knob.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_horizon_storage.py [--size 96 72] [--out table.md]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import shadelab as sl  # noqa: E402
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from  # noqa: E402
from shadelab.reference.renderer import render_reference  # noqa: E402
from techniques.registry import technique  # noqa: E402

LIGHTS = {
    "sun 17deg": [-0.9, -0.3, 0.35],
    "sun 20deg": [0.7, -0.35, -0.6],
    "sun 35deg": [0.5, -0.7, 0.5],
}

ROWS = [  # (group, technique key, params, bytes per texel)
    ("equal 5 B", "horizon_map", {"azimuths": 5}, 5),
    ("equal 5 B", "horizon_ellipse", {"precision": "8bit"}, 5),
    ("equal 10 B", "horizon_map", {"azimuths": 10}, 10),
    ("equal 10 B", "horizon_ellipse", {"precision": "fp16"}, 10),
    ("equal 20 B", "horizon_map", {"azimuths": 20}, 20),
    ("equal 20 B", "horizon_ellipse", {"precision": "fp32"}, 20),
    ("knob", "horizon_map", {"azimuths": 4}, 4),
    ("knob", "horizon_map", {"azimuths": 8}, 8),
    ("knob", "horizon_map", {"azimuths": 16}, 16),
    ("knob", "horizon_map", {"azimuths": 32}, 32),
    ("knob", "horizon_ellipse", {"resolution": 16}, 5),
    ("knob", "horizon_ellipse", {"resolution": 32}, 5),
    ("knob", "horizon_ellipse", {"resolution": 64}, 5),
    ("knob", "horizon_ellipse", {"resolution": 128}, 5),
]


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, nargs=2, default=(96, 72), metavar=("W", "H"))
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (Markdown)")
    ap.add_argument("--lights", nargs="+", default=list(LIGHTS), choices=list(LIGHTS))
    ap.add_argument("--rows", type=int, nargs="+", default=list(range(len(ROWS))), help="indices into ROWS")
    return ap


COMPACT = ["--size", "48", "36", "--lights", "sun 17deg", "--rows", "0", "1", "2", "3", "4", "5", "6", "9", "10", "13"]


def collect(args, echo=print) -> list[dict]:
    """One row per technique setting and light."""
    torch.set_num_threads(1)

    base = sl.load_scene(ROOT / "configs" / "scenes" / "heightfield_grazing.yaml")
    probes = []
    for name in args.lights:
        scene = base.with_spec(lights=[{"type": "directional", "direction": LIGHTS[name], "irradiance": [3, 3, 3]}])
        gb = sl.rasterize(scene, *args.size)
        ref = render_reference(scene, gb, spp=8, cache=False)            # delta light: deterministic
        uns = render_reference(scene.with_spec(shadows=False), gb, spp=8, cache=False)
        fg = gb.mask & (uns.radiance.sum(-1) > 0)                          # lit side of the surface
        shadowed = ref.radiance.sum(-1) < 0.999 * uns.radiance.sum(-1)
        probes.append((name, scene, gb, ref, uns, fg, shadowed))

    lines = ["| storage | technique | params | bytes/texel | light | relMSE | misclassified | shadowed (ref) | "
             "precompute_s | shade_s |", "|---|---|---|---:|---|---:|---:|---:|---:|---:|"]
    rows = []
    for group, key, params, nbytes in (ROWS[i] for i in args.rows):
        tech = technique(key, **params)
        t0 = time.perf_counter()
        state = tech.precompute(base)                                      # reads no lights: one for all
        pre = time.perf_counter() - t0
        for name, scene, gb, ref, uns, fg, shadowed in probes:
            tech.shade(gb, scene, state)
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                img = tech.shade(gb, scene, state)
                times.append(time.perf_counter() - t0)
            y = ref.radiance
            rel = float(((img - y) ** 2 / (y ** 2 + 0.01))[gb.mask].mean())
            mine = img.sum(-1) < 0.999 * uns.radiance.sum(-1)
            wrong = float((mine != shadowed)[fg].float().mean())
            p = ", ".join(f"{k}={v}" for k, v in tech.param_dict().items())
            r = {"group": group, "key": key, "params": dict(params), "param_text": p, "bytes": nbytes, "light": name,
                 "relmse": rel, "wrong": wrong, "shadowed": float(shadowed[fg].float().mean()), "precompute_s": pre,
                 "shade_s": statistics.median(times)}
            rows.append(r)
            lines.append(f"| {group} | {key} | {p} | {nbytes} | {name} | {rel:.4f} | {100 * wrong:.2f} % | "
                         f"{100 * r['shadowed']:.1f} % | {pre:.3f} | {r['shade_s']:.4f} |")
    table = "\n".join(lines)
    echo(table)
    if args.out is not None:
        args.out.write_text(table + "\n")
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    pairs = {}
    for r in rows:
        if r["group"].startswith("equal"):
            pairs.setdefault(f"{r['group']} at {r['light']}", {})[r["key"]] = r
    pairs = {k: v for k, v in pairs.items() if len(v) == 2}

    def ratio(a, b):
        return max(a, b) / max(min(a, b), 1e-300)

    def knob(key, name, lo, hi, light):
        by = {r["params"].get(name): r for r in rows if r["group"] == "knob" and r["key"] == key and r["light"] == light}
        return (by[lo]["relmse"], by[hi]["relmse"]) if lo in by and hi in by else None

    gains = {}
    for light in args.lights:
        m, e = knob("horizon_map", "azimuths", 4, 32, light), knob("horizon_ellipse", "resolution", 16, 128, light)
        if m and e:
            gains[light] = (m, e)
    config = f"heightfield_grazing.yaml (displaced-mesh reference), {args.size[0]}x{args.size[1]}, lights " \
             f"{', '.join(args.lights)}; one thread"
    return [
        make_claim("horizon-similar-quality", "§6.4.2, [70, 25]", "horizon maps and horizon ellipses achieve similar "
                   "results (at equal storage)", config=config + "; K = 5/10/20 against 8-bit/fp16/fp32 ellipses",
                   rule="holds if the two relMSEs are within a factor 2 of each other at every equal-storage pair",
                   cases={k: (v["horizon_map"]["relmse"], v["horizon_ellipse"]["relmse"]) for k, v in pairs.items()},
                   test=lambda x: ratio(*x) <= 2.0,
                   figure=lambda k, x: f"{k}: map {x[0]:.4f}, ellipse {x[1]:.4f}"),
        make_claim("horizon-similar-speed", "§6.4.2, [70, 25]", "horizon maps and horizon ellipses render at "
                   "comparable speed", config=config + "; shade time, median of 5",
                   rule="holds if the two shade times are within a factor 2 at every equal-storage pair",
                   cases={k: (v["horizon_map"]["shade_s"], v["horizon_ellipse"]["shade_s"]) for k, v in pairs.items()},
                   test=lambda x: ratio(*x) <= 2.0,
                   figure=lambda k, x: f"{k}: map {1e3 * x[0]:.1f} ms, ellipse {1e3 * x[1]:.1f} ms"),
        make_claim("horizon-more-samples", "§6.4.2, [70]", "horizon maps improve more easily by storing more horizon "
                   "samples", config=config + "; horizon_map K 4 -> 32 against horizon_ellipse resolution 16 -> 128",
                   rule="holds if horizon_map's relMSE falls from K = 4 to 32, by a larger factor than the ellipse's "
                        "from resolution 16 to 128",
                   cases=gains, test=lambda x: x[0][1] < x[0][0] and x[0][0] / x[0][1] > x[1][0] / x[1][1],
                   figure=lambda k, x: f"{k}: map {x[0][0]:.4f} -> {x[0][1]:.4f}, ellipse {x[1][0]:.4f} -> "
                                       f"{x[1][1]:.4f}"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    raise SystemExit(main())
