"""kautz_mccool_iso (survey §7.3.4, Eq. 24-28): exact case, convergence, reference bound,
stress inputs."""

import copy
import functools

import pytest
import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from techniques.common import pixel_frame
from techniques.registry import technique
from tests.techniques import probing

SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 6,
       "sun_radiance": [30, 29, 26], "turbidity": 3, "resolution": [128, 64]}
BP = {"type": "blinn_phong", "kd": [0.1, 0.25, 0.4], "ks": [0.5, 0.5, 0.5], "exponent": 30}
CT = {"type": "cook_torrance", "kd": [0.05, 0.05, 0.05], "ks": [1, 1, 1], "roughness": 0.3,
      "f0": [0.95, 0.64, 0.54]}
SCENE = {"objects": [{"geometry": {"type": "sphere", "subdivisions": 3, "radius": 0.8}, "material": BP}],
         "lights": [{"type": "environment", "map": SKY, "rotate_deg": 20}],
         "cameras": [{"position": [0, 0.5, 3.0]}, {"position": [2.2, 1.0, 2.0]}],
         "shadows": False}


def _scene(**changes):
    spec = copy.deepcopy(SCENE)
    spec.update(changes)
    return sl.load_scene(spec)


@functools.lru_cache(maxsize=None)
def _probe(width, height, spp):
    """``(scene, gbuffer, reference, its noise in relMSE units)`` of the probe (cached)."""
    scene = _scene()
    gb = sl.rasterize(scene, width, height)
    ref = render_reference(scene, gb, spp=spp, seed=0)
    return scene, gb, ref, probing.ref_noise(ref, gb.mask)


def _error(probe, variant, res):
    """relMSE (reference noise subtracted) of the technique at ``variant`` and ``res`` on ``probe``."""
    scene, gb, ref, _ = probe
    tech = technique("kautz_mccool_iso", variant=variant, resolution=res)
    return probing.relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask)


@functools.lru_cache(maxsize=None)
def _probe_error(variant, res):
    """relMSE (reference noise subtracted) and the noise, on the probe at 32 x 24, spp 256 (cached:
    the convergence and bound tests share precomputes)."""
    probe = _probe(32, 24, 256)
    return _error(probe, variant, res), probe[3]


@pytest.mark.parametrize("variant", ["3d", "2d"])
def test_modified_phong_under_constant_light_is_closed_form(variant):
    """modified_phong's lobe k_s (N+2)/(2 pi) (r.l)^N is radially symmetric about r: the fit is exact
    (fit error ~0) and, under a constant L0, the technique must give k_d L0 + k_s L0 (N+2)/(N+1) (n.r):
    the whole lobe integrated (also below the horizon) times the (n.r) moved out of the integral."""
    L0, n = 2.0, 20.0
    mat = {"type": "modified_phong", "kd": [0.3, 0.2, 0.1], "ks": [0.5, 0.5, 0.5], "exponent": n}
    spec = copy.deepcopy(SCENE)
    spec["objects"][0]["material"] = mat
    spec["lights"] = [{"type": "environment", "map": {"type": "constant", "radiance": [L0] * 3,
                                                      "resolution": [64, 32]}}]
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    tech = technique("kautz_mccool_iso", variant=variant, resolution=8, slices=4)
    state = tech.precompute(scene)
    assert float(state["objects"]["0"]["fit_error"].max()) < 1e-3
    img = tech.shade(gb, scene, state)
    px = gb.pixels()
    c = (pixel_frame(px).n * px.view).sum(-1).clamp(0, 1).double()
    want = torch.tensor(mat["kd"], dtype=torch.float64) * L0 + 0.5 * L0 * (n + 2) / (n + 1) * c[:, None]
    got = img[gb.mask].double()
    rel = (got - want).abs() / want
    assert rel.max() < 0.01, float(rel.max())   # table interpolation and the source's quadrature


def test_converges_along_resolution():
    """Nested refinement of the map (8 -> 16 -> 32): against the reference never worse beyond its
    noise, and strictly better from 8 to 32 (at 8 the paraboloid texels, ~0.5 rad, are wider than
    the N = 30 lobe)."""
    errs, noises = zip(*(_probe_error("3d", res) for res in (8, 16, 32)))
    noise = noises[0]
    # the three images are scored against the same reference, so its noise enters each relMSE
    # alike: 3x the noise bounds "never worse", 1x the noise "strictly better" (measured 4.25e-3,
    # 2.85e-3, 2.85e-3 with noise 7.2e-4: the fit's error is the floor from 16 on)
    assert errs[1] <= errs[0] + 3 * noise and errs[2] <= errs[1] + 3 * noise, (errs, noise)
    assert errs[2] < errs[0] - noise, (errs, noise)


