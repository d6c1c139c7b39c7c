"""sg_lighting (spherical Gaussians; issue 17): irradiance against the exact one per fit, the fits' order,
convergence along ``lobes``, the glossy GGX lobe against the reference, the reaction to a new
environment, float32 against float64. The shared checks (probes, refusals, extremes, B = 1 against
B > 1, unread parts) are test_protocol.py's."""

import copy
import itertools

import pytest
import torch

import shadelab as sl
from metrics import relmse
from shadelab.lighting import sg as SG
from shadelab.lighting.sh import sphere_quadrature
from shadelab.reference.renderer import render_reference
from techniques import _envspec as P
from techniques import sg_lighting as T
from techniques.common import environment_of, pixel_frame
from techniques.registry import technique
from tests.techniques import probing
from tests.techniques.probing import pixel_normals, probe_scene
from tests.techniques.conftest import PROBE_SIZE, SKY, STUDIO

F64 = torch.float64




def _relsq(E, bf):
    return float(((E - bf) ** 2).mean() / (bf ** 2).mean())


@pytest.fixture(scope="module")
def exact():
    """Per map (the probes' 64 x 32 studio and sky): the scene, the normals of the Lambert sphere probe
    (float64 G-buffer) and of a 24 x 48 sphere rule, the brute-force irradiance at both (the full
    sum over the map's nodes with its exact bilinear weights: sh_irradiance's oracle), and the G-buffer."""
    out = {}
    quad, _ = sphere_quadrature(24, 48)
    for name in ("lambert_sphere_studio", "lambert_sphere_sky"):
        scene = probe_scene(name)
        gb = sl.rasterize(scene, *PROBE_SIZE, dtype=F64)
        n = pixel_normals(gb)
        env = environment_of(scene)
        out[name] = (scene, n, P.prefilter_bruteforce(env, n, P.cosine_kernel()), quad,
                     P.prefilter_bruteforce(env, quad, P.cosine_kernel()), gb)
    return out


def _E(scene, normals, **params):
    state = technique("sg_lighting", **params).prepare(scene)
    return T.irradiance(state, normals), state


# measured relative squared errors of E at the probe's normals, 12 lobes at sharpness 6, cosine exact
#   studio: naive 1.57e-2, least_squares 1.55e-2, nnls 1.75e-2;  sky: 1.30e-2, 7.3e-4, 2.85e-3
# (sh_irradiance's 9 coefficients: 1.96e-3 and 5.5e-5). Bounds: 1.5 x measured.
BOUNDS = {("lambert_sphere_studio", "naive"): 1.57e-2, ("lambert_sphere_studio", "least_squares"): 1.55e-2,
          ("lambert_sphere_studio", "nnls"): 1.75e-2, ("lambert_sphere_sky", "naive"): 1.30e-2,
          ("lambert_sphere_sky", "least_squares"): 7.3e-4, ("lambert_sphere_sky", "nnls"): 2.85e-3}


@pytest.mark.parametrize("name,fit", sorted(BOUNDS))
def test_irradiance_against_the_exact_one(exact, name, fit):
    """E(n) at the Lambert sphere's normals against brute force, per fit, below 1.5 x the measured error
    (BOUNDS); the shaded image is k_d/pi E exactly (no delta light in these probes)."""
    scene, n, bf, _, _, gb = exact[name]
    E, state = _E(scene, n, fit=fit)
    err = _relsq(E, bf)
    assert err < 1.5 * BOUNDS[name, fit], err
    img = technique("sg_lighting", fit=fit).shade(gb, scene, state)
    kd = torch.tensor([0.7, 0.6, 0.5], dtype=F64)
    torch.testing.assert_close(img[gb.mask], kd * E / torch.pi, rtol=1e-12, atol=1e-14)


