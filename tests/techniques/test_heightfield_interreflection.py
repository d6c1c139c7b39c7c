"""heightfield_interreflection (§6.4.3, [25], survey Fig. 10): no bounce on a flat field, the one-bounce
light converging along the number of directions against the reference's ``bounces: 1`` on a deep
Lambertian height field, a bounded error (at a moved light too), the bump-map case agreeing with its
displaced twin and scored against the reference, which traces the height map's displaced surface
(shadelab/reference/heightfield.py), finite on stress inputs."""

from __future__ import annotations

import copy
import functools

import pytest
import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from techniques._horizon import height_fields
from techniques.heightfield_interreflection import sphere_directions
from techniques.registry import technique
from tests.techniques import probing

PROBE = "heightfield_bounce"
W, H = 48, 36


def _probe():
    """``(scene, gbuffer, reference, reference without what the technique adds)``, once per session."""
    return probing.rendered_pair(PROBE, W, H, {"bounces": 0}, spp=128, replicas=8)   # the bounce: Monte Carlo


@functools.lru_cache(maxsize=None)
def _state(**params):
    tech = technique("heightfield_interreflection", **params)
    return tech, tech.precompute(_probe()[0])


@functools.lru_cache(maxsize=None)
def _direct_technique(resolution: int = 32, azimuths: int = 32):
    """horizon_map with the same texture: the direct part of this technique, to isolate the bounce."""
    scene, gb, _, _ = _probe()
    h = technique("horizon_map", azimuths=azimuths, resolution=resolution)
    return h.shade(gb, scene, h.precompute(scene))


def relmse(x, ref, mask, y=None) -> float:
    """relMSE of x against y (default the reference), in the units of the whole image's reference, minus
    the reference's noise."""
    r = ref.radiance
    y = r if y is None else y
    err = ((x - y) ** 2 / (r ** 2 + 0.01))[mask].mean()
    noise = (ref.variance / (r ** 2 + 0.01))[mask].mean()
    return float(err - noise)


def bounce_error(img, resolution: int = 32) -> float:
    """Error of the technique's bounce alone: (image - its own direct part) against (reference - exact
    direct), so that the horizon map's edge misclassifications do not hide the gather's convergence."""
    _, gb, ref, direct = _probe()
    return relmse(img - _direct_technique(resolution), ref, gb.mask, ref.radiance - direct.radiance)




def _bounce_inputs(tech, scene, gb, state):
    """What ``gather_bounce`` takes for the scene's first height field: the field, the pixels, its rows,
    the incident table (float64), the world directions and the material."""
    hf = height_fields(scene)[0]
    px = gb.pixels()
    rows = (px.instance == hf.obj).nonzero()[:, 0]
    lin = tech.incident_table(scene, hf, state, torch.float64)
    world = state["dirs"] @ hf.L.T
    return hf, px, rows, lin, world / world.norm(dim=-1, keepdim=True), scene.objects[hf.obj].material

def _deep_lambert_plane():
    """The bump_plane probe as a Lambertian height field at amplitude 0.15 (deep bumps) under a
    17-degree sun, one bounce."""
    spec = probing.scene_spec("bump_plane")
    spec["lights"] = [{"type": "directional", "direction": [-1.0, -0.3, 0.3], "irradiance": [2, 2, 2]}]
    spec["bounces"] = 1
    height_map = dict(spec["objects"][0]["material"]["height_map"], amplitude=0.15)
    spec["objects"][0]["material"] = {"type": "lambert", "kd": [0.8, 0.8, 0.8], "height_map": height_map}
    return sl.load_scene(spec, base_dir=probing.SCENES)

def test_flat_field_has_no_bounce_and_is_exact():
    """Analytic case: on a flat height field no ray hits, so the image is the exact direct light."""
    spec = probing.scene_spec(PROBE)
    spec["objects"][0]["geometry"]["amplitude"] = 0.0
    scene = sl.load_scene(spec)
    tech = technique("heightfield_interreflection", directions=16, resolution=8)
    state = tech.precompute(scene)
    assert not state[f"hit_{height_fields(scene)[0].obj}"].any()
    gb = sl.rasterize(scene, 32, 24)
    img = tech.shade(gb, scene, state)
    ref = render_reference(scene.with_spec(bounces=0), gb, spp=8, cache=False)
    probing.assert_float_exact(img, ref, gb.mask, rel=1e-4)


