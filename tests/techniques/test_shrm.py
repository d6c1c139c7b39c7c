"""shrm (§7.4.3, Eq. 41-43, [66]): the spherical harmonic reflection map.

What is its own here (the protocol suite covers B = 1 against B > 1, refusals, extremes, the cache
keys of a moved environment): the SH pieces against shadelab.lighting.sh, the constant environment
(exact for Lambert; the view projection of the directional albedo for glossy models), an independent
per-pixel quadrature oracle of the same truncated quantity, convergence along ``bands`` against the
reference, the reaction to a new environment, rotation equivariance, float32 against float64.
"""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
import torch

import shadelab as sl
from shadelab import brdf
from shadelab.brdf.albedo import directional_albedo
from shadelab.lighting import sh
from shadelab.reference.renderer import render_reference
from shadelab.scene import content_hash
from techniques import shrm as S
from techniques.common import pixel_frame
from techniques.registry import technique
from tests.techniques.conftest import COOK_TORRANCE, SCENES, SKY, STUDIO, _sphere

F64 = torch.float64


def _scene(spec):
    return sl.load_scene(spec, base_dir=SCENES)


def _relmse_minus_noise(img, ref, mask):
    x, y = img[mask].double(), ref.radiance[mask].double()
    w = 1.0 / (y * y + 0.01)
    noise = float((ref.variance[mask].double() * w).mean())
    return float(((x - y) ** 2 * w).mean()) - noise, noise


def _frame_about(d):
    """An orthonormal (t, b) about unit ``d`` ``[..., 3]`` (any tangent: the oracle's BRDFs are isotropic)."""
    a = torch.where(d[..., :1].abs() < 0.9, torch.tensor([1.0, 0, 0], dtype=F64), torch.tensor([0, 1.0, 0], dtype=F64))
    t = torch.nn.functional.normalize(torch.cross(a.expand_as(d), d, dim=-1), dim=-1)
    return t, torch.cross(d, t, dim=-1)


def oracle(model, params, light, n, v, P, n_view=24, n_light=64):
    """The SHRM's definition by brute force, per pixel, sharing no code path with the technique (no
    BRDF coefficients, no SH rotation, no projection over r): the exit radiance of the SH-truncated
    lighting ``light`` ``[L^2, 3]`` at the views v'' of a polar grid about the pixel's r (Gauss-Legendre
    in r . v'', uniform in azimuth), each with its own normal n'' = (v'' + r)/|v'' + r|, integrated over
    a world-frame Gauss-Legendre sphere grid of light directions; then projected onto P bands of world
    SH in v'' and evaluated at the pixel's v. ``n``, ``v``: ``[K, 3]`` world. Returns ``[K, 3]``."""
    L = sh.sh_bands(light.shape[0])
    ld, lw = sh.sphere_quadrature(n_light, 2 * n_light)
    Lin = sh.sh_eval(ld, L) @ light
    z, wz = np.polynomial.legendre.leggauss(n_view)
    ct = torch.as_tensor(z, dtype=F64)
    st = (1 - ct ** 2).sqrt()
    ph = (torch.arange(2 * n_view, dtype=F64) + 0.5) * math.pi / n_view
    vw = (torch.as_tensor(wz, dtype=F64)[:, None] * (math.pi / n_view)).expand(-1, 2 * n_view).reshape(-1)
    out = []
    for k in range(n.shape[0]):
        r = 2 * (n[k] @ v[k]) * n[k] - v[k]
        tr, br = _frame_about(r[None])
        vd = (st[:, None, None] * (torch.cos(ph)[None, :, None] * tr + torch.sin(ph)[None, :, None] * br)
              + ct[:, None, None] * r).reshape(-1, 3)
        nn = torch.nn.functional.normalize(vd + r, dim=-1)
        t, b = _frame_about(nn)
        wo_l = torch.stack([(vd * t).sum(-1), (vd * b).sum(-1), (vd * nn).sum(-1)], -1)
        wi_l = torch.stack([ld @ t.T, ld @ b.T, ld @ nn.T], -1)
        Q, V = wi_l.shape[:2]
        f = model.eval(wi_l.reshape(-1, 3), wo_l.repeat(Q, 1), params).reshape(Q, V, 3)
        Bv = torch.einsum("q,qvc,qc->vc", lw, f, Lin)
        bi = torch.einsum("v,vi,vc->ic", vw, sh.sh_eval(vd, P), Bv)
        out.append(sh.sh_eval(v[k], P) @ bi)
    return torch.stack(out)


