"""[72]'s claims (survey §7.4.4): clustered PCA (CPCA) of the glossy transfer matrices renders faster
and stores less than the uncompressed matrices of prt_glossy [71], and at equal storage it is more
accurate than plain PCA over the whole mesh.

Usage: ``.venv/bin/python scripts/repro_cpca_prt.py [--size 128] [--spp 32] [--rays 256] [--threads 1]
[--transfer shadowed|interreflected]`` (about 30 s on two cores at the defaults, shadowed).

Scene: ``configs/scenes/prt_knot_ground_studio.yaml`` (a Phong torus knot over a 65 x 65-vertex
Lambertian ground in a 128 x 64 studio map, shadows), one camera, ``--size`` squared pixels. The
shadowed transfer matrices (5 bands: 625 floats per vertex, colourless; ``--transfer interreflected``:
one bounce, 1875 floats per colour triple) are computed once; then, from the same matrices:

* ``prt_glossy``: the matrices as they are;
* plain PCA (``clusters`` = 1) at ``terms`` 4, 8, 16;
* CPCA at (clusters, terms) = (16, 4), (64, 4), (64, 8), (256, 4), (256, 8), and for each the plain
  PCA of equal storage (the largest terms N' whose V N' + (N' + 1) D floats do not exceed CPCA's
  V (N + 1) + K (N + 1) D) and the plain PCA of equal error (the fewest terms whose total squared
  error on the matrices is at most CPCA's: [72]'s comparison, terms per vertex being the cost).

For each: storage (floats per vertex, per cluster, total, and the ratio to prt_glossy's V D), the
compression's total squared error on the matrices, relMSE against prt_glossy's image (the compression
alone) and against the reference (minus its noise), and times, each the median of 5 after a warm-up:
``transfer`` (the per-vertex transferred radiance, ``T_p L`` for prt_glossy, ``M_k L``, ``B_ki L`` and the
weighted sums for (C)PCA: the step [72] speeds up), and ``shade`` (the whole kernel: that step plus the
Gouraud interpolation, the per-pixel SH rotation and the BRDF dot product, which all three share).

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

import shadelab as sl
from metrics import relmse
from shadelab.lab.bench import median_time
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from techniques.common import environment_sh
from techniques import _prtglossy as PG
from techniques import _shbrdf as SB
from techniques.cpca_prt import compress, storage_floats
from techniques.registry import technique

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "configs" / "scenes" / "prt_knot_ground_studio.yaml"
BANDS, RESOLUTION = 5, 16
PCA_TERMS = (4, 8, 16)
CPCA = ((16, 4), (64, 4), (64, 8), (256, 4), (256, 8))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--rays", type=int, default=256)
    ap.add_argument("--iterations", type=int, default=2, help="Lloyd iterations per splitting round")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (oversubscribed cores slow LAPACK down)")
    ap.add_argument("--transfer", choices=("shadowed", "interreflected"), default="shadowed",
                    help="interreflected: one bounce (per-colour matrices, D = 3 n^4; the reference with bounces: 1)")
    ap.add_argument("--cpca", nargs="+", default=[f"{k},{n}" for k, n in CPCA], metavar="K,N",
                    help="the CPCA (clusters, terms) settings")
    return ap


COMPACT = ["--size", "48", "--spp", "8", "--rays", "64", "--cpca", "16,4", "64,4"]


def collect(args, echo=print) -> dict:
    """``{"rows": [...], "noise": ..., "seconds": ...}``: one row per method (prt_glossy first)."""
    torch.set_num_threads(args.threads)
    t_start = time.perf_counter()
    scene = sl.load_scene(SCENE)
    if args.transfer == "interreflected":
        scene = scene.with_spec(bounces=1)
    gb = sl.rasterize(scene, args.size, args.size)
    t0 = time.perf_counter()
    ref = sl.render_reference(scene, gb, spp=args.spp, seed=0)
    t_ref = time.perf_counter() - t0
    V = PG.vertex_count(scene)
    D = BANDS ** 4 * (3 if args.transfer == "interreflected" else 1)
    echo(f"scene {SCENE.name}: {V} vertices, {args.size}x{args.size}, {int(gb.mask.sum())} foreground pixels; "
         f"reference {args.spp} spp in {t_ref:.1f} s; torch threads {torch.get_num_threads()}")

    glossy = technique("prt_glossy", bands=BANDS, rays=args.rays, resolution=RESOLUTION)
    t0 = time.perf_counter()
    T = PG.transfer_matrices(scene, BANDS, args.rays, args.transfer)
    t_rays = time.perf_counter() - t0
    tables = SB.view_tables(scene, BANDS, RESOLUTION)
    light = environment_sh(scene, BANDS)
    base = {"bands": BANDS, "resolution": RESOLUTION, "L": light, **tables}
    state_g = {**base, "T": T}
    echo(f"{args.transfer} transfer matrices: {V} x {args.rays} rays, {t_rays:.1f} s; rank of the flattened matrices "
         f"{int(torch.linalg.matrix_rank(T.reshape(V, -1)))} of {D}")
    img_g = glossy.shade(gb, scene, state_g)
    rows = [{"name": "prt_glossy", "K": "-", "N": "-", "per_vertex": D, "per_cluster": 0, "total": V * D,
             "sq_error": 0.0, "vs_glossy": 0.0, "vs_ref": relmse(img_g, ref.radiance, gb.mask, ref.variance),
             "transfer_ms": 1e3 * median_time(lambda: PG.transferred_radiance(T, light, V)),
             "shade_ms": 1e3 * median_time(lambda: glossy.shade(gb, scene, state_g))}]
    cpca_tech = technique("cpca_prt", bands=BANDS, rays=args.rays, resolution=RESOLUTION)

    def measure_one(name, K, N):
        t0 = time.perf_counter()
        state = {**base, **compress(T, V, K, N, args.iterations)}
        t_fit = time.perf_counter() - t0
        img = cpca_tech.shade(gb, scene, state)
        st = storage_floats(V, D, K, N)
        if K == 1:                                           # one cluster: no index per vertex
            st = {"per_vertex": N, "per_cluster": (N + 1) * D, "total": V * N + (N + 1) * D}
        row = {"name": name, "K": K, "N": N, **st, "sq_error": state["error"],
               "vs_glossy": relmse(img, img_g, gb.mask), "vs_ref": relmse(img, ref.radiance, gb.mask, ref.variance),
               "transfer_ms": 1e3 * median_time(lambda: cpca_tech.vertex_radiance(scene, state)),
               "shade_ms": 1e3 * median_time(lambda: cpca_tech.shade(gb, scene, state)), "fit_s": t_fit}
        rows.append(row)
        echo(f"  {name:16s} K={K:<4} N={N:<3} fit {t_fit:6.1f} s  relMSE vs prt_glossy {row['vs_glossy']:.3e}", flush=True)
        return row

    # plain PCA's error at every N from one eigendecomposition (nested subspaces): its tail sums
    X = T.reshape(V, -1)
    Z = X - X.mean(0)
    evals = torch.linalg.eigvalsh(Z.T @ Z).flip(0).clamp_min(0.0)
    tail = torch.cat([evals.flip(0).cumsum(0).flip(0), torch.zeros(1, dtype=evals.dtype)])     # tail[N]
    for N in PCA_TERMS:
        measure_one("PCA", 1, N)
    for K, N in (tuple(int(x) for x in kn.split(",")) for kn in args.cpca):
        row = measure_one("CPCA", K, N)
        n_eq = max(0, (row["total"] - D) // (V + D))
        measure_one("PCA eq. storage", 1, int(n_eq))
        n_err = int(torch.nonzero(tail <= row["sq_error"])[0, 0])
        measure_one("PCA eq. error", 1, n_err)

    g = rows[0]
    echo("\n| method | clusters K | terms N | floats/vertex | floats/cluster | total floats | storage / prt_glossy "
         "| matrix sq. error | relMSE vs prt_glossy | relMSE - noise vs reference | transfer ms | speed-up | shade ms |")
    echo("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        echo(f"| {r['name']} | {r['K']} | {r['N']} | {r['per_vertex']} | {r['per_cluster']} | {r['total']} | "
             f"{r['total'] / g['total']:.4f} | {r['sq_error']:.3e} | {r['vs_glossy']:.2e} | {r['vs_ref']:.4e} | "
             f"{r['transfer_ms']:.2f} | {g['transfer_ms'] / r['transfer_ms']:.1f}x | {r['shade_ms']:.1f} |")
    noise = float((ref.variance[gb.mask].double() / (ref.radiance[gb.mask].double() ** 2 + 0.01)).mean())
    seconds = time.perf_counter() - t_start
    echo(f"\nreference noise (relMSE units) {noise:.2e}; total {seconds:.0f} s")
    echo("Each CPCA row is followed by the plain PCA of at most its storage ('PCA eq. storage') and by the plain PCA "
         "with the fewest terms whose matrix error is at most CPCA's ('PCA eq. error').")
    return {"rows": rows, "noise": noise, "seconds": seconds, "vertices": V}


def claims_of(res: dict, args) -> list[Claim]:
    rows = res["rows"]
    g = rows[0]
    cp = {}
    for i, r in enumerate(rows):
        if r["name"] == "CPCA":
            cp[f"K={r['K']} N={r['N']}"] = (r, rows[i + 1])            # the CPCA row, its equal-storage PCA
    config = (f"{SCENE.name} ({res['vertices']} vertices), {args.transfer} transfer, {BANDS} bands, {args.rays} rays, "
              f"{args.size}^2, {args.threads} thread(s)")
    return [
        make_claim("cpca-faster", "§7.4.4, [72]", "CPCA renders the transfer faster than the uncompressed matrices "
                   "(prt_glossy [71])", config=config, rule="holds if the per-vertex transfer step is faster than "
                   "prt_glossy's (speed-up > 1) at every CPCA setting",
                   cases={k: g["transfer_ms"] / c["transfer_ms"] for k, (c, _) in cp.items()}, test=lambda x: x > 1.0,
                   figure=lambda k, x: f"{k}: {x:.1f}x"),
        make_claim("cpca-storage", "§7.4.4, [72]", "CPCA stores less than the uncompressed transfer matrices",
                   config=config, rule="holds if CPCA's total floats < prt_glossy's at every setting",
                   cases={k: c["total"] / g["total"] for k, (c, _) in cp.items()}, test=lambda x: x < 1.0,
                   figure=lambda k, x: f"{k}: {x:.3f} of prt_glossy"),
        make_claim("cpca-vs-pca", "§7.4.4, [72]", "at equal storage CPCA is more accurate than plain PCA",
                   config=config, rule="holds if CPCA's matrix squared error < that of the plain PCA with at most "
                   "its storage, at every setting",
                   cases={k: (c["sq_error"], p["sq_error"], p["N"]) for k, (c, p) in cp.items()},
                   test=lambda x: x[0] < x[1],
                   figure=lambda k, x: f"{k}: {x[0]:.3g} vs PCA N={x[2]} {x[1]:.3g}"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