def test_the_three_fits_are_ordered_as_expected_on_the_studio(exact):
    """Studio (64 x 32): the radiance reconstruction's L2 error over the sphere (solid-angle weighted)
    is least squares <= NNLS and least squares <= naive (LS is the minimiser; measured 0.842, 0.846,
    0.865 of the map's energy: a studio's small lights are not a 12-lobe function); NNLS has no
    negative amplitude and no negative irradiance at the 1152 sphere normals, while least squares
    has negative amplitudes. Least squares is the default (the best irradiance on the sky, 18x below
    naive, and within 2 % of naive on the studio)."""
    scene, _, _, quad, _, _ = exact["lambert_sphere_studio"]
    dirs, rad, w = SG.envmap_samples(environment_of(scene))
    err, states = {}, {}
    for fit in SG.FITS:
        states[fit] = technique("sg_lighting", fit=fit).prepare(scene)
        rec = SG.sg_eval(dirs, states[fit]["axes"], states[fit]["sharpness"], states[fit]["amplitudes"])
        err[fit] = float((w[:, None] * (rec - rad) ** 2).sum() / (w[:, None] * rad ** 2).sum())
    assert err["least_squares"] <= err["nnls"] and err["least_squares"] <= err["naive"], err
    assert float(states["nnls"]["amplitudes"].min()) >= 0
    assert float(T.irradiance(states["nnls"], quad).min()) >= 0
    assert float(states["least_squares"]["amplitudes"].min()) < 0
    assert technique("sg_lighting").params.fit == "least_squares"


def test_converges_along_lobes(exact):
    """lobes 6 -> 12 -> 24 -> 48 with Probulator's rule lambda = K / 2 (3, 6, 12, 24): not nested
    layouts, so the expected shape is measured, not guaranteed. Measured, irradiance relative squared
    error at 1152 sphere normals, naive: studio 3.2e-2 .. 2.2e-3, sky 5.1e-2 .. 2.2e-3, falling at
    every step; least squares: its radiance L2 error falls at every step on both maps (studio 0.873,
    0.842, 0.629, 0.472) and its irradiance error ends far below its start (studio 1.5e-2 -> 5.9e-4)
    but not at every step (sky 7.9e-3, 7.3e-4, 1.7e-4, 5.0e-4). Asserted: naive's irradiance error
    falls at every step; LS's radiance error falls at every step; LS's irradiance error at 48 lobes is
    below a fifth of that at 6, on both maps."""
    for name in ("lambert_sphere_studio", "lambert_sphere_sky"):
        scene, _, _, quad, bfq, _ = exact[name]
        dirs, rad, w = SG.envmap_samples(environment_of(scene))
        naive, ls_E, ls_L2 = [], [], []
        for K in (6, 12, 24, 48):
            E, _ = _E(scene, quad, lobes=K, fit="naive")
            naive.append(_relsq(E, bfq))
            E, st = _E(scene, quad, lobes=K, fit="least_squares")
            assert st["sharpness"] == K / 2
            ls_E.append(_relsq(E, bfq))
            rec = SG.sg_eval(dirs, st["axes"], st["sharpness"], st["amplitudes"])
            ls_L2.append(float((w[:, None] * (rec - rad) ** 2).sum() / (w[:, None] * rad ** 2).sum()))
        assert all(b < a for a, b in itertools.pairwise(naive)), (name, naive)
        assert all(b < a for a, b in itertools.pairwise(ls_L2)), (name, ls_L2)
        assert ls_E[-1] < ls_E[0] / 5, (name, ls_E)


@pytest.fixture(scope="module")
def ggx_studio():
    scene = probe_scene("ggx_sphere_studio")
    gb = sl.rasterize(scene, *PROBE_SIZE)
    return scene, gb, render_reference(scene, gb, spp=16, seed=0)