def test_directions_are_nested_and_cover_the_sphere():
    d8, d64 = sphere_directions(8), sphere_directions(64)
    assert torch.equal(d64[:8], d8)
    assert torch.allclose(d64.norm(dim=-1), torch.ones(64, dtype=torch.float64))
    assert abs(float(d64[:, 1].mean())) < 0.05 and abs(float(sphere_directions(1024)[:, 1].mean())) < 0.01


def test_bounce_converges_along_directions():
    """Nested direction sets (Halton): doubling D never worse beyond the reference's noise (and 5 %),
    strictly better from 8 to 32 (measured bounce-only relMSE 0.058, 0.021, 0.0065 at D = 8, 16, 32;
    0.0017 and 0.0011 at 64 and 128, in the slow test)."""
    errs = []
    for d in (8, 16, 32):
        tech, state = _state(directions=d)
        errs.append(bounce_error(tech.shade(_probe()[1], _probe()[0], state)))
    for a, b in zip(errs, errs[1:]):
        assert b <= 1.05 * a + 1e-4, errs
    assert errs[-1] < 0.25 * errs[0], errs


@pytest.mark.slow
def test_bounce_converges_along_directions_full_range():
    errs = []
    for d in (8, 16, 32, 64, 128):
        tech, state = _state(directions=d)
        errs.append(bounce_error(tech.shade(_probe()[1], _probe()[0], state)))
    for a, b in zip(errs, errs[1:]):
        assert b <= 1.05 * a + 2e-4, errs
    assert errs[-1] < 0.05 * errs[0], errs


def test_error_bound_against_the_one_bounce_reference():
    """D = 64 at 32^2 texels (48 x 36 pixels, 128 spp: noise 0.0012, subtracted): the bounce alone
    measured 0.0017 (bound 0.003, x1.5 plus the noise estimate's own spread); the whole image 0.087
    (bound 0.12: dominated by the 32^2 horizon map's shadow edges), below the direct light alone (0.131,
    which misses the 8.5 % of the light that is indirect). The mean brightness is within 0.2 % of the
    reference's (measured 1.002; bound 3 %)."""
    scene, gb, ref, _ = _probe()
    tech, state = _state(directions=64)
    img = tech.shade(gb, scene, state)
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    fg = gb.mask
    assert bounce_error(img) < 0.003
    total = relmse(img, ref, fg)
    assert total < 0.12 and total < relmse(_direct_technique(), ref, fg)
    assert abs(float(img[fg].mean() / ref.radiance[fg].mean()) - 1.0) < 0.03


def test_the_old_state_gathers_a_moved_lights_bounce():
    """The scattering textures do not depend on the light (the protocol suite checks the key and the
    state): computed at the probe's light, they gather another light's bounce: bounce-only relMSE
    measured 0.0042 (whole image 0.062); bound x1.5."""
    scene = _probe()[0]
    tech, state = _state(directions=64)
    moved, gb, ref, direct = probing.relit(scene, [{"type": "directional", "direction": [0.6, -0.5, -0.6],
                                                    "irradiance": [3.0, 3.0, 3.0]}], W, H, {"bounces": 0}, spp=128)
    h = technique("horizon_map", azimuths=32, resolution=32)
    own_direct = h.shade(gb, moved, h.precompute(moved))
    err = relmse(tech.shade(gb, moved, state) - own_direct, ref, gb.mask, ref.radiance - direct.radiance)
    assert err < 1.5 * MOVED_BOUNCE


MOVED_BOUNCE = 0.0042      # measured, 48 x 36, 128 spp


def test_bump_map_case_matches_its_displaced_twin():
    """Capability bump_mapping: the technique serves a height-mapped plane as it serves the same heights
    displaced for real (a heightfield
    of the same image, amplitude and size, 128 cells: identical height grids): the incident one-bounce
    tables agree (sums within 5 %, measured 1.5 %) and the scattering textures hit the same texels
    (measured 99.9 %; bound 99 %)."""
    spec = probing.scene_spec("bump_plane")
    spec["lights"] = [{"type": "directional", "direction": [-1.0, -0.3, 0.3], "irradiance": [2, 2, 2]}]
    spec["bounces"] = 1
    spec["objects"][0]["material"] = {"type": "lambert", "kd": [0.8, 0.8, 0.8],
                                      "height_map": spec["objects"][0]["material"]["height_map"]}
    bump = sl.load_scene(spec, base_dir=probing.SCENES)
    twin_spec = copy.deepcopy(spec)
    twin_spec["objects"][0]["geometry"] = {"type": "heightfield", "size": 2, "amplitude": 0.04,
                                           "path": "bump_heights.exr", "subdivisions": 5}
    twin_spec["objects"][0]["material"] = {"type": "lambert", "kd": [0.8, 0.8, 0.8]}
    twin = sl.load_scene(twin_spec, base_dir=probing.SCENES)
    tech = technique("heightfield_interreflection", directions=32, resolution=32)
    assert tech.supports(bump) is None and tech.supports(twin) is None
    hb, ht = height_fields(bump)[0], height_fields(twin)[0]
    assert hb.kind == "bump" and ht.kind == "geometry"
    assert torch.allclose(hb.heights, ht.heights, atol=1e-6)
    sb, st = tech.precompute(bump), tech.precompute(twin)
    lb = tech.incident_table(bump, hb, sb, torch.float64)
    lt = tech.incident_table(twin, ht, st, torch.float64)
    assert float(lt.sum()) > 0
    ratio = float(lb.sum() / lt.sum())
    assert float((sb[f"hit_{hb.obj}"] == st[f"hit_{ht.obj}"]).float().mean()) > 0.99   # measured 0.9992
    assert abs(ratio - 1.0) < MEAN_TOL
    img = tech.shade(sl.rasterize(bump, 32, 24), bump, sb)
    assert torch.isfinite(img).all()


