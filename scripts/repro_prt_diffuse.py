"""Measure prt_diffuse's precompute (§7.5.1, [71]) against Embree's own ray rate, in one run.

For the teapot over the ground (configs/scenes/prt_teapot_ground.yaml, 6,809 vertices), per transfer
(shadowed: occlusion rays; interreflected: first hits and one bounce) and ray count: the precompute's
seconds, microseconds per vertex, its rays per second, and Embree's raw rate on the same rays (the
same origins and directions, one call: occlusion queries for shadowed, first hits for interreflected)
measured beside it; then the reaction to a turned map (the lighting's projection) and the kernel.

Run: OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_prt_diffuse.py [--rays 64 256 1024]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim
from techniques import _transfer
from techniques._vertex import vertex_surface
from techniques.registry import technique


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="configs/scenes/prt_teapot_ground.yaml")
    ap.add_argument("--rays", type=int, nargs="+", default=[64, 256, 1024])
    return ap


COMPACT = ["--rays", "64"]
ROOT = Path(__file__).resolve().parents[1]


def collect(args, echo=print) -> dict:
    """``{"vertices": V, "rows": one per transfer and ray count, times in s}``."""
    path = Path(args.scene) if Path(args.scene).is_file() else ROOT / args.scene
    scene = sl.load_scene(path)
    vs = vertex_surface(scene)
    _transfer.scene_rays(scene)                                       # the BVH, built once, outside the clocks
    gb = sl.rasterize(scene, 256, 192)
    echo(f"{args.scene}: {vs.count} vertices")
    echo("| transfer | rays | precompute s | us / vertex | Mrays/s | Embree Mrays/s | share | react ms | shade ms |")
    echo("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for transfer in ("shadowed", "interreflected"):
        for d in args.rays:
            tech = technique("prt_diffuse", rays=d, transfer=transfer, bands=6)
            t0 = time.perf_counter()
            state = tech.precompute(scene)
            pre = time.perf_counter() - t0
            dirs = _transfer.cosine_directions(vs.normal, vs.tangent, vs.bitangent, d, 0)
            o = (vs.position + _transfer.ray_offset(scene) * vs.normal)[:, None].expand(-1, d, -1).reshape(-1, 3)
            w = dirs.reshape(-1, 3)
            rs = _transfer.scene_rays(scene)
            t0 = time.perf_counter()
            if transfer == "shadowed":
                rs.occluded(o, w, float("inf"))
            else:
                rs.intersect(o, w)
            raw = time.perf_counter() - t0
            n = vs.count * d
            t0 = time.perf_counter()
            state = tech.react(scene, state)
            react = time.perf_counter() - t0
            tech.shade(gb, scene, state)
            t0 = time.perf_counter()
            for _ in range(5):
                tech.shade(gb, scene, state)
            shade = (time.perf_counter() - t0) / 5
            rows.append({"transfer": transfer, "rays": d, "precompute_s": pre, "embree_s": raw, "react_s": react,
                         "shade_s": shade})
            echo(f"| {transfer} | {d} | {pre:.2f} | {1e6 * pre / vs.count:.0f} | {n / pre / 1e6:.2f} | "
                 f"{n / raw / 1e6:.2f} | {raw / pre:.0%} | {1e3 * react:.1f} | {1e3 * shade:.1f} |", flush=True)
    return {"vertices": vs.count, "rows": rows}


def claims_of(res: dict, args) -> list[Claim]:
    config = f"prt_diffuse, 6 bands, {Path(args.scene).name} ({res['vertices']} vertices), 256x192, one thread"
    cases = {f"{r['transfer']} {r['rays']} rays": r for r in res["rows"]}
    return [
        make_claim("prt-diffuse-interactive", "§7.5.1, [71]", "once the transfer is precomputed, a change of lighting "
                   "costs a projection and a dot product per vertex: interactive", config=config,
                   rule="holds if react + shade < 0.1 s (10 frames per second) for every transfer and ray count",
                   cases=cases, test=lambda r: r["react_s"] + r["shade_s"] < 0.1,
                   figure=lambda k, r: f"{k}: react {1e3 * r['react_s']:.1f} ms + shade {1e3 * r['shade_s']:.1f} ms"),
        make_claim("prt-diffuse-ray-bound", "§7.5.1 (lab)", "the transfer precompute is bound by ray casting",
                   config=config + "; Embree timed on the same rays in the same run",
                   rule="holds if Embree's raw time is at least half the precompute, for every transfer and ray count",
                   cases=cases, test=lambda r: r["embree_s"] / r["precompute_s"] >= 0.5,
                   figure=lambda k, r: f"{k}: Embree {100 * r['embree_s'] / r['precompute_s']:.0f} % of "
                                       f"{r['precompute_s']:.2f} s"),
    ]


def measure(compact: bool = False, echo=None) -> list[Claim]:
    """The claim rows of this script (``compact``: small sizes)."""
    torch.set_num_threads(1)
    args = parser().parse_args(COMPACT if compact else [])
    return claims_of(collect(args, echo or (lambda *a, **k: None)), args)


main = main_from(parser, collect)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