def test_glossy_ggx_against_the_reference(ggx_studio):
    """ggx_sphere_studio (alpha 0.3, coloured f0, 12 lobes): relMSE against the reference (16 spp, its
    noise subtracted) measured 0.175 (least squares), 0.130 (naive), 0.194 (nnls) at 64 spp; the
    error is the 12-lobe lighting (lobes of about 24 degrees against the studio's 10-40 degree lights)
    and the one-SG NDF. Asserted: < 0.25 for each fit, the glossy term is most of the image (the
    diffuse part alone is more than 1.5x worse: measured 0.315 at 16 spp, against 0.185), and 48 lobes do better than 12."""
    scene, gb, ref = ggx_studio
    err = {}
    for fit in SG.FITS:
        tech = technique("sg_lighting", fit=fit)
        err[fit] = relmse(tech.shade(gb, scene, tech.prepare(scene)), ref.radiance, gb.mask, ref.variance)
    assert all(e < 0.25 for e in err.values()), err
    tech = technique("sg_lighting")
    state = tech.prepare(scene)
    px = gb.pixels()
    diffuse = px.scatter(torch.tensor([0.2, 0.12, 0.08]) * T.irradiance(state, pixel_frame(px).n) / torch.pi)
    assert relmse(diffuse, ref.radiance, gb.mask, ref.variance) > 1.5 * err["least_squares"]
    many = technique("sg_lighting", lobes=48)
    assert relmse(many.shade(gb, scene, many.prepare(scene)), ref.radiance, gb.mask, ref.variance) < err["least_squares"]


@pytest.mark.parametrize("change", ["rotated", "swapped"])
def test_a_new_environment_reruns_the_reaction_alone(ggx_studio, change):
    """Turning the studio 40 degrees or swapping it for the sky: precompute_inputs and the precompute
    unchanged, react_inputs and the amplitudes changed, and the old precompute's reaction shades as a
    fresh prepare (bit for bit)."""
    old = probe_scene("ggx_sphere_studio")
    env = ({"type": "environment", "map": copy.deepcopy(STUDIO), "rotate_deg": 40} if change == "rotated"
           else {"type": "environment", "map": copy.deepcopy(SKY)})
    new = probe_scene("ggx_sphere_studio", lights=[env])
    tech = technique("sg_lighting")
    assert tech.precompute_inputs(new) == tech.precompute_inputs(old)
    assert tech.react_inputs(new) != tech.react_inputs(old)
    pre = tech.precompute(old)
    reacted = tech.react(new, pre)
    assert not torch.allclose(reacted["amplitudes"], tech.prepare(old)["amplitudes"])
    gb = ggx_studio[1]                                  # the same geometry and cameras
    assert torch.equal(tech.shade(gb, new, reacted), tech.shade(gb, new, tech.prepare(new)))


def test_a_rotated_environment_rotates_the_irradiance(exact):
    """The fit is in the world frame: the studio turned 90 degrees about +Y lit at R n equals the
    unturned studio's brute-force irradiance at n to the same error as unturned (nnls, relsq < 3e-2)."""
    scene, _, _, quad, bfq, _ = exact["lambert_sphere_studio"]
    turned = probe_scene("lambert_sphere_studio", lights=[{"type": "environment", "map": copy.deepcopy(STUDIO),
                                                      "rotate_deg": 90}])
    R = environment_of(turned).rotation
    E, _ = _E(turned, quad @ R.T)
    assert _relsq(E, bfq) < 3e-2


def test_point_lights_are_added_exactly():
    """The studio plus a point light = the studio alone + direct_delta (shadelab.brdf's lambert)."""
    probing.assert_point_lights_added_exactly("sg_lighting")


def test_refuses_what_it_does_not_serve():
    """Rect lights (by area_light_reason's words), other models by name, no environment."""
    rect = probe_scene("rect_ground")
    assert "rect light" in technique("sg_lighting").supports(rect)
    assert "cook_torrance" in technique("sg_lighting").supports(probe_scene("glossy_teapot_sky"))
    assert technique("sg_lighting").supports(probe_scene("ggx_spheres_sky")) is None


