"""ltc_area (Heitz, Dupuy, Hill, Neubelt 2016): the polygon integral, the clip, the fit, the images.

- The polygon integral with M = I is the polygon formula of the rect tests
  (``tests/shadelab/reference/test_reference_rect.py``: ``polygon_irradiance``) where the rectangle is
  above the horizon, and their midpoint quadrature (which clamps the cosine) where it straddles it: the
  clip to the upper hemisphere gives 3, 4 and 5 vertices; wholly below it gives 0.
- The diffuse part is exact for Lambert: a Lambertian plane under a rect light that straddles its
  horizon equals k_d/pi L E per pixel (E by quadrature); a rect facing away gives exactly 0.
- The fit (8^2 table, the size of the default suite): the relative L1 error per cell below recorded
  bounds; each fitted LTC integrates to 1 over the sphere (quadrature in world directions, not the
  warp it was built from); its magnitude and Fresnel terms are the GGX directional albedos at f0 = 1
  and f0 = 0 by shadelab.brdf.albedo's quadrature; the closed-form integral of the transformed polygon
  equals a quadrature of the fitted distribution over the rectangle; the fitter's lobe is the lab's
  ggx (kd 0, ks 1, f0 1) and its pdf the lab's visible-normal pdf; the batched Nelder-Mead finds known
  minima.
- Against the reference on ``ggx_sphere_rect`` (no shadows): relMSE below a recorded bound, and the
  point-light stand-in (same power) far worse, both measured; a 2^2 table worse than 8^2 (slow: along
  8 -> 16 -> 32 the image converges to the 32^2 table's, and the error against the reference settles on
  the LTC's own floor, which it does not fall below: see that test); float32 against float64.
- supports(): ggx and lambert under rect lights; environments and other models refused by name; delta
  lights beside a rect light added exactly.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch

import metrics
import shadelab as sl
from shadelab.brdf import get as get_brdf
from shadelab.brdf.albedo import directional_albedo
from shadelab.brdf.microfacet import ggx_visible_reflection_pdf
from shadelab.reference.renderer import render_reference
from techniques import _ltc
from techniques.common import direct_delta
from techniques.ltc_area import point_intensity, rect_lights
from techniques.registry import technique
from tests.shadelab.reference.test_reference_rect import polygon_irradiance, quadrature_irradiance
from tests.techniques.probing import assert_precisions_agree

F64 = torch.float64
R_TEST = 8


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Small tensors: on two shared cores torch's threads only contend (the albedo quadrature ran 16x
    slower with two); restored after the module."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def table():
    return _ltc.cached_table(R_TEST)


@pytest.fixture(scope="module")
def sphere_rect(probes):
    """(scene, G-buffer, reference) of ggx_sphere_rect's first camera, 16 spp, unshadowed (cached)."""
    scene, gb = probes.camera("ggx_sphere_rect", 0)
    return scene, gb, render_reference(scene, gb, spp=16, seed=0)


def _local(x, n, corners):
    """The corners ``[4, 3]`` relative to points ``x`` ``[M, 3]`` in a frame with z = ``n`` ``[M, 3]``."""
    from shadelab.geometry.frames import orthonormal_tangent
    t = orthonormal_tangent(n)
    b = torch.linalg.cross(n, t, dim=-1)
    rel = corners[None] - x[:, None]
    return torch.stack([(rel * t[:, None]).sum(-1), (rel * b[:, None]).sum(-1), (rel * n[:, None]).sum(-1)], -1)


def _corners(spec):
    c, u, v = (torch.tensor(spec[k], dtype=F64) for k in ("position", "u", "v"))
    return torch.stack([c, c + u, c + u + v, c + v])


# ------------------------------------------------------------------------------- the polygon integral

