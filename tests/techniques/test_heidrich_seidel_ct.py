"""heidrich_seidel_ct: two 2D tables converge to the exact Cook-Torrance; precision and D axis matter."""

import functools

import pytest
import torch

import shadelab as sl
from shadelab.scene import read_yaml
from metrics import relmse
from techniques.registry import technique
from tests.techniques import probing
from tests.techniques.probing import SCENES, exact_direct as exact

PROBE = SCENES / "tables_ct_spheres.yaml"
W, H = 64, 48
shade = functools.partial(probing.shade, "heidrich_seidel_ct")       # shade(scene, gb, **params) -> [B, H, W, 3]
probe = probing.rendered_fixture(PROBE, W, H, spp=64, replicas=8)


def spec_with(**material):
    spec = read_yaml(PROBE)
    spec["cameras"] = spec["cameras"][:1]
    for o in spec["objects"][:2]:
        o["material"].update(material)
    return spec


def test_error_bound_against_the_reference(probe):
    scene, gb, ref = probe
    img = shade(scene, gb)                                   # defaults: 64 texels, float32, sqrt(1 - n.h) axis
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    assert (img[~gb.mask] == 0).all()
    err = relmse(img, ref.radiance, gb.mask, ref.variance)
    # measured 1.7e-4 (the bilinear error across the m = 0.05 gold lobe, 25 texels wide on the sqrt axis);
    # the reference is exact here (delta lights, no shadows: noise ~1e-34). Bound: measured x 1.75.
    assert err < 3e-4


@pytest.mark.parametrize("m", [0.05, 0.2, 0.5])
def test_converges_to_exact_cook_torrance_with_resolution(m):
    scene = sl.load_scene(spec_with(roughness=m))
    gb = sl.rasterize(scene, 48, 36)
    ex = exact(gb, scene)
    errs = [relmse(shade(scene, gb, resolution=r), ex, gb.mask) for r in (16, 32, 64, 128, 256)]
    for a, b in zip(errs, errs[1:]):
        assert b <= a * 1.0001 + 1e-12                      # doubling the resolution never makes it worse
    assert errs[-1] < errs[0] / 1000                         # measured ratios 5e4 (m 0.05) to 7e5 (m 0.5)
    assert errs[-1] < 2e-6                                   # measured <= 1.2e-6 at 256 texels (m = 0.05)


