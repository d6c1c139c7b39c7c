"""shadow_map: depth maps from the light, bias and PCF, scored against the shadowed reference.

Probe: configs/scenes/shadow_probe_point.yaml (teapot, sphere and torus knot over a ground plane, one
point light; two cameras) and its directional-light twin shadow_probe_sun.yaml. With point and
directional lights the reference is deterministic (exact BRDF times one shadow ray: its variance is 0),
so every comparison here is against an exact image; "noise" margins below are for the map's own
rasterisation jitter, stated where used.
"""

import math

import pytest
import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from shadelab.geometry.rays import RayScene
from shadelab.lighting.lights import incident
from techniques.common import delta_lights
from techniques.registry import technique
from tests.techniques import probing

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

POINT = ROOT / "configs/scenes/shadow_probe_point.yaml"
SUN = ROOT / "configs/scenes/shadow_probe_sun.yaml"
W, H = 64, 48


def relmse(img, ref, mask, sel=None):
    x, y = img[mask].double(), ref.radiance[mask].double()
    noise = ref.variance[mask].double() / (y * y + 0.01)
    e = (x - y) ** 2 / (y * y + 0.01) - noise
    if sel is not None:
        e = e[sel]
    return float(e.mean())


_cache = {}


def probe(path=POINT, w=W, h=H):
    key = (str(path), w, h)
    if key not in _cache:
        scene = sl.load_scene(path)
        gb = sl.rasterize(scene, w, h)
        _cache[key] = (scene, gb, render_reference(scene, gb, spp=8, replicas=8))
    return _cache[key]


def run(scene, gb, **params):
    tech = technique("shadow_map", **params)
    assert tech.supports(scene) is None
    return tech.shade(gb, scene, tech.precompute(scene))


def ray_visibility(scene, gb):
    """The reference's own shadow-ray visibility of the first light per foreground pixel ``[N]``."""
    px = gb.pixels()
    x = px.position.double()
    ng = px.geometric_normal.double()
    rs = RayScene([o.mesh for o in scene.objects])
    eps = 2e-5 * rs.extent
    wi, _, dist = incident(delta_lights(scene)[0], x)
    side = torch.sign((ng * wi).sum(-1, keepdim=True))
    return ~rs.occluded(x + eps * side * ng, wi, dist - 2 * eps), (ng * wi).sum(-1)


def test_analytic_case_axis_aligned_square_under_the_sun():
    """The sun straight down on a square occluder over a plane: the shadow is the square's footprint.
    Away from the footprint's edge (more than 2 texels), nearest-texel shadow mapping is exact: the
    image equals the exact reference to float precision there."""
    spec = {"objects": [{"geometry": {"type": "plane", "size": 1.0}, "transform": {"translate": [0, 0.5, 0]},
                         "material": {"type": "lambert", "kd": 0.5}},
                        {"geometry": {"type": "plane", "size": 4.0}, "material": {"type": "lambert", "kd": 0.8}}],
            "lights": [{"type": "directional", "direction": [0, -1, 0], "irradiance": [2, 2, 2]}],
            "cameras": [{"position": [0.3, 2.5, 2.5], "look_at": [0, 0, 0]}]}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, W, H)
    ref = render_reference(scene, gb, spp=8)
    res = 128
    img = run(scene, gb, resolution=res, filter="nearest", bias=1e-3)
    px = gb.pixels()
    x = px.position.double()
    texel = 2 * 2.0 * 1.01 * math.sqrt(2) / res          # square frustum over the box's corners, 1 % margin
    ground = px.instance == 1
    edge_dist = (x[:, [0, 2]].abs().max(dim=1).values - 0.5).abs()
    far = ground & (edge_dist > 2 * texel)
    assert far.sum() > 500
    got, want = img[gb.mask][far], ref.radiance[gb.mask][far]
    assert torch.allclose(got, want, rtol=1e-5, atol=1e-6)
    inside = far & (x[:, [0, 2]].abs().max(dim=1).values < 0.5)
    assert inside.sum() > 20 and (got[inside[far]] == 0).all()          # the umbra is black, as it should be


