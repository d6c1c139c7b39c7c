"""latta_kolb (§7.3.5, [44]): homomorphic factorisation of Eq. 29's 4D map into [44]'s two textures
P(n) Q(r) (the default) or P(n) Q(r) S(v) (variant three_factor); exact for a Lambertian material
(one factor), the factorisation error reported, both forms scored against the reference, finite on
stress inputs."""

import copy

import pytest
import torch

import shadelab as sl
from shadelab.lighting.envmap import cube_lookup
from techniques import _envview as ev
from techniques.latta_kolb import factorize
from techniques.registry import technique
from tests.techniques import probing
from tests.techniques.probing import relmse_minus_noise

F64 = torch.float64
SKY, PROBE = probing.SHARP_SKY, probing.GLOSSY_TEAPOT_SKY
FAST = {"views": 162, "samples": 16, "grid": (64, 32)}           # CI-sized input map
THREE = {**FAST, "variant": "three_factor"}


def scene_with(material):
    spec = copy.deepcopy(PROBE)
    spec["objects"][0]["material"] = material
    return sl.load_scene(spec)


@pytest.fixture(scope="module")
def probe():
    scene = sl.load_scene(PROBE)
    gb = sl.rasterize(scene, 48, 36)
    return scene, gb, sl.render_reference(scene, gb, spp=256, seed=0)


def _along_resolution(scene, gb, ref, fit: str, **params) -> tuple[list[float], list[float]]:
    """relMSE - noise of the image and the fit's error (``state[fit]``, first channel) at R = 4, 8, 16."""
    errs, fits = [], []
    for r in (4, 8, 16):
        tech = technique("latta_kolb", resolution=r, **params)
        state = tech.precompute(scene)
        errs.append(relmse_minus_noise(tech.shade(gb, scene, state), ref, gb.mask))
        fits.append(float(state[fit][0]))
    return errs, fits


def test_lambert_is_exact_up_to_resolution():
    """Analytic case: for Lambert L(v, n) = k_d/pi E(n) is one factor P(n) (Q = S = 1 is in the model),
    so the factorisation converges to the input and the image to the reference as the cube maps
    refine. Measured relMSE - noise 0.0032, 0.0004, 0.0002 at R = 4, 8, 16 (fit rel. RMS 2.6 %,
    0.9 %, 0.6 %); required: strictly better each doubling beyond noise, 16 below 1e-3, fit < 1.5 %."""
    scene = scene_with({"type": "lambert", "kd": [0.6, 0.5, 0.4]})
    gb = sl.rasterize(scene, 32, 24)
    ref = sl.render_reference(scene, gb, spp=128, seed=0)
    noise = probing.ref_noise(ref, gb.mask)
    errs, fits = _along_resolution(scene, gb, ref, "fit_rel_rms", **FAST)
    assert errs[0] > errs[1] + noise and errs[1] > errs[2] - noise, errs
    assert errs[2] < 1e-3 and fits[2] < 0.015 and fits[0] > fits[1] > fits[2], (errs, fits)


def test_factorize_recovers_an_exact_product():
    """A synthetic 4D function that is exactly P(n) Q(r) S(v) of smooth positive fields is recovered
    (the solver and the bilinear taps agree with cube_lookup)."""
    views, _ = ev.geodesic_sphere(162)
    table = torch.zeros(162, 12, 12, 3, dtype=F64)
    from techniques.latta_kolb import input_samples
    v, n, _ = input_samples(views, table)
    r = 2 * (n * v).sum(-1, keepdim=True) * n - v
    a = torch.tensor([0.3, -0.2, 0.5], dtype=F64)
    vals = torch.exp(0.5 * n[:, 1:2] + 0.3 * (r @ a)[:, None] - 0.2 * v[:, 0:1]).expand(-1, 3) * torch.tensor([1.0, 0.5, 2.0], dtype=F64)
    fit = factorize(v, n, vals, 8, 0.05)
    assert fit["fit_rel_rms"] < 0.01, fit["fit_rel_rms"]
    approx = cube_lookup(fit["P"], n) * cube_lookup(fit["Q"], r) * cube_lookup(fit["S"], v)
    assert torch.allclose(approx, vals, rtol=0.05)


def test_two_factors_recover_an_exact_two_factor_product_and_not_a_view_term():
    """[44]'s two textures: P(n) Q(r) of smooth positive fields is recovered with S left at ones; a
    third, view-dependent term exp(-0.2 v_x) is beyond the two-factor model (its fit error is the
    term's), and within the three-factor one."""
    from techniques.latta_kolb import input_samples
    views, _ = ev.geodesic_sphere(162)
    v, n, _ = input_samples(views, torch.zeros(162, 12, 12, 3, dtype=F64))
    r = 2 * (n * v).sum(-1, keepdim=True) * n - v
    a = torch.tensor([0.3, -0.2, 0.5], dtype=F64)
    two = torch.exp(0.5 * n[:, 1:2] + 0.3 * (r @ a)[:, None]).expand(-1, 3) * torch.tensor([1.0, 0.5, 2.0], dtype=F64)
    fit = factorize(v, n, two, 8, 0.05, factors=2)
    assert fit["fit_rel_rms"] < 0.01 and (fit["S"] == 1).all(), fit["fit_rel_rms"]
    assert torch.allclose(cube_lookup(fit["P"], n) * cube_lookup(fit["Q"], r), two, rtol=0.05)
    three = two * torch.exp(-0.2 * v[:, 0:1])
    fit2, fit3 = factorize(v, n, three, 8, 0.05, factors=2), factorize(v, n, three, 8, 0.05, factors=3)
    assert fit3["fit_rel_rms"] < 0.01 < fit2["fit_rel_rms"], (fit2["fit_rel_rms"], fit3["fit_rel_rms"])


