"""banks_env (survey §7.3.6, Eq. 32): exact limit, convergence, the leak, stress inputs, the tangent's anisotropy."""

import copy
import math

import pytest
import torch

import shadelab as sl
from shadelab.brdf import banks_normalization
from shadelab.reference.renderer import render_reference
from techniques import _envfit as EF
from techniques.common import environment_of, pixel_frame
from techniques.registry import technique
from tests.techniques import probing

STUDIO = {"type": "studio", "resolution": [128, 64], "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}
SCENE = {"objects": [{"geometry": {"type": "torus", "subdivisions": 2, "major_radius": 0.6, "minor_radius": 0.25},
                      "transform": {"rotate_deg": [55, 0, 15]},
                      "material": {"type": "banks", "kd": [0.2, 0.12, 0.06], "ks": [0.6, 0.6, 0.6], "exponent": 20}}],
         "lights": [{"type": "environment", "map": STUDIO}],
         "cameras": [{"position": [0, 0.8, 2.6]}, {"position": [-2.2, 0.6, 1.2]}],
         "shadows": False}


def _scene(**changes):
    spec = copy.deepcopy(SCENE)
    spec.update(changes)
    return sl.load_scene(spec)


def _oracle(scene, gb):
    """Eq. 32 by per-pixel quadrature (no map): [N, 3] front + behind, and the split."""
    px = gb.pixels()
    fr = pixel_frame(px)
    mat = scene.objects[0].material
    s = EF.banks_eq32_split(environment_of(scene), fr.t, px.view, fr.n, float(mat.params["exponent"][0]),
                            mat.params["kd"], mat.params["ks"])
    return s


def _rel(x, y):
    return float(((x - y) ** 2 / (y * y + 0.01)).mean())


def test_constant_environment_closed_form():
    """Under a constant L0, Eq. 32 does not depend on t: k_s c_N 2 pi int cos(a_l + a_v - pi)_+^N
    sin a_l da_l + k_d pi L0 (int sqrt(1 - (l.t)^2) dl = pi^2). The map must reproduce it."""
    L0, n = 1.5, 20.0
    scene = _scene(lights=[{"type": "environment", "map": {"type": "constant", "radiance": [L0] * 3,
                                                           "resolution": [64, 32]}}])
    gb = sl.rasterize(scene, 32, 24)
    tech = technique("banks_env", resolution=16)
    img = tech.shade(gb, scene, tech.precompute(scene))
    px = gb.pixels()
    fr = pixel_frame(px)
    av = torch.acos((fr.t * px.view).sum(-1).double().clamp(-1, 1))
    al = torch.linspace(0, math.pi, 20001, dtype=torch.float64)
    integrand = torch.cos(al[None, :] + av[:, None] - math.pi).clamp(min=0) ** n * torch.sin(al)[None, :]
    m = 2 * math.pi * torch.trapezoid(integrand, al, dim=1)
    cn = float(banks_normalization(torch.tensor([n], dtype=torch.float64))[0])
    kd = torch.tensor([0.2, 0.12, 0.06], dtype=torch.float64)
    want = 0.6 * cn * L0 * m[:, None] + kd * math.pi * L0
    got = img[gb.mask].double()
    rel = ((got - want).abs() / want)
    # measured at R = 8: 1.75 % max (linear interpolation between 9 slices); at R = 16: see the bound
    assert rel.max() < 0.01, float(rel.max())


def test_converges_to_eq32_along_resolution():
    """Nested refinement (resolution doubles, slices R + 1 nest): the error against Eq. 32 itself
    (per-pixel quadrature, noise-free) falls at every step."""
    scene = _scene()
    gb = sl.rasterize(scene, 32, 24)
    want = _oracle(scene, gb)
    y = (want["front"] + want["behind"]).float()
    errs = []
    for res in (4, 8, 16):
        tech = technique("banks_env", resolution=res)
        errs.append(_rel(tech.shade(gb, scene, tech.precompute(scene))[gb.mask], y))
    assert errs[1] < errs[0] and errs[2] < errs[1], errs
    assert errs[2] < 0.005, errs       # measured 6.0e-2, 1.5e-2, 1.5e-3 at R = 4, 8, 16: margin ~3x


def test_error_against_reference_and_the_leak():
    """Against the unshadowed reference the error is the dropped (n.l) weight and the light from
    behind, not the maps: the technique matches Eq. 32 (above) but is far too bright. Measured here:
    relMSE 5.6 against the reference, the leak (n.l < 0 part) 37 % of the image, the image 2.7x the
    reference's mean; bound the relMSE at about twice the measured value, and check the
    decomposition: image ~ front + behind, reference ~ front weighted by n.l."""
    scene = _scene()
    gb = sl.rasterize(scene, 32, 24)
    ref = render_reference(scene, gb, spp=128, seed=0)
    fg = gb.mask
    tech = technique("banks_env", resolution=8)
    img = tech.shade(gb, scene, tech.precompute(scene))[fg]
    y = ref.radiance[fg]
    noise = float((ref.variance[fg] / (y * y + 0.01)).mean())
    err = _rel(img, y) - noise
    assert err < 12.0, err
    split = _oracle(scene, gb)
    leak = float(split["behind"].sum() / (split["front"] + split["behind"]).sum())
    assert 0.05 < leak < 0.6, leak
    assert float(img.mean()) > 1.5 * float(y.mean())                        # far too bright
    # the unshadowed truth by quadrature agrees with the reference (same BRDF, same hemisphere)
    truth = split["front_cos"].float()
    assert abs(float(truth.mean() / y.mean()) - 1) < 0.05


@pytest.mark.parametrize("exponent,scale", [(1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)])
def test_stress_inputs_stay_finite_and_dtypes_agree(exponent, scale):
    """Grazing views, tangent parallel to the normal (sphere poles: the tangent degenerates), extreme
    exponents and radiance scales; float32 agrees with float64."""
    spec = copy.deepcopy(SCENE)
    spec["objects"] = [{"geometry": {"type": "sphere", "subdivisions": 2, "radius": 0.8},
                        "material": {"type": "banks", "kd": 0.3, "ks": 0.6, "exponent": exponent}}]
    spec["lights"] = [{"type": "environment", "map": STUDIO, "scale": scale}]
    spec["cameras"] = [{"position": [0, 3.0, 0.01], "up": [0, 0, -1]}, {"position": [0, 0, 3]}]
    scene = sl.load_scene(spec)
    probing.assert_precisions_agree(technique("banks_env", resolution=4), scene, (24, 18), rtol=1e-4, atol=1e-6 * scale)


@pytest.mark.slow
def test_full_resolution_range_against_eq32():
    scene = _scene()
    gb = sl.rasterize(scene, 48, 36)
    want = _oracle(scene, gb)
    y = (want["front"] + want["behind"]).float()
    errs = []
    for res in (4, 8, 16, 32):
        tech = technique("banks_env", resolution=res)
        errs.append(_rel(tech.shade(gb, scene, tech.precompute(scene))[gb.mask], y))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs


def test_anisotropy_follows_the_g_buffer_tangent():
    """Certain anisotropic (Figure 11): the map is indexed by the tangent, so it agrees with Eq. 32 for
    the torus's own fibres and not for fibres turned 90 degrees about the normal (b in place of t)."""
    scene = _scene()
    gb = sl.rasterize(scene, 32, 24)
    tech = technique("banks_env", resolution=16)
    img = tech.shade(gb, scene, tech.precompute(scene))[gb.mask]
    own = _oracle(scene, gb)
    px = gb.pixels()
    fr = pixel_frame(px)
    mat = scene.objects[0].material
    turned = EF.banks_eq32_split(environment_of(scene), fr.b, px.view, fr.n, float(mat.params["exponent"][0]),
                                 mat.params["kd"], mat.params["ks"])
    e_own = _rel(img, (own["front"] + own["behind"]).float())
    e_turned = _rel(img, (turned["front"] + turned["behind"]).float())
    assert e_own < 0.005 and e_turned > 20 * e_own, (e_own, e_turned)   # measured 1.5e-3 and 2.31


# ------------------------------------------------------------------------------ blocks (issue 14)

@pytest.mark.parametrize("param", ["latlong", "cube", "sphere", "paraboloid"])
def test_two_slice_lookup_equals_the_full_lookup_and_lerp(param):
    """:func:`techniques._envspec.lookup_slices` (8 taps of the two slices a point reads) against the
    full bilinear lookup of all K slices followed by :func:`techniques._envfit.lerp_nodes`, at slice
    coordinates from 0 to K - 1 inclusive (both ends) and at random world directions: on float32 inputs
    the two-slice read filters in float32 and the full lookup in float64, so they agree to float32
    rounding of values in [0, 1] (a few ulps of 1, 1e-6)."""
    from techniques import _envspec as PF

    g = torch.Generator().manual_seed(5)
    K = 5
    shape = PF.texel_directions(param, 6).shape[:-1]
    image = torch.rand(*shape, K * 3, generator=g)
    dirs = torch.randn(300, 3, generator=g)
    x = torch.rand(300, generator=g) * (K - 1)
    x[:3] = torch.tensor([0.0, K - 1.0, 2.0])
    want = EF.lerp_nodes(PF.lookup(param, image, dirs).reshape(300, K, 3), x)
    got = PF.lookup_slices(param, image, dirs, x)
    assert got.dtype == torch.float32 and got.shape == (300, 3)
    assert torch.allclose(got, want, rtol=0, atol=1e-6), float((got - want).abs().max())