def test_depth_maps_hold_linear_depth():
    """The cube faces and the orthographic map store eye depth along the light's axis: a plane at a
    known distance reads back that distance (24-bit depth buffer, linearised)."""
    spec = {"objects": [{"geometry": {"type": "plane", "size": 40.0}, "material": {"type": "lambert"}}],
            "lights": [{"type": "point", "position": [0.3, 2.0, -0.2], "intensity": [1, 1, 1]},
                       {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}],
            "cameras": [{"position": [0, 3, 3], "look_at": [0, 0, 0]}]}
    scene = sl.load_scene(spec)
    st = technique("shadow_map", resolution=32).precompute(scene)
    point, sun = st["lights"]
    down = point["maps"][3]                                  # the -Y face looks straight at the plane
    assert torch.isfinite(down).all() and torch.allclose(down, torch.full_like(down, 2.0), rtol=1e-5)
    assert torch.isinf(point["maps"][2]).all()                # +Y face: nothing above the light
    m = sun["maps"][0]
    hit = torch.isfinite(m)
    assert hit.float().mean() > 0.3
    assert (m[hit] - m[hit].mean()).abs().max() < 1e-5 * m[hit].mean()   # a horizontal plane: constant depth


def test_error_bound_against_the_shadowed_reference():
    """Defaults (512 texels, pcf2, bias 0.02) on the point probe. Measured relMSE 1.1e-3 (the shadow
    boundary's O(texel) band and PCF's soft edge); bound 2e-3 (~2x). Without shadows the error is
    0.083 (75x), so the bound is not met trivially."""
    scene, gb, ref = probe()
    e = relmse(run(scene, gb), ref, gb.mask)
    assert e < 2e-3
    unshadowed = relmse(run(scene, gb, bias=1e9), ref, gb.mask)   # a bias larger than the scene: no shadow
    assert unshadowed > 20 * e


def test_error_falls_as_the_resolution_doubles():
    """pcf2, bias 0.05, 64 -> 512 texels per face: boundary misclassification is O(texel), so each
    doubling must not be worse (the reference has no noise; a 2 % slack covers the rasteriser putting
    a texel centre on either side of an edge), and 512 is strictly better than 64 (measured 1.08e-2,
    3.8e-3, 1.9e-3, 1.46e-3)."""
    scene, gb, ref = probe()
    errs = [relmse(run(scene, gb, resolution=r, filter="pcf2", bias=0.05), ref, gb.mask) for r in (64, 128, 256, 512)]
    for a, b in zip(errs, errs[1:]):
        assert b <= 1.02 * a, errs
    assert errs[-1] < 0.3 * errs[0], errs


def test_bias_curve_has_acne_and_leak_arms():
    """At 256 texels: bias 0 gives acne everywhere the map's texel-centre depths lie above the surface
    (measured 0.37), a bias as large as the objects lets light leak under them (peter panning,
    measured 0.08 at 1.0), with a minimum between (measured 1.9e-3 at 0.03)."""
    scene, gb, ref = probe()
    biases = [0.0, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0]
    errs = [relmse(run(scene, gb, resolution=256, filter="pcf2", bias=b), ref, gb.mask) for b in biases]
    k = min(range(len(errs)), key=errs.__getitem__)
    assert 0 < k < len(errs) - 1, errs
    assert errs[0] > 10 * errs[k] and errs[-1] > 10 * errs[k], errs
    assert all(errs[i] >= errs[i + 1] for i in range(k)), errs           # acne falls as the bias grows
    assert all(errs[i] <= errs[i + 1] for i in range(k, len(errs) - 1)), errs   # then the leaks grow


def test_pcf_gives_fractional_visibility_and_lowers_the_boundary_error():
    """Nearest is a binary test; pcf2 (bilinear 2x2) gives fractions on shadow edges, and on the
    boundary pixels (those whose exact visibility differs from a 4-neighbour's) its error is lower
    (measured at 128 texels: nearest 0.035, pcf2 0.020). The wider boxes blur past the hard
    reference edge (pcf3 0.040, pcf5 0.058): against exact hard shadows only the texel-sized
    bilinear kernel pays; that shape is asserted too."""
    scene, gb, ref = probe()
    px = gb.pixels()
    tech_n = technique("shadow_map", resolution=128, filter="nearest", bias=0.05)
    tech_p = technique("shadow_map", resolution=128, filter="pcf2", bias=0.05)
    st = tech_n.precompute(scene)
    vn = tech_n.visibility(st["lights"][0], px.position)
    vp = tech_p.visibility(st["lights"][0], px.position)
    assert set(vn.unique().tolist()) <= {0.0, 1.0}
    frac = (vp > 0.01) & (vp < 0.99)
    assert frac.sum() > 20
    vis, _ = ray_visibility(scene, gb)
    img = px.scatter(vis.double()[:, None])[..., 0]
    edge = torch.zeros_like(img, dtype=torch.bool)
    m = gb.mask
    for dy, dx in ((0, 1), (1, 0)):
        a, b = img[:, dy:, dx:], img[:, :img.shape[1] - dy, :img.shape[2] - dx]
        both = m[:, dy:, dx:] & m[:, :m.shape[1] - dy, :m.shape[2] - dx]
        d = (a != b) & both
        edge[:, dy:, dx:] |= d
        edge[:, :img.shape[1] - dy, :img.shape[2] - dx] |= d
    sel = edge[m]
    assert sel.sum() > 50
    en = relmse(tech_n.shade(gb, scene, st), ref, m, sel)
    ep = relmse(tech_p.shade(gb, scene, st), ref, m, sel)
    assert ep < 0.8 * en, (en, ep)
    e5 = relmse(technique("shadow_map", resolution=128, filter="pcf5", bias=0.05).shade(gb, scene, st), ref, m, sel)
    assert e5 > ep


