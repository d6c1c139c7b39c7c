"""phong_per_pixel: exact against the unshadowed reference, finite on stress inputs."""


import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from techniques.registry import technique
from tests.techniques import probing

SCENE = probing.teapot_on_plane()


def test_matches_the_unshadowed_reference_to_float_precision():
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, 48, 36)
    img = probing.shade("phong_per_pixel", scene, gb)
    ref = render_reference(scene, gb, spp=8, cache=False)
    assert img.shape == (2, 36, 48, 3) and img.dtype == torch.float32
    probing.assert_float_exact(img, ref, gb.mask, rel=1e-4)                          # float32 kernel against the float64 reference


def test_stress_inputs_stay_finite():
    """Grazing light and view, huge and tiny exponents, radiance-sized intensities."""
    for scene in probing.grazing_stress_scenes(SCENE):
        img = technique("phong_per_pixel").shade(sl.rasterize(scene, 32, 24), scene, {})
        assert torch.isfinite(img).all() and (img >= 0).all()


def test_float64_kernel_matches_the_reference_to_float64_rounding():
    """The fused loop (techniques._fused, direct_delta's path for blinn_phong) in float64 against the
    reference on a float64 G-buffer: the maths is the reference's, reassociated, so they agree to the
    rounding of the reference's float32 radiance (half an ulp, 6e-8: 5.9e-8 measured), where the
    float32 kernel is at 1e-4 (the test above)."""
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, 40, 30, dtype=torch.float64)
    img = probing.shade("phong_per_pixel", scene, gb)
    ref = render_reference(scene, gb, spp=8, cache=False)
    assert img.dtype == torch.float64
    probing.assert_float_exact(img, ref, gb.mask, rel=2.4e-7)


def test_the_fused_kernel_is_the_generic_loop():
    """shade (the fused path) against direct_delta's generic loop (fused=False: each object's
    BlinnPhong.eval in the pixel frame) on the two-object, two-light teapot: float32 rounding apart
    (max relative error below 2e-5 over values above 1e-3 of the brightest)."""
    from techniques.common import direct_delta

    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, 48, 36)
    img = probing.shade("phong_per_pixel", scene, gb)
    generic = gb.pixels().scatter(direct_delta(gb, scene, fused=False))
    scale = float(generic.max())
    err = (img - generic).abs() / generic.abs().clamp_min(1e-3 * scale)
    assert float(err.max()) < 2e-5, float(err.max())
