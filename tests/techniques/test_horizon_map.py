"""horizon_map (§6.4.2, [70]): exact where the horizon is sampled, convergent in K, bounded error against
the shadowed reference on a displaced height field (at a moved light too), bump-map shadows against a
brute-force ray-march oracle and scored against the reference, which traces the height map's displaced
surface (shadelab/reference/heightfield.py), finite on stress inputs."""

from __future__ import annotations

import functools
import math

import pytest
import torch

import shadelab as sl
from shadelab.geometry.rays import RayScene
from shadelab.reference.renderer import render_reference
from techniques._horizon import height_fields, horizon_visibility, light_local, texel_surface, texel_uv
from techniques.registry import technique
from tests.techniques.probing import relmse_minus_noise as relmse
from tests.techniques import probing

PROBE = "heightfield_grazing"
W, H = 64, 48


def _probe():
    """``(scene, gbuffer, reference, reference without what the technique adds)``, once per session."""
    return probing.rendered_pair(PROBE, W, H, {"shadows": False})     # delta light: deterministic


@functools.lru_cache(maxsize=None)
def _state(scene_key: str, **params):
    scene = _probe()[0] if scene_key == "probe" else sl.load_scene(scene_key)
    tech = technique("horizon_map", **params)
    return tech, tech.precompute(scene)


def test_exact_at_texel_centres_and_stored_azimuths():
    """Analytic case: at a texel centre, for a light along a stored azimuth, with fp32 storage, there is
    nothing to interpolate and the test is the height field's own visibility: it must agree with Embree's
    shadow ray from the mesh (the real geometry) except where the ray grazes a ridge within the march's
    half-cell sampling (measured: >= 99.7 % of lit-side texels at 10-35 degrees; bound 99 %)."""
    scene = _probe()[0]
    tech = technique("horizon_map", azimuths=16, resolution=32, precision="fp32")
    state = tech.precompute(scene)
    hf = height_fields(scene)[0]
    uv = texel_uv(32).reshape(-1, 2)
    sp = texel_surface(scene, hf, uv)
    rays = RayScene([o.mesh for o in scene.objects])
    for k in (1, 5, 11):
        for elev in (10.0, 20.0, 35.0):
            phi, e = 2 * math.pi * k / 16, math.radians(elev)
            d = torch.tensor([math.cos(e) * math.cos(phi), math.sin(e), -math.cos(e) * math.sin(phi)],
                             dtype=torch.float64)
            wi = (hf.L @ d) / (hf.L @ d).norm()
            wi = wi.expand(uv.shape[0], 3)
            az, s = light_local(hf, wi)
            assert torch.allclose(az, torch.full_like(az, phi), atol=1e-9)
            vis = horizon_visibility(state[f"horizon_{hf.obj}"], uv, az, s) > 0.5
            occluded = rays.occluded(sp.position + 1e-5 * sp.geometric_normal, wi, float("inf"))
            front = (sp.geometric_normal * wi).sum(-1) > 0
            assert float((vis == ~occluded)[front].float().mean()) >= 0.99


def test_error_bound_and_self_shadowing_on_the_probe():
    """K = 32 at 64^2 texels on the grazing probe: measured relMSE 0.033 (misclassified pixels along
    shadow edges, each costing ~(x/0.1)^2 where the reference is black); bound 0.05 (x1.5). The scene
    occludes: the unshadowed image scores 0.198, and 7 % of the pixels are in shadow."""
    scene, gb, ref, uns = _probe()
    fg = gb.mask
    shadowed = (ref.radiance[fg].sum(-1) < 0.999 * uns.radiance[fg].sum(-1)).float().mean()
    assert shadowed > 0.05
    tech, state = _state("probe", azimuths=32)
    img = tech.shade(gb, scene, state)
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    err = relmse(img, ref, fg)
    assert err < 0.05
    assert err < 0.25 * relmse(uns.radiance, ref, fg)


def test_convergence_in_azimuths():
    """Doubling K never worse beyond noise (the reference is deterministic here; we allow 2 % for
    a pixel flipping at an edge), strictly better from 4 to 32 (measured 0.177, 0.140, 0.038, 0.033)."""
    scene, gb, ref, _ = _probe()
    errs = [relmse(_state("probe", azimuths=k)[0].shade(gb, scene, _state("probe", azimuths=k)[1]), ref, gb.mask)
            for k in (4, 8, 16, 32)]
    for a, b in zip(errs, errs[1:]):
        assert b <= a * 1.02 + 1e-4, errs
    assert errs[-1] < 0.5 * errs[0], errs


def test_error_bound_at_a_moved_light():
    """The state computed at the probe's light shades another light within a bound (measured 0.062 at
    K = 32: this light's shadows are longer; bound 0.09, x1.5). (That the key and the state do not
    change with the light: the protocol suite.)"""
    scene, _, _, _ = _probe()
    tech, state = _state("probe", azimuths=32)
    moved, gb, ref, uns = probing.relit(scene, [{"type": "directional", "direction": [0.7, -0.35, -0.6],
                                                 "irradiance": [3.0, 3.0, 3.0]}], W, H, {"shadows": False})
    err = relmse(tech.shade(gb, moved, state), ref, gb.mask)
    assert err < 0.09 and err < 0.3 * relmse(uns.radiance, ref, gb.mask)


