"""Reproduction (survey §7.3.1, [8, 28]): error of each environment-map parameterisation at equal
texel count, for mirror reflection (env_specular).

The survey (after Heidrich-Seidel [28]) prefers the dual paraboloid and the cube map to the sphere map
and the lat-long map for view-independent environment maps: more uniform sampling of the sphere for the
same memory. This script measures it: for each texel budget T (default 6*16^2 .. 6*128^2) every
parameterisation gets the resolution R whose texel count is nearest T (latlong 2R^2, cube 6R^2, sphere
R^2, paraboloid 2R^2; the actual count is printed), and env_specular's relMSE against the exact mirror
reference (deterministic: k_s lookup(r_v)) is printed per scene: a mirror sphere and a mirror teapot
under sun-and-sky and in the studio; then, camera-independently, the relMSE of each resampled map's
lookup against the source map's over directions uniform on the sphere.

Usage (SHADELAB_CACHE outside the repository):
    SHADELAB_CACHE=/tmp/envspec_cache OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_env_parameterizations.py \
        [--size 64 48] [--texels 1536 6144 24576 98304] [--sphere-samples 200000]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

import shadelab as sl  # noqa: E402
from metrics import relmse  # noqa: E402
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from  # noqa: E402
from shadelab.reference.renderer import render_reference  # noqa: E402
from techniques import _envspec as P  # noqa: E402
from techniques.registry import technique  # noqa: E402

SCENES = ["env_mirror_sphere_sky", "env_mirror_teapot_sky", "env_mirror_sphere_studio", "env_mirror_teapot_studio"]


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, nargs=2, default=[64, 48], metavar=("W", "H"))
    ap.add_argument("--texels", type=int, nargs="+", default=[1536, 6144, 24576, 98304])
    ap.add_argument("--scenes", nargs="+", default=SCENES)
    ap.add_argument("--sphere-samples", type=int, default=200000)
    return ap


COMPACT = ["--size", "32", "24", "--texels", "1536", "6144", "--scenes", "env_mirror_sphere_sky",
           "env_mirror_teapot_studio", "--sphere-samples", "20000"]


def _gmean(errs) -> float:
    return float(torch.tensor(errs, dtype=torch.float64).clamp_min(1e-12).log().mean().exp())


def collect(args, echo=print) -> dict:
    """``{"images": {param: [relMSE per scene and budget]}, "sphere": {param: [...]}, "gm_images", "gm_sphere"}``."""
    w, h = args.size
    summary = {p: [] for p in P.PARAMETERIZATIONS}
    summary_sphere = {p: [] for p in P.PARAMETERIZATIONS}
    for name in args.scenes:
        scene = sl.load_scene(ROOT / "configs" / "scenes" / f"{name}.yaml")
        gb = sl.rasterize(scene, w, h)
        ref = render_reference(scene, gb, spp=8)
        echo(f"\n## {name} ({w}x{h}, {int(gb.mask.sum())} pixels; relMSE against the exact mirror reference)\n")
        echo("| texels (target) | " + " | ".join(f"{p} R (texels): relMSE" for p in P.PARAMETERIZATIONS) + " |")
        echo("|---|" + "---|" * len(P.PARAMETERIZATIONS))
        for t in args.texels:
            cells = []
            for i, p in enumerate(P.PARAMETERIZATIONS):
                r = P.resolution_for_texels(p, t)
                tech = technique("env_specular", parameterization=p, resolution=r)
                t0 = time.perf_counter()
                state = tech.precompute(scene)
                t1 = time.perf_counter()
                e = relmse(tech.shade(gb, scene, state), ref.radiance, gb.mask)
                summary[p].append(e)
                cells.append(f"{r} ({P.texel_count(p, r)}): {e:.4g} [{t1 - t0:.2f} s]")
            echo(f"| {t} | " + " | ".join(cells) + " |")
    # View-independent reading ([28]'s argument): the resampled map's lookup against the source's over
    # directions uniform on the sphere (no camera favours any part of the map; the images above are
    # seen from around +Z, where the sphere map, centred on +Z, is sampled best).
    from shadelab.lighting.lights import scene_lights
    g = torch.Generator().manual_seed(0)
    dirs = torch.randn(args.sphere_samples, 3, generator=g, dtype=torch.float64)
    dirs = dirs / dirs.norm(dim=1, keepdim=True)
    for env_scene in ("env_mirror_sphere_sky", "env_mirror_sphere_studio"):
        scene = sl.load_scene(ROOT / "configs" / "scenes" / f"{env_scene}.yaml")
        env = scene_lights(scene)[0].envmap
        exact = env.lookup(dirs).double()
        echo(f"\n## {env_scene}'s map over {args.sphere_samples} uniform directions (relMSE of the lookup)\n")
        echo("| texels (target) | " + " | ".join(P.PARAMETERIZATIONS) + " |")
        echo("|---|" + "---|" * len(P.PARAMETERIZATIONS))
        for t in args.texels:
            cells = []
            for p in P.PARAMETERIZATIONS:
                r = P.resolution_for_texels(p, t)
                img = P.resample(env, p, r, 0)
                x = P.lookup(p, img, dirs).double()
                e = float(((x - exact) ** 2 / (exact * exact + 0.01)).mean())
                summary_sphere[p].append(e)
                cells.append(f"{r}: {e:.4g}")
            echo(f"| {t} | " + " | ".join(cells) + " |")
    gm_sphere = {p: _gmean(errs) for p, errs in summary_sphere.items()}
    gm_images = {p: _gmean(errs) for p, errs in summary.items()}
    echo("\n## geometric mean over both maps and budgets, uniform directions (lower is better)\n")
    for p, gm in gm_sphere.items():
        echo(f"- {p}: {gm:.4g}")
    echo("\n## geometric mean of relMSE over scenes and budgets, images (lower is better)\n")
    for p, gm in gm_images.items():
        echo(f"- {p}: {gm:.4g}")
    return {"images": summary, "sphere": summary_sphere, "gm_images": gm_images, "gm_sphere": gm_sphere}


def claims_of(res: dict, args) -> list[Claim]:
    config = (f"env_specular on {', '.join(args.scenes)} at {args.size[0]}x{args.size[1]}; texel budgets "
              f"{', '.join(map(str, args.texels))}; {args.sphere_samples} uniform directions on the sky and studio maps")
    gs, gi = res["gm_sphere"], res["gm_images"]
    pairs = {f"{a} < {b}": (gs[a], gs[b], gi[a], gi[b]) for a in ("paraboloid", "cube") for b in ("sphere", "latlong")}
    return [make_claim(
        "env-parameterization", "§7.3.1, [8, 28]", "at equal memory the dual paraboloid and the cube map sample the "
        "sphere better than the sphere map and the lat-long map", config=config,
        rule="holds if, over uniform directions (the view-independent reading of [28]), the geometric-mean relMSE of "
             "each of paraboloid and cube is below each of sphere and lat-long",
        cases=pairs, test=lambda x: x[0] < x[1],
        figure=lambda k, x: f"{k}: {x[0]:.3g} vs {x[1]:.3g} (images {x[2]:.3g} vs {x[3]:.3g})")]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    raise SystemExit(main())
