"""prt_glossy (§7.5.1 [71], Eq. 50-51): per-vertex transfer matrices, transferred radiance interpolated,
rotated into the pixel's frame and integrated against the BRDF as kautz_sh_brdf does.

The protocol suite (test_protocol.py) covers B = 1 against B > 1, refusals, extremes, invalid
parameters and the cache keys (a turned environment keeps the precompute); here: what is this
technique's own. Probes from conftest.py (40 x 32, two cameras); references at 64 spp, 8 replicas
(noise about 4e-3 in relMSE units on the torus probes), rendered once per session.
"""

from __future__ import annotations

import copy
import functools
import itertools

import pytest
import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from shadelab.scene import content_hash
from techniques import _prtglossy as PG
from techniques.registry import technique
from tests.techniques.conftest import PROBE_SIZE, PROBES, SCENES
from tests.techniques.probing import assert_precisions_agree, relmse_minus_noise

F64 = torch.float64


def _spec(name, **changes):
    spec = PROBES[name]()
    spec.update(copy.deepcopy(changes))
    return spec


def _scene(name, **changes):
    return sl.load_scene(_spec(name, **changes), base_dir=SCENES)


@functools.cache
def _rendered(name, rotate=0.0, bounces=None, constant=False, spp=64):
    """(scene, gbuffer, reference) of probe ``name``: its environment turned by ``rotate`` degrees, the
    scene's ``bounces`` replaced, or a constant environment; cached for the session."""
    spec = _spec(name)
    if rotate:
        spec["lights"][0]["rotate_deg"] = rotate
    if bounces is not None:
        spec["bounces"] = bounces
    if constant:
        spec["lights"] = [{"type": "environment", "map": {"type": "constant", "radiance": [1.0, 0.8, 0.6],
                                                          "resolution": [16, 8]}}]
    scene = sl.load_scene(spec, base_dir=SCENES)
    gb = sl.rasterize(scene, *PROBE_SIZE)
    return scene, gb, render_reference(scene, gb, spp=spp, seed=0)


def _image(scene, gb, **params):
    tech = technique("prt_glossy", **params)
    assert tech.supports(scene) is None, tech.supports(scene)
    return tech.shade(gb, scene, tech.prepare(scene))


def _bias(img, ref, mask):
    return float((img[mask].double().mean() - ref.radiance[mask].double().mean()) / ref.radiance[mask].double().mean())


# ------------------------------------------------------------------------- exact relations

@pytest.mark.parametrize("name", ["phong_sphere_studio", "ward_sphere_sky", "prt_ward_torus_ground_studio"])
def test_unshadowed_equals_kautz_sh_brdf(name):
    """T = I: the transferred radiance is the lighting itself at every vertex, its Gouraud interpolation
    is exact (a constant), and the rest is kautz_sh_brdf's Eq. 47-48, so the images agree to float32
    rounding (relative 1e-5) on any scene (measured: identical), convex or not, isotropic or
    anisotropic, textured k_d included (negative values of the truncation clamped at 0 on both sides)."""
    scene = _scene(name)
    gb = sl.rasterize(scene, *PROBE_SIZE)
    kautz = technique("kautz_sh_brdf", bands=4, resolution=8)
    expected = kautz.shade(gb, scene, kautz.prepare(scene)).clamp_min(0.0)        # prt_glossy clamps ringing
    got = _image(scene, gb, transfer="unshadowed", bands=4, resolution=8)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-6 * float(expected.abs().max()))


def test_shadowed_transfer_of_a_convex_object_is_the_identity():
    """On a sphere no upper-hemisphere ray hits the mesh (the vertex normal's tangent plane supports a
    convex polyhedron), so every matrix is exactly I (the control variate leaves no Monte Carlo term)
    and the image is the unshadowed one, exactly."""
    scene = _scene("phong_sphere_studio")
    T = PG.transfer_matrices(scene, 4, 64, "shadowed")
    assert T.shape == (PG.vertex_count(scene), 16, 16, 1)
    assert torch.equal(T, torch.eye(16, dtype=F64)[None, :, :, None].expand_as(T))
    gb = sl.rasterize(scene, *PROBE_SIZE)
    assert torch.equal(_image(scene, gb, bands=4, rays=64, resolution=8),
                       _image(scene, gb, bands=4, transfer="unshadowed", resolution=8))