@pytest.mark.parametrize("variant,bound", [("3d", 0.006), ("2d", 0.006)])
def test_error_against_reference(variant, bound):
    """Blinn-Phong N = 30 under sun and sky at resolution 32: measured relMSE (noise subtracted)
    2.85e-3 (3d) and 3.2e-3 (2d); the bound is ~2x the larger: the fit's radial-symmetry error and the
    (n.l) -> (n.r) approximation dominate, not the reference's noise (7e-4)."""
    err, _ = _probe_error(variant, 32)
    assert err < bound, err


def test_two_d_lobes_approach_three_d_fit():
    """Adding lobes to the 2D fit (rank-K least squares, nested) never raises its fit error, and a
    coloured Cook-Torrance fit is per channel."""
    scene = _scene(objects=[{"geometry": {"type": "sphere", "subdivisions": 2}, "material": CT}])
    from techniques.kautz_mccool_iso import fit_material
    mat = scene.objects[0].material
    errs = [float(fit_material(mat, "2d", k, 8)["fit_error"].mean()) for k in (1, 2, 3)]
    e3 = float(fit_material(mat, "3d", 1, 8)["fit_error"].mean())
    assert errs[0] >= errs[1] - 1e-9 >= errs[2] - 2e-9 >= e3 - 3e-9, (errs, e3)
    fe = fit_material(mat, "3d", 1, 8)["fit_error"]
    assert not torch.allclose(fe[0], fe[2])                     # the channels differ (coloured f0)


@pytest.mark.parametrize("material,scale", [
    ({"type": "blinn_phong", "exponent": 1.0}, 1e-6), ({"type": "blinn_phong", "exponent": 1e4}, 1e6),
    ({"type": "cook_torrance", "roughness": 1e-3}, 1.0), ({"type": "cook_torrance", "roughness": 1.0}, 1e6)])
def test_stress_inputs_stay_finite_and_dtypes_agree(material, scale):
    """Grazing views (a camera skimming the sphere's rim), extreme exponents and roughness, radiance
    scales 1e-6..1e6; float32 and float64 G-buffers agree."""
    spec = copy.deepcopy(SCENE)
    spec["objects"][0]["material"] = material
    spec["lights"] = [{"type": "environment", "map": SKY, "scale": scale}]
    spec["cameras"] = [{"position": [0, 0, 3]}, {"position": [0, 0.805, 3], "look_at": [0, 0.805, 0]}]
    scene = sl.load_scene(spec)
    probing.assert_precisions_agree(technique("kautz_mccool_iso", resolution=8, slices=4), scene, (24, 18), rtol=1e-3, atol=1e-5 * scale)


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["3d", "2d"])
def test_full_resolution_range(variant):
    probe = _probe(48, 36, 512)
    noise = probe[3]
    errs = [_error(probe, variant, res) for res in (8, 16, 32, 64)]
    assert all(b <= a + 3 * noise for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0], errs


FIG17_SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 4,
             "sun_radiance": [60, 58, 52], "turbidity": 3, "resolution": [256, 128]}


@pytest.mark.slow
@pytest.mark.parametrize("material", [
    {"type": "blinn_phong", "kd": [0.1, 0.25, 0.4], "ks": [0.5, 0.5, 0.5], "exponent": 198.0},   # m = 0.1
    {"type": "cook_torrance", "kd": [0.0, 0.0, 0.0], "ks": [1, 1, 1], "roughness": 0.3, "f0": [0.95, 0.64, 0.54]},
], ids=["blinn_phong-m0.1", "cook_torrance-m0.3"])
def test_fig17_the_3d_variant_beats_the_2d_one(material):
    """§7.3.4, Fig. 17: the 3D approximation is closer to ray tracing than the 2D one. scripts/
    repro_kautz_mccool_2d_3d.py's setting (a sphere under the sun and sky turned 20 degrees), at 32 x 24,
    spp 128, resolution 16. Measured relMSE 3d / 2d: Blinn-Phong 2.1e-3 / 4.3e-3 (m = 0.1) and
    6.1e-3 / 7.9e-3 (m = 0.3); Cook-Torrance 1.27 / 2.93 (m = 0.1) and 0.41 / 4.05 (m = 0.3): the 3D
    variant wins on all four, but for Cook-Torrance neither is close (relMSE near or above 0.4: the
    radially symmetric lobe cannot hold its off-specular peak and Fresnel), so Fig. 17's
    "indistinguishable" holds for Blinn-Phong only. Two of the four run here (the time of the slow
    suite): the ordering is asserted on both, the closeness on Blinn-Phong, its failure on Cook-Torrance."""
    spec = {"objects": [{"geometry": {"type": "sphere", "subdivisions": 4, "radius": 0.8}, "material": material}],
            "lights": [{"type": "environment", "map": FIG17_SKY, "rotate_deg": 20}],
            "cameras": [{"position": [0, 0.5, 3.0], "fov_deg": 40}], "shadows": False}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    ref = render_reference(scene, gb, spp=128, seed=0)
    err = {}
    for variant in ("3d", "2d"):
        tech = technique("kautz_mccool_iso", variant=variant, resolution=16)
        err[variant] = probing.relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask)
    assert err["3d"] < err["2d"], err
    if material["type"] == "blinn_phong":
        assert err["3d"] < 0.01, err
    else:
        assert err["3d"] > 0.1, err            # recorded: the claim's "indistinguishable" fails here