def _params(spec: dict) -> dict:
    return {k: torch.tensor([v if isinstance(v, list) else [v]], dtype=F64) for k, v in spec.items() if k != "type"}


# ------------------------------------------------------------------------------ the SH pieces

def test_pole_rotation_and_rotation_rows_match_the_sh_module():
    """rotate_about_pole equals sh.rotate by R_y(phi); rotation_rows equals the rows of sh_rotation."""
    torch.manual_seed(0)
    c = torch.randn(36, 3, dtype=F64)
    phi = torch.tensor([0.7, -2.3], dtype=F64)
    g = S.rotate_about_pole(c, phi)
    for k, a in enumerate(phi.tolist()):
        R = torch.tensor([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]], dtype=F64)
        assert torch.allclose(g[k], sh.rotate(c, R), atol=1e-12)
    R = S._rot_x(torch.tensor([0.3, 1.1, 2.9], dtype=F64))
    rows = S.view_rows(7, 3)
    assert torch.allclose(S.rotation_rows(R, 7, rows), sh.sh_rotation(R, 7)[:, rows], atol=1e-12)


# ------------------------------------------------------------------------ constant environment

def _constant(material, radiance=(0.5, 1.0, 2.0)):
    return _scene(_sphere(material, [{"type": "environment", "map": {"type": "constant", "radiance": list(radiance)}}]))


def test_constant_environment_lambert_is_exact():
    """Lambert under a constant map: K integrates to k_d at every (r, v), so every view band beyond
    the first vanishes and L_o = k_d L exactly, at every ``bands``: against k_d and L as stored
    (float32) measured max relative error 1e-13 (float64 G-buffer), bound 1e-9; 1e-5 in float32."""
    scene = _constant({"type": "lambert", "kd": [0.7, 0.6, 0.5]})
    gbs = {dtype: sl.rasterize(scene, 24, 20, dtype=dtype) for dtype in (F64, torch.float32)}
    for bands in (1, 4):
        tech = technique("shrm", bands=bands, lighting_bands=4)
        state = tech.prepare(scene)
        # L as the projection holds it (rounded to float32, the map's dtype)
        want = torch.tensor([0.7, 0.6, 0.5], dtype=F64) * state["light"][0] / math.sqrt(4 * math.pi)
        for dtype, tol in ((F64, 1e-9), (torch.float32, 1e-5)):
            gb = gbs[dtype]
            img = tech.shade(gb, scene, state)
            assert float((img[gb.mask].double() / want - 1).abs().max()) < tol
            assert (img[~gb.mask] == 0).all()


