"""horizon_ellipse (§6.4.2, [25]): exact where the projected horizon is an ellipse, saturating along its
resolution at the ellipse's own fitting error, bounded error against the shadowed reference on a displaced
height field (at a moved light too), bump-map shadows against a ray-march oracle and scored against the
reference, which traces the height map's displaced surface, finite on stress inputs. The measured finding: at grazing light the ellipse misclassifies far more than horizon maps."""

from __future__ import annotations

import functools
import math

import pytest
import torch

from shadelab.geometry.rays import RayScene
from techniques._horizon import height_fields, light_local, march_horizons, texel_surface, texel_uv
from techniques.horizon_ellipse import conic, fit_ellipses
from techniques.registry import technique
from tests.techniques.probing import relmse_minus_noise as relmse
from tests.techniques import probing

PROBE = "heightfield_grazing"
W, H = 64, 48


def _probe():
    """``(scene, gbuffer, reference, reference without what the technique adds)``, once per session."""
    return probing.rendered_pair(PROBE, W, H, {"shadows": False})     # delta light: deterministic


@functools.lru_cache(maxsize=None)
def _state(**params):
    tech = technique("horizon_ellipse", **params)
    return tech, tech.precompute(_probe()[0])


def test_an_elliptic_horizon_is_fitted_exactly():
    """Analytic case: horizons whose projection is an ellipse (centre (0.1, -0.05), semi-axes 0.8 and
    0.6, rotated 30 degrees) are recovered to rounding, and the inside test is then exact."""
    phis = torch.arange(32, dtype=torch.float64) * (2 * math.pi / 32)
    cx, cy, a, b, rot = 0.1, -0.05, 0.8, 0.6, math.radians(30)
    # radius r(phi) of the ellipse boundary along each azimuth from the origin (solve the quadratic)
    ca, sa = math.cos(rot), math.sin(rot)
    dx, dy = torch.cos(phis), torch.sin(phis)
    u, v = dx * ca + dy * sa, -dx * sa + dy * ca
    u0, v0 = (-cx) * ca + (-cy) * sa, -(-cx) * sa + (-cy) * ca
    qa = u * u / a ** 2 + v * v / b ** 2
    qb = 2 * (u * u0 / a ** 2 + v * v0 / b ** 2)
    qc = u0 ** 2 / a ** 2 + v0 ** 2 / b ** 2 - 1
    r = (-qb + torch.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    elev = torch.acos(r)[None]
    coef = fit_ellipses(elev, phis)
    pts = torch.rand(2000, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 2 - 1
    pu = (pts[:, 0] - cx) * ca + (pts[:, 1] - cy) * sa
    pv = -(pts[:, 0] - cx) * sa + (pts[:, 1] - cy) * ca
    truth = pu ** 2 / a ** 2 + pv ** 2 / b ** 2 < 1
    q = conic(coef.expand(2000, 5), pts[:, 0], pts[:, 1])
    margin = (pu ** 2 / a ** 2 + pv ** 2 / b ** 2 - 1).abs() > 1e-9
    assert ((q < 1) == truth)[margin].all()
    # and a texel that sees the whole hemisphere stores the unit circle
    flat = fit_ellipses(torch.zeros(1, 32, dtype=torch.float64), phis)
    assert torch.allclose(flat, torch.tensor([[1.0, 0, 1.0, 0, 0]], dtype=torch.float64), atol=1e-9)


def test_high_light_is_classified_like_the_real_geometry():
    """The limit where the ellipse is good: at 35 and 50 degrees elevation, texel-centre visibility
    agrees with Embree's shadow rays on >= 98.8 % of the lit-side texels (measured 98.8-100 %; bound
    98 %). At 10 degrees it falls to ~83 % (measured), the representation's weakness near the horizon."""
    scene = _probe()[0]
    hf = height_fields(scene)[0]
    uv = texel_uv(32).reshape(-1, 2)
    sp = texel_surface(scene, hf, uv)
    phis = torch.arange(32, dtype=torch.float64) * (2 * math.pi / 32)
    coef = fit_ellipses(march_horizons(hf, uv, phis), phis)
    rays = RayScene([o.mesh for o in scene.objects])
    for phi in (0.3, 2.0, 4.0):
        for elev in (35.0, 50.0):
            e = math.radians(elev)
            d = torch.tensor([math.cos(e) * math.cos(phi), math.sin(e), -math.cos(e) * math.sin(phi)],
                             dtype=torch.float64)
            wi = ((hf.L @ d) / (hf.L @ d).norm()).expand(uv.shape[0], 3)
            az, s = light_local(hf, wi)
            r = torch.sqrt(1 - s * s)
            vis = conic(coef, r * torch.cos(az), r * torch.sin(az)) < 1
            occluded = rays.occluded(sp.position + 1e-5 * sp.geometric_normal, wi, float("inf"))
            front = (sp.geometric_normal * wi).sum(-1) > 0
            assert float((vis == ~occluded)[front].float().mean()) >= 0.98


def test_error_bound_on_the_probe():
    """R = 64 on the grazing probe (17 degrees): measured relMSE 0.116, far above horizon_map's 0.033 at
    K = 32 (the ellipse cannot follow a horizon dented in one azimuth); bound 0.14 (x1.2: the reference
    is deterministic, so this guards the fit). It still beats no shadows (0.198)."""
    scene, gb, ref, uns = _probe()
    tech, state = _state(resolution=64)
    img = tech.shade(gb, scene, state)
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    err = relmse(img, ref, gb.mask)
    assert err < 0.14
    assert err < 0.75 * relmse(uns.radiance, ref, gb.mask)


def test_resolution_saturates_at_the_fitting_error():
    """Expected shape along ``resolution`` (texel-grid refinement of a fixed fit): better from 8 to 16,
    then flat within 2 % (measured 0.133, 0.116, 0.115, 0.116 at 8, 16, 32, 64): the error is the
    ellipse's, not the texture's, beyond 16 texels per side on this 64-cell height field."""
    scene, gb, ref, _ = _probe()
    errs = [relmse(_state(resolution=r)[0].shade(gb, scene, _state(resolution=r)[1]), ref, gb.mask)
            for r in (8, 16, 32, 64)]
    assert errs[1] < 0.95 * errs[0], errs
    assert max(errs[1:]) <= 1.02 * min(errs[1:]), errs


def test_error_bound_at_a_moved_light():
    """The state computed at the probe's light shades another light (20 degrees up) within a bound:
    measured relMSE 0.344 against 0.539 unshadowed; bound 0.40 and below 0.75 x unshadowed. (That the
    key and the state do not change with the light: the protocol suite.)"""
    scene = _probe()[0]
    tech, state = _state(resolution=64)
    moved, gb, ref, uns = probing.relit(scene, [{"type": "directional", "direction": [0.7, -0.35, -0.6],
                                                 "irradiance": [3.0, 3.0, 3.0]}], W, H, {"shadows": False})
    err = relmse(tech.shade(gb, moved, state), ref, gb.mask)
    assert err < 0.40 and err < 0.75 * relmse(uns.radiance, ref, gb.mask)


def test_bump_map_shadows_against_a_ray_march_oracle():
    """Capability bump_mapping: on the flat height-mapped plane the ellipse's visibility at each pixel's uv is compared with a brute-force march of the map (half-
    texel steps) under a 2.8-degree light (14 % of the pixels in shadow): the ellipse agrees on a
    measured 96.6 % of them (AGREE_BUMP); bound 2 points below."""
    scene, gb, wi, shadow = probing.grazing_bump_shadows(W, H)
    tech = technique("horizon_ellipse", resolution=64)
    assert tech.supports(scene) is None
    state = tech.precompute(scene)
    vis = tech.visibility_fn(gb, scene, state)(0, wi.float(), None) > 0.5
    assert shadow.float().mean() > 0.05
    assert float((vis == ~shadow).float().mean()) >= AGREE_BUMP - 0.02


AGREE_BUMP = 0.966          # measured (horizon_map K = 32 agrees on 99.2 % of the same pixels)


def test_stress_inputs_stay_finite_and_float64_agrees():
    """Grazing and below-horizon lights, grazing view, exponents 1 to 1e4, intensities 1e-6 to 1e6."""
    tech = technique("horizon_ellipse", resolution=8)
    for scene in probing.height_field_stress_scenes(PROBE):
        probing.assert_precisions_agree(tech, scene, (32, 24), rtol=0.0, atol_of_max=1e-4)


@pytest.mark.slow
def test_resolution_and_precision_full_range():
    """Resolution 128 stays on the plateau (within 2 % of 16-64), and the 8-bit coefficients cost
    under 2 % against fp32 (range scaling keeps the conic's inside test)."""
    scene, gb, ref, _ = _probe()
    errs = [relmse(_state(resolution=r)[0].shade(gb, scene, _state(resolution=r)[1]), ref, gb.mask)
            for r in (16, 32, 64, 128)]
    assert max(errs) <= 1.02 * min(errs), errs
    e8 = errs[2]
    e32 = relmse(_state(resolution=64, precision="fp32")[0].shade(gb, scene, _state(resolution=64, precision="fp32")[1]),
                 ref, gb.mask)
    assert abs(e8 - e32) <= 0.02 * e32, (e8, e32)



@pytest.mark.slow
def test_bump_map_scored_against_the_height_field_reference():
    """Capability bump_mapping, scored directly against the reference whose rays see the map's displaced
    surface: at R = 64 on the height-mapped plane under the 2.8-degree sun the ellipse measures relMSE
    BUMP_NEW (its misclassified texels near the horizon: horizon_map's K = 32 measures 3.9e-5 there),
    against BUMP_FLAT for the flat reference, which counted its shadows as error (the unshadowed image
    scores 3.96e-4 against the new one). Bounds: x1.5 the measured figure, and below 0.75 x the
    unshadowed image's error (measured 0.50 x)."""
    scene, gb, ref, flat = probing.grazing_bump_plane(W, H)
    tech = technique("horizon_ellipse", resolution=64)
    img = tech.shade(gb, scene, tech.precompute(scene))
    err = relmse(img, ref, gb.mask)
    assert err < 1.5 * BUMP_NEW
    assert err < 0.75 * relmse(flat.radiance, ref, gb.mask)


BUMP_NEW = 1.96e-4       # measured, 64 x 48 (R = 64, 8-bit; 2.02e-4 at R = 16)
BUMP_FLAT = 2.42e-4      # measured against the reference of the flat plane's rays
