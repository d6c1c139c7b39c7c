"""mcallister_lafortune_env (§7.3.7, Eq. 33-37): the (n.l)-out approximation measured against its closed
form, convergence in the number of exponent levels, anisotropic and shift-variant probes against the
reference, stress inputs."""

import copy
import math

import numpy as np
import pytest
import torch

import shadelab as sl
from metrics import compare
from shadelab.brdf.albedo import directional_albedo
from shadelab.imageio import write_exr
from shadelab.reference.renderer import render_reference
from techniques.common import pixel_frame
from techniques.mcallister_lafortune_env import exponent_levels
from techniques.registry import technique
from tests.techniques import probing
from tests.conftest import ROOT

ANISO = ROOT / "configs/scenes/envphong_lafortune_aniso.yaml"
TEXTURED = ROOT / "configs/scenes/envphong_lafortune_textured.yaml"
CONSTANT = {"type": "constant", "radiance": [1.0, 1.0, 1.0], "resolution": [32, 16]}


def _lafortune(n, c=(-1.0, -1.0, 1.0), rho=1.0, kd=0.0):
    return {"type": "lafortune", "kd": [kd] * 3, "lobes": [{"rho": [rho] * 3, "c": list(c), "n": n}]}


def _sphere(material, env_map, cameras=None, shadows=False):
    return {"objects": [{"geometry": {"type": "sphere", "radius": 1.0, "subdivisions": 4}, "material": material}],
            "lights": [{"type": "environment", "map": env_map}],
            "cameras": cameras or [{"position": [0, 0, 3.2], "fov_deg": 40}], "shadows": shadows}


def _relmse(img, ref, mask):
    s = compare(img, ref, mask, metrics=["relmse", "ref_noise"])
    return s["relmse"], s["ref_noise"]


# ------------------------------------------------------------------------------------ analytic case

@pytest.mark.parametrize("n", [10.0, 100.0])
def test_moving_n_dot_l_out_is_the_known_ratio_under_uniform_light(n):
    """L_in = 1, one lobe with c = (-1, -1, 1) (|o(v)| = 1, o(v) = r_v): the technique gives
    (n.r_v) 2 pi/(N+1) exactly (Eq. 37), the model integral_{n.l>0} (r_v.l)^N (n.l) dl (quadrature):
    at normal view their ratio is (N+2)/(N+1) (+9 % at N = 10), and everywhere it is the technique's
    only error (the prefiltered map is within 3e-3 of its closed form)."""
    scene = sl.load_scene(_sphere(_lafortune(n), CONSTANT))
    gb = sl.rasterize(scene, 28, 28)
    tech = technique("mcallister_lafortune_env", levels=1, resolution=16)
    img = tech.shade(gb, scene, tech.precompute(scene))
    px = gb.pixels()
    wo = pixel_frame(px).to_local(px.view).to(torch.float64)
    got = img.reshape(-1, 3)[px.index, 0].to(torch.float64)
    closed = wo[:, 2].clamp(min=0) * 2 * math.pi / (n + 1)
    assert ((got - closed).abs() / closed).max() < 3e-3
    m = wo.shape[0]
    P = {"kd": torch.zeros(m, 3, dtype=torch.float64), "lobes_rho": torch.ones(1, 1, 3, dtype=torch.float64),
         "lobes_c": torch.tensor([[[-1.0, -1.0, 1.0]]], dtype=torch.float64),
         "lobes_n": torch.tensor([[[n]]], dtype=torch.float64)}
    exact = directional_albedo("lafortune", P, wo, resolution=(48, 64))[:, 0]
    centre = wo[:, 2] > math.cos(math.radians(8))
    assert centre.sum() > 10
    ratio = got[centre] / exact[centre]
    assert torch.allclose(ratio, torch.full_like(ratio, (n + 2) / (n + 1)), rtol=6e-3)


def test_exponent_levels_are_nested_and_exact_at_the_ends():
    lv = {k: exponent_levels(5.0, 200.0, k) for k in (2, 3, 5, 9, 17)}
    for a, b in ((2, 3), (3, 5), (5, 9), (9, 17)):
        assert all(any(abs(x - y) < 1e-9 * y for y in lv[b]) for x in lv[a])
    assert lv[2] == pytest.approx([5.0, 200.0]) and exponent_levels(7.0, 7.0, 9) == [7.0]
    assert exponent_levels(5.0, 20.0, 1) == pytest.approx([10.0])


# ----------------------------------------------------------------- levels: a textured exponent

