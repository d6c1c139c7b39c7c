"""Reproduce Ng, Ramamoorthi and Hanrahan's claims for non-linear wavelet lighting ([60], survey §7.5.1):

(a) about 100 Haar coefficients give sharp shadows that SH cannot give at a reasonable count;
(b) with few coefficients SH blurs while Haar quantises;
(c) about 1 % of the coefficients suffice for a complex environment.

One scene, two maps: a Lambertian torus knot over a Lambertian ground (65 x 65 vertices) under the
sun-and-sky map (configs/scenes/prt_wavelet_knot_sky.yaml: a 3-degree sun giving twice the sky's
irradiance, sharp shadows) and under the studio map (prt_wavelet_knot_studio.yaml: three large lights,
soft shadows). The geometry is the same, so each technique precomputes once and reacts to each map
(its dynamic lighting). Against the path-traced reference of each (shadows, no bounce), relMSE minus
the reference's noise over the foreground, for

* wavelet_shadows at ``--resolution`` N (6 N^2 Haar coefficients in all), k = ``--counts`` kept
  coefficients, the three selections (unweighted, area-weighted, transport-weighted);
* prt_diffuse (shadowed SH transfer, ``--rays`` rays per vertex) with ``--bands`` b, b^2 coefficients,
  through the registry (technique("prt_diffuse", bands=b, ...)).

Printed: one table per map (error against coefficient count, both bases), the k from which the
transport-weighted error is within 10 % of the full Haar expansion's (claim c, as a share of 6 N^2),
the ratio of the errors at 100 coefficients (claim a), the total variation of the ground's image
against the reference's (claim b: below 1 is blur; Haar's blocks keep it near 1 or above), and the
costs: precompute times, transfer storage, Embree's occlusion ray rate measured in the same run
against the precompute's rays per second, and the shading time (median of 5) of the sparse dot
product against the SH one.

With ``--out DIR``: ``DIR/strip_<map>.png`` (reference, Haar at few and at 100 coefficients, SH at the
same counts, tonemapped with the reference's 99th percentile, 2x nearest-neighbour), each image as
PNG, and ``DIR/wavelet_vs_sh.csv``.

Run: ``.venv/bin/python scripts/repro_wavelet_shadows.py [--out /tmp/wavelet_repro]``: measured 21 s on
the 2 cores idle with the references cached (about 20 s more to render them), 4 minutes when other
work shares the cores (a source edit anywhere invalidates the cached references).

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
import torch

import shadelab as sl
from shadelab.lab.claims import Claim, fmt, main_from, make_claim, measure_from, timed
from metrics import relmse
from metrics.display import reference_p99, tonemap
from shadelab.imageio import write_png
from shadelab.lighting import haar
from shadelab.reference.renderer import render_reference
from techniques._transfer import ray_offset, scene_rays
from techniques._vertex import vertex_surface
from techniques.registry import technique

ROOT = Path(__file__).resolve().parents[1]
MAPS = {"sky": "prt_wavelet_knot_sky", "studio": "prt_wavelet_knot_studio"}
SELECTIONS = ("unweighted", "area", "transport")


def noise(ref, mask) -> float:
    y = ref.radiance[mask].double()
    return float((ref.variance[mask].double() / (y * y + 0.01)).mean())


def total_variation(img: torch.Tensor, mask: torch.Tensor) -> float:
    """Sum of |horizontal and vertical differences| of the luminance where both pixels are in ``mask``."""
    y = img.double() @ torch.tensor([0.2126, 0.7152, 0.0722], dtype=torch.float64)
    tv = 0.0
    for a, b, ma, mb in ((y[:, :, 1:], y[:, :, :-1], mask[:, :, 1:], mask[:, :, :-1]),
                         (y[:, 1:, :], y[:, :-1, :], mask[:, 1:, :], mask[:, :-1, :])):
        both = ma & mb
        tv += float((a - b).abs()[both].sum())
    return tv


def embree_rate(scene, rays: int = 1 << 20) -> float:
    """Occlusion rays per second of Embree on this scene: rays from the vertices (lifted along their
    normals) in uniformly random directions."""
    vs = vertex_surface(scene)
    g = torch.Generator().manual_seed(0)
    v = torch.randint(0, vs.count, (rays,), generator=g)
    d = torch.randn(rays, 3, generator=g, dtype=torch.float64)
    d = d / d.norm(dim=-1, keepdim=True)
    o = vs.position[v] + ray_offset(scene) * vs.normal[v]
    rs = scene_rays(scene)
    rs.occluded(o[:1024], d[:1024], float("inf"))
    t = time.perf_counter()
    rs.occluded(o, d, float("inf"))
    return rays / (time.perf_counter() - t)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="folder for the image strips and the CSV (outside the repository)")
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48], help="image [width, height]")
    ap.add_argument("--spp", type=int, default=128, help="reference samples per pixel")
    ap.add_argument("--resolution", type=int, default=32, help="wavelet_shadows cube face side N")
    ap.add_argument("--counts", type=int, nargs="+", default=[9, 25, 49, 100, 200, 400, 1000],
                    help="Haar coefficient counts k (the full 6 N^2 is added)")
    ap.add_argument("--bands", type=int, nargs="+", default=[3, 5, 7, 10], help="prt_diffuse bands b (b^2 coefficients)")
    ap.add_argument("--rays", type=int, default=256, help="prt_diffuse rays per vertex")
    return ap


COMPACT = ["--size", "32", "24", "--spp", "16", "--resolution", "16", "--counts", "9", "25", "100", "--bands", "3",
           "10", "--rays", "64"]


def collect(args, echo=print) -> dict:
    """``{"rows": errors per map, basis, selection and count, "maps": {map: {"full", "enough", "ratio_100",
    "tv": {(basis, k): TV ratio}}}, "total": 6 N^2}``."""
    t_start = time.perf_counter()
    n = args.resolution
    total = 6 * n * n
    counts = sorted({k for k in args.counts if k < total} | {total})
    scenes = {m: sl.load_scene(ROOT / "configs" / "scenes" / f"{f}.yaml") for m, f in MAPS.items()}
    assert scenes["sky"].part("geometry") == scenes["studio"].part("geometry")
    assert scenes["sky"].part("materials") == scenes["studio"].part("materials")
    gbs = {m: sl.rasterize(s, *args.size) for m, s in scenes.items()}
    refs = {}
    for m, s in scenes.items():
        t = time.perf_counter()
        refs[m] = render_reference(s, gbs[m], spp=args.spp)
        echo(f"reference {m}: {args.size[0]}x{args.size[1]}, {args.spp} spp, noise {noise(refs[m], gbs[m].mask):.2e} "
              f"relMSE ({time.perf_counter() - t:.1f} s{', cached' if refs[m].cached else ''})")

    # ---- precomputes (geometry only: one for both maps)
    base = scenes["sky"]
    vs = vertex_surface(base)
    wav = technique("wavelet_shadows", resolution=n, coefficients=total, selection="transport")
    t = time.perf_counter()
    w_state = wav.precompute(base)
    w_pre = time.perf_counter() - t
    dirs, _ = haar.cube_texels(n)
    w_rays = int(sum(int((vs.normal[lo:lo + 512] @ dirs.reshape(-1, 3).T > 0).sum()) for lo in range(0, vs.count, 512)))
    sh_states, sh_pre = {}, {}
    for b in args.bands:
        tech = technique("prt_diffuse", bands=b, rays=args.rays)
        t = time.perf_counter()
        sh_states[b] = tech.precompute(base)
        sh_pre[b] = time.perf_counter() - t
    rate = embree_rate(base)

    # ---- errors
    rows = []
    images = {m: {} for m in scenes}
    for m, s in scenes.items():
        gb, ref = gbs[m], refs[m]
        for sel in SELECTIONS:
            for k in counts:
                tech = technique("wavelet_shadows", resolution=n, coefficients=k, selection=sel)
                img = tech.shade(gb, s, tech.react(s, w_state))
                rows.append({"map": m, "basis": "haar", "selection": sel, "coefficients": k,
                             "relmse": relmse(img, ref.radiance, gb.mask, ref.variance)})
                if sel == "transport":
                    images[m][("haar", k)] = img
        for b in args.bands:
            tech = technique("prt_diffuse", bands=b, rays=args.rays)
            img = tech.shade(gb, s, tech.react(s, sh_states[b]))
            rows.append({"map": m, "basis": "sh", "selection": f"bands {b}", "coefficients": b * b,
                         "relmse": relmse(img, ref.radiance, gb.mask, ref.variance)})
            images[m][("sh", b * b)] = img

    def err(m, basis, sel, k):
        for r in rows:
            if (r["map"], r["basis"], r["coefficients"]) == (m, basis, k) and (basis == "sh" or r["selection"] == sel):
                return r["relmse"]
        return None

    per_map = {}
    for m in scenes:
        fig = per_map.setdefault(m, {"tv": {}})
        echo(f"\n### {MAPS[m]} ({m}): relMSE minus noise (noise {noise(refs[m], gbs[m].mask):.1e}), N = {n}, "
              f"6 N^2 = {total}")
        echo("| coefficients | share of 6 N^2 | Haar unweighted | Haar area | Haar transport | SH (prt_diffuse) |")
        echo("|---|---|---|---|---|---|")
        ks = sorted(set(counts) | {b * b for b in args.bands})
        for k in ks:
            cells = []
            for sel in SELECTIONS:
                e = err(m, "haar", sel, k)
                cells.append(f"{e:.2e}" if e is not None else "")
            e_sh = err(m, "sh", None, k)
            sh = f"{e_sh:.2e} ({int(round(k ** 0.5))} bands)" if e_sh is not None else ""
            echo(f"| {k} | {100 * k / total:.2f} % | " + " | ".join(cells) + f" | {sh} |")
        full = err(m, "haar", "transport", total)
        enough = next((k for k in counts if err(m, "haar", "transport", k) <= 1.1 * full + 1e-12), total)
        fig.update(full=full, enough=enough)
        echo(f"(c) transport-weighted within 10 % of the full expansion ({full:.2e}) from k = {enough} "
              f"({100 * enough / total:.2f} % of {total})")
        if 100 in counts and 10 in args.bands:
            fig["ratio_100"] = err(m, 'sh', None, 100) / err(m, 'haar', 'transport', 100)
            echo(f"(a) at 100 coefficients: Haar (transport) {err(m, 'haar', 'transport', 100):.2e}, "
                  f"SH 10 bands {err(m, 'sh', None, 100):.2e}: ratio SH / Haar "
                  f"{err(m, 'sh', None, 100) / err(m, 'haar', 'transport', 100):.1f}")
        ground = gbs[m].mask & (gbs[m].instance_id == 1)
        tv_ref = total_variation(refs[m].radiance, ground)
        parts = []
        for key in sorted(images[m], key=lambda x: (x[0], x[1])):
            if key[1] <= 100:
                fig["tv"][key] = total_variation(images[m][key], ground) / tv_ref
                parts.append(f"{key[0]} {key[1]}: {total_variation(images[m][key], ground) / tv_ref:.2f}")
        echo("(b) ground total variation / reference's (< 1: blur): " + ", ".join(parts))

    # ---- costs
    echo(f"\nprecompute: wavelet_shadows N = {n}: {w_pre:.1f} s for {vs.count} vertices, {w_rays} occlusion rays "
          f"({w_rays / vs.count:.0f} per vertex, {w_rays / w_pre / 1e6:.2f} M rays/s including the Haar transform; "
          f"Embree alone {rate / 1e6:.2f} M rays/s in this run); transfer {w_state['storage_bytes'] / 1e6:.1f} MB float32")
    for b in args.bands:
        u = sh_states[b]["U"] if isinstance(sh_states[b], dict) and "U" in sh_states[b] else None
        mb = f", transfer {u.numel() * u.element_size() / 1e6:.1f} MB" if u is not None else ""
        echo(f"precompute: prt_diffuse bands {b}: {sh_pre[b]:.1f} s ({args.rays} rays per vertex){mb}")
    s, gb = scenes["sky"], gbs["sky"]
    for k in (100, min(1000, total)):
        tech = technique("wavelet_shadows", resolution=n, coefficients=k)
        st = tech.react(s, w_state)
        _, dt = timed(lambda: tech.shade(gb, s, st))
        echo(f"shade: wavelet_shadows k = {k}: {1e3 * dt:.1f} ms ({vs.count} vertices x {k} terms, then interpolation)")
    for b in args.bands[-1:]:
        tech = technique("prt_diffuse", bands=b, rays=args.rays)
        st = tech.react(s, sh_states[b])
        _, dt = timed(lambda: tech.shade(gb, s, st))
        echo(f"shade: prt_diffuse bands {b}: {1e3 * dt:.1f} ms")

    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "wavelet_vs_sh.csv", "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=["map", "basis", "selection", "coefficients", "relmse"])
            wr.writeheader()
            wr.writerows(rows)
        few = [k for k in (9, 25, 100) if ("haar", k) in images["sky"] and ("sh", k) in images["sky"]]
        for m in scenes:
            p99 = reference_p99(refs[m].radiance, gbs[m].mask)
            panels = [("reference", refs[m].radiance)] + [(f"haar_{k}", images[m][("haar", k)]) for k in few] \
                + [(f"sh_{k}", images[m][("sh", k)]) for k in few]
            tiles = []
            for name, img in panels:
                tile = tonemap(img[0].float().numpy(), p99)
                write_png(out / f"{m}_{name}.png", tile)
                tiles.append(np.repeat(np.repeat(tile, 2, 0), 2, 1))
                tiles.append(np.ones((tiles[-1].shape[0], 2, 3), dtype=np.float32))
            write_png(out / f"strip_{m}.png", np.concatenate(tiles[:-1], 1))
        echo(f"\nwrote {out}/strip_sky.png, strip_studio.png (reference | Haar k = {few} | SH at the same counts), "
              f"the panels and wavelet_vs_sh.csv")
    echo(f"total {time.perf_counter() - t_start:.0f} s")
    return {"rows": rows, "maps": per_map, "total": total}



def claims_of(res: dict, args) -> list[Claim]:
    maps, total = res["maps"], res["total"]
    config = (f"Lambertian torus knot over a ground (65 x 65 vertices), sun-and-sky (sharp) and studio (soft) maps; "
              f"wavelet_shadows N = {args.resolution} ({total} coefficients), prt_diffuse bands "
              f"{', '.join(map(str, args.bands))} ({args.rays} rays); {args.size[0]}x{args.size[1]}, reference "
              f"{args.spp} spp")
    few = min(k for k in args.counts if any(b * b == k for b in args.bands)) if any(
        b * b in args.counts for b in args.bands) else None
    out = []
    if "ratio_100" in maps.get("sky", {}):
        out.append(make_claim(
            "wavelet-100-sharp", "§7.5.1, [60]", "about 100 Haar coefficients give sharp shadows that SH cannot give "
            "at a reasonable count", config=config + "; 100 coefficients: Haar transport-weighted against SH 10 bands",
            rule="holds if, under the sharp-shadow (sky) map, SH's relMSE at 100 coefficients is >= 2x Haar's",
            cases={"sky": maps["sky"]["ratio_100"]}, test=lambda x: x >= 2.0,
            figure=", ".join(f"{m}: SH / Haar {v['ratio_100']:.1f}" for m, v in maps.items() if "ratio_100" in v)))
    if few is not None:
        out.append(make_claim(
            "wavelet-blur-quantise", "§7.5.1, [60]", "with few coefficients SH blurs while Haar quantises",
            config=config + f"; {few} coefficients, the ground's total variation against the reference's",
            rule="holds if SH's total-variation ratio is < 1 (blur) and Haar's is above SH's, on every map",
            cases={m: (v["tv"].get(("sh", few)), v["tv"].get(("haar", few))) for m, v in maps.items()},
            test=lambda x: None not in x and x[0] < 1.0 and x[1] > x[0],
            figure=lambda k, x: f"{k}: SH {fmt(x[0])}, Haar {fmt(x[1])}"))
    out.append(make_claim(
        "wavelet-1-percent", "§7.5.1, [60]", "about 1 % of the coefficients suffice for a complex environment",
        config=config + "; transport-weighted selection",
        rule="holds if the error comes within 10 % of the full Haar expansion's from at most 2 % of the coefficients, "
             "on every map", cases={m: v["enough"] / total for m, v in maps.items()}, test=lambda x: x <= 0.02,
        figure=lambda k, x: f"{k}: {100 * x:.2f} % ({round(x * total)} of {total})"))
    return out


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