@pytest.mark.parametrize("material, bands, truncation", [
    ({"type": "phong", "kd": 0.2, "ks": 0.6, "exponent": 30.0}, 3, 0.05),
    pytest.param({**COOK_TORRANCE}, 3, 0.03, marks=pytest.mark.slow),
    ({**COOK_TORRANCE}, 4, 0.025),
])
def test_constant_environment_gives_the_projected_albedo(material, bands, truncation):
    """A constant map L: the exit radiance is L a(theta_o), a the directional albedo
    (shadelab.brdf.albedo, an independent lobe-adapted quadrature), a function of theta' = angle(r, v)
    = 2 theta_o alone, so the SHRM must equal the zonal projection of L a(theta'/2) onto the view bands
    p < P (Gauss-Legendre in cos theta'): measured max relative deviation below 2e-4 (phong, P = 3),
    3.2e-4 (CT, P = 4; the two quadratures of the grazing end); bound 1e-3. Against a itself the difference is the view
    truncation: measured max relative 0.036 (phong, P = 3: the lobe's cut by the horizon, which moves
    with the view), 0.021 / 0.017 (CT, P = 3 / 4), over theta_o < 80 degrees (0.072, 0.037, 0.017 over
    all views: the grazing end, where a drops, is worst); bounds 0.05, 0.03, 0.025."""
    model = brdf.get(material["type"])
    params = _params(material)
    L = torch.tensor([0.5, 1.0, 2.0], dtype=F64)
    light = torch.zeros(16, 3, dtype=F64)
    light[0] = L * math.sqrt(4 * math.pi)
    B = S.convert(light, S.brdf_coeffs(model, params, 4, bands), S.reflection_grid(4, bands))
    # the zonal projection of L a(theta'/2)
    z, wz = np.polynomial.legendre.leggauss(64)
    cos_t = torch.as_tensor(z, dtype=F64)
    theta_o = 0.5 * torch.arccos(cos_t)
    wo = torch.stack([torch.sin(theta_o), torch.zeros_like(theta_o), torch.cos(theta_o)], -1)
    a = directional_albedo(model, params, wo) * L
    dirs = torch.stack([torch.zeros_like(cos_t), cos_t, (1 - cos_t ** 2).sqrt()], -1)
    y = sh.sh_eval(dirs, bands)
    coef = torch.einsum("k,ki,kc->ic", torch.as_tensor(wz, dtype=F64) * 2 * math.pi, y, a)
    zonal_only = torch.tensor([float(m == 0) for p in range(bands) for m in range(-p, p + 1)], dtype=F64)
    coef = coef * zonal_only[:, None]                  # a(theta') is zonal: only the m = 0 terms
    # SHRM at views about random r
    torch.manual_seed(3)
    r = torch.nn.functional.normalize(torch.randn(64, 3, dtype=F64), dim=-1)
    t, b = _frame_about(r)
    cos_k = torch.linspace(-0.95, 0.99, 64, dtype=F64)
    phi = torch.rand(64, dtype=F64) * 2 * math.pi
    sk = (1 - cos_k ** 2).sqrt()[:, None]
    v = sk * (torch.cos(phi)[:, None] * t + torch.sin(phi)[:, None] * b) + cos_k[:, None] * r
    got = S.evaluate(B, v, r)
    zonal = sh.sh_eval(torch.stack([torch.zeros_like(cos_k), cos_k, sk[:, 0]], -1), bands) @ coef
    assert float(((got - zonal).abs() / zonal.abs()).max()) < 1e-3
    th = 0.5 * torch.arccos(cos_k)
    a_k = directional_albedo(model, params, torch.stack([torch.sin(th), torch.zeros_like(th), torch.cos(th)], -1)) * L
    keep = th < math.radians(80)
    assert float(((got - a_k).abs() / a_k)[keep].max()) < truncation


# --------------------------------------------------------------------------- the oracle

@pytest.mark.parametrize("material", [
    {"type": "phong", "kd": [0.25, 0.15, 0.1], "ks": [0.6, 0.6, 0.6], "exponent": 30.0},
    pytest.param({**COOK_TORRANCE}, marks=pytest.mark.slow),
])
def test_shade_matches_the_per_pixel_quadrature_oracle(material):
    """End to end on a sphere under the 64x32 sky (pixels through the G-buffer's hemisphere-rule frame):
    the shaded value at 2 pixels against :func:`oracle` (the same SH-truncated lighting, 10 bands, and
    the same view projection, P = 3, by brute-force quadrature, n_view = 16, n_light = 48). The
    difference is the oracle's own quadrature error, which falls as it is refined: on random (n, v)
    with 12 lighting bands, max relative 8.6e-4 / 3.0e-4 / 1.4e-4 (phong N = 30) and 5.0e-4 /
    2.3e-4 / 7.8e-5 (CT) at (n_view, n_light) = (12, 40) / (16, 48) / (24, 64); bound 1e-3."""
    scene = _scene(_sphere(copy.deepcopy(material), [{"type": "environment", "map": copy.deepcopy(SKY)}]))
    gb = sl.rasterize(scene, 16, 12, dtype=F64)
    tech = technique("shrm", bands=3, lighting_bands=10)
    state = tech.prepare(scene)
    img = tech.shade(gb, scene, state)
    px = gb.pixels()
    pick = torch.linspace(0, px.count - 1, 4).long()[1:3]
    n, v = pixel_frame(px).n[pick], px.view[pick]
    got = img[gb.mask][pick]
    want = oracle(brdf.get(material["type"]), _params(material), state["light"], n, v, 3, n_view=16, n_light=48)
    assert float(((got - want).abs() / want.abs()).max()) < 1e-3