def test_conductor_fresnel_is_tabulated_too():
    """eta, k (the exact conductor Fresnel of shadelab.brdf) instead of Schlick's f0: the same convergence."""
    scene = sl.load_scene(spec_with(roughness=0.2, eta=[0.2, 0.9, 1.1], k=[3.9, 2.4, 2.2]))
    gb = sl.rasterize(scene, 48, 36)
    ex = exact(gb, scene)
    errs = [relmse(shade(scene, gb, resolution=r), ex, gb.mask) for r in (16, 64, 256)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-7                 # measured 5e-4, 2e-6, 8e-9 order


def test_precision_ordering(probe):
    scene, gb, _ = probe
    ex = exact(gb, scene)
    e = {p: relmse(shade(scene, gb, resolution=256, precision=p), ex, gb.mask) for p in ("fp32", "fp16", "8bit")}
    assert e["fp32"] <= e["fp16"] * 1.05 + 1e-10        # fp16 rounding adds (~1e-8 here)
    assert e["8bit"] > 10 * e["fp16"]                        # 8 bits: 1/255 of the peak D (measured ~2e-4 vs 1e-6)


def test_sqrt_axis_resolves_a_sharp_lobe_that_the_naive_axis_cannot():
    scene = sl.load_scene(spec_with(roughness=0.05))
    gb = sl.rasterize(scene, 48, 36)
    ex = exact(gb, scene)
    e = {d: relmse(shade(scene, gb, resolution=64, d_param=d), ex, gb.mask) for d in ("sqrt", "theta", "cos")}
    assert e["sqrt"] < e["cos"] / 100 and e["theta"] < e["cos"] / 100     # measured ~1e5 times better


def test_float32_and_float64_agree(probe):
    scene, gb, _ = probe
    g64 = sl.rasterize(scene, W, H, dtype=torch.float64)
    a = shade(scene, gb, resolution=128)
    b = shade(scene, g64, resolution=128)
    assert b.dtype == torch.float64
    assert relmse(a, b, gb.mask) < 1e-9


@pytest.mark.parametrize("m,intensity", [(1e-3, 1e6), (1.0, 1e-6), (0.05, 1.0)])
def test_stress_inputs_stay_finite(m, intensity):
    """Grazing light and view over the ground, roughness 1e-3 to 1, intensities 1e-6 to 1e6, all precisions."""
    spec = read_yaml(PROBE)
    for o in spec["objects"]:
        o["material"]["roughness"] = m
    spec["lights"] = probing.grazing_lights(intensity)
    spec["cameras"] = [{"position": [0, 0.02, 3], "look_at": [0, 0.0, 0]}, {"position": [0, 3, 0.01]}]
    probing.assert_tables_stay_finite("heidrich_seidel_ct", sl.load_scene(spec), tol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("m", [0.05, 0.2, 0.5])
def test_full_resolution_and_precision_range(m):
    scene = sl.load_scene(spec_with(roughness=m))
    gb = sl.rasterize(scene, 64, 48)
    ex = exact(gb, scene)
    res = (8, 16, 32, 64, 128, 256, 512)
    errs = {p: [relmse(shade(scene, gb, resolution=r, precision=p), ex, gb.mask) for r in res]
            for p in ("fp32", "fp16", "8bit")}
    f32 = errs["fp32"]
    for a, b in zip(f32, f32[1:]):
        assert b <= a * 1.0001 + 1e-12
    assert f32[-1] < f32[0] / 1e4
    for i in range(len(res)):                                # fp16 tracks float32 until its rounding floor
        assert errs["fp16"][i] <= 1.05 * f32[i] + 1e-7
    assert errs["8bit"][-1] > 10 * errs["fp16"][-1]


def test_state_round_trips_through_the_precompute_cache(probe, tmp_path):
    """8-bit and fp16 texels (uint8, float16 tensors) and the scales survive the on-disk cache."""
    from shadelab.cache import Cache
    scene, gb, _ = probe
    cache = Cache(tmp_path)
    for p in ("8bit", "fp16"):
        tech = technique("heidrich_seidel_ct", resolution=16, precision=p)
        state = tech.precompute(scene)
        cache.put("precompute", tech.precompute_inputs(scene), state)
        back = cache.get("precompute", tech.precompute_inputs(scene))
        assert torch.equal(tech.shade(gb, scene, state), tech.shade(gb, scene, back))


@pytest.mark.parametrize("precision,d_param", [("fp32", "sqrt"), ("8bit", "theta"), ("fp16", "cos")])
def test_kernel_equals_the_per_object_light_loop(probe, precision, d_param):
    """The kernel (world dot products with the rule's normal, every object's tables in one stack read at the
    pixel's object, issue 14) against shade_loop, the per-object light loop in the local frame through
    _tables.lookup_2d that it replaced: float64 to 1e-12 relative; float32 as close to float64 as the loop's
    own float32 (within 2x of its error, max over pixels relative to the image maximum)."""
    scene, gb, _ = probe
    tech = technique("heidrich_seidel_ct", resolution=32, precision=precision, d_param=d_param)
    state = tech.prepare(scene)
    g64 = sl.rasterize(scene, W, H, dtype=torch.float64)
    fused64, loop64 = tech.shade(g64, scene, state), tech.shade_loop(g64, scene, state)
    scale = float(loop64.abs().max())
    assert scale > 0 and float((fused64 - loop64).abs().max()) < 1e-12 * scale
    fused32, loop32 = tech.shade(gb, scene, state), tech.shade_loop(gb, scene, state)
    assert fused32.dtype == torch.float32 and torch.isfinite(fused32).all()
    own = float((loop32.double() - loop64).abs().max())
    assert float((fused32.double() - loop64).abs().max()) <= 2.0 * own + 1e-7 * scale