@pytest.fixture(scope="module")
def gradient_scene(tmp_path_factory):
    """A sphere whose lobe exponent varies smoothly (geometric 5 -> 200 along u) from an EXR texture."""
    path = tmp_path_factory.mktemp("envphong") / "exponent.exr"
    u = (np.arange(64) + 0.5) / 64
    row = 5.0 * (200.0 / 5.0) ** np.abs(2 * u - 1)                 # 5 at u = 1/2, 200 at the seam
    row[0], row[-1] = 200.0, 200.0                                  # the texture's range is exactly [5, 200]
    row[31] = 5.0
    write_exr(path, np.repeat(np.repeat(row[None, :, None], 8, 0), 3, 2).astype(np.float32))
    mat = {"type": "lafortune", "kd": [0.1, 0.1, 0.1],
           "lobes": [{"rho": [0.7, 0.7, 0.7], "c": [-1.0, -1.0, 1.0],
                      "n": {"type": "texture", "path": str(path), "srgb": False}}]}
    spec = _sphere(mat, {"type": "studio", "resolution": [128, 64], "background": [0.05, 0.05, 0.05],
                         "lights": [{"direction": [0.3, 0.6, 0.8], "size_deg": [25, 15], "radiance": [5, 5, 5]}]},
                   cameras=[{"position": [0, 0.3, 3.2], "fov_deg": 40}, {"position": [2.5, 0.5, -2.0], "fov_deg": 40}])
    scene = sl.load_scene(spec)
    return scene, sl.rasterize(scene, 32, 32)


def _subset(state, levels):
    """The state of a coarser nested level set, taken from a finer one (the maps are the same ones)."""
    fine = state["levels"].tolist()
    idx = [min(range(len(fine)), key=lambda i: abs(fine[i] - x)) for x in levels]
    assert all(abs(fine[i] - x) < 1e-9 * x for i, x in zip(idx, levels))
    ch = torch.tensor([3 * i + c for i in idx for c in range(3)])
    return {**state, "levels": state["levels"][idx], "glossy": state["glossy"].index_select(-1, ch)}


def test_levels_converge_on_a_textured_exponent(gradient_scene):
    """Nested levels 2, 3, 5 against 9 (the interpolation error alone, no noise; the coarser states
    are channel subsets of the 9-level precompute, which is what a 2-, 3- or 5-level precompute
    computes): never worse, and 5 levels far better than 2. Measured relMSE against 17 levels:
    2: 9.3e-4, 3: 4.3e-5, 5: 5.6e-6, 9: 3.2e-7 (and 1 level, not nested: 5.4e-4)."""
    scene, gb = gradient_scene
    lo, hi = 5.0, 200.0
    fine = technique("mcallister_lafortune_env", levels=9, resolution=16)
    state = fine.precompute(scene)
    assert state["levels"].tolist() == pytest.approx(exponent_levels(lo, hi, 9))
    y = fine.shade(gb, scene, state)
    errs = []
    for lv in (2, 3, 5):
        img = fine.shade(gb, scene, _subset(state, exponent_levels(lo, hi, lv)))
        errs.append(compare(img, y, gb.mask, metrics=["relmse"])["relmse"])
    for a, b in zip(errs, errs[1:]):
        assert b <= a * 1.05
    assert errs[-1] < errs[0] / 10


# --------------------------------------------------------------------------- against the reference

@pytest.fixture(scope="module")
def aniso():
    scene = sl.load_scene(str(ANISO))
    gb = sl.rasterize(scene, 40, 30)
    return scene, gb, render_reference(scene, gb, spp=128, replicas=8, seed=0)


def test_anisotropic_probe_error_bound(aniso):
    """Anisotropic lobes (c_x != c_y) under a studio map, levels = 2 (both exponents, 20 and 60, exact):
    measured relMSE 1.3e-4 (40x30 x 2 cameras, spp 128), below its ref_noise 2.2e-4: the (n.l)-out
    approximation (+5 % and +2 % at normal view) and the map's resolution are small here. Bound 1e-3
    (measured + 4x ref_noise: the noise dominates the estimate). An isotropic stand-in (c_x = c_y =
    their mean) scores 6.2e-3 against the same reference: the anisotropy is captured."""
    scene, gb, ref = aniso
    tech = technique("mcallister_lafortune_env", levels=2)
    img = tech.shade(gb, scene, tech.precompute(scene))
    rel, noise = _relmse(img, ref, gb.mask)
    assert rel < 1e-3
    iso_spec = copy.deepcopy(scene.spec)
    for o in iso_spec["objects"]:
        c = o["material"]["lobes"][0]["c"]
        m = (c[0] + c[1]) / 2
        o["material"]["lobes"][0]["c"] = [m, m, c[2]]
    iso = sl.load_scene(iso_spec)
    iso_img = tech.shade(sl.rasterize(iso, 40, 30), iso, tech.precompute(iso))
    rel_iso, _ = _relmse(iso_img, ref, gb.mask)
    assert rel_iso > 3 * max(rel, noise)


