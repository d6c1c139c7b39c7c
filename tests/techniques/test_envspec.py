"""techniques/_envspec: the shared environment prefilter (group envspec).

Constant maps give the constant times the kernel's integral; normalised lobes keep the map's power;
the restricted, downsampled sums converge to the brute-force full sum; the parameterisation helpers
agree with shadelab.lighting.envmap.
"""

import math

import pytest
import torch

from shadelab.lighting.envmap import EnvMap
from techniques import _envspec as P

SKY = {"type": "sky", "sun_elevation_deg": 30, "sun_azimuth_deg": 40, "sun_radius_deg": 4,
       "sun_radiance": [300, 290, 260], "turbidity": 3, "sky_scale": 1.0, "resolution": [128, 64]}


def _dirs(n=400, seed=0):
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g, dtype=torch.float64)
    return d / d.norm(dim=1, keepdim=True)


@pytest.fixture(scope="module")
def sky():
    return EnvMap.from_spec(SKY, rotate_deg=25.0)


@pytest.mark.parametrize("kernel", [P.cosine_kernel(), P.phong_kernel(1), P.phong_kernel(10),
                                    P.phong_kernel(100), pytest.param(P.phong_kernel(1e4), marks=pytest.mark.slow)],
                         ids=lambda k: k.name)
def test_constant_environment_gives_the_kernel_integral(kernel):
    env = EnvMap.from_spec({"type": "constant", "radiance": [1.0, 2.0, 3.0], "resolution": [64, 32]})
    v = P.prefilter(env, _dirs(), kernel)
    expect = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64) * kernel.integral
    # Midpoint rule over source texels small against the lobe (h <= width/8, a cube copy finer than
    # this coarse 64x32 map where the lobe needs it): measured worst 2.2e-4 (phong 100, 1e4: 2.5e-5,
    # cosine 2e-4); 2e-3 leaves a 9x margin.
    assert ((v / expect) - 1).abs().max() < 2e-3


def test_normalised_lobe_preserves_total_power(sky):
    """integral over out of integral L(w) K(out.w) dw = integral L for a kernel with integral 1."""
    power_in = (sky.latlong.double() * sky.integration_weights().double()[..., None]).sum((0, 1))
    for n in (4.0, 16.0):
        img = P.prefilter_map(sky, "cube", 16, P.phong_kernel(n), dtype=torch.float64)
        power_out = (img * P.solid_angles("cube", 16)[..., None]).sum((0, 1, 2))
        # quadrature of a smooth prefiltered map over 16^2 cube texels, plus the source rule's
        # midpoint error; measured <= 3e-4 (n = 4 and 16), bound with a 10x margin
        err = float(((power_out / power_in) - 1).abs().max())
        assert err < 3e-3, (n, err)


def test_converges_to_the_bruteforce_sum(sky):
    d = _dirs(300, 1)
    for kernel in (P.cosine_kernel(), P.phong_kernel(30)):
        bf = P.prefilter_bruteforce(sky, d, kernel)
        errs = []
        for rs in (4, 8, 16, 32):
            src = P.make_source(sky, kernel.width, cube_resolution=rs)
            v = P.prefilter(sky, d, kernel, source=src)
            errs.append(float(((v - bf) ** 2).sum() / (bf ** 2).sum()))
        # nested refinements of the source copy never get worse (a 1e-7 floor: the cube copy's
        # own supersampling), and the ends differ by more than 10x
        assert all(b <= a * 1.05 + 1e-7 for a, b in zip(errs, errs[1:])), errs
        assert errs[-1] < errs[0] / 10, errs
        # the default source rule is within 1e-4 relative squared error (measured 4e-6 / 4e-6)
        v = P.prefilter(sky, d, kernel)
        assert float(((v - bf) ** 2).sum() / (bf ** 2).sum()) < 1e-4


def test_support_restriction_and_pairwise_kernels_change_nothing(sky):
    d = _dirs(200, 2)
    k = P.phong_kernel(60.0, tol=1e-9)
    src = P.make_source(sky, k.width)
    restricted = P.prefilter(sky, d, k, source=src)
    full = P.prefilter(sky, d, k.fn, support_cos=-1.0, source=src)
    pair = P.prefilter(sky, d, lambda o, i: k.fn(o @ i.T), support_cos=k.support_cos, source=src, pairwise=True)
    # the lobe beyond the support holds tol^((N+1)/N) ~ 1e-9 of its power
    assert torch.allclose(restricted, full, rtol=1e-6, atol=1e-6)
    assert torch.allclose(restricted, pair, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("param", P.PARAMETERIZATIONS)
def test_parameterisation_helpers_agree_with_envmap(sky, param):
    r = 16
    dirs = P.texel_directions(param, r)
    assert dirs.shape[:-1] == P.solid_angles(param, r).shape
    assert P.texel_count(param, r) == dirs[..., 0].numel()
    assert abs(float(P.solid_angles(param, r).sum()) - 4 * math.pi) < 1e-9
    # a map holding its own texel directions looks them up again (texels inside the image/disc)
    img = dirs.clone()
    back = P.lookup(param, img, dirs)
    inside = P.solid_angles(param, r) > 0
    if param in ("sphere", "paraboloid"):        # texel centres inside the disc
        c = (torch.arange(r, dtype=torch.float64) + 0.5) / r * 2 - 1
        inside = inside & (c[None, :] ** 2 + c[:, None] ** 2 < 1.0)
    if param == "latlong":                       # pole rows: every node is the pole
        inside[0] = inside[-1] = False
    assert torch.allclose(back[inside], dirs[inside], atol=1e-9)
    # the resampled environment keeps its power (solid-angle-correct filtering)
    res = P.resample(sky, param, 32, 0).double()
    power = (res * P.solid_angles(param, 32)[..., None]).sum(tuple(range(res.dim() - 1)))
    ref = (sky.latlong.double() * sky.integration_weights().double()[..., None]).sum((0, 1))
    assert ((power / ref) - 1).abs().max() < 3e-3        # measured <= 8e-4 (latlong, R = 32)


def test_aliases_and_bad_names():
    assert P.canonical("sphere_map") == "sphere" and P.canonical("dual_paraboloid") == "paraboloid"
    with pytest.raises(ValueError, match="parameterization"):
        P.texel_directions("octahedral", 8)
    with pytest.raises(ValueError, match="exponent"):
        P.phong_kernel(0.0)
