"""sh_irradiance (§7.4.1 [65], Eq. 38-40): SH irradiance, its quadratic form, windows, and the reaction
to a new environment. The shared checks (probes, refusals, extremes, B = 1 against B > 1, unread
parts) are test_protocol.py's."""

import copy
import itertools
import math

import pytest
import torch

import shadelab as sl
from metrics import relmse
from shadelab.lighting import sh
from shadelab.lighting.sh import irradiance_from_sh
from shadelab.reference.renderer import render_reference
from techniques import _envspec as P
from techniques import sh_irradiance as T
from techniques.common import environment_of
from techniques.registry import technique
from tests.conftest import sidak_z
from tests.techniques import probing
from tests.techniques.probing import pixel_normals, probe_scene
from tests.techniques.conftest import PROBE_SIZE, PROBES, SKY, STUDIO

F64 = torch.float64
SUN = [0.5265, 0.5736, 0.6275]        # SKY's sun (elevation 35, azimuth 40), world = map frame




def _E(scene, gb, **params):
    tech = technique("sh_irradiance", **params)
    state = tech.prepare(scene)
    return T.irradiance(state, pixel_normals(gb)), state


def _anti_sun_sky():
    """The Lambertian sphere under SKY, seen from the side away from the sun (where the truncated
    expansion of the sun's delta-like lobe rings below zero) and from below."""
    return probe_scene("lambert_sphere_sky",
                  cameras=[{"position": [-3 * a for a in SUN], "fov_deg": 40},
                           {"position": [-2.0, -2.0, -0.5], "fov_deg": 40}])


@pytest.fixture(scope="module")
def studio():
    """Studio probe (float64 G-buffer) and the brute-force irradiance at its pixels' normals: the full
    sum over the 64x32 map's nodes with its exact bilinear weights (techniques._envspec's oracle;
    against its cube-32 prefilter it differs by a relative squared 4e-6)."""
    scene = probe_scene("lambert_sphere_studio")
    gb = sl.rasterize(scene, *PROBE_SIZE, dtype=F64)
    bf = P.prefilter_bruteforce(environment_of(scene), pixel_normals(gb), P.cosine_kernel())
    return scene, gb, bf


def test_constant_environment_gives_kd_times_L():
    """Analytic: E = pi L under a constant map (only c_00 is non-zero), so L_o = k_d L; float64 to
    1e-12, the float32 image to float32 rounding."""
    scene = probe_scene("lambert_sphere_studio",
                   lights=[{"type": "environment", "map": {"type": "constant", "radiance": [0.5, 1.0, 2.0],
                                                           "resolution": [64, 32]}}])
    kd_L = torch.tensor([0.7, 0.6, 0.5], dtype=F64) * torch.tensor([0.5, 1.0, 2.0], dtype=F64)
    gb, gb32 = sl.rasterize(scene, 32, 24, dtype=F64), sl.rasterize(scene, 32, 24)
    for bands in (1, 3, 5):
        tech = technique("sh_irradiance", bands=bands)
        state = tech.prepare(scene)
        img = tech.shade(gb, scene, state)
        torch.testing.assert_close(img[gb.mask], kd_L.expand(int(gb.mask.sum()), 3), atol=1e-12, rtol=1e-12)
        img32 = tech.shade(gb32, scene, state)
        assert float((img32[gb.mask].double() / kd_L - 1).abs().max()) < 1e-6, bands
        assert (img32[~gb.mask] == 0).all()


def test_a_band_limited_environment_is_exact():
    """A random 3-band field (sh_random, bands 3) is lit exactly by 3 bands: E = irradiance_from_sh of
    its own coefficients. The technique projects the map's bilinear reading (what the reference sees),
    which differs from the field by the interpolation error, O(h^2): max relative error of E at the
    sphere's normals measured 1.8e-3, 1.1e-4, 6.8e-6 at 64x32, 256x128, 1024x512 (a factor 16 per 4x).
    Asserted: < 2e-5 at 1024x512 and at least 8x smaller per 4x resolution."""
    errs = []
    for res in ([64, 32], [256, 128], [1024, 512]):
        spec = PROBES["lambert_sphere_sh_random"]()
        spec["lights"][0]["map"]["resolution"] = res
        scene = sl.load_scene(spec)
        gb = sl.rasterize(scene, 40, 32, dtype=F64)
        E, _ = _E(scene, gb)
        exact = irradiance_from_sh(environment_of(scene).sh_coeffs.double(), pixel_normals(gb))
        errs.append(float(((E - exact).abs() / exact.abs()).max()))
    assert errs[-1] < 2e-5, errs
    assert all(b < a / 8 for a, b in itertools.pairwise(errs)), errs


