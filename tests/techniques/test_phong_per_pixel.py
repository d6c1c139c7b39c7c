"""phong_per_pixel: exact against the unshadowed reference, finite on stress inputs."""

import copy

import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from techniques.registry import technique

SCENE = {"objects": [{"geometry": {"type": "teapot", "subdivisions": 2},
                      "material": {"type": "blinn_phong", "kd": [0.4, 0.2, 0.1], "ks": [0.5, 0.5, 0.5], "exponent": 60}},
                     {"geometry": {"type": "plane", "size": 5}, "transform": {"translate": [0, -0.49, 0]},
                      "material": {"type": "blinn_phong", "kd": 0.5, "ks": 0.1, "exponent": 5}}],
         "lights": [{"type": "point", "position": [2, 3, 2], "intensity": [20, 20, 20]},
                    {"type": "directional", "direction": [0.3, -1, -0.2], "irradiance": [1, 0.8, 0.6]}],
         "cameras": [{"position": [0, 1.2, 3]}, {"position": [2.5, 0.8, 1.5]}],
         "shadows": False}


def test_matches_the_unshadowed_reference_to_float_precision():
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, 48, 36)
    tech = technique("phong_per_pixel")
    assert tech.supports(scene) is None
    img = tech.shade(gb, scene, tech.precompute(scene))
    ref = render_reference(scene, gb, spp=8, cache=False)
    assert img.shape == (2, 36, 48, 3) and img.dtype == torch.float32
    fg = gb.mask
    rel = (img[fg] - ref.radiance[fg]).abs() / ref.radiance[fg].abs().clamp_min(1e-3)
    assert rel.max() < 1e-4                          # float32 kernel against the float64 reference
    assert (img[~fg] == 0).all()


def test_stress_inputs_stay_finite():
    """Grazing light and view, huge and tiny exponents, radiance-sized intensities."""
    for exponent, intensity in ((1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)):
        spec = copy.deepcopy(SCENE)
        spec["objects"][0]["material"]["exponent"] = exponent
        spec["lights"] = [{"type": "point", "position": [0, -0.489, 3], "intensity": [intensity] * 3},
                          {"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3}]
        spec["cameras"] = [{"position": [0, -0.48, 3]}]                   # grazing over the plane
        scene = sl.load_scene(spec)
        img = technique("phong_per_pixel").shade(sl.rasterize(scene, 32, 24), scene, {})
        assert torch.isfinite(img).all() and (img >= 0).all()