MEAN_TOL = 0.05            # measured ratio 1.015 (bumped vs mesh normals at the texels)


def test_stress_inputs_stay_finite_and_float64_agrees():
    """Grazing and below-horizon lights, grazing view, intensities 1e-6 to 1e6, a glossy material
    with exponent 1e4 (the gather evaluates the exact BRDF of the scene)."""
    tech = technique("heightfield_interreflection", directions=8, resolution=8, azimuths=8)
    for material, intensity in (({"type": "lambert"}, 1e-6), ({"type": "lambert"}, 1e6),
                                ({"type": "cook_torrance", "roughness": 1e-3}, 1.0),
                                ({"type": "cook_torrance", "roughness": 1.0}, 1.0),
                                ({"type": "blinn_phong", "exponent": 1e4}, 1.0),
                                ({"type": "blinn_phong", "exponent": 1.0}, 1.0)):
        spec = probing.scene_spec(PROBE)
        spec["objects"][0]["material"] = material
        spec["lights"] = [{"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3},
                          {"type": "directional", "direction": [0, 1, 0], "irradiance": [intensity] * 3},
                          {"type": "point", "position": [0, 0.05, 3], "intensity": [intensity] * 3},
                          {"type": "directional", "direction": [-0.5, -0.3, 0.1], "irradiance": [intensity] * 3}]
        spec["cameras"] = [{"position": [0, 0.35, 3]}, {"position": [0.1, 3, 0.0]}]
        scene = sl.load_scene(spec)
        probing.assert_precisions_agree(tech, scene, (32, 24), rtol=0.0, atol_of_max=1e-4)


@pytest.mark.slow
def test_bump_map_scored_against_the_height_field_reference():
    """Capability bump_mapping, scored directly: the reference's shadow and bounce rays see the map's
    displaced surface. On the height-mapped Lambertian plane at amplitude 0.15 (deep bumps: 1.7 % of
    the pixels in cast shadow, 0.5 % of the light indirect) under a 17-degree sun, one bounce,
    48 x 36 at 64 spp (noise 7.9e-5, subtracted), D = 64 at 32^2 texels measures relMSE BUMP_NEW,
    where the reference as it was (flat rays: no shadow, no bounce) scores it BUMP_FLAT, about what
    that flat image scores against the new one (6.1e-3). Bounds: x1.5 the measured figure plus the
    noise estimate's own spread (1e-4), below a quarter of the flat image's error, and the mean
    brightness within 3 % (measured BUMP_MEAN)."""
    scene = _deep_lambert_plane()
    gb = sl.rasterize(scene, W, H)
    ref = render_reference(scene, gb, spp=64)
    flat = render_reference(scene.with_spec(shadows=False, bounces=0), gb, spp=8)
    tech = technique("heightfield_interreflection", directions=64, resolution=32)
    img = tech.shade(gb, scene, tech.precompute(scene))
    err = relmse(img, ref, gb.mask)
    assert err < 1.5 * BUMP_NEW + 1e-4
    assert err < 0.25 * relmse(flat.radiance, ref, gb.mask)
    assert abs(float(img[gb.mask].mean() / ref.radiance[gb.mask].mean()) - 1.0) < 0.03


BUMP_NEW = 2.6e-4        # measured (D = 64, 32^2 texels, 48 x 36, 64 spp; 3.3e-4 at D = 16)
BUMP_FLAT = 3.0e-3       # measured against the flat plane's reference
BUMP_MEAN = 1.004        # measured mean brightness ratio


# ------------------------------------------------------- the gather's Lambertian fast path (issue 14)

@functools.lru_cache(maxsize=None)
def _small(material: str, dtype=torch.float32):
    """(technique, scene, gbuffer, state) on the probe's height field with ``material``, 32 x 24, two
    cameras: D = 16 directions, an 8^2 table."""
    spec = probing.scene_spec(PROBE)
    if material != "lambert":
        spec["objects"][0]["material"] = {"type": material, "kd": [0.5, 0.4, 0.3], "ks": [0.4, 0.4, 0.4],
                                          "exponent": 30}
    scene = sl.load_scene(spec)
    tech = technique("heightfield_interreflection", directions=16, resolution=8, azimuths=8)
    return tech, scene, sl.rasterize(scene, 32, 24, dtype=dtype), tech.precompute(scene)


def test_lambertian_fast_path_is_the_brdf_sum():
    """The Lambertian gather as one product of masked cosines and L_in (times k_d / pi) equals the sum
    of the model's eval over every (pixel, direction) pair: to 1e-12 relative in float64, and the bounce
    is not zero (the probe's valleys see lit slopes)."""
    from techniques.heightfield_interreflection import gather_bounce

    tech, scene, gb, state = _small("lambert", torch.float64)
    hf, px, rows, lin, world, mat = _bounce_inputs(tech, scene, gb, state)
    fast = gather_bounce(hf, px, rows, lin, world, mat, 4.0 * torch.pi / 16)
    slow = gather_bounce(hf, px, rows, lin, world, mat, 4.0 * torch.pi / 16, fast=False)
    assert float(slow.abs().max()) > 0
    torch.testing.assert_close(fast, slow, rtol=1e-12, atol=1e-12 * float(slow.abs().max()))


def test_lambert_direct_is_direct_delta():
    """The Lambertian direct light without a tangent frame is common.direct_delta's generic loop bit for
    bit (the same lanes, products and order), in float32 and float64, with a point and a directional
    light, the horizon map's visibility, and a second Lambertian object (per-object k_d)."""
    from techniques._horizon import horizon_visibility_fn
    from techniques.common import direct_delta
    from techniques.heightfield_interreflection import lambert_direct

    spec = probing.scene_spec(PROBE)
    spec["objects"].append({"name": "ball", "geometry": {"type": "sphere", "radius": 0.25, "subdivisions": 1},
                            "transform": {"translate": [0.2, 0.5, 0.1]},
                            "material": {"type": "lambert", "kd": [0.3, 0.6, 0.2]}})
    spec["lights"].append({"type": "point", "position": [0.5, 0.6, 0.4], "intensity": [2, 2, 2]})
    scene = sl.load_scene(spec)
    tech = technique("heightfield_interreflection", directions=4, resolution=8, azimuths=8)
    state = tech.precompute(scene)
    for dtype in (torch.float32, torch.float64):
        gb = sl.rasterize(scene, 32, 24, dtype=dtype)
        vis = horizon_visibility_fn(gb, scene, state)
        fast = lambert_direct(gb, scene, vis)
        assert torch.equal(fast, direct_delta(gb, scene, visibility=vis, fused=False))
        assert float(fast.amax()) > 0 and bool((fast == 0).any())          # lit and unlit pixels
        assert torch.equal(lambert_direct(gb, scene), direct_delta(gb, scene, fused=False))


def test_lambertian_fast_path_on_a_height_mapped_plane():
    """On a height-mapped plane the bounce's n_g is the bumped normal, so the fast path drops the lit-side
    mask: it still equals the eval sum over every (pixel, direction) pair (float64, 1e-12), in blocks
    that split the texel cells (block = 7 pixels) as whole."""
    from techniques.heightfield_interreflection import gather_bounce

    scene = _deep_lambert_plane()
    tech = technique("heightfield_interreflection", directions=16, resolution=8, azimuths=8)
    state = tech.precompute(scene)
    gb = sl.rasterize(scene, 32, 24, dtype=torch.float64)
    hf, px, rows, lin, world, mat = _bounce_inputs(tech, scene, gb, state)
    assert hf.kind == "bump"
    slow = gather_bounce(hf, px, rows, lin, world, mat, 4.0 * torch.pi / 16, fast=False)
    assert float(slow.abs().max()) > 0
    for block in (None, 7):
        fast = gather_bounce(hf, px, rows, lin, world, mat, 4.0 * torch.pi / 16, block=block)
        torch.testing.assert_close(fast, slow, rtol=1e-12, atol=1e-12 * float(slow.abs().max()))