def test_shift_variant_probe_error_bound():
    """Checker-textured exponent (6 / 150) and albedo; levels = 2 hits both exponents exactly, so the
    error is the (n.l)-out approximation (+14 % at N = 6 at normal view; bias +3.5 %) and resolution:
    measured relMSE 6.7e-3 (32x24 x 2 cameras, spp 128, ref_noise 2.4e-3). Bound 1e-2 (measured +
    1.5x ref_noise). One level (the geometric mean 30 for both) is much worse: measured 2.75e-2."""
    scene = sl.load_scene(str(TEXTURED))
    gb = sl.rasterize(scene, 32, 24)
    ref = render_reference(scene, gb, spp=128, replicas=8, seed=0)
    two = technique("mcallister_lafortune_env", levels=2)
    rel2, _ = _relmse(two.shade(gb, scene, two.precompute(scene)), ref, gb.mask)
    one = technique("mcallister_lafortune_env", levels=1)
    rel1, _ = _relmse(one.shade(gb, scene, one.precompute(scene)), ref, gb.mask)
    assert rel2 < 1e-2
    assert rel1 > 3 * rel2


# --------------------------------------------------------------------------------- stress, dtypes

@pytest.mark.parametrize("n,c,scale", [(1.0, (-1.0, -1.0, 1.0), 1e-6), (1e4, (-1.02, -0.9, 1.01), 1e6),
                                       (300.0, (0.0, 0.0, 1.0), 1.0)])
def test_stress_inputs_stay_finite_and_float32_matches_float64(n, c, scale):
    """Grazing view over a plane, exponents 1 to 1e4, |o(v)| > 1 (s^N capped as the model caps it),
    a degenerate lobe axis (c = (0, 0, 1): o(v) = n v_z), radiance 1e-6 to 1e6."""
    mat = _lafortune(n, c=c, rho=0.5, kd=0.3)
    spec = {"objects": [{"geometry": {"type": "sphere", "radius": 0.5, "subdivisions": 3}, "material": mat},
                        {"geometry": {"type": "plane", "size": 5}, "transform": {"translate": [0, -0.5, 0]},
                         "material": mat}],
            "lights": [{"type": "environment", "scale": scale,
                        "map": {"type": "sky", "resolution": [64, 32], "sun_elevation_deg": 2}}],
            # grazing over the plane; and straight down onto the sphere's pole, where the UV
            # parameterisation is singular (the G-buffer's tangent is re-orthogonalised there)
            "cameras": [{"position": [0, -0.49, 3], "look_at": [0, -0.3, 0]},
                        {"position": [0, 2.5, 1e-4], "look_at": [0, 0, 0], "up": [0, 0, -1]}], "shadows": False}
    scene = sl.load_scene(spec)
    probing.assert_precisions_agree(technique("mcallister_lafortune_env", levels=1, resolution=8), scene, (32, 24), rtol=2e-3, atol=1e-6 * scale)


def test_tangent_parallel_to_the_normal_stays_finite(monkeypatch):
    """The anisotropic lobe reads the tangent: hand the kernel a tangent equal to the normal (the
    hemisphere rule's shading_frame must repair it) and the image stays finite and non-negative."""
    import techniques.mcallister_lafortune_env as M
    from shadelab.brdf.shading import shading_frame

    def parallel(px):
        return shading_frame(px.shading_normal, px.geometric_normal, px.shading_normal.clone(), px.view)

    monkeypatch.setattr(M, "pixel_frame", parallel)
    scene = sl.load_scene(_sphere(_lafortune(50.0, c=(-1.0, -0.5, 1.0), rho=0.8, kd=0.1),
                                  {"type": "sky", "resolution": [64, 32]}))
    tech = technique("mcallister_lafortune_env", levels=1, resolution=8)
    img = tech.shade(sl.rasterize(scene, 24, 24), scene, tech.precompute(scene))
    assert torch.isfinite(img).all() and (img >= 0).all() and img.max() > 0


# ----------------------------------------------------------------------------------------- slow

@pytest.mark.slow
def test_levels_never_worse_against_the_reference(gradient_scene):
    """Along the nested levels 2, 3, 5, 9 the error against the reference never grows beyond its noise,
    and 9 is better than 2. (One level is not part of the nesting: its single map sits at the geometric
    mean, 31.6, and it scores between 2 and 3 levels. Measured relMSE, 32x32 x 2 cameras, spp 256,
    ref_noise 2.5e-5: 1 level 8.3e-4, 2: 1.04e-3, 3: 3.1e-4, 5: 3.06e-4, 9: 3.10e-4; the floor is the
    (n.l)-out approximation, +2.3 % bias.)"""
    scene, gb = gradient_scene
    ref = render_reference(scene, gb, spp=256, replicas=8, seed=0)
    errs = []
    for lv in (2, 3, 5, 9):
        tech = technique("mcallister_lafortune_env", levels=lv, resolution=16)
        errs.append(_relmse(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
    for (a, na), (b, _) in zip(errs, errs[1:]):
        assert b <= a + 2 * na
    assert errs[-1][0] < errs[0][0] / 2


# ------------------------------------------------------------------------------ blocks (issue 14)