@pytest.mark.parametrize("key", ["horizon_map"])
def test_bump_map_shadows_match_a_ray_march_oracle(key):
    """Capability bump_mapping: the technique's visibility on a flat plane with a height map, checked
    pixel by pixel against a brute-force march of the map itself (half-texel steps) at every pixel's uv under a 2.8-degree light (the map's bumps are 0.04 high on a side of
    2: lower light casts no shadows), 14 % shadowed; measured agreement 99.2 %; bound 98 %."""
    scene, gb, wi, shadow = probing.grazing_bump_shadows(W, H)
    tech = technique(key, azimuths=32, resolution=64)
    assert tech.supports(scene) is None
    state = tech.precompute(scene)
    hf = height_fields(scene)[0]
    az, s = light_local(hf, wi)
    vis = horizon_visibility(state[f"horizon_{hf.obj}"], gb.pixels().uv.to(torch.float64), az, s) > 0.5
    assert shadow.float().mean() > 0.05                          # the light is low enough to cast shadows
    assert float((vis == ~shadow).float().mean()) >= 0.98
    img = tech.shade(gb, scene, state)
    assert torch.isfinite(img).all()


def test_stress_inputs_stay_finite_and_float64_agrees():
    """Grazing and below-horizon lights, grazing view, exponents 1 to 1e4, intensities 1e-6 to 1e6,
    Cook-Torrance roughness 1e-3 and 1 under a light 0.006 degrees above the base plane."""
    tech = technique("horizon_map", azimuths=8, resolution=16)
    for scene in probing.height_field_stress_scenes(PROBE):
        probing.assert_precisions_agree(tech, scene, (32, 24), rtol=0.0, atol_of_max=1e-4)
    for roughness in (1e-3, 1.0):                     # the exact BRDF is the scene's, whatever its model
        spec = probing.scene_spec(PROBE)
        spec["objects"][0]["material"] = {"type": "cook_torrance", "roughness": roughness}
        spec["lights"] = [{"type": "directional", "direction": [1, -1e-4, 0], "irradiance": [1e6] * 3}]
        scene = sl.load_scene(spec)
        img = tech.shade(sl.rasterize(scene, 32, 24), scene, tech.precompute(scene))
        assert torch.isfinite(img).all() and (img >= 0).all()


@pytest.mark.slow
def test_convergence_in_azimuths_full_range_two_lights():
    """K = 4 ... 64 under the probe's sun and a 20-degree sun from elsewhere: doubling never worse than
    2 % (a pixel flipping at an edge), K = 64 below a third of K = 4 (measured at 96 x 72, 20 degrees:
    0.537, 0.131, 0.104, 0.047 for K = 4 ... 32)."""
    scene = _probe()[0]
    for direction in ([-0.9, -0.3, 0.35], [0.7, -0.35, -0.6]):
        s = scene.with_spec(lights=[{"type": "directional", "direction": direction, "irradiance": [3, 3, 3]}])
        gb = sl.rasterize(s, W, H)
        ref = render_reference(s, gb, spp=8)
        errs = [relmse(_state("probe", azimuths=k)[0].shade(gb, s, _state("probe", azimuths=k)[1]), ref, gb.mask)
                for k in (4, 8, 16, 32, 64)]
        for a, b in zip(errs, errs[1:]):
            assert b <= a * 1.02 + 1e-4, (direction, errs)
        assert errs[-1] < errs[0] / 3, (direction, errs)


def test_transformed_height_field():
    """Rotated (10, 40, -5 degrees), scaled 1.3 and moved: the tangent-frame conversion follows the
    object's transform (measured relMSE 0.0054 against 0.043 without shadows; bound a quarter of it)."""
    spec = probing.scene_spec(PROBE)
    spec["objects"][0]["transform"] = {"rotate_deg": [10, 40, -5], "scale": 1.3, "translate": [0.1, -0.2, 0.0]}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, W, H)
    ref = render_reference(scene, gb, spp=8)
    uns = render_reference(scene.with_spec(shadows=False), gb, spp=8)
    tech = technique("horizon_map", azimuths=32)
    err = relmse(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask)
    assert err < 0.25 * relmse(uns.radiance, ref, gb.mask)


@pytest.mark.slow
def test_bump_map_scored_against_the_height_field_reference():
    """Capability bump_mapping, scored directly: the reference's rays see the map's displaced surface,
    so on the height-mapped plane under the 2.8-degree sun (14 % of the pixels in the bumps' shadows)
    K = 32 at 64^2 texels measures relMSE BUMP_NEW against it (the shadow edges), where the flat
    reference counted its correct shadows as error (BUMP_FLAT against that one, about what the
    unshadowed image scores against the new reference, 3.96e-4). Bounds: x1.5 the measured figure,
    below a quarter of the unshadowed image's error, and the old reference's figure 4x above it."""
    scene, gb, ref, flat = probing.grazing_bump_plane(W, H)
    tech = technique("horizon_map", azimuths=32, resolution=64)
    img = tech.shade(gb, scene, tech.precompute(scene))
    err = relmse(img, ref, gb.mask)
    assert err < 1.5 * BUMP_NEW
    assert err < 0.25 * relmse(flat.radiance, ref, gb.mask)
    assert relmse(img, flat, gb.mask) > 4 * err


BUMP_NEW = 3.9e-5        # measured, 64 x 48 (horizon_map K = 32, 64^2 texels, 8-bit)
BUMP_FLAT = 3.75e-4      # measured against the reference of the flat plane's rays
