"""env_diffuse (§7.3.2, Eq. 18): the brute-force irradiance map, looked up by the normal."""

import copy
from pathlib import Path

import pytest
import torch

import shadelab as sl
from shadelab.lighting.lights import scene_lights
from shadelab.reference.renderer import render_reference
from shadelab.lighting.sh import irradiance_from_sh
from techniques import _envspec as P
from techniques.common import pixel_frame
from techniques.registry import technique

from tests.conftest import sidak_z

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
W, H = 40, 30
SPP = 256


def _load(name):
    return sl.load_scene(SCENES / f"{name}.yaml")


def _relmse_minus_noise(img, ref, mask):
    x, y = img[mask].double(), ref.radiance[mask].double()
    w = 1.0 / (y * y + 0.01)
    noise = float((ref.variance[mask].double() * w).mean())
    return float(((x - y) ** 2 * w).mean()) - noise, noise


def _shade(scene, gb, **params):
    tech = technique("env_diffuse", **params)
    return tech.shade(gb, scene, tech.precompute(scene))


@pytest.fixture(scope="module")
def studio():
    scene = _load("env_diffuse_sphere_studio")
    gb = sl.rasterize(scene, W, H)
    return scene, gb, render_reference(scene, gb, spp=SPP)


def test_constant_environment_gives_kd_times_L():
    """Analytic: E = pi L under a constant map, so L_o = k_d L exactly; the only error is the source
    rule's midpoint sum (<= 2e-4, test_envspec); bound 1e-3. The reference agrees per pixel
    (z-test, Sidak at 1 %, Student t with replicas - 1 dof)."""
    spec = copy.deepcopy(_load("env_diffuse_sphere_studio").spec)
    spec["lights"] = [{"type": "environment", "map": {"type": "constant", "radiance": [0.5, 1.0, 2.0]}}]
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    img = _shade(scene, gb, resolution=8)
    kd = torch.tensor([0.7, 0.6, 0.5]) * torch.tensor([0.5, 1.0, 2.0])
    fg = gb.mask
    assert ((img[fg] / kd - 1).abs()).max() < 1e-3
    assert (img[~fg] == 0).all()
    ref = render_reference(scene, gb, spp=64)
    z = (img[fg] - ref.radiance[fg]).abs() / ref.variance[fg].sqrt().clamp_min(1e-12)
    assert float(z.max()) < sidak_z(0.01, z.numel(), df=ref.replicas - 1)