def test_float32_and_float64_agree(ggx_studio):
    """The same state shades a float32 and a float64 G-buffer alike (relative 1e-5): the GGX sphere in
    the studio (diffuse and glossy terms), at the defaults, nnls with Hill's fit, and 48 lobes with the
    cosine as one SG."""
    scene, g32, _ = ggx_studio
    g64 = sl.rasterize(scene, *PROBE_SIZE, dtype=F64)
    for params in ({}, {"fit": "nnls", "cosine": "hill"}, {"lobes": 48, "cosine": "sg"}):
        tech = technique("sg_lighting", **params)
        state = tech.prepare(scene)
        a, b = tech.shade(g32, scene, state), tech.shade(g64, scene, state)
        assert a.dtype == torch.float32 and b.dtype == F64
        torch.testing.assert_close(a.double(), b, rtol=1e-5, atol=1e-6 * float(b.abs().max()))


def _ggx_inputs(n, dtype, seed=4):
    gen = torch.Generator().manual_seed(seed)
    normals = torch.nn.functional.normalize(torch.randn(n, 3, generator=gen, dtype=F64), dim=-1)
    views = torch.nn.functional.normalize(torch.randn(n, 3, generator=gen, dtype=F64), dim=-1)
    views = torch.where(((normals * views).sum(-1) < 0)[:, None], -views, views)     # the front hemisphere
    alpha = torch.rand(n, generator=gen, dtype=F64) * 0.9 + 0.02
    ks, f0 = torch.rand(n, 3, generator=gen, dtype=F64), torch.rand(n, 3, generator=gen, dtype=F64)
    return [a.to(dtype) for a in (normals, views, alpha, ks, f0)]


@pytest.mark.parametrize("lobes,sharpness", [(12, 6.0), (48, 24.0), (6, 200.0)])
def test_the_fused_ggx_lobe_is_the_warped_inner_product(lobes, sharpness):
    """ggx_block (the shading kernel's [b, K] form of the inner products) against
    shadelab.lighting.sg.ggx_specular ([b, K, 3] products of SGs): float64 to 1e-12; in float32 both are
    compared with float64 evaluated at the same (float32) inputs, whose n.v near 0 and sharp lobes make
    the last digits arbitrary: the fused form's RMS error is within 2x of the reference function's own
    float32 one and its largest error within 10x (a wrong term would be orders of magnitude off)."""
    axes = SG.fibonacci_axes(lobes)
    amps = torch.rand(lobes, 3, generator=torch.Generator().manual_seed(lobes), dtype=F64) * 4 - 1
    args64 = _ggx_inputs(3000, F64)
    want = SG.ggx_specular(*args64, axes, sharpness, amps)
    got = T.ggx_block(*args64, axes, sharpness, amps)
    scale = float(want.abs().max())
    assert float((got - want).abs().max()) <= 1e-12 * scale
    args32 = _ggx_inputs(3000, torch.float32)
    got32 = T.ggx_block(*args32, axes, sharpness, amps)
    ref32 = SG.ggx_specular(*args32, axes, sharpness, amps)
    exact = SG.ggx_specular(*[a.double() for a in args32], axes, sharpness, amps)
    assert got32.dtype == torch.float32
    e_fused, e_ref = (got32.double() - exact).abs(), (ref32.double() - exact).abs()
    assert float(e_fused.pow(2).mean().sqrt()) <= 2.0 * float(e_ref.pow(2).mean().sqrt()) + 1e-9 * scale
    assert float(e_fused.max()) <= 10.0 * float(e_ref.max()) + 1e-9 * scale
    assert float(e_fused.max()) <= 1e-5 * scale


@pytest.mark.parametrize("dtype", [torch.float32, F64])
def test_the_blocked_irradiance_reads_the_table_as_sg_irradiance(dtype):
    tech = technique("sg_lighting")
    state = tech.precompute(None)                                    # the layout reads nothing
    state["amplitudes"] = torch.rand(state["lobes"], 3, generator=torch.Generator().manual_seed(2), dtype=F64)
    n = _ggx_inputs(2000, dtype)[0]
    assert torch.equal(T.irradiance_block(state, n), T.irradiance(state, n))