# ------------------------------------------------------------------- against the reference

def _bands_errors(spec, spp):
    scene = _scene(spec)
    gb = sl.rasterize(scene, 40, 32)
    ref = render_reference(scene, gb, spp=spp, seed=0)
    errs, noise = [], 0.0
    for P in (1, 2, 3, 4):
        tech = technique("shrm", bands=P)
        e, noise = _relmse_minus_noise(tech.shade(gb, scene, tech.prepare(scene)), ref, gb.mask)
        errs.append(e)
    return errs, noise


def _check_convergence(errs, noise, top):
    for a, b in itertools.pairwise(errs):
        assert b <= a + noise, errs                    # adding a band is never worse beyond the noise
    assert errs[0] - errs[-1] > 10 * noise, errs        # and the ends differ well beyond it
    assert errs[-1] < top, errs


def test_converges_along_bands_on_the_phong_spheres():
    """phong_spheres_sky (Phong N = 30 sphere, N = 100 torus, 64x32 sky), 16 lighting bands, 64 spp:
    relMSE (raw) measured 7.1e-2, 1.90e-2, 1.35e-2, 1.04e-2 for P = 1..4, reference noise 3.8e-3.
    Phong's lobe about r does not move with the view, so what P adds is the lobe's horizon cut
    (grazing pixels); the floor is the 16-band lighting (24 bands: 9.0e-3 at P = 4) and the torus's
    N = 100 lobe. Bounds: each band never worse beyond the noise, P = 1 minus P = 4 > 10x the noise,
    P = 4 minus the noise below 1.5e-2 (measured 6.6e-3)."""
    from tests.techniques.conftest import PROBES
    errs, noise = _bands_errors(PROBES["phong_spheres_sky"](), 64)
    _check_convergence(errs, noise, 1.5e-2)


@pytest.mark.slow
def test_converges_along_bands_on_a_cook_torrance_sphere():
    """A Cook-Torrance sphere (m = 0.3, coloured f0, k_d 0.1) under the sky, 16 lighting bands: relMSE
    (raw) measured 0.190, 0.122, 0.094, 0.083 for P = 1..4 at 64 spp (noise 1.1e-2; minus the noise
    0.179 .. 0.072): the microfacet lobe about r changes shape with the view (Fresnel, G, the
    off-specular peak), and the Lambertian term is a function of n+, so four view bands leave a
    larger error than Phong's. Run at 128 spp (noise about 5.5e-3, so that the ends' difference,
    about 0.107, clears 10x the noise). Bounds as for Phong, P = 4 (minus noise) below 0.09."""
    spec = _sphere(copy.deepcopy(COOK_TORRANCE), [{"type": "environment", "map": copy.deepcopy(SKY)}])
    errs, noise = _bands_errors(spec, 128)
    _check_convergence(errs, noise, 0.09)


# ---------------------------------------------------------------- the reaction to new lighting