def test_shadowed_matrices_are_symmetric_contractions():
    """``T_ij = integral Y_i V Y_j`` is symmetric, and (V in [0, 1], estimated by the identity minus a
    positive semi-definite sum) its eigenvalues lie in [1 - 2 pi max|Y|^2 ..., 1]: here checked as
    ``T <= I`` (I - T positive semi-definite) to 1e-12, with a strictly occluded vertex somewhere."""
    scene = _scene("prt_glossy_torus_ground_studio")
    T = PG.transfer_matrices(scene, 3, 32, "shadowed")[..., 0]
    torch.testing.assert_close(T, T.transpose(1, 2), rtol=0, atol=1e-14)
    ev = torch.linalg.eigvalsh(torch.eye(9, dtype=F64) - T)
    assert float(ev.min()) > -1e-12
    assert float(ev.max()) > 0.1


def test_constant_environment_gives_the_references_ambient_occlusion():
    """Under a constant environment c, T L is c times the projection of V, and Eq. 51 gives
    c integral V f*_n: the ambient occlusion of the Lambertian torus and ground up to the truncation of
    the clamped cosine to 5 bands. Against the reference (which traces the visibility): relMSE minus
    noise measured 2.6e-4, bias +0.04 %; bounds 2e-3 and 1 %; the unshadowed transfer (no occlusion)
    is far off (relMSE 0.32)."""
    scene, gb, ref = _rendered("prt_torus_ground_studio", constant=True, spp=32)
    img = _image(scene, gb, rays=256)
    err = relmse_minus_noise(img, ref, gb.mask)
    unshadowed = relmse_minus_noise(_image(scene, gb, transfer="unshadowed"), ref, gb.mask)
    print("constant environment: relmse", err, "bias", _bias(img, ref, gb.mask), "unshadowed", unshadowed)
    assert err < 2e-3, err
    assert abs(_bias(img, ref, gb.mask)) < 0.01
    assert unshadowed > 5 * err


# -------------------------------------------------------------------------- determinism, rays

def test_the_transfer_is_deterministic_for_a_seed():
    scene = _scene("prt_glossy_torus_ground_studio", bounces=1)
    a = PG.transfer_matrices(scene, 3, 8, "interreflected", seed=2)
    b = PG.transfer_matrices(scene, 3, 8, "interreflected", seed=2)
    c = PG.transfer_matrices(scene, 3, 8, "interreflected", seed=3)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_the_occluded_part_converges_with_rays():
    """The shadowed matrices at 16 and 256 rays against 4096 (another seed): the RMS error falls by at
    least the plain Monte Carlo rate's 4 over 16x the rays (stratified: faster; measured 9.1x)."""
    scene = _scene("prt_glossy_torus_ground_studio")
    exact = PG.transfer_matrices(scene, 3, 4096, "shadowed", seed=1)
    err = {d: float((PG.transfer_matrices(scene, 3, d, "shadowed") - exact).pow(2).mean().sqrt()) for d in (16, 256)}
    print("transfer RMS error by rays", err)
    assert err[256] < err[16] / 4, err


@pytest.mark.parametrize("name", ["prt_glossy_torus_ground_studio", "prt_ward_torus_ground_studio"])
def test_error_against_the_reference_falls_with_rays(name):
    """relMSE minus the reference's noise at 16 rays against 256: measured 0.081 -> 0.069 (Phong) and
    0.018 -> 0.0084 (Ward); the 5-band truncation is the floor that remains."""
    scene, gb, ref = _rendered(name)
    e16 = relmse_minus_noise(_image(scene, gb, rays=16), ref, gb.mask)
    e256 = relmse_minus_noise(_image(scene, gb, rays=256), ref, gb.mask)
    print(name, "relmse at 16 and 256 rays", e16, e256)
    assert e256 < 0.9 * e16, (e16, e256)