def test_quadratic_form_equals_the_zonal_evaluation(studio):
    """The 3-band kernel's n^T M n (this module's axes) is the general sum e_i Y_i(n) to 1e-12 (float64),
    at the probe's normals and at random ones, for every window; and with no window both are
    shadelab.lighting.sh.irradiance_from_sh of the projected radiance."""
    scene, gb, _ = studio
    g = torch.Generator().manual_seed(0)
    rnd = torch.randn(2000, 3, generator=g, dtype=F64)
    for n in (pixel_normals(gb), rnd / rnd.norm(dim=1, keepdim=True)):
        for window in T.WINDOWS:
            state = technique("sh_irradiance", bands=3, window=window).prepare(_anti_sun_sky())
            q = T.irradiance_quadratic(state["M"], n)
            z = T.irradiance_zonal(state["coeffs"], n)
            torch.testing.assert_close(q, z, atol=1e-12, rtol=0)
        state = technique("sh_irradiance", bands=3).prepare(scene)
        torch.testing.assert_close(T.irradiance(state, n), irradiance_from_sh(state["L"], n), atol=1e-12, rtol=0)
    # M is symmetric, one per channel
    assert state["M"].shape == (3, 4, 4) and torch.equal(state["M"], state["M"].transpose(1, 2))


def test_converges_along_bands_to_the_brute_force_irradiance(studio):
    """Studio probe: relative squared error of E against the brute-force irradiance, bands 1..5, measured
    1.49e-1, 1.98e-2, 1.97e-3, 1.97e-3, 2.35e-4 (4 bands equal 3: A^_3 = 0). Asserted: never worse,
    bands 4 = bands 3 to rounding, 3 bands < 4e-3 (2x margin), 5 bands 100x better than 1."""
    scene, gb, bf = studio
    errs, E = [], {}
    for b in range(1, 6):
        E[b], _ = _E(scene, gb, bands=b)
        errs.append(float(((E[b] - bf) ** 2).mean() / (bf ** 2).mean()))
    assert all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(errs)), errs
    torch.testing.assert_close(E[4], E[3], atol=1e-12, rtol=0)
    assert errs[2] < 4e-3, errs
    assert errs[4] < errs[0] / 100, errs


def test_windowing_removes_the_negative_irradiance_of_the_sun():
    """The sun makes the truncated E negative away from it (a delta's 9-term E is 0.094 + 0.5 t +
    0.469 t^2 times its power, < 0 for t = n.s in (-0.82, -0.24)). On the anti-sun views of the sky
    sphere measured negative fractions: 2 bands 0.258, 3 bands 0.0289, 5 bands 0.0062 unwindowed, 0 with
    hann, lanczos and sloan (lambda 2.2e-2, 5.9e-3, 4.0e-3). Asserted: 3 bands > 1 %, 0 with every
    window, and the image keeps the negative values (nothing is clamped)."""
    scene = _anti_sun_sky()
    gb = sl.rasterize(scene, *PROBE_SIZE)
    frac = {}
    for bands in (2, 3, 5):
        for window in T.WINDOWS:
            state = technique("sh_irradiance", bands=bands, window=window).prepare(scene)
            frac[bands, window] = T.negative_fraction(state, gb)
    assert frac[3, "none"] > 0.01 and frac[2, "none"] > frac[3, "none"] > frac[5, "none"] > 0, frac
    assert all(frac[b, w] == 0 for b in (2, 3, 5) for w in ("hann", "lanczos", "sloan")), frac
    tech = technique("sh_irradiance")
    img = tech.shade(gb, scene, tech.prepare(scene))
    assert float(img[gb.mask].min()) < 0


def test_negative_fraction_follows_the_closed_form():
    """One bright texel (a near-delta of direction s): the 3-band E is proportional to f(t) = 3/32 +
    t/2 + 15/32 t^2, t = n.s. Every anti-sun pixel with |f(t)| > 0.002 (the texel's bilinear tent blurs
    the rest) has the sign of f, and negative_fraction counts the negative ones."""
    s = torch.tensor(SUN, dtype=F64)
    scene = probe_scene("lambert_sphere_sky",
                   lights=[{"type": "environment", "map": {"type": "texel", "direction": SUN,
                                                           "radiance": [1000.0, 1000.0, 1000.0],
                                                           "resolution": [256, 128]}}],
                   cameras=[{"position": [-3 * a for a in SUN], "fov_deg": 40}])
    gb = sl.rasterize(scene, *PROBE_SIZE, dtype=F64)
    E, state = _E(scene, gb)
    n = pixel_normals(gb)
    t = n @ s
    f = 3 / 32 + t / 2 + 15 / 32 * t * t
    clear = f.abs() > 0.002
    assert int(clear.sum()) > 0.8 * t.numel()
    assert torch.equal((E[clear] < 0).all(-1), f[clear] < 0)
    neg = (E < 0).any(-1)
    assert T.negative_fraction(state, gb) == pytest.approx(float(neg.double().mean()))
    assert 0.2 < T.negative_fraction(state, gb) < 0.8


