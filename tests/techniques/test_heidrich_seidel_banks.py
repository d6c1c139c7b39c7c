"""heidrich_seidel_banks: the (l.t, v.t) table converges to the exact Banks model on an anisotropic torus."""

import functools

import pytest
import torch

import shadelab as sl
from shadelab.scene import read_yaml
from metrics import relmse
from tests.techniques import probing
from tests.techniques.probing import SCENES, exact_direct as exact

PROBE = SCENES / "tables_banks_torus.yaml"
W, H = 64, 48
shade = functools.partial(probing.shade, "heidrich_seidel_banks")       # shade(scene, gb, **params) -> [B, H, W, 3]
probe = probing.rendered_fixture(PROBE, W, H, spp=64, replicas=8)


def test_error_bound_against_the_reference_on_an_anisotropic_torus(probe):
    scene, gb, ref = probe
    img = shade(scene, gb)                                   # 64 x 64 texels, float32
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    assert (img[~gb.mask] == 0).all()
    # measured 2.5e-5: bilinear error across the N = 40 cone (width ~1/sqrt(40) rad, ~5 texels of v.t);
    # the reference is exact here (a point light, no shadows). Bound: measured x 2.
    assert relmse(img, ref.radiance, gb.mask, ref.variance) < 5e-5


def _banks_with_turned_fibres(gb, scene):
    """The exact Banks image with each pixel's fibres along the bitangent instead of the tangent."""
    from techniques.common import eval_scene_brdf, object_groups, shade_delta
    px = gb.pixels()
    groups = object_groups(scene, px, gb.dtype)
    turn = lambda v: torch.stack([v[:, 1], -v[:, 0], v[:, 2]], dim=-1)      # (t, b, n) -> (b, -t, n)
    return px.scatter(shade_delta(gb, scene, lambda wi, wo, lit: eval_scene_brdf(groups, turn(wi), turn(wo))))


def test_the_highlight_follows_the_tangent(probe):
    """Certain anisotropic: on the torus (UV tangent turning around the ring) the table matches the exact
    Banks model, and is far from the same model with the fibres turned by 90 degrees."""
    scene, gb, _ = probe
    img = shade(scene, gb, resolution=128)
    assert relmse(img, exact(gb, scene), gb.mask) < 5e-6              # measured 1.5e-6
    turned = _banks_with_turned_fibres(gb, scene)
    assert relmse(img, turned, gb.mask) > 1e-2                        # an anisotropic difference, ~1e4 x the error


def test_converges_along_the_resolution(probe):
    scene, gb, _ = probe
    ex = exact(gb, scene)
    errs = [relmse(shade(scene, gb, resolution=r), ex, gb.mask) for r in (16, 32, 64, 128, 256)]
    for a, b in zip(errs, errs[1:]):
        assert b <= a * 1.0001 + 1e-12                      # doubling never worse
    assert errs[-1] < errs[0] / 1000                         # measured 5.4e-3 -> 9e-8


@pytest.mark.parametrize("exponent,intensity", [(1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)])
def test_stress_inputs_stay_finite(exponent, intensity):
    """Grazing light and view, exponents 1 to 1e4, intensities 1e-6 to 1e6; a sphere seen at its pole,
    where the UV tangent is parallel to the normal (the frame's Gram-Schmidt fallback)."""
    spec = read_yaml(PROBE)
    spec["objects"][0]["material"]["exponent"] = exponent
    spec["objects"].append({"name": "pole", "geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 3},
                            "transform": {"translate": [1.2, 0.3, 0.5]},
                            "material": {"type": "banks", "kd": 0.3, "ks": 0.6, "exponent": exponent}})
    spec["lights"] = probing.grazing_lights(intensity)
    spec["cameras"] = [{"position": [0, 0.02, 3], "look_at": [0, 0.0, 0]},
                       {"position": [1.2, 3.0, 0.5001], "look_at": [1.2, 0.3, 0.5]}]
    probing.assert_tables_stay_finite("heidrich_seidel_banks", sl.load_scene(spec), tol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("exponent", [5.0, 40.0, 400.0])
def test_full_resolution_range(exponent):
    spec = read_yaml(PROBE)
    spec["objects"][0]["material"]["exponent"] = exponent
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, W, H)
    ex = exact(gb, scene)
    errs = [relmse(shade(scene, gb, resolution=r), ex, gb.mask) for r in (8, 16, 32, 64, 128, 256, 512)]
    for a, b in zip(errs, errs[1:]):
        assert b <= a * 1.0001 + 1e-12
    assert errs[-1] < errs[0] / 1e4


@pytest.mark.parametrize("precision", ["fp32", "8bit"])
def test_kernel_equals_the_per_object_light_loop(probe, precision):
    """The kernel (world dot products with the frame's tangent and normal, every object's table in one stack
    read at the pixel's object, issue 14) against shade_loop, the per-object light loop in the local frame
    through _tables.lookup_2d that it replaced: the same sums in the same order, so float64 to 1e-12 and
    float32 to 1e-6 relative to the image maximum."""
    from techniques.registry import technique

    scene, gb, _ = probe
    tech = technique("heidrich_seidel_banks", resolution=32, precision=precision)
    state = tech.prepare(scene)
    for g, rel in ((sl.rasterize(scene, W, H, dtype=torch.float64), 1e-12), (gb, 1e-6)):
        fused, loop = tech.shade(g, scene, state), tech.shade_loop(g, scene, state)
        assert fused.dtype == g.dtype and torch.isfinite(fused).all()
        scale = float(loop.abs().max())
        assert scale > 0 and float((fused - loop).abs().max()) <= rel * scale