def test_batched_slices_equal_the_per_kernel_prefilter():
    """The 3D precompute sums every kernel that shares a source in one pass over the (output, source
    texel) pairs (_prefilter_slices); against the per-slice, per-channel _envfit.prefilter_channels it
    replaced (same sources, made in the same order), on a coloured Cook-Torrance (three kernels per
    slice): equal to 1e-4 of each map's largest value (measured at most 1.4e-5 on envfit_spheres_sky at
    R = 32: float32 sums)."""
    from techniques import _envfit as EF
    from techniques import _envspec as PF
    from techniques.common import environment_of
    from techniques.kautz_mccool_iso import _channel_kernels, _prefilter_slices, fit_material
    scene = _scene(objects=[{"geometry": {"type": "sphere", "subdivisions": 1}, "material": CT}])
    env = environment_of(scene)
    fit = fit_material(scene.objects[0].material, "3d", 1, 2)        # normal and grazing view
    floor = PF.texel_angle("paraboloid", 8)
    new = _prefilter_slices(env, "paraboloid", 8, fit["table"], {}, floor)
    sources = {}
    for s in range(2):
        old = EF.prefilter_channels(env, "paraboloid", 8, _channel_kernels(fit["table"][s], False), sources, floor)
        assert new[s].shape == old.shape and new[s].dtype == torch.float64
        for c in range(3):
            scale = float(old[..., c].abs().max())
            assert scale > 0
            assert float((new[s][..., c] - old[..., c]).abs().max()) <= 1e-4 * scale, (s, c)


@pytest.mark.parametrize("param,axes", [("paraboloid", [0, 1, 2]), ("cube", [0, 1, 2]), ("sphere", [0, 1])])
def test_mirror_symmetric_sums_equal_the_direct_sums_and_a_float64_reference(param, axes):
    """_group_sums reads the kernels for the canonical outputs only and applies them to the radiance
    permuted by each axis mirror (outputs and cube source are mirror-symmetric: three mirrors for the
    paraboloid and cube maps, two for the sphere map, whose rim is -Z). Against the same sums without
    the symmetry, and against a float64 sum of the same lerped kernel rows over the same texels: within
    2e-6 of each map's largest value (the old float32 node coordinate, from cos rather than from 0.5 (1 -
    cos) in float64, was 1.3e-5 to 2.1e-5 off that reference on envfit_spheres_sky at R = 32; the
    symmetric sums 3.6e-7)."""
    import math
    from techniques import _envfit as EF
    from techniques import _envspec as PF
    from techniques.common import environment_of
    from techniques.kautz_mccool_iso import _channel_kernels, _group_sums, _symmetry, _table_rows, fit_material
    scene = _scene(objects=[{"geometry": {"type": "sphere", "subdivisions": 1}, "material": CT}])
    env = environment_of(scene)
    fit = fit_material(scene.objects[0].material, "3d", 1, 2)
    tab = fit["table"][1]                                               # grazing view: the sharp slice
    kernels = _channel_kernels(tab, False)
    rows = [_table_rows(tab[c], k.support_cos) for c, k in enumerate(kernels)]
    sc = min(k.support_cos for k in kernels)
    src = EF.source_for(env, max(kernels[0].width, PF.texel_angle(param, 8)), {})
    dirs = PF.texel_directions(param, 8).reshape(-1, 3)
    out = dirs / torch.linalg.vector_norm(dirs, dim=-1, keepdim=True)
    assert _symmetry(out, src)[0] == axes
    sym = _group_sums(src, out, rows, sc)
    direct = _group_sums(src, out, rows, sc, symmetric=False)
    lo, dif = (torch.stack([r[i] for r in rows]).double() for i in (0, 1))
    a = lo.shape[1] + 1
    x = (0.5 * (1.0 - out @ src.dirs.T)).clamp(0.0, 1.0).sqrt().sqrt() * (a - 1)
    i0 = x.long().clamp(max=a - 2)
    t = (x - i0).clamp(0.0, 1.0)
    wr = src.radiance * src.weights[:, None]
    ref = torch.stack([(lo[j][i0] + dif[j][i0] * t) @ wr for j in range(3)])     # [3, N, 3]
    assert math.isfinite(float(sym.sum()))
    for j in range(3):
        scale = float(ref[j, :, j].abs().max())
        assert scale > 0
        assert float((sym[j, :, j] - direct[j, :, j]).abs().max()) <= 2e-6 * scale, j
        assert float((sym[j, :, j] - ref[j, :, j]).abs().max()) <= 2e-6 * scale, j