def test_converges_to_the_sh_closed_form():
    """Analytic: under an exactly band-limited (3-band SH) field, E(n) = sum A_l L_lm Y_lm(n)
    (shadelab.lighting.sh.irradiance_from_sh). Relative squared error of E at the pixels' normals, measured
    R = 2 .. 64: 2.5e-3, 2.2e-4, 2.4e-5, 2.5e-6, 3.4e-7, 1.0e-7 (floor 6e-8: the map's bilinear
    reading of the point-sampled field); doubling never worse, bound 1e-6 at R = 32 (3x margin)."""
    scene = _load("env_diffuse_bumpy_sh")
    env = scene_lights(scene)[0].envmap
    gb = sl.rasterize(scene, W, H)
    n = pixel_frame(gb.pixels()).n.double()
    exact = irradiance_from_sh(env.sh_coeffs.double(), n)
    errs = []
    for r in (2, 4, 8, 16, 32):
        tech = technique("env_diffuse", resolution=r)
        st = tech.precompute(scene)
        e = P.lookup(st["param"], st["irradiance"], n).double()
        errs.append(float(((e - exact) ** 2).mean() / (exact ** 2).mean()))
    assert all(b <= a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-6, errs


def test_error_bound_and_z_test_against_the_reference(studio):
    """Studio sphere, cube R = 16: relMSE minus the reference's noise measured 4.8e-5 (48x36, noise
    7e-4); bound 5e-4, a 10x margin (the noise subtraction itself fluctuates by ~1e-4 at this spp).
    Per pixel the technique is inside the reference's noise (z-test, Sidak 1 %, t with 7 dof)."""
    scene, gb, ref = studio
    img = _shade(scene, gb, resolution=16)
    err, noise = _relmse_minus_noise(img, ref, gb.mask)
    assert err < 5e-4, (err, noise)
    fg = gb.mask
    z = (img[fg] - ref.radiance[fg]).abs() / ref.variance[fg].sqrt().clamp_min(1e-12)
    assert float(z.max()) < sidak_z(0.01, z.numel(), df=ref.replicas - 1)


def test_converges_with_resolution_against_the_reference(studio):
    """Doubling R is never worse beyond the reference's noise, and R = 2 is strictly worse than
    R = 32 by far more than it (measured 1.9e-2, 2.2e-3, 2.9e-4, 4.8e-5, 2.2e-5 above noise 7e-4)."""
    scene, gb, ref = studio
    out = [_relmse_minus_noise(_shade(scene, gb, resolution=r), ref, gb.mask) for r in (2, 4, 8, 16, 32)]
    errs, noise = [e for e, _ in out], out[0][1]
    assert all(b <= a + noise for a, b in zip(errs, errs[1:])), errs
    assert errs[0] - errs[-1] > 10 * noise, errs


def test_float32_and_float64_agree(studio):
    scene, gb, _ = studio
    for param in P.PARAMETERIZATIONS:
        tech = technique("env_diffuse", resolution=8, parameterization=param)
        state = tech.precompute(scene)
        a = tech.shade(gb, scene, state)
        b = tech.shade(sl.rasterize(scene, W, H, dtype=torch.float64), scene, state)
        assert b.dtype == torch.float64
        assert torch.allclose(a.double(), b, rtol=1e-4, atol=1e-6), param


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_stress_inputs_stay_finite(scale):
    """Radiance 1e-6 .. 1e6, a coarse sphere (interpolated normals facing away at the rim), a ground
    plane seen at grazing incidence, plus a point light at the plane's level (n.l = 0)."""
    spec = copy.deepcopy(_load("env_diffuse_sphere_studio").spec)
    spec["objects"] = [dict(spec["objects"][0], geometry={"type": "sphere", "radius": 0.8, "subdivisions": 1}),
                       {"geometry": {"type": "plane", "size": 6}, "transform": {"translate": [0, -0.8, 0]},
                        "material": {"type": "lambert", "kd": 0.5}}]
    spec["lights"] = [{"type": "environment", "map": {"type": "sh_random", "bands": 3, "seed": 1}, "scale": scale},
                      {"type": "point", "position": [0, -0.8, 2.0], "intensity": [scale] * 3}]
    spec["cameras"] = [{"position": [0, -0.79, 3.0], "look_at": [0, -0.8, 0]}, {"position": [0, 0.2, 2.5]}]
    scene = sl.load_scene(spec)
    for param in P.PARAMETERIZATIONS:
        img = _shade(scene, sl.rasterize(scene, 32, 24), resolution=4, parameterization=param)
        assert torch.isfinite(img).all() and (img >= 0).all()


def test_the_shadowed_torus_shows_the_missing_occlusion():
    """No self-shadowing: on the torus with shadows the inner ring is darker in the reference. Measured
    (48x36, R = 16, 256 spp) relMSE - noise 1.5e-2 shadowed against 1e-5 unshadowed, and the technique is
    brighter (bias +3 %); asserted: 20x larger and a positive bias."""
    errs, bias = {}, {}
    for name in ("env_diffuse_torus_sky", "env_diffuse_torus_sky_shadowed"):
        scene = _load(name)
        gb = sl.rasterize(scene, 32, 24)
        ref = render_reference(scene, gb, spp=128)
        img = _shade(scene, gb, resolution=16)
        errs[name] = _relmse_minus_noise(img, ref, gb.mask)[0]
        bias[name] = float(img[gb.mask].mean() / ref.radiance[gb.mask].mean() - 1)
    assert errs["env_diffuse_torus_sky_shadowed"] > 20 * max(errs["env_diffuse_torus_sky"], 1e-4), errs
    assert bias["env_diffuse_torus_sky_shadowed"] > 0.01, bias


@pytest.mark.slow
@pytest.mark.parametrize("name", ["env_diffuse_sphere_studio", "env_diffuse_torus_sky", "env_diffuse_bumpy_sh"])
@pytest.mark.parametrize("param", P.PARAMETERIZATIONS)
def test_full_resolution_range(name, param):
    """R = 2 .. 64 in every parameterisation against a 1024-spp reference: never worse beyond the
    noise, R = 64 within 3x the noise of the reference."""
    scene = _load(name)
    gb = sl.rasterize(scene, W, H)
    ref = render_reference(scene, gb, spp=1024)
    out = [_relmse_minus_noise(_shade(scene, gb, resolution=r, parameterization=param), ref, gb.mask)
           for r in (2, 4, 8, 16, 32, 64)]
    errs, noise = [e for e, _ in out], out[0][1]
    assert all(b <= a + noise for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 3 * noise, errs


def test_point_lights_are_added_exactly():
    """Delta lights beside the environment are shaded with shadelab.brdf's lambert (direct_delta):
    constant map + point light on the sphere, the z-test against the reference as above."""
    spec = copy.deepcopy(_load("env_diffuse_sphere_studio").spec)
    spec["lights"] = [{"type": "environment", "map": {"type": "constant", "radiance": [0.2, 0.2, 0.2]}},
                      {"type": "point", "position": [1.5, 2.0, 2.0], "intensity": [5.0, 4.0, 3.0]}]
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    img = _shade(scene, gb, resolution=8)
    ref = render_reference(scene, gb, spp=64)
    fg = gb.mask
    z = (img[fg] - ref.radiance[fg]).abs() / ref.variance[fg].sqrt().clamp_min(1e-12)
    assert float(z.max()) < sidak_z(0.01, z.numel(), df=ref.replicas - 1)