def test_error_falls_with_bands():
    """The knob: relMSE minus noise at 3, 4, 5, 6 bands on the Ward probe (128 rays), measured 0.042,
    0.018, 0.0088, 0.0048: each step better (the truncation of the studio's area lights and the Ward
    lobe)."""
    scene, gb, ref = _rendered("prt_ward_torus_ground_studio")
    errs = [relmse_minus_noise(_image(scene, gb, bands=n, rays=128), ref, gb.mask) for n in (3, 4, 5, 6)]
    print("relmse by bands", errs)
    assert all(b < a for a, b in itertools.pairwise(errs)), errs


# ----------------------------------------------------------------------- against the reference

# relMSE minus noise measured at the defaults (5 bands, 256 rays, 16^2 view table), and the bound: the
# truncation of the studio's small bright lights (the Phong lobe, exponent 20, needs more than 5 bands).
BOUNDS = {"prt_glossy_torus_ground_studio": (0.069, 0.1), "prt_ward_torus_ground_studio": (0.0084, 0.015),
          "prt_torus_ground_studio": (0.0074, 0.012)}


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_shadowed_against_the_reference(name):
    """relMSE minus the reference noise below the bound of :data:`BOUNDS`, and at most half the
    unshadowed transfer's (kautz_sh_brdf's image: measured 0.31, 0.23, 0.23), whose missing
    self-shadowing and cast shadows dominate its error."""
    scene, gb, ref = _rendered(name)
    err = relmse_minus_noise(_image(scene, gb), ref, gb.mask)
    unshadowed = relmse_minus_noise(_image(scene, gb, transfer="unshadowed"), ref, gb.mask)
    print(name, "shadowed", err, "unshadowed", unshadowed)
    assert err < BOUNDS[name][1], err
    assert err < 0.5 * unshadowed, (err, unshadowed)


def test_the_grounds_own_transfer_captures_the_cast_shadow():
    """The shadow the torus casts on the ground is the ground's per-vertex transfer (33 x 33 vertices):
    on the ground's pixels alone, relMSE minus noise against the reference is at most a third of the
    unshadowed one (measured 0.010 against 0.33), and the darkest tenth of the ground's pixels (the
    shadow) are darker than with the unshadowed transfer by more than 30 % (measured: at 27 % of it; the
    reference at 20 %)."""
    scene, gb, ref = _rendered("prt_glossy_torus_ground_studio")
    ground = gb.mask & (gb.instance_id == 1)
    img = _image(scene, gb)
    flat = _image(scene, gb, transfer="unshadowed")
    err, err_flat = relmse_minus_noise(img, ref, ground), relmse_minus_noise(flat, ref, ground)
    print("ground pixels: shadowed", err, "unshadowed", err_flat)
    assert err < err_flat / 3, (err, err_flat)
    lum = lambda x: x[ground].double().mean(-1)
    shadow = lum(ref.radiance) < torch.quantile(lum(ref.radiance), 0.1)
    ratio = float(lum(img)[shadow].mean() / lum(flat)[shadow].mean())
    ref_ratio = float(lum(ref.radiance)[shadow].mean() / lum(flat)[shadow].mean())
    print("shadow / unshadowed: technique", ratio, "reference", ref_ratio)
    assert ratio < 0.7 and ref_ratio < 0.7, (ratio, ref_ratio)


def test_a_turned_environment_needs_no_new_precompute():
    """Turning the environment by 90 degrees keeps the precompute's cache key; reacting to the turned
    scene with the old precompute gives an image within the same error bound of the *turned scene's*
    reference (measured 0.0104 against 0.0084 unturned; bound 0.015) and far from the unturned
    reference (0.19)."""
    scene, gb, ref = _rendered("prt_ward_torus_ground_studio")
    turned, gb_t, ref_t = _rendered("prt_ward_torus_ground_studio", rotate=90.0)
    tech = technique("prt_glossy")
    assert content_hash(tech.precompute_inputs(turned)) == content_hash(tech.precompute_inputs(scene))
    assert content_hash(tech.react_inputs(turned)) != content_hash(tech.react_inputs(scene))
    pre = tech.precompute(scene)
    img = tech.shade(gb_t, turned, tech.react(turned, pre))
    err = relmse_minus_noise(img, ref_t, gb_t.mask)
    wrong = relmse_minus_noise(img, ref, gb.mask)
    print("turned environment: against its reference", err, "against the unturned one", wrong)
    assert err < BOUNDS["prt_ward_torus_ground_studio"][1], err
    assert wrong > 5 * err, (err, wrong)


