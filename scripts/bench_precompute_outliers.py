"""Time the two precompute outliers of issue 14 (goal 5), in one thread as the sweep runner times them.

* ``mcallister_sbrdf`` (survey §6.3.2 [50]): the per-texel Lafortune fit of a 32 x 32 SBRDF texture
  whose 1,024 texels are all distinct (the Ward material of ``configs/scenes/sbrdf_sphere.yaml`` with
  k_d and alpha_x as smooth 32 x 32 image textures, so that no two texels share their parameters and
  the fit cannot deduplicate them), at ``lobes`` 1, 2, 3 (the sweep's knob);
* ``kautz_mccool_iso`` (survey §7.3.4 [35]): the 3D variant's precompute at resolution 64 on
  ``configs/scenes/envfit_spheres_sky.yaml`` (``configs/sweeps/envmap_envfit.yaml``'s entry), and at 32.

Usage: ``.venv/bin/python scripts/bench_precompute_outliers.py [--only sbrdf|kautz] [--lobes 1 2 3]
[--resolutions 32 64] [--threads 1]``. It prints the wall and CPU time of the code as it is.

Measured on the shared two-core development machine while other engineers ran tests (load average
6 to 25, so wall times were 4 to 8x the CPU times; CPU seconds are the comparable figure), before
(forward-difference Jacobians, one prefilter per slice and channel) and after the batched rewrite:

==============================================  ======================  =====================
what                                            before (CPU s)          after (CPU s)
==============================================  ======================  =====================
mcallister_sbrdf lobes 1 / 2 / 3, 1,024 texels  16.6 / 72.3 / 173.2     4.1 / 12.4 / 38.1
mcallister_sbrdf lobes 3, 64 texels (8 x 8)     13.0                    3.2
mcallister_sbrdf lobes 3, 16 texels (4 x 4)     3.9                     1.0
kautz_mccool_iso 3d R = 16 / 32                 6.5 / 24.5              1.9 / 7.2
kautz_mccool_iso 3d R = 64 (side by side)      113.4 (145.8 wall)      30.6 (61.9 wall)
==============================================  ======================  =====================

The "after" 1,024-texel figures were taken at a lower load (8 to 16) than the "before" ones (~24),
which inflates CPU time less: the side-by-side rows (same load) are the 64- and 16-texel ones (4x).
Fit errors (mean loss, lobes 1-3) before 0.0938155 0.0592638 0.0541251, after 0.0938154 0.0592633
0.0541250.

Second pass (goal 5's "a tenth"): old = the batched code above, new = the code as it is, side by side in
one process (copies of the old functions), one thread, CPU seconds, machine load 13 to 25 (`uptime`;
other engineers' tests: wall times were 3 to 7x the CPU times):

==============================================  ======================  =====================
what                                            old (CPU s)             new (CPU s)
==============================================  ======================  =====================
mcallister_sbrdf fit, lobes 3, 1,024 texels     43.6                    26.2
mcallister_sbrdf fit, lobes 3, 64 texels        4.65                    1.7 / 2.0
kautz_mccool_iso 3d R = 32 (both objects)       7.10 (17.3 wall)        2.11 (5.3 wall)
kautz_mccool_iso 3d R = 64 (both objects)       43.5 (298.9 wall)       8.0 (59.9 wall)
==============================================  ======================  =====================

and this script on the new code (load 20 to 23): mcallister_sbrdf lobes 1 / 2 / 3, 3.6 / 10.3 / 21.6 s
CPU (26.1 / 51.8 / 53.1 s wall); kautz_mccool_iso 3d R = 32 / 64, 1.8 / 6.1 s CPU (4.5 / 14.7 s wall).
Against the issue's walls (146 s, 197 s) the 3D precompute is at 1/13 to 1/32 (wall at load 20 /
CPU); the SBRDF fit at 1/7 (CPU), not yet the tenth. Results: the SBRDF fit takes the same steps
(per-texel loss new / old in [1 - 3e-9, 1 + 4e-11] on 1,024 texels, lobes 1-3; fit errors unchanged:
0.0938154 0.0592633 0.054125); the 3D maps' sums are now within 3.6e-7 of each map's largest value of
a float64 sum of the same kernel rows at R = 32 (old: 1.3e-5 to 2.1e-5, its float32 node coordinate),
so new and old differ by the old's error (2.1e-5 at R = 32, 5.0e-5 at R = 64).

Third pass (the SBRDF fit only; techniques/_bump.py's LM takes the same steps for less: mask-free lobe
columns, the colours' loss from their normal equations, the Jacobian's u_max term mapped in after the Gram
product, no gathers while every texel is in the batch): old = the second pass's code, new = the code as it
is, side by side in one process, one thread, two runs each, machine load 20 to 27:

==============================================  ======================  =====================
what                                            old (CPU s)             new (CPU s)
==============================================  ======================  =====================
mcallister_sbrdf fit, lobes 3, 1,024 texels     26.7 / 29.0             15.9 / 18.2
mcallister_sbrdf fit, lobes 3, 128 texels       3.3 / 3.5 / 3.8         2.2 / 2.5 / 2.6
==============================================  ======================  =====================

with the same results (fit errors 0.0938154 0.0592633 0.054125; per-texel losses new / old within
1.1e-12 on 128 texels, 1 to six digits on 1,024). Where the time goes now (64 texels, lobes 3, one
Levenberg-Marquardt iteration, best of 40 at load ~10): Gauss-Newton system 6.6 ms (its Gram product
2.8, the Jacobian rows 2.0), lobe columns 2.2 (exp and log of [64, 3, 937] float64), colours 1.2 (of
which the NNLS sweeps 0.7). A float32 Gram product (3x faster alone) gained nothing measurable end to
end and moved the 2-lobe losses by up to 2.6e-5; a looser LM tolerance (1e-10 for 1e-12) gained ~10 %
and moved single 2-lobe texels by up to 18 % (either way), so neither was kept.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch

import shadelab as sl
from shadelab.brdf.texture import ImageTexture
from shadelab.scene import read_yaml
from techniques.registry import technique

SCENES = Path(__file__).resolve().parents[1] / "configs" / "scenes"


def distinct_ward(resolution: int = 32):
    """The sbrdf_sphere scene with k_d ``[R, R, 3]`` and alpha_x ``[R, R, 1]`` smooth image textures (every
    texel distinct)."""
    scene = sl.load_scene(read_yaml(SCENES / "sbrdf_sphere.yaml"), base_dir=SCENES)
    t = (torch.arange(resolution, dtype=torch.float64) + 0.5) / resolution
    v, u = torch.meshgrid(t, t, indexing="ij")
    kd = torch.stack([0.1 + 0.35 * u, 0.1 + 0.15 * (v + u) / 2, 0.45 - 0.35 * v], -1)
    ax = (0.1 + 0.35 * (0.5 + 0.5 * torch.sin(2 * math.pi * (u + 0.3 * v))))[..., None] + 1e-3 * v[..., None]
    mat = scene.objects[0].material
    mat.params["kd"] = ImageTexture(kd)
    mat.params["alpha_x"] = ImageTexture(ax)
    return scene


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("sbrdf", "kautz"))
    ap.add_argument("--lobes", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.only in (None, "sbrdf"):
        scene = distinct_ward(32)
        for lobes in args.lobes:
            tech = technique("mcallister_sbrdf", lobes=lobes, resolution=32)
            t0, c0 = time.perf_counter(), time.process_time()
            state = tech.precompute(scene)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            err = state["fit_error"]["ball"]
            print(f"mcallister_sbrdf lobes={lobes} 32x32 distinct texels: {dt:8.2f} s wall {dc:8.2f} s cpu  "
                  "fit_error " + " ".join(f"{e:.6g}" for e in err), flush=True)
    if args.only in (None, "kautz"):
        scene = sl.load_scene(read_yaml(SCENES / "envfit_spheres_sky.yaml"), base_dir=SCENES)
        for res in args.resolutions:
            tech = technique("kautz_mccool_iso", variant="3d", resolution=res)
            t0, c0 = time.perf_counter(), time.process_time()
            tech.precompute(scene)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            print(f"kautz_mccool_iso 3d resolution={res} envfit_spheres_sky: {dt:8.2f} s wall {dc:8.2f} s cpu",
                  flush=True)


if __name__ == "__main__":
    main()
