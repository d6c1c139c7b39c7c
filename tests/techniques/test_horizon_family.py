"""What the horizon techniques (``techniques/_horizon.py``'s family) must all do, tested once."""

import math

import pytest
import torch

import shadelab as sl
from shadelab.brdf import texture
from shadelab.reference.renderer import render_reference
from techniques._horizon import bilinear, horizon_visibility, lerp_taps, quad_texels, texel_taps
from techniques.registry import technique
from tests.techniques import probing


@pytest.mark.parametrize("key, params", [("horizon_map", {"azimuths": 4, "resolution": 16}),
                                         ("horizon_ellipse", {"resolution": 8})])
def test_flat_height_field_is_the_unshadowed_exact_image(key, params):
    """Analytic case: a flat field casts no shadow, so the image is the exact direct light (float32)."""
    spec = probing.scene_spec("heightfield_grazing")
    spec["objects"][0]["geometry"]["amplitude"] = 0.0
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    tech = technique(key, **params)
    img = tech.shade(gb, scene, tech.prepare(scene))
    probing.assert_float_exact(img, render_reference(scene, gb, spp=8, cache=False), gb.mask, rel=1e-4)


# ------------------------------------------------ the shared lookups (issue 14: one gather per point)

def _sphere_over(spec: dict) -> dict:
    """``spec`` with a small Lambertian sphere above the height field: a second object, so that the
    visibility's per-object selection is an index, not the whole foreground."""
    spec["objects"].append({"name": "ball", "geometry": {"type": "sphere", "radius": 0.25, "subdivisions": 1},
                            "transform": {"translate": [0.2, 0.45, 0.1]},
                            "material": {"type": "lambert", "kd": [0.5, 0.5, 0.5]}})
    return spec


@pytest.mark.parametrize("res", [1, 2, 5, 16])
def test_taps_lookup_has_the_bilinear_lookups_bits(res):
    """A lookup through Taps and quad_texels (one row of four texels per point) is bit for bit the
    bilinear lookup (clamp to edge) of texture.sample_2d, inside the square and outside it (clamped),
    for a table of one texel too; and a per-channel table too ([R, R, K, 3])."""
    gen = torch.Generator().manual_seed(res)
    uv = torch.rand(500, 2, generator=gen, dtype=torch.float64) * 1.4 - 0.2
    table = torch.randn(res, res, 3, generator=gen, dtype=torch.float64)
    taps = texel_taps(uv, res)
    got = lerp_taps(quad_texels(table).index_select(0, taps.base), taps)
    assert torch.equal(got, bilinear(table, uv))
    deep = torch.randn(res, res, 4, 3, generator=gen, dtype=torch.float64)
    assert torch.equal(lerp_taps(quad_texels(deep).index_select(0, taps.base), taps), bilinear(deep, uv))


def _old_horizon_visibility(table, uv, phi, s):
    """The test as it was written before the one-gather lookup: two bilinear lookups (one per azimuth,
    texture.sample_2d with a channel) and their lerp."""
    k0, k1, w = texture.taps_1d(phi * (table.shape[-1] / (2.0 * math.pi)), table.shape[-1], wrap="repeat")
    h0 = bilinear(table, uv, k0)
    return (s > h0 + w * (bilinear(table, uv, k1) - h0)).to(table.dtype)


def test_horizon_visibility_per_point_and_for_one_direction():
    """Per point (a point light): the same bits as two bilinear lookups and a lerp. One direction for
    every point (a directional light, phi and s of shape [1]): the azimuths blended over the texels
    first, the same sum regrouped; at random points the step agrees everywhere (no point lies within
    rounding of its horizon) and both paths shadow a fair share (the test is not vacuous)."""
    gen = torch.Generator().manual_seed(7)
    table = torch.rand(16, 16, 12, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    uv = torch.rand(1500, 2, generator=gen, dtype=torch.float64)
    phi = torch.rand(1500, generator=gen, dtype=torch.float64) * (2 * math.pi)
    s = torch.rand(1500, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    assert torch.equal(horizon_visibility(table, uv, phi, s), _old_horizon_visibility(table, uv, phi, s))
    for p in (0.0, 1.3, 2 * math.pi * 5 / 12, 6.2):
        one = torch.tensor([p], dtype=torch.float64)
        for level in (-0.3, 0.1, 0.45):
            lvl = torch.tensor([level], dtype=torch.float64)
            uniform = horizon_visibility(table, uv, one, lvl)
            assert uniform.shape == (1500,)
            assert torch.equal(uniform, _old_horizon_visibility(table, uv, one.expand(1500), lvl.expand(1500)))
            assert torch.equal(uniform, horizon_visibility(table, texel_taps(uv, 16), one, lvl))
        assert 0.05 < float(horizon_visibility(table, uv, one, torch.tensor([0.1], dtype=torch.float64)).mean()) < 0.95


@pytest.mark.parametrize("key, params", [("horizon_map", {"azimuths": 8, "resolution": 16}),
                                         ("horizon_ellipse", {"resolution": 16})])
def test_a_directional_lights_rows_and_a_point_lights_agree(key, params):
    """visibility_fn takes a directional light's stride-0 rows as one direction (a lookup of one
    [R, R] image per pixel) and the same rows materialised per pixel (the per-point gather): the same
    visibility at every pixel, with a second object in the scene (the height field's pixels picked by
    index, the sphere's left at 1) and in float32 and float64 G-buffers."""
    from techniques._horizon import horizon_visibility_fn

    scene = sl.load_scene(_sphere_over(probing.scene_spec("heightfield_grazing")))
    tech = technique(key, **params)
    state = tech.prepare(scene)
    for dtype in (torch.float32, torch.float64):
        gb = sl.rasterize(scene, 40, 30, dtype=dtype)
        px = gb.pixels()
        vis = (horizon_visibility_fn(gb, scene, state) if key == "horizon_map"
               else tech.visibility_fn(gb, scene, state))
        on_field = px.instance == 0
        assert bool(on_field.any()) and bool((~on_field).any())
        for direction in ([-0.9, -0.3, 0.35], [0.2, -0.5, -0.6], [0.0, -1.0, 0.0]):
            d = torch.tensor(direction, dtype=dtype)
            wi = (-d / d.norm()).expand(px.count, 3)
            assert wi.stride(0) == 0
            one, each = vis(0, wi, None), vis(0, wi.contiguous(), None)
            assert torch.equal(one, each)
            assert bool((one[~on_field] == 1).all())
        shadowed = vis(0, (-torch.tensor([-0.9, -0.3, 0.35], dtype=dtype)).expand(px.count, 3), None)
        assert 0.0 < float(shadowed[on_field].mean()) < 1.0