def test_the_polygon_integral_is_the_polygon_formula_above_the_horizon():
    g = torch.Generator().manual_seed(1)
    spec = {"position": [0.3, 0.9, -0.8], "u": [1.2, 0, 0], "v": [0, 0.5 * math.sin(0.7), 0.5 * math.cos(0.7)]}
    x = torch.rand(64, 3, generator=g, dtype=F64) * torch.tensor([3.0, 0.4, 3.0], dtype=F64) - torch.tensor([1.5, 0.2, 1.5], dtype=F64)
    n = torch.nn.functional.normalize(torch.randn(64, 3, generator=g, dtype=F64) * 0.2
                                      + torch.tensor([0.0, 1.0, 0.0], dtype=F64), dim=-1)
    local = _local(x, n, _corners(spec))
    above = (local[..., 2] > 0).all(1)
    assert above.sum() > 20
    ours = _ltc.polygon_form_factor(local)[above] * math.pi
    expected = polygon_irradiance(x[above], n[above], spec["position"], spec["u"], spec["v"])
    torch.testing.assert_close(ours, expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("below, vertices", [(1, 5), (2, 4), (3, 3)])
def test_the_clip_to_the_horizon_against_quadrature(below, vertices):
    """A square tilted through the plane z = 0 of the point, 1, 2 or 3 corners below: clipped to 5, 4
    and 3 vertices, its cosine integral equals the midpoint quadrature (cos clamped at 0)."""
    x = torch.zeros(1, 3, dtype=F64)
    n = torch.tensor([[0.0, 1.0, 0.0]], dtype=F64)
    # corner heights: rotate a unit square about its diagonal so that `below` corners dip under y = 0
    lifts = {1: [-0.2, 0.3, 0.8, 0.3], 2: [-0.2, -0.3, 0.5, 0.6], 3: [-0.9, -0.1, 0.7, -0.1]}[below]
    c = torch.tensor([-0.5, lifts[0], -1.0], dtype=F64)
    u = torch.tensor([1.0, lifts[1] - lifts[0], 0.0], dtype=F64)
    v = torch.tensor([0.0, lifts[3] - lifts[0], 0.8], dtype=F64)
    assert abs(float(c[1] + u[1] + v[1]) - lifts[2]) < 1e-12            # a parallelogram through all four
    corners = torch.stack([c, c + u, c + u + v, c + v])
    local = _local(x, n, corners)
    cand, count = _ltc.clip_to_horizon(local)
    assert int(count) == vertices
    ours = float(_ltc.polygon_form_factor(local)) * math.pi
    # the quadrature's point must see the emitting side: orient the light towards it
    front = float(((x[0] - c) * torch.linalg.cross(u, v)).sum()) > 0
    spec_u, spec_v = (u, v) if front else (v, u)
    quad = float(quadrature_irradiance(x, n, c, spec_u, spec_v, nodes=800)[0])
    assert quad > 0.01
    assert abs(ours - quad) < 2e-4 * quad + 1e-7, (ours, quad)


def test_a_polygon_below_the_horizon_integrates_to_zero():
    p = torch.tensor([[[0.1, 0.1, -1.0], [1.0, 0.0, -0.5], [1.0, 1.0, -0.2], [0.0, 1.0, -0.7]]], dtype=F64)
    assert float(_ltc.polygon_form_factor(p)) == 0.0
    assert int(_ltc.clip_to_horizon(p)[1]) == 0


# -------------------------------------------------------------------------------- exact for Lambert

def _lambert_plane(rect):
    return {"objects": [{"geometry": {"type": "plane", "size": 4.0}, "material": {"type": "lambert", "kd": [0.8, 0.5, 0.3]}}],
            "lights": [{"type": "rect", "radiance": [5.0, 4.0, 3.0], **rect}],
            "cameras": [{"position": [0.3, 1.2, 2.2], "look_at": [0, 0, 0], "fov_deg": 60}], "shadows": False}


STRADDLING = {"position": [-0.6, -0.3, -0.9], "u": [1.2, 0.0, 0.0], "v": [0.0, 0.9, 0.35]}


def test_the_diffuse_part_is_exact_for_lambert_per_pixel():
    """k_d/pi L E at every pixel of a Lambertian plane under a rect light that passes through the plane
    (its lower part below every pixel's horizon): E by quadrature."""
    scene = sl.load_scene(_lambert_plane(STRADDLING))
    gb = sl.rasterize(scene, 12, 9, dtype=F64)
    tech = technique("ltc_area", lut_resolution=2)
    img = tech.shade(gb, scene, tech.prepare(scene))
    px = gb.pixels()
    e = quadrature_irradiance(px.position, px.geometric_normal, STRADDLING["position"], STRADDLING["u"],
                              STRADDLING["v"], nodes=150)
    expected = torch.tensor([0.8, 0.5, 0.3], dtype=F64) / math.pi * torch.tensor([5.0, 4.0, 3.0], dtype=F64) * e[:, None]
    got = img.reshape(-1, 3)[px.index]
    assert float(e.max()) > 0.05 and float((e == 0).double().mean()) < 0.5
    torch.testing.assert_close(got, expected, rtol=2e-3, atol=1e-6)


def test_a_rect_facing_away_gives_zero():
    flipped = {"position": [-0.5, 1.5, -0.5], "u": [0, 0, 1], "v": [1, 0, 0]}      # emits upwards, away
    for variant in ("ltc",):
        scene = sl.load_scene(_lambert_plane(flipped))
        gb = sl.rasterize(scene, 16, 12)
        tech = technique("ltc_area", lut_resolution=2, variant=variant)
        img = tech.shade(gb, scene, tech.prepare(scene))
        assert (img == 0).all()


# -------------------------------------------------------------------------------------------- the fit

def test_the_fitters_lobe_is_the_labs_ggx():
    g = torch.Generator().manual_seed(3)
    n = 512
    wo = torch.nn.functional.normalize(torch.rand(n, 3, generator=g, dtype=F64) * torch.tensor([2, 2, 1.0], dtype=F64)
                                       - torch.tensor([1, 1, 0.0], dtype=F64), dim=-1)
    wi = torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=F64), dim=-1)
    alpha = 10 ** (-3 * torch.rand(n, generator=g, dtype=F64))
    params = {"kd": torch.zeros(n, 3, dtype=F64), "ks": torch.ones(n, 3, dtype=F64), "alpha": alpha[:, None],
              "f0": torch.ones(n, 3, dtype=F64)}
    lab = get_brdf("ggx").eval(wi, wo, params)[:, 0]
    ours = _ltc.ggx_lobe(wi, wo, alpha)
    torch.testing.assert_close(ours, lab, rtol=1e-9, atol=1e-12)
    # the fit's componentwise lobe and pdf, for views in the xz plane
    v = torch.stack([torch.sqrt(1 - wo[:, 2] ** 2), torch.zeros(n, dtype=F64), wo[:, 2]], -1)
    g1v = 2.0 / (v[:, 2] + torch.sqrt(v[:, 2] ** 2 + alpha ** 2 * v[:, 0] ** 2))
    f, pdf = _ltc._lobe_xyz(wi[:, 0], wi[:, 1], wi[:, 2], v[:, 0], v[:, 2], alpha, g1v)
    torch.testing.assert_close(f, _ltc.ggx_lobe(wi, v, alpha), rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(pdf, ggx_visible_reflection_pdf(wi, v, alpha), rtol=1e-9, atol=1e-12)


def test_batched_nelder_mead_finds_known_minima():
    centres = torch.tensor([[1.0, -2.0, 0.5], [0.01, 0.02, -0.03], [3.0, 3.0, 3.0]], dtype=F64)
    scales = torch.tensor([1.0, 100.0, 0.1], dtype=F64)

    def objective(x, idx):
        return (scales[idx][:, None] * (x - centres[idx]) ** 2).sum(1) + 1.0

    best, value, iters = _ltc.nelder_mead(objective, torch.zeros(3, 3, dtype=F64), delta=0.5,
                                          tolerance=1e-12, max_iterations=400)
    torch.testing.assert_close(best, centres, rtol=0, atol=1e-4)
    assert (value - 1.0).abs().max() < 1e-7 and (iters > 10).all()


#: Recorded relative L1 errors (integral |f - n_D D| / n_D, 0 perfect, 2 disjoint) of the 8^2 fit:
#: max 0.876 (the grazing column theta = 1.57, where the 3-parameter LTC cannot follow GGX's lobe), mean
#: 0.132; within theta <= 60 degrees (cos >= 0.5) at most 0.184 (alpha 0.33 at 48 degrees); at normal
#: incidence at most 0.036. Restarting Nelder-Mead from six other points finds the same minima (to 1e-4
#: in L3): these are the 3-parameter LTC's own errors under the authors' L3 objective, not the search's.
L1_BOUNDS = {"all": 0.95, "mean": 0.15, "theta_le_60": 0.22, "normal": 0.045}


def test_the_fit_error_per_cell_is_below_its_bounds(table, record_property):
    l1 = table["l1"]
    _, cos_t, _ = _ltc.table_axes(R_TEST)
    record_property("ltc_l1_max", float(l1.max()))
    record_property("ltc_l1_mean", float(l1.mean()))
    assert torch.isfinite(table["error"]).all() and (table["error"] >= 0).all()
    assert float(l1.max()) < L1_BOUNDS["all"]
    assert float(l1.mean()) < L1_BOUNDS["mean"]
    assert float(l1[:, cos_t >= 0.5].max()) < L1_BOUNDS["theta_le_60"]
    assert float(l1[:, 0].max()) < L1_BOUNDS["normal"]


def test_each_fitted_ltc_integrates_to_one_over_the_sphere(table):
    """A midpoint quadrature in world directions over the whole sphere (cells with alpha >= 0.18, whose
    lobes a 384 x 768 grid resolves)."""
    alphas, _, _ = _ltc.table_axes(R_TEST)
    nt, npf = 384, 768
    th = (torch.arange(nt, dtype=F64) + 0.5) / nt * math.pi
    ph = (torch.arange(npf, dtype=F64) + 0.5) / npf * 2 * math.pi
    T, P = torch.meshgrid(th, ph, indexing="ij")
    w = torch.stack([torch.sin(T) * torch.cos(P), torch.sin(T) * torch.sin(P), torch.cos(T)], -1).reshape(1, -1, 3)
    dw = (torch.sin(T) * (math.pi / nt) * (2 * math.pi / npf)).reshape(1, -1)
    cells = [(a, t) for a in range(R_TEST) for t in (0, 3, 6) if alphas[a] >= 0.18]
    assert len(cells) >= 9
    minv = _ltc.inverse_from_table(torch.stack([table["inv"][a, t] for a, t in cells]))
    total = torch.cat([(_ltc.ltc_eval(minv[i:i + 1], w) * dw).sum(1) for i in range(len(cells))])
    torch.testing.assert_close(total, torch.ones_like(total), rtol=0, atol=2e-3)


def test_magnitude_and_fresnel_are_the_ggx_albedos(table):
    """n_D = the albedo of ggx (kd 0, ks 1) at f0 = 1; f_D = its albedo at f0 = 0 (the (1 - v.h)^5
    share), by shadelab.brdf.albedo's deterministic quadrature, on 20 cells; the fit estimated both
    from 32^2 stratified visible-normal samples (measured: within 7.9e-3 on the 8^2 table)."""
    alphas, cos_t, theta = _ltc.table_axes(R_TEST)
    a, t = torch.meshgrid(torch.tensor([1, 3, 5, 7]), torch.tensor([0, 2, 4, 6, 7]), indexing="ij")
    a, t = a.reshape(-1), t.reshape(-1)
    wo = torch.stack([torch.sin(theta[t]), torch.zeros_like(theta[t]), torch.cos(theta[t])], -1)
    n = wo.shape[0]
    for f0, key in ((1.0, "magnitude"), (0.0, "fresnel")):
        params = {"kd": torch.zeros(n, 3, dtype=F64), "ks": torch.ones(n, 3, dtype=F64),
                  "alpha": alphas[a][:, None], "f0": torch.full((n, 3), f0, dtype=F64)}
        albedo = directional_albedo("ggx", params, wo, resolution=(48, 64))[:, 0]
        torch.testing.assert_close(table[key][a, t], albedo, rtol=0, atol=1e-2)


def test_the_closed_form_of_the_transformed_polygon_is_the_ltcs_integral(table):
    """integral over the rectangle of the fitted D (world directions, area quadrature) = the clamped
    cosine's closed-form integral over M^-1 P: the transform goes the right way."""
    corners = torch.tensor([[-0.3, -0.2, 1.0], [0.9, -0.2, 1.2], [0.9, 0.5, 1.2], [-0.3, 0.5, 1.0]], dtype=F64)
    for a, t in ((4, 3), (6, 5), (3, 6)):
        minv = _ltc.inverse_from_table(table["inv"][a, t][None])
        closed = float(_ltc.polygon_form_factor(torch.einsum("nij,nvj->nvi", minv, corners[None])))
        nodes = 400
        s = (torch.arange(nodes, dtype=F64) + 0.5) / nodes
        uu, vv = torch.meshgrid(s, s, indexing="ij")
        e_u, e_v = corners[1] - corners[0], corners[3] - corners[0]
        p = (corners[0] + uu[..., None] * e_u + vv[..., None] * e_v).reshape(1, -1, 3)
        nl = torch.linalg.cross(e_u, e_v)
        r = p.norm(dim=-1)
        cos_l = (p * nl).sum(-1).abs() / (nl.norm() * r)
        quad = float((_ltc.ltc_eval(minv, p / r[..., None]) * cos_l / r ** 2).mean() * nl.norm())
        assert closed > 0.01 and abs(closed - quad) < 1e-3 * closed, (a, t, closed, quad)


# ------------------------------------------------------------------------------------ the images

#: Recorded on ggx_sphere_rect's first camera (16 spp reference, its noise 2.4e-3 subtracted): ltc at
#: 8^2 relMSE 2.4e-3, the point stand-in 8.5e-2 (36x worse; its bias -0.71: an isotropic point of the
#: panel's power is a quarter of its on-axis intensity); a 2^2 table 4.1e-2. With both cameras and 256
#: spp (the slow test's reference): ltc 3.5e-3 at 8^2, 4.3e-3 at 32^2, the LTC's own floor (the
#: 3-parameter shape at alpha 0.3, Schlick's F moved out of the integral, the fit's sampled magnitude).
RELMSE_LTC_8 = 8e-3


def test_ltc_beats_the_point_stand_in_against_the_reference(sphere_rect, record_property):
    scene, gb, ref = sphere_rect
    errs = {}
    for variant in ("ltc", "point"):
        tech = technique("ltc_area", lut_resolution=R_TEST, variant=variant)
        img = tech.shade(gb, scene, tech.prepare(scene))
        assert torch.isfinite(img).all() and (img[~gb.mask] == 0).all()
        errs[variant] = metrics.relmse(img, ref.radiance, gb.mask, ref.variance)
        record_property(f"relmse_{variant}", errs[variant])
    assert errs["ltc"] < RELMSE_LTC_8, errs
    assert errs["point"] > 5 * errs["ltc"], errs


def test_a_coarser_table_is_worse(sphere_rect):
    scene, gb, ref = sphere_rect
    err = {}
    for r in (2, R_TEST):
        tech = technique("ltc_area", lut_resolution=r)
        err[r] = metrics.relmse(tech.shade(gb, scene, tech.prepare(scene)), ref.radiance, gb.mask, ref.variance)
    assert err[2] > 2 * err[R_TEST], err


@pytest.mark.slow
def test_convergence_along_lut_resolution(probes, record_property):
    """8 -> 16 -> 32. The expected shape: the image converges to the finest table's (the knob's own
    error, tabulation and interpolation, shrinks strictly), while the error against the reference
    settles on the LTC approximation's floor instead of falling: measured relMSE 3.53e-3, 4.05e-3,
    4.28e-3 (256 spp, both cameras): the coarse table's interpolation error happens to cancel part of
    the fit's own bias at 8^2, so "finer is better against the reference" does not hold here."""
    scene, gb = probes.scene("ggx_sphere_rect"), probes.gbuffer("ggx_sphere_rect")
    ref = render_reference(scene, gb, spp=256, seed=0)
    images, errs = {}, {}
    for r in (8, 16, 32):
        tech = technique("ltc_area", lut_resolution=r)
        images[r] = tech.shade(gb, scene, tech.prepare(scene))
        errs[r] = metrics.relmse(images[r], ref.radiance, gb.mask, ref.variance)
        record_property(f"relmse_lut{r}", errs[r])
    to_finest = {r: metrics.relmse(images[r], images[32], gb.mask) for r in (8, 16)}
    record_property("relmse_to_lut32", to_finest)
    assert to_finest[16] < to_finest[8], to_finest
    assert abs(errs[16] - errs[32]) < abs(errs[8] - errs[32]), errs
    assert max(errs.values()) < RELMSE_LTC_8, errs


def test_float32_against_float64(sphere_rect):
    scene, _, _ = sphere_rect
    tech = technique("ltc_area", lut_resolution=R_TEST)
    assert_precisions_agree(tech, scene, (32, 24), rtol=2e-3, atol_of_max=2e-5)


# ------------------------------------------------------------------------------------------ supports

def test_supports_rect_lights_on_ggx_and_lambert_and_refuses_the_rest(probes):
    tech = technique("ltc_area", lut_resolution=2)
    assert tech.supports(probes.scene("rect_ground")) is None
    assert "environment" in tech.supports(probes.scene("ggx_sphere_studio"))
    assert "blinn_phong" in tech.supports(probes.scene("blinn_phong_teapot"))
    spec = probes.spec("ggx_sphere_rect")
    spec["lights"] = [{"type": "point", "position": [1, 2, 3], "intensity": [1, 1, 1]}]
    assert tech.supports(sl.load_scene(spec)) == "needs a rect light"


def test_delta_lights_beside_a_rect_light_are_added_exactly(probes):
    spec = probes.spec("ggx_sphere_rect")
    spec["lights"] = spec["lights"] + [{"type": "point", "position": [1.5, 2.5, 2.0], "intensity": [12, 12, 12]}]
    both = sl.load_scene(spec)
    gb = sl.rasterize(both, 24, 18)
    rect_only = both.with_spec(lights=spec["lights"][:1])
    for variant in ("ltc", "point"):
        tech = technique("ltc_area", lut_resolution=2, variant=variant)
        state = tech.prepare(both)
        extra = tech.shade(gb, both, state) - tech.shade(gb, rect_only, state)
        torch.testing.assert_close(extra, gb.pixels().scatter(direct_delta(gb, both)), rtol=1e-4, atol=1e-6)


def test_the_point_stand_in_has_the_rects_power():
    scene = sl.load_scene(_lambert_plane({"position": [-0.5, 1.5, -0.5], "u": [1, 0, 0], "v": [0, 0, 1]}))
    light = rect_lights(scene)[0]
    # 4 pi I = pi L A: the isotropic point light radiates the panel's flux
    torch.testing.assert_close(4 * math.pi * point_intensity(light), math.pi * light.area * light.radiance)
    torch.testing.assert_close(point_intensity(light, "on_axis"), light.area * light.radiance)


def test_changing_the_light_keeps_the_precompute():
    """The table reads no scene part: a moved rect light (dynamic lighting) shares its cache key."""
    from shadelab.scene import content_hash
    a = sl.load_scene(_lambert_plane(STRADDLING))
    moved = copy.deepcopy(STRADDLING)
    moved["position"] = [0.0, 0.5, -1.5]
    b = sl.load_scene(_lambert_plane(moved))
    tech = technique("ltc_area")
    assert content_hash(tech.precompute_inputs(a)) == content_hash(tech.precompute_inputs(b))


# ------------------------------------------------------------------------------ blocks (issue 14)

def _sorted_clip_form_factor(p: torch.Tensor) -> torch.Tensor:
    """The earlier formulation of :func:`techniques._ltc.polygon_form_factor` (a stable sort compacts the
    clipped vertices, a gather finds each edge's end, ``linalg.cross``), kept as the oracle of the
    component-wise one."""
    n, nv, _ = p.shape
    q = torch.roll(p, -1, dims=1)
    zp, zq = p[..., 2], q[..., 2]
    keep, cross = zp >= 0, (zp >= 0) != (zq >= 0)
    t = zp / torch.where(cross, zp - zq, torch.ones_like(zp))
    hit = p + t[..., None] * (q - p)
    hit = torch.cat([hit[..., :2], torch.zeros_like(hit[..., 2:])], dim=-1)
    cand = torch.stack([p, hit], dim=2).reshape(n, 2 * nv, 3)
    valid = torch.stack([keep, cross], dim=2).reshape(n, 2 * nv)
    order = torch.sort((~valid).to(torch.int8), dim=1, stable=True).indices
    cand, count = cand.gather(1, order[..., None].expand(-1, -1, 3)), valid.sum(1)
    tiny = torch.finfo(p.dtype).tiny
    unit = cand / cand.norm(dim=-1, keepdim=True).clamp_min(tiny)
    j = torch.arange(unit.shape[1])
    nxt = torch.where(j[None] + 1 < count[:, None], j[None] + 1, torch.zeros_like(j[None]))
    b = unit.gather(1, nxt[..., None].expand(-1, -1, 3))
    c = torch.linalg.cross(unit, b, dim=-1)
    s = c.norm(dim=-1)
    term = torch.atan2(s, (unit * b).sum(-1)) * c[..., 2] / s.clamp_min(tiny)
    term = torch.where((j[None] < count[:, None]) & (s > 0), term, torch.zeros_like(term))
    total = term.sum(1).abs() / (2.0 * math.pi)
    return torch.where(count >= 3, total, torch.zeros_like(total))


def test_the_component_wise_form_factor_equals_the_sorted_clip():
    """Random quadrilaterals straddling the horizon (every count of corners below it): the rank-scatter
    compaction and component-wise edge sum equal the sort-and-gather form to rounding (the edge terms
    are O(1), so an absolute 1e-13 in float64 and 1e-6 in float32), the clipped vertices lie above the
    horizon, zeros after them."""
    g = torch.Generator().manual_seed(14)
    p = torch.randn(4000, 4, 3, generator=g, dtype=F64)
    p[:7, :, 2] = -p[:7, :, 2].abs()                                   # wholly below: 0
    for dtype, eps in ((F64, 1e-13), (torch.float32, 1e-6)):      # the edge terms are O(1): absolute eps
        q = p.to(dtype)
        got, want = _ltc.polygon_form_factor(q), _sorted_clip_form_factor(q)
        assert torch.allclose(got, want, rtol=eps, atol=eps), float((got - want).abs().max())
        assert (got[:7] == 0).all()
    cand, count = _ltc.clip_to_horizon(p)
    counts = set(count.tolist())
    assert {0, 3, 4, 5} <= counts
    k = torch.arange(cand.shape[1])[None] < count[:, None]
    assert (cand[~k] == 0).all() and (cand[k][:, 2] >= 0).all()


# ------------------------------------------------------------------------ the component-wise kernel (issue 14)

def test_a_planar_convex_quad_leaves_the_hemisphere_once():
    """Rect lights seen from random points and normals (planar convex quads, their M^-1 images too):
    the component-wise clip (each edge clipped alone, one horizon arc from the exit to the entry)
    equals the sorted clip to rounding, with every count of corners below the horizon, and never
    needs the compacted fallback (at most one exit per polygon)."""
    g = torch.Generator().manual_seed(3)
    spec = {"position": [-0.6, 0.4, -0.5], "u": [1.2, 0.0, 0.1], "v": [0.1, 0.5, 0.6]}
    x = torch.randn(3000, 3, generator=g, dtype=F64) * 0.8
    n = torch.nn.functional.normalize(torch.randn(3000, 3, generator=g, dtype=F64), dim=-1)
    local = _local(x, n, _corners(spec))
    minv = torch.eye(3, dtype=F64).repeat(3000, 1, 1)
    minv[:, 0, 0], minv[:, 0, 2] = 1.0 + 3.0 * torch.rand(3000, generator=g, dtype=F64), torch.randn(3000, generator=g, dtype=F64)
    polys = torch.cat([local, torch.einsum("nij,nvj->nvi", minv, local)])
    below = (polys[..., 2] < 0).sum(1)
    assert {0, 1, 2, 3, 4} <= set(below.tolist())
    x_, y_, z_ = (polys[..., k].T.contiguous() for k in range(3))
    kept = (z_ >= 0).double()
    assert int((kept * (1.0 - torch.roll(kept, -1, 0))).sum(0).max()) == 1        # one exit at most
    for dtype, eps in ((F64, 1e-13), (torch.float32, 1e-6)):
        q = polys.to(dtype)
        got, want = _ltc.polygon_form_factor(q), _sorted_clip_form_factor(q)
        assert torch.allclose(got, want, rtol=eps, atol=eps), float((got - want).abs().max())


def _matrix_form(tech, scene, gb, state) -> torch.Tensor:
    """The LTC integral ``[B, H, W, 3]`` as the kernel before issue 14 wrote it: the frame's basis as a
    ``[N, 3, 3]`` matrix product, M^-1 as a matrix, every pixel's both polygons through the compacted
    clip, the materials through object_groups."""
    from shadelab.brdf.shading import front_facing
    from techniques.common import object_groups, pixel_frame

    px = gb.pixels()
    dtype = gb.dtype
    frame = pixel_frame(px)
    n, view, x = frame.n, px.view, px.position
    kd, ks = torch.zeros(px.count, 3, dtype=dtype), torch.zeros(px.count, 3, dtype=dtype)
    f0, alpha = torch.ones(px.count, 3, dtype=dtype), torch.ones(px.count, dtype=dtype)
    for sel, model, params in object_groups(scene, px, dtype):
        kd[sel] = params["kd"].expand(int(sel.sum()), 3)
        if model.key == "ggx":
            ks[sel], f0[sel] = params["ks"].expand(int(sel.sum()), 3), params["f0"].expand(int(sel.sum()), 3)
            alpha[sel] = params["alpha"][:, 0]
    cos_v = (view * n).sum(-1)
    t1 = view - cos_v[:, None] * n
    length = t1.norm(dim=-1, keepdim=True)
    t1 = torch.where(length > 1e-6, t1 / length, frame.t)
    basis = torch.stack([t1, torch.linalg.cross(n, t1, dim=-1), n], dim=1)
    look = _ltc.lookup(state, cos_v.clamp(0.0, 1.0), alpha)
    minv = _ltc.inverse_from_table(look["inv"])
    scale = f0 * look["magnitude"][:, None] + (1.0 - f0) * look["fresnel"][:, None]
    out = torch.zeros(px.count, 3, dtype=dtype)
    for light in rect_lights(scene):
        c, u, v = (t.to(dtype) for t in (light.corner, light.u, light.v))
        local = torch.bmm(torch.stack([c, c + u, c + u + v, c + v])[None] - x[:, None], basis.transpose(1, 2))
        diffuse = _ltc._compacted_form_factor(local)
        spec = _ltc._compacted_form_factor(torch.bmm(local, minv.transpose(1, 2)))
        value = (kd * diffuse[:, None] + ks * scale * spec[:, None]) * light.radiance.to(dtype)
        lit = (((x - c) * light.normal.to(dtype)).sum(-1) > 0) & front_facing(px.geometric_normal, view)
        out += torch.where(lit[:, None], value, 0.0)
    return px.scatter(out)


@pytest.mark.parametrize("name", ["ggx_sphere_rect", "rect_ground"])
def test_the_component_wise_kernel_is_the_matrix_form(probes, name):
    """The kernel on components (the frame as three columns, M^-1's four entries, the k_s pixels' M^-1
    polygons alone, the clip without compaction) equals the matrix form it replaced: to 1e-12 of the
    image's maximum on a float64 G-buffer (both cameras), to 2e-6 on a float32 one."""
    scene = probes.scene(name)
    tech = technique("ltc_area", lut_resolution=R_TEST)
    state = tech.prepare(scene)
    for dtype, eps in ((F64, 1e-12), (torch.float32, 2e-6)):
        gb = sl.rasterize(scene, 48, 36, dtype=dtype)
        got, want = tech.shade(gb, scene, state), _matrix_form(tech, scene, gb, state)
        assert got.dtype == dtype and float(want.max()) > 0
        assert float((got - want).abs().max()) <= eps * float(want.abs().max()), (dtype, float((got - want).abs().max()))