def test_cube_faces_read_by_axis_equal_the_full_product_bit_for_bit(monkeypatch):
    """The cube map's light frame by signed axes (each face coordinate one world coordinate times +-1
    plus the translation) equals the general form (every face's ``views @ x``, an [N, 6, 3] product,
    the face of greatest depth) bit for bit, in float32 and float64, and so do the visibilities of
    every filter through it; a rotation that is no signed permutation takes the general form."""
    from techniques import shadow_map as sm

    scene = sl.load_scene(POINT)
    gb = sl.rasterize(scene, 32, 24)
    axes = sm._axes
    entry = technique("shadow_map", resolution=32).precompute(scene)["lights"][0]
    assert axes(entry["views"]) is not None
    for dtype in (torch.float32, torch.float64):
        x = gb.pixels().position.to(dtype)
        g = torch.Generator().manual_seed(2)
        x = torch.cat([x, (4 * torch.rand(500, 3, generator=g) - 2).to(dtype)])   # and points all around
        for filt in ("nearest", "pcf2", "pcf5"):
            tech = technique("shadow_map", resolution=32, filter=filt)
            face, z, lx, ly = sm._light_frame(entry, x)
            v = entry["views"].to(dtype)
            local = torch.einsum("fij,nj->nfi", v[:, :3, :3], x) + v[:, :3, 3][None]
            sel = torch.arange(x.shape[0])
            assert torch.equal(face, (-local[..., 2]).argmax(1))
            for got, want in ((z, -local[sel, face, 2]), (lx, local[sel, face, 0]), (ly, local[sel, face, 1])):
                assert torch.equal(got, want)
            fast = tech.visibility(entry, x)
            monkeypatch.setattr(sm, "_axes", lambda views: None)
            assert torch.equal(fast, tech.visibility(entry, x))
            monkeypatch.setattr(sm, "_axes", axes)
    skew = entry["views"].clone()
    skew[:, :3, :3] *= 1 + 1e-12
    assert axes(skew) is None                                    # not exactly +-1 and 0: the general form


def test_batched_lookup_equals_a_per_pixel_loop():
    """An independent per-pixel Python loop (face by the dominant axis, texel coordinates, each filter's
    taps and weights written out) gives the batched kernel's visibility on sampled pixels."""
    scene, gb, _ = probe()
    px = gb.pixels()
    g = torch.Generator().manual_seed(1)
    pick = torch.randperm(px.count, generator=g)[:60]
    x = px.position.double()[pick]
    for filt in ("nearest", "pcf2", "pcf3"):
        tech = technique("shadow_map", resolution=64, filter=filt, bias=0.05)
        st = tech.precompute(scene)
        entry = st["lights"][0]
        got = tech.visibility(entry, x)
        light = scene.spec["lights"][0]["position"]
        maps, views = entry["maps"].double(), entry["views"]
        res = maps.shape[-1]
        for k in range(x.shape[0]):
            d = [float(x[k, i]) - light[i] for i in range(3)]
            axis = max(range(3), key=lambda i: abs(d[i]))
            face = 2 * axis + (0 if d[axis] > 0 else 1)               # +X, -X, +Y, -Y, +Z, -Z
            loc = views[face, :3, :3] @ x[k] + views[face, :3, 3]
            z = -float(loc[2])
            assert abs(z - abs(d[axis])) < 1e-9
            col = (float(loc[0]) / z + 1) * res / 2 - 0.5
            row = (1 - float(loc[1]) / z) * res / 2 - 0.5

            def lit(r, c):
                r, c = min(max(r, 0), res - 1), min(max(c, 0), res - 1)
                return 1.0 if z <= float(maps[face, r, c]) + 0.05 else 0.0

            if filt == "nearest":
                want = lit(round(row), round(col))
            elif filt == "pcf2":
                r0, c0 = math.floor(row), math.floor(col)
                fr, fc = row - r0, col - c0
                want = ((1 - fr) * (1 - fc) * lit(r0, c0) + (1 - fr) * fc * lit(r0, c0 + 1)
                        + fr * (1 - fc) * lit(r0 + 1, c0) + fr * fc * lit(r0 + 1, c0 + 1))
            else:
                want = sum(lit(round(row) + i, round(col) + j) for i in (-1, 0, 1) for j in (-1, 0, 1)) / 9
            assert abs(float(got[k]) - want) < 1e-9, (filt, k)