def test_a_new_environment_reruns_the_reaction_only():
    """Swapping the sky for the studio map, or turning it: precompute_inputs (the cache key of the BRDF
    coefficients) stay, the old precompute reacting to the new scene shades exactly as a fresh
    prepare does, and the image changes. Lighting turned by any rotation R (its SH coefficients by
    sh.rotate) turns the SHRM: L'(R n, R v) = L(n, v), to rounding (1e-10 of the largest value)."""
    base = _sphere({"type": "blinn_phong", "kd": 0.2, "ks": 0.5, "exponent": 20.0},
                   [{"type": "environment", "map": copy.deepcopy(SKY)}])
    scene = _scene(base)
    tech = technique("shrm", bands=3, lighting_bands=8)
    pre = tech.precompute(scene)
    gb = sl.rasterize(scene, 16, 12, dtype=F64)
    before = tech.shade(gb, scene, tech.react(scene, pre))
    for lights in ([{"type": "environment", "map": copy.deepcopy(STUDIO)}],
                   [{"type": "environment", "map": copy.deepcopy(SKY), "rotate_deg": 75.0}]):
        other = _scene({**copy.deepcopy(base), "lights": lights})
        assert content_hash(tech.precompute_inputs(other)) == content_hash(tech.precompute_inputs(scene))
        old = tech.shade(gb, other, tech.react(other, pre))
        fresh = tech.shade(gb, other, tech.prepare(other))
        assert torch.allclose(old, fresh, rtol=1e-12, atol=1e-14)
        assert not torch.allclose(old, before, rtol=1e-3)
    # rotation equivariance of the SHRM itself: the sky's coefficients turned by R (sh.rotate)
    la = pre_light = tech.react(scene, pre)["light"]
    c, s_ = math.cos(1.3), math.sin(1.3)
    R = torch.tensor([[c, 0, s_], [0, 1, 0], [-s_, 0, c]], dtype=F64) @ S._rot_x(torch.tensor([0.4], dtype=F64))[0]
    grid = S.reflection_grid(8, 3)
    Ba, Bb = S.convert(pre_light, pre["rho"][0], grid), S.convert(sh.rotate(la, R), pre["rho"][0], grid)
    torch.manual_seed(4)
    v = torch.nn.functional.normalize(torch.randn(32, 3, dtype=F64), dim=-1)
    n = torch.nn.functional.normalize(v + torch.randn(32, 3, dtype=F64), dim=-1)
    n = torch.where((n * v).sum(-1, keepdim=True) < 0, -n, n)
    r = 2 * (n * v).sum(-1, keepdim=True) * n - v
    got = S.evaluate(Bb, v @ R.T, r @ R.T)
    assert torch.allclose(got, S.evaluate(Ba, v, r), atol=1e-10 * float(got.abs().max()))


def test_float32_and_float64_agree(probes):
    """The same state shading a float32 and a float64 G-buffer of the phong_spheres_sky probe: relative
    1e-4 (the state is float64; the kernel runs in the G-buffer's dtype)."""
    scene = probes.scene("phong_spheres_sky")
    tech = technique("shrm", bands=3, lighting_bands=8)
    state = tech.prepare(scene)
    a = tech.shade(probes.gbuffer("phong_spheres_sky"), scene, state)
    b = tech.shade(sl.rasterize(scene, 40, 32, dtype=F64), scene, state)
    assert a.dtype == torch.float32 and b.dtype == F64
    assert torch.allclose(a.double(), b, rtol=1e-4, atol=1e-6 * float(b.abs().max()))


# ------------------------------------------------------------------------------ blocks (issue 14)

def test_evaluate_in_blocks_equals_the_triple_contraction():
    """``evaluate`` (``[n, J^2] @ [J^2, P^2 * 3]`` per block, then the view SH) against the direct
    ``einsum("ni,nj,ijc->nc")`` of Eq. 43, float64, random SHRM and directions, blocks of 5 pixels (a
    ragged last block) and one block: equal to rounding."""
    g = torch.Generator().manual_seed(3)
    P, J = 3, 9
    B = torch.randn(P * P, J * J, 3, generator=g, dtype=F64)
    v = torch.nn.functional.normalize(torch.randn(203, 3, generator=g, dtype=F64), dim=-1)
    r = torch.nn.functional.normalize(torch.randn(203, 3, generator=g, dtype=F64), dim=-1)
    want = torch.einsum("ni,nj,ijc->nc", sh.sh_eval(v, P), sh.sh_eval(r, J), B)
    for block in (5, 203, None):
        got = S.evaluate(B, v, r, block=block)
        assert torch.allclose(got, want, rtol=1e-12, atol=1e-12 * float(want.abs().max())), block
    assert S.evaluate(B, v[:0], r[:0]).shape == (0, 3)
