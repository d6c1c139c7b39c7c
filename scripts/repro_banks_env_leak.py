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
"""

from __future__ import annotations

import argparse

import shadelab as sl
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[48, 36])
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--resolution", type=int, default=16)
    ap.add_argument("--exponent", type=float, default=30.0)
    args = ap.parse_args()
    print("| bright light | leak share | image mean | leak mean | front (no cos) mean | truth (Eq. 31) mean | "
          "reference mean | relMSE image | relMSE image - leak | relMSE Eq.31 quadrature | ref noise |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, d in (("behind (-Z)", [0.0, 0.1, -1.0]), ("in front (+Z), control", [0.0, 0.1, 1.0])):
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
        share = float(leak.sum() / (leak + front).sum())
        noise = float((v / (y * y + 0.01)).mean())
        print(f"| {name} | {share:.3f} | {float(img.mean()):.4f} | {float(leak.mean()):.4f} | "
              f"{float(front.mean()):.4f} | {float(truth.mean()):.4f} | {float(y.mean()):.4f} | "
              f"{rel(img, y, v):.3e} | {rel(img - leak, y, v):.3e} | {rel(truth, y, v):.3e} | {noise:.1e} |",
              flush=True)


if __name__ == "__main__":
    main()
