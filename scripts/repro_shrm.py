"""Reproduction of survey §7.4.3 / Ramamoorthi-Hanrahan 2002 [66]: the SHRM's conversion time and its
accuracy at quadratic and cubic view order.

For each material (pure lobes, k_d = 0, except Lambert; [66] measured BRDFs by themselves):
lambert, phong N = 8 / 32 / 128, blinn_phong N = 32, cook_torrance m = 0.2 / 0.5 (f0 = 1), isotropic
ward alpha = 0.2, and each view order P = 3 (quadratic) and 4 (cubic):

* ``precompute_s``: the BRDF coefficients rho (materials only, once per BRDF);
* ``react_s``: [66]'s "conversion" of a new environment into the SHRM: SH projection of the map
  (``lighting_bands`` bands, bilinear) plus the conversion into B_ij (their claim: 0.1 s to 2 s);
* ``accuracy``: [66]'s measure, 1 - relative L2 error of the reflected radiance, over the whole space
  of reflection directions r and views v (a Gauss-Legendre x uniform grid of r, a polar grid of views
  about each r), the P-band SHRM against the full view dependence under the same SH-truncated
  lighting (``B_full(r, v) = c(theta') . L_r``: the kernel's light coefficients at the view, dotted
  with the lighting turned into r's frame; the view expansion is the only difference);
  ``energy`` = ||B_P||^2 / ||B_full||^2, the fraction of the BRDF-filtered energy captured (the two
  are tied by the projection's orthogonality: 1 - accuracy = sqrt(1 - energy) up to quadrature).

The environment: the probes' sun and sky (sun elevation 35 degrees, radius 6 degrees) at 256 x 128.
Timings are of this machine (2 shared CPU cores, float64), single runs, so expect noise.

Measured here (2026-12-17, 1 thread while the machine was shared, L = 16; accuracy and energy at P = 3
/ 4, react_s the range over both): lambert 0.904 / 0.930 (energy 0.991 / 0.995), phong N = 8 0.954 /
0.970, N = 32 0.962 / 0.970, N = 128 0.981 / 0.983, blinn_phong N = 32 0.988 / 0.992, cook_torrance
m = 0.2 0.933 / 0.947, m = 0.5 0.884 / 0.910, ward iso 0.2 0.970 / 0.981; react_s 0.05 .. 0.27 s,
precompute_s 0.55 .. 2.0 s. [66]'s "> 90 %" holds at P = 3 for all but cook_torrance m = 0.5 (0.884),
and at P = 4 for all. The (6, 12) accuracy grid agrees with an (8, 16) one within 0.004.

Run:
    OMP_NUM_THREADS=2 .venv/bin/python scripts/repro_shrm.py [--lighting-bands 16]

``measure(compact=False)`` returns this script's rows of ``shadelab claims`` (figures, configuration and verdict by the
rule written beside each claim, shadelab/lab/claims.py); ``compact`` runs the sizes of ``COMPACT``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

import shadelab as sl
from shadelab.lab.claims import Claim, main_from, make_claim, measure_from
from shadelab import brdf
from shadelab.lighting import sh
from techniques import shrm as S
from techniques.common import environment_of
from techniques.registry import technique

F64 = torch.float64
SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 6,
       "sun_radiance": [60, 57, 52], "turbidity": 3, "resolution": [256, 128]}
MATERIALS = [
    ("lambert", {"type": "lambert", "kd": 0.8}),
    ("phong N=8", {"type": "phong", "kd": 0.0, "ks": 1.0, "exponent": 8}),
    ("phong N=32", {"type": "phong", "kd": 0.0, "ks": 1.0, "exponent": 32}),
    ("phong N=128", {"type": "phong", "kd": 0.0, "ks": 1.0, "exponent": 128}),
    ("blinn_phong N=32", {"type": "blinn_phong", "kd": 0.0, "ks": 1.0, "exponent": 32}),
    ("cook_torrance m=0.2", {"type": "cook_torrance", "kd": 0.0, "ks": 1.0, "roughness": 0.2, "f0": 1.0}),
    ("cook_torrance m=0.5", {"type": "cook_torrance", "kd": 0.0, "ks": 1.0, "roughness": 0.5, "f0": 1.0}),
    ("ward iso alpha=0.2", {"type": "ward", "kd": 0.0, "ks": 1.0, "alpha_x": 0.2, "alpha_y": 0.2}),
]


def scene_of(material: dict):
    return sl.load_scene({"objects": [{"geometry": {"type": "sphere", "subdivisions": 1}, "material": material}],
                          "lights": [{"type": "environment", "map": SKY}],
                          "cameras": [{"position": [0, 0, 3]}], "shadows": False})


def accuracy(scene, state, L: int, P: int, n_r: int = 6, n_view: int = 12) -> tuple[float, float]:
    """(1 - relative L2 error, energy fraction) of the P-band SHRM over a grid of (r, v)."""
    mat = scene.objects[0].material
    model, params = brdf.get(mat.model), mat.params_at(None, 1, F64)
    z, wz = np.polynomial.legendre.leggauss(n_view)
    cos_view = torch.as_tensor(z, dtype=F64)
    c = S.kernel_coeffs(model, params, cos_view, L)                          # [V, L^2, 3], view at azimuth 0
    n_phi_v = 2 * n_view
    phi_v = (torch.arange(n_phi_v, dtype=F64) + 0.5) * (2 * math.pi / n_phi_v)
    wv = torch.as_tensor(wz, dtype=F64)[:, None] * (2 * math.pi / n_phi_v)   # [V, 1] over [V, Fv]
    zr, wzr = np.polynomial.legendre.leggauss(n_r)
    theta_r = torch.as_tensor(np.arccos(zr), dtype=F64)
    phi_r = (torch.arange(2 * n_r, dtype=F64) + 0.5) * (math.pi / n_r)
    light = state["light"]
    B = state["shrm"][0]
    st = torch.sqrt(1 - cos_view ** 2)
    v_loc = torch.stack([st[:, None] * torch.sin(phi_v)[None], cos_view[:, None].expand(-1, n_phi_v),
                         st[:, None] * torch.cos(phi_v)[None]], -1)            # [V, Fv, 3], r = +Y
    # the lighting in each r's frame, R_0 = R_x(-theta) R_y(-phi) (r -> +Y), for all r at once
    L_phi = S.rotate_about_pole(light, -phi_r)                                 # [F, L^2, 3]
    tilt = sh.sh_rotation(S._rot_x(-theta_r), L)                               # [T, L^2, L^2]
    L_loc = torch.einsum("tij,fjc->tfic", tilt, L_phi)                         # [T, F, L^2, 3]
    # B_full at v' = R_y(phi_v) v'_0(theta'): c(theta') . (L_loc turned by -phi_v)
    L_turn = S.rotate_about_pole(L_loc, -phi_v)                                # [Fv, T, F, L^2, 3]
    full = torch.einsum("vic,gtfic->tfvgc", c, L_turn)                         # [T, F, V, Fv, 3]
    # the same (r, v) in the world frame: v = R_0^T v' (rows v' R_0), r likewise
    cph, sph = torch.cos(phi_r), torch.sin(phi_r)
    zero, one = torch.zeros_like(cph), torch.ones_like(cph)
    Ry = torch.stack([torch.stack([cph, zero, sph], -1), torch.stack([zero, one, zero], -1),
                      torch.stack([-sph, zero, cph], -1)], -2)                 # R_y(phi) [F, 3, 3]
    Rx = S._rot_x(theta_r)                                                     # R_x(theta) [T, 3, 3]
    R0 = torch.einsum("tji,fkj->tfik", Rx, Ry)                                 # R_x(theta)^T R_y(phi)^T
    v_world = torch.einsum("vgi,tfij->tfvgj", v_loc, R0)
    r_world = R0[:, :, 1, :][:, :, None, None, :].expand_as(v_world)
    approx = S.evaluate(B, v_world.reshape(-1, 3), r_world.reshape(-1, 3)).reshape(full.shape)
    w = (torch.as_tensor(wzr, dtype=F64)[:, None, None, None] * (math.pi / n_r)) * wv[None, None]
    w = w[..., None]
    err2 = float(((full - approx) ** 2 * w).sum())
    full2 = float((full ** 2 * w).sum())
    proj2 = float((approx ** 2 * w).sum())
    return 1.0 - math.sqrt(err2 / full2), proj2 / full2


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lighting-bands", type=int, default=16)
    ap.add_argument("--materials", nargs="+", default=[n for n, _ in MATERIALS], choices=[n for n, _ in MATERIALS],
                    metavar="NAME", help="a subset of the materials, by their printed names")
    return ap


COMPACT = ["--lighting-bands", "8", "--materials", "lambert", "phong N=32", "cook_torrance m=0.5",
           "ward iso alpha=0.2"]


def collect(args, echo=print) -> list[dict]:
    """One row per material and view order P."""
    L = args.lighting_bands
    echo(f"SHRM (survey §7.4.3, [66]); lighting and BRDF bands L = {L}; sky 256x128; float64, "
         f"{torch.get_num_threads()} threads")
    echo(f"{'material':22s} {'P':>2s} {'precompute_s':>12s} {'react_s':>8s} {'accuracy':>9s} {'energy':>8s}")
    rows = []
    for name, mat in MATERIALS:
        if name not in args.materials:
            continue
        scene = scene_of(mat)
        environment_of(scene)                                                  # build the map outside the timing
        for P in (3, 4):
            tech = technique("shrm", bands=P, lighting_bands=L)
            t0 = time.perf_counter()
            pre = tech.precompute(scene)
            t1 = time.perf_counter()
            state = tech.react(scene, pre)
            t2 = time.perf_counter()
            acc, energy = accuracy(scene, state, L, P)
            rows.append({"material": name, "P": P, "precompute_s": t1 - t0, "react_s": t2 - t1, "accuracy": acc,
                         "energy": energy})
            echo(f"{name:22s} {P:2d} {t1 - t0:12.2f} {t2 - t1:8.3f} {acc:9.4f} {energy:8.4f}", flush=True)
    return rows


def claims_of(rows: list[dict], args) -> list[Claim]:
    by = {}
    for r in rows:
        by.setdefault(r["material"], {})[r["P"]] = r
    config = f"shrm, sun and sky 256x128, lighting bands L = {args.lighting_bands}, float64, {torch.get_num_threads()} " \
             f"thread(s)"
    return [
        make_claim("shrm-accuracy", "§7.4.3, [66]", "quadratic or cubic SH in the view direction give more than 90 % "
                   "accuracy for many BRDFs", config=config + "; [66]'s 1 - relative L2 error over all (r, v)",
                   rule="holds if the accuracy at P = 3 or P = 4 exceeds 0.90 for every material",
                   cases={m: (v[3]["accuracy"], v[4]["accuracy"]) for m, v in by.items()},
                   test=lambda x: max(x) > 0.90, figure=lambda k, x: f"{k}: {x[0]:.3f} / {x[1]:.3f}"),
        make_claim("shrm-conversion", "§7.4.3, [66]", "converting an environment into an SHRM takes 0.1 s to 2 s",
                   config=config + "; react (projection of the map and the conversion), single runs",
                   rule="holds if every conversion takes at most 2 s (faster than 0.1 s counts as holding)",
                   cases={f"{m} P={p}": r["react_s"] for m, v in by.items() for p, r in v.items()},
                   test=lambda x: x <= 2.0, figure=lambda k, x: f"{k}: {x:.3f} s"),
    ]


measure = measure_from(parser, COMPACT, collect, claims_of)
main = main_from(parser, collect)


if __name__ == "__main__":
    main()