# ------------------------------------------------------------------------------- interreflected

def test_interreflected_transfer_against_the_bounce_reference():
    """With one bounce in the reference (bounces: 1): the interreflected transfer (light bounced off the
    Lambertian ground and the torus's k_d) is closer to it than the shadowed one, in relMSE minus noise
    (measured at 128 rays: Lambertian torus 0.0107 -> 0.0072, Phong torus 0.074 -> 0.062) and in bias
    (-3.6 % -> +0.7 %, -5.5 % -> -2.2 %; the rest the Phong lobe's bounced light, which the
    diffuse-reflector transfer leaves out). Matrices per colour: ``[V, n^2, n^2, 3]``."""
    for name in ("prt_torus_ground_studio", "prt_glossy_torus_ground_studio"):
        scene, gb, ref = _rendered(name, bounces=1)
        shadowed = _image(scene, gb, rays=128)
        inter = _image(scene, gb, rays=128, transfer="interreflected")
        e_s, e_i = relmse_minus_noise(shadowed, ref, gb.mask), relmse_minus_noise(inter, ref, gb.mask)
        b_s, b_i = _bias(shadowed, ref, gb.mask), _bias(inter, ref, gb.mask)
        print(name, "shadowed", e_s, b_s, "interreflected", e_i, b_i)
        assert e_i < 0.9 * e_s, (e_s, e_i)
        assert abs(b_i) < 0.5 * abs(b_s), (b_s, b_i)
    T = PG.transfer_matrices(scene, 3, 8, "interreflected")
    assert T.shape == (PG.vertex_count(scene), 9, 9, 3)
    assert not torch.equal(T[..., 0], T[..., 2])                       # the torus's k_d tints its bounce


def test_interreflected_more_bounces_add_light():
    """Each bounce adds non-negative light on average: the mean radiance grows from 1 to 3 bounces
    (Lambertian torus over the ground, constant environment, where every term is positive; measured
    0.4665, 0.4745, 0.4755: each bounce about a tenth of the one before)."""
    means = []
    for b in (1, 2, 3):
        spec = _spec("prt_torus_ground_studio", bounces=b)
        spec["lights"] = [{"type": "environment", "map": {"type": "constant", "radiance": [1, 1, 1],
                                                          "resolution": [16, 8]}}]
        scene = sl.load_scene(spec, base_dir=SCENES)
        gb = sl.rasterize(scene, *PROBE_SIZE)
        means.append(float(_image(scene, gb, transfer="interreflected", bounces=b, rays=32, bands=3)[gb.mask].mean()))
    print("mean radiance by bounces", means)
    assert means[0] < means[1] < means[2], means


def test_interreflected_batched_cameras_and_finite():
    """Beside the protocol suite's tiny setting: two bounces on a scene that asks for two, the batched
    G-buffer shades as each camera alone, nothing is NaN, the background is 0."""
    scene = _scene("prt_ward_torus_ground_studio", bounces=2)
    gb = sl.rasterize(scene, *PROBE_SIZE)
    tech = technique("prt_glossy", transfer="interreflected", bounces=2, rays=16, bands=3, resolution=4)
    state = tech.prepare(scene)
    both = tech.shade(gb.restricted(type(tech).needs), scene, state)
    assert torch.isfinite(both).all() and (both[~gb.mask] == 0).all()
    for b in range(gb.batch_size):
        one = gb.select([b])
        torch.testing.assert_close(tech.shade(one, one.scene, state)[0], both[b], rtol=1e-5,
                                   atol=1e-6 * float(both.abs().max()))


# ------------------------------------------------------------------------------------ the rest

