"""Reproduce the survey's §7.3.6 remark on banks_env ([39], Eq. 32): "since the self-shadowing term is
omitted, an object using this environment map does reflect light from behind it. This is usually not
noticeable unless a bright light source shines 'through'."

A brushed (Banks) sphere seen from +Z in a dark studio with one bright area light placed BEHIND the
sphere (direction -Z, hidden from every visible point's upper hemisphere for most of the disc), and a
weak light in front. For every foreground pixel the Eq. 32 integral of banks_env is split by
per-pixel quadrature over the environment's own texels (techniques._envfit.banks_eq32_split) into

* behind: the light it adds from directions with n.l < 0 (the leak, reported apart),
* front: what it integrates over n.l > 0 without the (n.l) weight,
* front_cos: the same with the weight, the unshadowed truth (Eq. 31),

and the technique's image (maps at ``--resolution``) and the path-traced reference (unshadowed) are
scored: total error = leak + missing cosine + map discretisation. Printed: means over the foreground,
the leak's share of the image, relMSE of the image, of the image minus the leak, and of front_cos
against the reference (the decomposition's check), for the light behind and, as a control, the same
light moved in front.

Run: SHADELAB_CACHE=/tmp/envfit_cache OMP_NUM_THREADS=1 .venv/bin/python scripts/repro_banks_env_leak.py [--size 48 36] [--spp 256]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from techniques import _envfit as EF
from techniques.common import environment_of, pixel_frame
from techniques.registry import technique


def scene_with(light_dir, exponent: float):
    studio = {"type": "studio", "resolution": [256, 128], "background": [0.02, 0.02, 0.02],
              "lights": [{"direction": light_dir, "size_deg": [30, 30], "radiance": [40, 40, 40]},
                         {"direction": [0.3, 0.5, 1.0], "size_deg": [20, 20], "radiance": [2, 2, 2]}]}
    return sl.load_scene({
        "objects": [{"geometry": {"type": "sphere", "subdivisions": 4, "radius": 0.8},
                     "transform": {"rotate_deg": [0, 0, 30]},
                     "material": {"type": "banks", "kd": [0.2, 0.2, 0.2], "ks": [0.6, 0.6, 0.6], "exponent": exponent}}],
        "lights": [{"type": "environment", "map": studio}],
        "cameras": [{"position": [0, 0, 3.0], "fov_deg": 40}], "shadows": False})


def rel(x, y, v=None):
    d = (x - y) ** 2 - (0 if v is None else v)
    return float((d / (y * y + 0.01)).mean())


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[48, 36])
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--resolution", type=int, default=16)
    ap.add_argument("--exponent", type=float, default=30.0)
    return ap


COMPACT = ["--size", "32", "24", "--spp", "32", "--resolution", "8"]
CASES = (("behind (-Z)", [0.0, 0.1, -1.0]), ("in front (+Z), control", [0.0, 0.1, 1.0]))


def collect(args, echo=print) -> list[dict]:
    """One row per placement of the bright light: the means and relMSEs of the table."""
    echo("| bright light | leak share | image mean | leak mean | front (no cos) mean | truth (Eq. 31) mean | "
         "reference mean | relMSE image | relMSE image - leak | relMSE Eq.31 quadrature | ref noise |")
    echo("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for name, d in CASES:
        scene = scene_with(d, args.exponent)
        gb = sl.rasterize(scene, *args.size)
        fg = gb.mask
        ref = sl.render_reference(scene, gb, spp=args.spp, seed=0)
        y, v = ref.radiance[fg].double(), ref.variance[fg].double()
        tech = technique("banks_env", resolution=args.resolution)
        img = tech.shade(gb, scene, tech.precompute(scene))[fg].double()
        px = gb.pixels()
        fr = pixel_frame(px)
        mat = scene.objects[0].material
        split = EF.banks_eq32_split(environment_of(scene), fr.t, px.view, fr.n, args.exponent,
                                    mat.params["kd"], mat.params["ks"])
        leak, front, truth = split["behind"], split["front"], split["front_cos"]
        r = {"light": name, "share": float(leak.sum() / (leak + front).sum()), "image": float(img.mean()),
             "leak": float(leak.mean()), "front": float(front.mean()), "truth": float(truth.mean()),
             "reference": float(y.mean()), "rel_image": rel(img, y, v), "rel_no_leak": rel(img - leak, y, v),
             "rel_truth": rel(truth, y, v), "noise": float((v / (y * y + 0.01)).mean())}
        rows.append(r)
        echo(f"| {name} | {r['share']:.3f} | {r['image']:.4f} | {r['leak']:.4f} | "
             f"{r['front']:.4f} | {r['truth']:.4f} | {r['reference']:.4f} | "
             f"{r['rel_image']:.3e} | {r['rel_no_leak']:.3e} | {r['rel_truth']:.3e} | {r['noise']:.1e} |",
             flush=True)
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    behind, front = rows[0], rows[1]
    config = (f"banks sphere (exponent {args.exponent:g}), studio with a bright 30-deg light behind (-Z) and, as "
              f"control, in front; banks_env resolution {args.resolution}; {args.size[0]}x{args.size[1]}, "
              f"reference {args.spp} spp")
    return [make_claim(
        "banks-leak", "§7.3.6, [39]", "dropping the self-shadowing term makes light from behind leak through",
        config=config, rule="holds if, with the light behind, the leak (Eq. 32 over n.l < 0) is >= 5 % of the image "
                            "and >= 3x its share with the light in front, and removing it lowers the relMSE",
        cases={"light behind": (behind, front)},
        test=lambda c: c[0]["share"] >= 0.05 and c[0]["share"] >= 3 * c[1]["share"]
        and c[0]["rel_no_leak"] < c[0]["rel_image"],
        figure=(f"leak share {behind['share']:.3f} behind vs {front['share']:.3f} in front; relMSE "
                f"{behind['rel_image']:.3g} -> {behind['rel_no_leak']:.3g} without the leak"))]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