def test_sloan_picks_the_smallest_window_that_removes_the_negative_values():
    """sloan's lambda: at lambda the windowed E is >= 0 everywhere (checked at 20000 random directions,
    beyond the grid it searched, to -1e-9 of E's mean), at 0.99 lambda it is negative somewhere (on a
    200 x 400 grid); where E is already >= 0 (the studio) lambda is 0 and the coefficients are unchanged."""
    e = technique("sh_irradiance", bands=3).prepare(_anti_sun_sky())["coeffs"]
    lam = T.sloan_lambda(e)
    assert lam > 0
    g = torch.Generator().manual_seed(1)
    d = torch.randn(20000, 3, generator=g, dtype=F64)
    d = d / d.norm(dim=1, keepdim=True)
    band = torch.tensor([0, 1, 1, 1, 2, 2, 2, 2, 2])
    at = T.irradiance_zonal(e * T.window_coeffs("sloan", 3, lam)[band][:, None], d)
    assert float(at.min()) >= -1e-9 * float(at.mean()), float(at.min())
    fine = sh.sphere_quadrature(200, 400)[0]
    below = T.irradiance_zonal(e * T.window_coeffs("sloan", 3, 0.99 * lam)[band][:, None], fine)
    assert float(below.min()) < 0
    state = technique("sh_irradiance", window="sloan").prepare(probe_scene("lambert_sphere_studio"))
    assert state["lambda"] == 0.0
    torch.testing.assert_close(state["coeffs"], technique("sh_irradiance").prepare(
        probe_scene("lambert_sphere_studio"))["coeffs"], atol=0, rtol=0)


def test_windows_are_defined_as_documented():
    assert T.window_coeffs("none", 3).tolist() == [1.0, 1.0, 1.0]
    torch.testing.assert_close(T.window_coeffs("hann", 3), torch.tensor([1.0, 0.75, 0.25], dtype=F64))
    torch.testing.assert_close(T.window_coeffs("lanczos", 3),
                               torch.tensor([1.0, math.sin(math.pi / 3) / (math.pi / 3),
                                             math.sin(2 * math.pi / 3) / (2 * math.pi / 3)], dtype=F64))
    torch.testing.assert_close(T.window_coeffs("sloan", 3, 0.5), torch.tensor([1.0, 1 / 3, 1 / 19], dtype=F64))


@pytest.mark.parametrize("change", ["rotated", "swapped"])
def test_a_new_environment_reruns_the_reaction_alone(change):
    """Turning the studio 40 degrees, or swapping it for the sky: precompute_inputs (and the precompute
    itself) unchanged, react_inputs and the reaction's coefficients changed, and the old precompute's
    reaction shades the new scene exactly as a fresh prepare (bit for bit), and so matches the new
    scene's reference as well (rotated: the same relMSE, and per pixel within the reference's noise at
    5 bands, z-test, Sidak 1 %, t with 7 dof)."""
    old = probe_scene("lambert_sphere_studio")
    env = ({"type": "environment", "map": copy.deepcopy(STUDIO), "rotate_deg": 40} if change == "rotated"
           else {"type": "environment", "map": copy.deepcopy(SKY)})
    new = probe_scene("lambert_sphere_studio", lights=[env])
    tech = technique("sh_irradiance", bands=5)
    assert tech.precompute_inputs(new) == tech.precompute_inputs(old)
    assert tech.react_inputs(new) != tech.react_inputs(old)
    pre = tech.precompute(old)
    for k, v in tech.precompute(new).items():
        assert torch.equal(v, pre[k]) if isinstance(v, torch.Tensor) else v == pre[k], k
    reacted, fresh = tech.react(new, pre), tech.prepare(new)
    assert not torch.allclose(reacted["coeffs"], tech.prepare(old)["coeffs"])
    gb = sl.rasterize(new, 32, 24)
    img, img_fresh = tech.shade(gb, new, reacted), tech.shade(gb, new, fresh)
    assert torch.equal(img, img_fresh)
    if change == "swapped":             # (the same image: the reference check below is the rotated one's)
        return
    ref = render_reference(new, gb, spp=64)
    assert relmse(img, ref.radiance, gb.mask, ref.variance) == relmse(img_fresh, ref.radiance, gb.mask, ref.variance)
    fg = gb.mask
    z = (img[fg] - ref.radiance[fg]).abs() / ref.variance[fg].sqrt().clamp_min(1e-12)
    assert float(z.max()) < sidak_z(0.01, z.numel(), df=ref.replicas - 1)


def test_point_lights_are_added_exactly():
    """The studio plus a point light = the studio alone + direct_delta (shadelab.brdf's lambert)."""
    probing.assert_point_lights_added_exactly("sh_irradiance")


@pytest.mark.parametrize("params", [{"bands": 3}, {"bands": 5}, {"bands": 3, "window": "sloan"}])
def test_float32_and_float64_agree(params):
    """The same state shades a float32 and a float64 G-buffer alike (relative 1e-5); textured k_d."""
    scene = probe_scene("textured_lambert_sphere_studio")
    tech = technique("sh_irradiance", **params)
    state = tech.prepare(scene)
    a = tech.shade(sl.rasterize(scene, *PROBE_SIZE), scene, state)
    b = tech.shade(sl.rasterize(scene, *PROBE_SIZE, dtype=F64), scene, state)
    assert a.dtype == torch.float32 and b.dtype == F64
    torch.testing.assert_close(a.double(), b, rtol=1e-5, atol=1e-6 * float(b.abs().max()))
