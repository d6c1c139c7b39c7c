"""[45]'s claim (survey §7.4.4): matrix radiance transfer with PCA-compressed matrices renders about ten
times faster than Kautz et al.'s [38] per-point SH rotation and dot product, at equal error.

Usage: ``.venv/bin/python scripts/repro_matrix_radiance_transfer.py [--size 256] [--spp 32]``
(about 2-3 minutes on two cores at the defaults).

On one 256x256 scene (a Cook-Torrance teapot in a 128x64 studio map of three area lights, one camera) it renders the
reference and, for each setting of ``matrix_radiance_transfer`` (``basis`` 64, 144 x ``terms`` 4, 16, full; 5 bands) and,
when the registry has it, of ``kautz_sh_brdf`` (5 bands, the same SH truncation, x its ``resolution`` 8, 16, 32), measures relMSE
against the reference and the time of ``shade`` (median of 5 after a warm-up), and of ``react`` (the
reaction to a new environment) and ``precompute`` once. Then, for every ``kautz_sh_brdf`` setting, the
fastest ``matrix_radiance_transfer`` setting whose relMSE is at most 5 % above it: the speed-up at
equal error, of ``shade`` alone and of ``react + shade`` (a frame in which the lighting changes).
Without ``kautz_sh_brdf`` in the registry it prints its own table and says the comparison is pending.

Note the structure of the two costs: ``kautz_sh_brdf`` rotates the lighting per pixel (n^2 x n^2 per
band block) and takes an n^2 dot product; ``matrix_radiance_transfer`` moves the lighting product into
the reaction (PCA basis matrices times L, then per-vertex weights) and is left with four taps per
vertex and camera plus a Gouraud interpolation per pixel.

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time

import torch

import shadelab as sl
import metrics
from shadelab.lab.bench import median_time
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from techniques.registry import get_class, list_techniques, technique

SCENE = {
    "objects": [{"name": "teapot", "geometry": {"type": "teapot", "subdivisions": 3},
                 "material": {"type": "cook_torrance", "kd": [0.12, 0.08, 0.05], "ks": [0.7, 0.7, 0.7],
                              "roughness": 0.3, "f0": [0.9, 0.8, 0.6]}}],
    "lights": [{"type": "environment",
                "map": {"type": "studio", "resolution": [128, 64], "background": [0.05, 0.05, 0.06],
                        "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                                   {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                                   {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}}],
    "cameras": [{"position": [0, 1.0, 3.0], "look_at": [0, 0, 0], "fov_deg": 40}],
    "shadows": False,
}

MRT_SETTINGS = [{"basis": b, "terms": t, "bands": 5} for b in (64, 144) for t in (4, 16, 1024)]
KAUTZ_SETTINGS = [{"bands": 5, "resolution": r} for r in (8, 16, 32)]


def relmse(img, ref, mask) -> float:
    """relMSE of ``img`` against the reference ``ref``, its noise subtracted (:func:`metrics.relmse`)."""
    return metrics.relmse(img, ref.radiance, mask, ref.variance)


def measure_one(key: str, params: dict, scene, gb, ref, echo=print) -> dict | None:
    tech = technique(key, **{k: v for k, v in params.items()
                             if k in {f for f in list_techniques()[key]["params"]}})
    reason = tech.supports(scene)
    if reason:
        echo(f"{key} {params}: skipped ({reason})")
        return None
    t0 = time.perf_counter()
    pre = tech.precompute(scene)
    t1 = time.perf_counter()
    state = tech.react(scene, pre)
    t2 = time.perf_counter()
    react_s = median_time(lambda: tech.react(scene, pre), repeats=3) if type(tech).react_reads else 0.0
    shade_s = median_time(lambda: tech.shade(gb, scene, state))
    img = tech.shade(gb, scene, state)
    row = {"technique": key, "params": tech.param_dict(), "asked": dict(params), "relmse": relmse(img, ref, gb.mask),
           "precompute_s": t1 - t0, "react_first_s": t2 - t1, "react_s": react_s, "shade_s": shade_s}
    echo(f"{key:26s} {row['params']!s:48s} relMSE {row['relmse']:.4e}  precompute {row['precompute_s']:7.2f} s"
          f"  react {row['react_s'] * 1e3:8.1f} ms  shade {row['shade_s'] * 1e3:8.2f} ms", flush=True)
    return row


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--compact-settings", action="store_true",
                    help="basis 64 x terms 4 and full, kautz_sh_brdf resolution 8 only")
    return ap


COMPACT = ["--size", "96", "--spp", "8", "--compact-settings"]


def collect(args, echo=print) -> dict:
    """``{"mrt": rows, "kautz": rows, "equal": [(kautz row, fastest MRT row within 5 % or None)]}``."""
    torch.set_num_threads(max(1, torch.get_num_threads()))
    mrt_settings = [p for p in MRT_SETTINGS if p["basis"] == 64 and p["terms"] in (4, 1024)] \
        if args.compact_settings else MRT_SETTINGS
    kautz_settings = KAUTZ_SETTINGS[:1] if args.compact_settings else KAUTZ_SETTINGS
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, args.size, args.size)
    t0 = time.perf_counter()
    ref = sl.render_reference(scene, gb, spp=args.spp, seed=0)
    echo(f"scene: Cook-Torrance teapot (subdivisions 3), studio 128x64, {args.size}x{args.size}, "
         f"{int(gb.mask.sum())} foreground pixels; reference {args.spp} spp in {time.perf_counter() - t0:.1f} s; "
         f"torch threads {torch.get_num_threads()}")
    mrt = [r for r in (measure_one("matrix_radiance_transfer", p, scene, gb, ref, echo) for p in mrt_settings) if r]
    out = {"mrt": mrt, "kautz": [], "equal": []}
    try:
        get_class("kautz_sh_brdf")
    except KeyError:
        echo("\nkautz_sh_brdf is not in the registry yet: the equal-error comparison is pending "
             "(rerun this script once techniques/kautz_sh_brdf.py exists).")
        return out
    kautz = [r for r in (measure_one("kautz_sh_brdf", p, scene, gb, ref, echo) for p in kautz_settings) if r]
    out["kautz"] = kautz
    echo("\nequal error (the fastest matrix_radiance_transfer setting within 5 % of each kautz_sh_brdf relMSE):")
    for k in kautz:
        ok = [m for m in mrt if m["relmse"] <= 1.05 * k["relmse"]]
        if not ok:
            out["equal"].append((k, None))
            echo(f"  kautz {k['params']} relMSE {k['relmse']:.4e}: no MRT setting reaches it")
            continue
        m = min(ok, key=lambda r: r["shade_s"])
        out["equal"].append((k, m))
        frame_k = k["shade_s"] + k["react_s"]
        frame_m = m["shade_s"] + m["react_s"]
        echo(f"  kautz {k['params']} relMSE {k['relmse']:.4e} shade {k['shade_s'] * 1e3:.2f} ms | MRT {m['params']} "
             f"relMSE {m['relmse']:.4e} shade {m['shade_s'] * 1e3:.2f} ms: shade speed-up "
             f"{k['shade_s'] / m['shade_s']:.1f}x, react+shade speed-up {frame_k / frame_m:.1f}x")
    return out


def claims_of(res: dict, args) -> list[Claim]:
    config = f"Cook-Torrance teapot, studio 128x64, {args.size}^2, reference {args.spp} spp, 5 bands"
    eq = {f"kautz resolution {k['asked']['resolution']}": (k, m) for k, m in res["equal"]}
    pca = {}
    for b in sorted({m["asked"]["basis"] for m in res["mrt"]}):
        by = {m["asked"]["terms"]: m for m in res["mrt"] if m["asked"]["basis"] == b}
        if 1024 in by and min(by) < 1024:
            pca[f"basis {b}"] = (by[1024], by[min(by)], min(by))
    frame = (lambda r: r["shade_s"] + r["react_s"])
    return [
        make_claim("mrt-vs-kautz", "§7.4.4, [45]", "matrix radiance transfer renders about ten times faster than "
                   "[38]'s per-point rotation and dot product, at equal error", config=config,
                   rule="holds if the fastest MRT setting within 5 % of kautz_sh_brdf's relMSE shades >= 5x faster "
                        "(about tenfold, within a factor 2), for every kautz_sh_brdf setting",
                   cases=eq, test=lambda x: x[1] is not None and x[0]["shade_s"] / x[1]["shade_s"] >= 5.0,
                   figure=lambda k, x: f"{k}: " + ("no MRT setting reaches its relMSE" if x[1] is None else
                                                   f"shade {x[0]['shade_s'] / x[1]['shade_s']:.1f}x, react+shade "
                                                   f"{frame(x[0]) / frame(x[1]):.1f}x (MRT {x[1]['asked']})")),
        make_claim("mrt-pca-speedup", "§7.4.4, [45]", "PCA of the transfer matrices speeds rendering up about tenfold",
                   config=config + "; MRT terms = full (1024) against the fewest PCA terms, a lighting change per "
                                   "frame (react + shade)",
                   rule="holds if react + shade with PCA is >= 5x faster than with the full matrices, at every basis",
                   cases=pca, test=lambda x: frame(x[0]) / frame(x[1]) >= 5.0,
                   figure=lambda k, x: f"{k}: {frame(x[0]) / frame(x[1]):.1f}x at {x[2]} terms (relMSE "
                                       f"{x[0]['relmse']:.3g} -> {x[1]['relmse']:.3g})"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