def test_float32_agrees_with_float64():
    """One prepared state, float32 and float64 G-buffers: within 1e-4 relative plus 1e-5 of the largest
    value (float32 rotation blocks and table lookups)."""
    scene = _scene("prt_ward_torus_ground_studio")
    assert_precisions_agree(technique("prt_glossy", rays=32, bands=4, resolution=8), scene, PROBE_SIZE,
                            rtol=1e-4, atol_of_max=1e-5)


def test_supports():
    tech = technique("prt_glossy")
    assert tech.supports(_scene("prt_glossy_torus_ground_studio")) is None
    assert "environment" in tech.supports(_scene("blinn_phong_teapot"))
    assert "point" in tech.supports(_scene("lambert_sphere_studio_point"))
    inter = technique("prt_glossy", transfer="interreflected")
    assert inter.supports(_scene("prt_glossy_torus_ground_studio", bounces=1)) is None
    banks = _spec("prt_glossy_torus_ground_studio", bounces=1)
    banks["objects"][0]["material"] = {"type": "banks", "kd": 0.3, "ks": 0.4, "exponent": 20}
    banks = sl.load_scene(banks, base_dir=SCENES)
    assert tech.supports(banks) is None
    assert "k_d/pi" in inter.supports(banks)


# ----------------------------------------------------------------------- the blocked kernel (issue 14)

def _eq51_whole_image(gb, scene, state, radiance):
    """Eq. 51 over the whole compacted foreground at once, the pre-blocking formulation (the G-buffer's
    own interpolation, every pixel's frame, rotation blocks and view-table lookups in one go)."""
    from shadelab.brdf.shading import front_facing
    from shadelab.lighting.sh import sh_rotation_blocks
    from techniques import _shbrdf as SB
    from techniques.common import object_groups, pixel_frame

    px, dtype, bands = gb.pixels(), gb.dtype, int(state["bands"])
    v, k = radiance.shape[:2]
    lp = gb.interpolate_compact(radiance.reshape(v, k * 3).to(dtype)).reshape(-1, k, 3)
    frame = pixel_frame(px)
    wo = frame.to_local(px.view)
    blocks = sh_rotation_blocks(SB.frame_rotation(frame), bands)
    local = torch.cat([blk @ lp[:, l * l:(l + 1) ** 2] for l, blk in enumerate(blocks)], dim=1)
    out = torch.zeros(px.count, 3, dtype=dtype)
    for sel, _model, P in object_groups(scene, px, dtype):
        i = state["material_index"][int(px.instance[sel][0])]
        c = SB.lookup_coefficients(state[f"base_{i}"], wo[sel])
        for p in state[f"linear_{i}"]:
            c = c + P[p][:, None, :] * SB.lookup_coefficients(state[f"unit_{i}_{p}"], wo[sel])
        out[sel] = SB.dot(local[sel], c)
    out = torch.where(front_facing(px.geometric_normal, px.view)[:, None], out, 0.0)
    return px.scatter(out.clamp_min(0.0))


@pytest.mark.parametrize("name", ["prt_ward_torus_ground_studio", "prt_textured_torus_ground_studio"])
def test_blocked_kernel_equals_the_whole_image(name):
    """Issue 14 (memory): the per-pixel work runs over blocks of compacted pixels. Blocks of 97 pixels
    (tens of blocks, boundaries inside each object) equal the pre-blocking whole-image formulation of
    Eq. 51 to 1e-12 in float64 (the textured probe exercises the linear parameters' tables, looked up
    side by side). That any block size gives the same image, for every technique, is the protocol's
    (tests/techniques/test_protocol.py)."""
    scene = _scene(name)
    tech = technique("prt_glossy", rays=8, bands=3, resolution=4)
    state = tech.prepare(scene)
    radiance = PG.transferred_radiance(state["T"], state["L"], PG.vertex_count(scene))
    gb64 = sl.rasterize(scene, *PROBE_SIZE, dtype=F64)
    assert int(gb64.mask.sum()) > 10 * 97
    expected = _eq51_whole_image(gb64, scene, state, radiance)
    got = PG.shade_radiance(gb64, scene, state, radiance, block=97)
    assert got.dtype == F64 and float(expected.abs().max()) > 0
    torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12 * float(expected.abs().max()))
