"""[38]'s claim (survey §7.4.4): in Kautz-Sloan-Snyder SH BRDF shading, rotating the lighting into
each point's tangent frame (Eq. 47) is the bottleneck, not the dot product with the BRDF's
coefficients (Eq. 48) ("the rotation into the local coordinate system is currently only possible on
the CPU ... fixed lighting or fixed view is considerably faster as the rotation ... can be
precomputed").

Prints, for bands 3, 4, 5, on a 256x256 G-buffer of a probe-like scene (the Cook-Torrance teapot of
the ``glossy_teapot_sky`` probe, one camera), the median over 5 timed runs (after a warm-up) of the
kernel's parts, in ms and as fractions of their sum:

* rotation: the per-pixel SH rotation blocks (Ivanic-Ruedenberg, ``sh_rotation_blocks``) and their
  product with the lighting vector (Eq. 47, ``_shbrdf.rotate_lighting``);
* lookup: the bilinear read of c(v) from the parabolic view table;
* dot: Eq. 48 (``_shbrdf.dot``);

and, for scale, the same rotation by ``shadelab.lighting.sh.sh_rotation``'s quadrature matrices.

Run: ``.venv/bin/python scripts/repro_kautz_sh_brdf.py [--size 256] [--dtype float32] [--threads 1]``.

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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from shadelab.lighting.sh import sh_rotation
from techniques import _shbrdf as SB
from techniques.common import pixel_frame
from techniques.registry import technique

SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 6,
       "sun_radiance": [60, 57, 52], "turbidity": 3, "resolution": [64, 32]}
SCENE = {"objects": [{"name": "teapot", "geometry": {"type": "teapot", "subdivisions": 2},
                      "material": {"type": "cook_torrance", "kd": [0.12, 0.08, 0.05], "ks": [0.7, 0.7, 0.7],
                                   "roughness": 0.3, "f0": [0.9, 0.8, 0.6]}}],
         "lights": [{"type": "environment", "map": SKY}],
         "cameras": [{"position": [0, 1.0, 3.0]}], "shadows": False}


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def timed(fn, repeats: int = 5, device: str = "cpu") -> tuple[float, object]:
    out = fn()                                           # warm-up
    times = []
    for _ in range(repeats):
        _sync(device)
        t = time.perf_counter()
        out = fn()
        _sync(device)
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3, out


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    ap.add_argument("--threads", type=int, default=1,
                    help="torch CPU threads (fixed and printed; on a busy 2-core machine 2 threads ran "
                         "the rotation 30x slower than 1, from OpenMP contention)")
    ap.add_argument("--device", default="cpu", help="torch device of the kernel (cpu, cuda)")
    ap.add_argument("--resolution", type=int, default=8, help="view-table size (does not change the kernel's cost)")
    return ap


COMPACT = ["--size", "96"]


def collect(args, echo=print) -> dict:
    """``{"pixels": foreground pixels, "rows": one per band count, times in ms}``."""
    dtype = getattr(torch, args.dtype)
    torch.set_num_threads(args.threads)
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, args.size, args.size, dtype=dtype)
    px = gb.pixels()
    frame = pixel_frame(px)
    dev = args.device
    wo = frame.to_local(px.view.to(dtype)).to(dev)
    R = SB.frame_rotation(frame).to(dtype).to(dev)
    echo(f"{args.size}x{args.size} G-buffer, {px.count} foreground pixels, {args.dtype}, "
         f"device {dev}, torch threads {torch.get_num_threads()}, median of 5 runs")
    echo(f"{'bands':>5} {'rotation ms':>12} {'lookup ms':>10} {'dot ms':>8} {'rotation %':>11} "
         f"{'lookup %':>9} {'dot %':>6} {'sh_rotation ms (cpu)':>21}")
    rows = []
    for bands in (3, 4, 5):
        tech = technique("kautz_sh_brdf", bands=bands, resolution=args.resolution)
        state = tech.prepare(scene)
        light, table = state["light"].to(dev), state["base_0"].to(dev)
        t_rot, light_local = timed(lambda light=light: SB.rotate_lighting(R, light), device=dev)
        t_look, c = timed(lambda table=table: SB.lookup_coefficients(table, wo), device=dev)
        t_dot, _ = timed(lambda a=light_local, c=c: SB.dot(a, c), device=dev)
        t_quad, _ = timed(lambda b=bands, light=light: torch.matmul(sh_rotation(R.cpu(), b), light.cpu().to(dtype)),
                           repeats=3)
        total = t_rot + t_look + t_dot
        rows.append({"bands": bands, "rotation_ms": t_rot, "lookup_ms": t_look, "dot_ms": t_dot,
                     "quadrature_ms": t_quad, "rotation_share": t_rot / total})
        echo(f"{bands:>5} {t_rot:>12.1f} {t_look:>10.1f} {t_dot:>8.1f} {100 * t_rot / total:>10.1f}% "
             f"{100 * t_look / total:>8.1f}% {100 * t_dot / total:>5.1f}% {t_quad:>21.1f}")
    return {"pixels": px.count, "rows": rows}


def claims_of(res: dict, args) -> list[Claim]:
    return [make_claim(
        "ksh-rotation-bottleneck", "§7.4.4, [38]", "rotating the lighting into each point's frame (Eq. 47) is the "
        "bottleneck of SH BRDF shading, not the dot product (Eq. 48)",
        config=f"kautz_sh_brdf kernel parts, Cook-Torrance teapot, {args.size}^2 ({res['pixels']} pixels), "
               f"{args.dtype}, {args.device}, {args.threads} thread(s), median of 5",
        rule="holds if the rotation takes more than half of rotation + lookup + dot at every band count",
        cases={f"{r['bands']} bands": r for r in res["rows"]}, test=lambda r: r["rotation_share"] > 0.5,
        figure=lambda k, r: f"{k}: rotation {100 * r['rotation_share']:.0f} % ({r['rotation_ms']:.1f} ms, "
                            f"dot {r['dot_ms']:.1f} ms)")]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