def test_self_shadowing_on_the_occluding_probe():
    """The probe's casters shadow the ground and themselves: the map finds (almost) exactly the
    reference's shadowed pixels (lit side only), at 1024 texels with nearest filtering."""
    scene, gb, ref = probe()
    tech = technique("shadow_map", resolution=1024, filter="nearest", bias=0.02)
    st = tech.precompute(scene)
    v = tech.visibility(st["lights"][0], gb.pixels().position)
    vis, cos = ray_visibility(scene, gb)
    lit_side = cos > 0.05
    shadowed = (~vis & lit_side).float().mean()
    assert shadowed > 0.05                                        # the probe does occlude
    wrong = ((v > 0.5) != vis) & lit_side
    assert wrong.float().mean() < 0.01                             # measured 0.29 % (shadowed: 8.7 %)


def test_directional_light_probe():
    """The sun probe: the fitted orthographic map. Measured relMSE 2.3e-2 at 256 texels (bias 0.1),
    7.7e-3 at 1024 (3 ground pixels on the boundary carry most of it); bounds 2x."""
    scene, gb, ref = probe(SUN)
    assert relmse(run(scene, gb, resolution=256, bias=0.1), ref, gb.mask) < 5e-2
    assert relmse(run(scene, gb, resolution=1024, bias=0.1), ref, gb.mask) < 1.6e-2


def test_float32_and_float64_agree_and_stress_inputs_stay_finite():
    spec = {"objects": [{"geometry": {"type": "sphere", "radius": 0.4, "subdivisions": 2},
                         "transform": {"translate": [0, 0.0, 0]},
                         "material": {"type": "blinn_phong", "kd": 0.3, "ks": 0.5, "exponent": 1e4}},
                        {"geometry": {"type": "plane", "size": 4}, "transform": {"translate": [0, -0.4, 0]},
                         "material": {"type": "cook_torrance", "kd": 0.2, "ks": 0.8, "roughness": 1e-3, "f0": 1.0}}],
            "cameras": [{"position": [0, -0.39, 3], "look_at": [0, -0.2, 0]}, {"position": [0, 2, 2.5]}]}
    for scene in probing.shadow_stress_scenes(spec, ground_y=-0.4):
        for filt in ("nearest", "pcf2", "pcf5"):
            # depth ties at a texel may flip in float32
            tech = technique("shadow_map", resolution=64, filter=filt, bias=0.01)
            probing.assert_precisions_agree(tech, scene, (32, 24), rtol=1e-4, atol_of_max=1e-6, fraction=0.995)


@pytest.mark.slow
def test_full_resolution_range_and_filters():
    """64 -> 2048 texels, every filter, on the point probe at bias 0.02
    and 0.05 and 0.1 (best of the three): each filter's error at 2048 is below a third of its error at
    64, and the sequence never rises by more than 5 %. Measured strictly falling for every filter:
    nearest 1.6e-2 -> 2.4e-4, pcf2 9.0e-3 -> 2.2e-4, pcf3 1.8e-2 -> 4.8e-4, pcf5 2.7e-2 -> 7.5e-4."""
    scene, gb, ref = probe()
    resolutions = (64, 128, 256, 512, 1024, 2048)
    states = {r: technique("shadow_map", resolution=r).precompute(scene) for r in resolutions}   # bias-free
    for filt in ("nearest", "pcf2", "pcf3", "pcf5"):
        errs = []
        for r in resolutions:
            techs = [technique("shadow_map", resolution=r, filter=filt, bias=b) for b in (0.02, 0.05, 0.1)]
            errs.append(min(relmse(t.shade(gb, scene, states[r]), ref, gb.mask) for t in techs))
        assert errs[-1] < errs[0] / 3, (filt, errs)
        for a, b in zip(errs, errs[1:]):
            assert b <= 1.05 * a, (filt, errs)