def test_resolution_shape_and_factorisation_error(probe):
    """Three factors. Non-convergent knob (the product model has a floor on a glossy material with a diffuse term: a
    sum is not a product). Expected shape, measured (relMSE - noise): 0.066 (R = 4), 0.049 (8), 0.052 (16),
    fit relMSE 0.17, 0.12, 0.10 (rel. RMS ~20 %): better from 4 to 8, then flat within 15 %; the
    fit error to the input samples falls with R."""
    scene, gb, ref = probe
    errs, fits = _along_resolution(scene, gb, ref, "fit_relmse", **THREE)
    assert errs[1] < errs[0] and errs[2] < 1.15 * errs[1], errs
    assert fits[0] > fits[1] > fits[2], fits


def test_both_forms_against_the_reference(probe):
    """Both forms scored on the glossy teapot (R = 8, views 162, samples 16, 48x36, spp 256), relMSE -
    noise measured: two factors 0.089 (R = 4, 8, 16: 0.126, 0.089, 0.087; fit rel. RMS 14 %), three
    factors 0.049 (0.066, 0.049, 0.052; fit relMSE 0.17, 0.12, 0.10). The bounds are 1.5x those; the
    floors are the product models', not noise (ref noise ~0.001), and S(v) pays: three factors at
    most 0.75x two."""
    scene, gb, ref = probe
    errs = {}
    for variant, bound in (("two_factor", 0.135), ("three_factor", 0.075)):
        tech = technique("latta_kolb", resolution=8, **{**FAST, "variant": variant})
        state = tech.precompute(scene)
        img = tech.shade(gb, scene, state)
        assert img.shape == (2, 36, 48, 3) and img.dtype == torch.float32
        assert (img[~gb.mask] == 0).all()
        assert (state["S"] == 1).all() == (variant == "two_factor")
        errs[variant] = relmse_minus_noise(img, ref, gb.mask)
        assert errs[variant] < bound, (variant, errs[variant])
    assert errs["three_factor"] < 0.75 * errs["two_factor"], errs


def test_elevation_factor_lowers_the_error(probe):
    """Our option (not [44]): a 1D factor T(n . v) more. Measured with three factors at R = 8 on the
    64x48 probes (relMSE - noise): teapot/sky 0.047 -> 0.033, torus/studio 0.129 -> 0.089, bumpy/sky
    0.033 -> 0.011; here (48x36) required: at least 15 % lower than without (measured 0.049 -> 0.033;
    with two factors 0.089 -> 0.077)."""
    scene, gb, ref = probe
    errs = []
    for el in (False, True):
        tech = technique("latta_kolb", resolution=8, elevation_factor=el, **THREE)
        errs.append(relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
    assert errs[1] < 0.85 * errs[0], errs


@pytest.mark.parametrize("material,scale", [
    ({"type": "cook_torrance", "kd": 0.1, "ks": 0.8, "roughness": 1e-3, "f0": [1, 1, 1]}, 1e6),
    ({"type": "cook_torrance", "kd": 0.0, "ks": 0.8, "roughness": 1.0, "f0": [1, 1, 1]}, 1e-6),
    ({"type": "blinn_phong", "kd": 0.2, "ks": 0.5, "exponent": 1e4}, 1.0),
    ({"type": "blinn_phong", "kd": 0.2, "ks": 0.5, "exponent": 1.0}, 1.0)])
def test_stress_inputs_stay_finite_and_float64_agrees(material, scale):
    scene = sl.load_scene(probing.sphere_on_plane(material, SKY, scale))
    tech = technique("latta_kolb", resolution=4, views=12, samples=8, grid=(16, 8), elevation_factor=True)
    state = tech.precompute(scene)
    assert all(torch.isfinite(state[k]).all() for k in ("P", "Q", "S", "T"))
    img32 = tech.shade(sl.rasterize(scene, 24, 16), scene, state)
    img64 = tech.shade(sl.rasterize(scene, 24, 16, dtype=F64), scene, state)
    assert torch.isfinite(img32).all() and (img32 >= 0).all() and img64.dtype == F64
    assert torch.allclose(img32.double(), img64, rtol=1e-4, atol=1e-4 * scale)


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["two_factor", "three_factor"])
@pytest.mark.parametrize("name", ["envview_teapot_sky", "envview_torus_studio", "envview_bumpy_sky"])
def test_full_resolution_range_on_the_probe_scenes(root, name, variant):
    """R = 4 .. 16 (views 162, samples 16) at 64x48, spp 512: better from 4 to 8; 16 within 1.15x of 8
    with three factors (the product model's floor), 1.25x with two (they over-fit the 162 views
    sooner: the teapot measured 0.110, 0.077, 0.091). R = 32 over-fits the 162 views (17 degrees apart; measured at 96x72:
    0.080 against 0.061 at 16 on the teapot) and is left to the sweep."""
    scene = sl.load_scene(root / "configs" / "scenes" / f"{name}.yaml")
    gb = sl.rasterize(scene, 64, 48)
    ref = sl.render_reference(scene, gb, spp=512, seed=0)
    errs = []
    for r in (4, 8, 16):
        tech = technique("latta_kolb", resolution=r, **{**FAST, "variant": variant})
        errs.append(relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
    flat = 1.15 if variant == "three_factor" else 1.25
    assert errs[1] < errs[0] and errs[2] < flat * errs[1], errs
