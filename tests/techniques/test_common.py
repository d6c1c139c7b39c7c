"""techniques.common's one light loop: DESIGN.md's hemisphere rule, the reference's, for every technique.

The probe is one quad in the xz-plane (geometric normal +y) whose vertex normals all lean towards +x,
n_s = (1, 0.2, 0) / |.| (79 degrees from n_g), so that the shading and the geometric normal disagree
about light and view:

- seen from above (n_g . v > 0, n_s . v > 0), a light from wi = (1, -0.1, 0) is above n_s but below n_g:
  it must give nothing (light_contributes: n_g . wi <= 0);
- seen from below (n_g . v < 0: the back of the one-sided quad) while n_s . v > 0, a light from +y
  above both normals must give nothing either (light_contributes: front_facing fails), though n_s
  faces both the eye and the light. (Every per-pixel loop before the shared one lit this back side: they
  tested lit_side, some also wo_l.z > 0, which holds here; shadow_volume's volumes happened to shadow it.)
"""

import math

import pytest
import torch

import shadelab as sl
from shadelab.brdf.shading import front_facing, light_contributes, lit_side, shading_frame
from shadelab.reference.renderer import render_reference
from techniques.common import direct_delta, light_loop, pixel_frame, shade_delta
from techniques.registry import technique

W, H = 32, 24
NS = [1.0, 0.2, 0.0]
ABOVE = {"position": [2.5, 3.0, 0.0], "look_at": [0, 0, 0], "fov_deg": 45}
BELOW = {"position": [3.0, -1.5, 0.0], "look_at": [0, 0, 0], "fov_deg": 45}
FROM_ABOVE = {"type": "directional", "direction": [0, -1, 0], "irradiance": [2, 2, 2]}         # wi = +y
UNDER_NG = {"type": "directional", "direction": [-1, 0.1, 0], "irradiance": [2, 2, 2]}         # wi = (1, -0.1, 0)

BLINN = {"type": "blinn_phong", "kd": [0.5, 0.4, 0.3], "ks": 0.3, "exponent": 20}
CT = {"type": "cook_torrance", "kd": 0.2, "ks": 0.6, "roughness": 0.3, "f0": 0.9}
# (technique, parameters, material) for the techniques whose delta lights go through the one loop
PIXEL_TECHNIQUES = [
    ("phong_per_pixel", {}, BLINN),
    ("bump_blinn_phong", {"resolution": 16}, BLINN),
    ("heidrich_seidel_ct", {"resolution": 16}, CT),
    ("heidrich_seidel_banks", {"resolution": 16}, {"type": "banks", "kd": 0.3, "ks": 0.5, "exponent": 20}),
    ("kautz_seidel_sv", {"resolution": 16},
     {"type": "ward", "kd": 0.2, "ks": 0.3, "alpha_x": 0.2, "alpha_y": 0.4}),
    ("separable_svd", {"resolution": 8, "terms": 2}, CT),
    ("homomorphic_factorization", {"resolution": 8}, CT),
    ("mcallister_sbrdf", {"lobes": 1}, BLINN),
    ("shadow_volume", {}, BLINN),
    ("shadow_map", {"resolution": 64}, BLINN),
]
# per-vertex techniques: a vertex has no geometric normal (its normal stands for n_s and n_g), so only
# the back-facing case applies to them
VERTEX_TECHNIQUES = [("opengl_gouraud", {}, BLINN), ("vertex_analytic", {}, BLINN)]


@pytest.fixture(scope="module")
def quad_obj(tmp_path_factory):
    path = tmp_path_factory.mktemp("probe") / "leaning_quad.obj"
    lines = ["v -1 0 1", "v 1 0 1", "v 1 0 -1", "v -1 0 -1", "vn %g %g %g" % tuple(NS),
             "f 1//1 2//1 3//1", "f 1//1 3//1 4//1"]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def probe(quad_obj, material, lights, camera, extra=()):
    return sl.load_scene({
        "objects": [{"name": "quad", "geometry": {"type": "file", "path": quad_obj}, "material": material},
                    *extra],
        "lights": lights, "cameras": [camera], "shadows": True})


def render(key, params, scene):
    tech = technique(key, **params)
    assert tech.supports(scene) is None, tech.supports(scene)
    gb = sl.rasterize(scene, W, H)
    return gb, tech.shade(gb, scene, tech.precompute(scene))


def test_the_probe_is_what_it_claims(quad_obj):
    """The quad's pixels have the normals, views and light directions the cases need."""
    for camera, facing in ((ABOVE, True), (BELOW, False)):
        gb = sl.rasterize(probe(quad_obj, BLINN, [FROM_ABOVE], camera), W, H)
        px = gb.pixels()
        assert px.count > 100
        ns = torch.tensor(NS, dtype=gb.dtype) / math.hypot(*NS)
        assert torch.allclose(px.shading_normal, ns.expand_as(px.shading_normal), atol=1e-5)
        assert torch.allclose(px.geometric_normal, torch.tensor([0.0, 1.0, 0.0]).expand_as(px.geometric_normal))
        assert (front_facing(px.geometric_normal, px.view) == facing).all()
        assert ((px.shading_normal * px.view).sum(-1) > 0).all()
        frame = pixel_frame(px)
        assert torch.allclose(frame.n, px.shading_normal)              # n_s faces the eye: the BRDF's frame
        up = torch.tensor([0.0, 1.0, 0.0]).expand_as(px.view)
        assert lit_side(frame, px.geometric_normal, up).all()           # light from +y is above both normals
        assert (light_contributes(frame, px.geometric_normal, px.view, up) == facing).all()
        under = torch.nn.functional.normalize(torch.tensor([1.0, -0.1, 0.0]), dim=0).expand_as(px.view)
        assert ((frame.n * under).sum(-1) > 0).all() and ((px.geometric_normal * under).sum(-1) < 0).all()
        assert not light_contributes(frame, px.geometric_normal, px.view, under).any()


@pytest.mark.parametrize("key,params,material", PIXEL_TECHNIQUES, ids=[t[0] for t in PIXEL_TECHNIQUES])
def test_light_below_the_geometric_normal_gives_nothing(quad_obj, key, params, material):
    """A light above the interpolated normal but below the geometric one lights no pixel of any technique,
    as in the reference; the same technique under a light above both lights the quad (the control)."""
    gb, img = render(key, params, probe(quad_obj, material, [UNDER_NG], ABOVE))
    assert gb.mask.sum() > 100 and torch.isfinite(img).all()
    assert (img == 0).all()
    gb, lit = render(key, params, probe(quad_obj, material, [FROM_ABOVE], ABOVE))
    assert (lit[gb.mask].sum(-1) > 0).float().mean() > 0.9


@pytest.mark.parametrize("key,params,material", PIXEL_TECHNIQUES + VERTEX_TECHNIQUES,
                         ids=[t[0] for t in PIXEL_TECHNIQUES + VERTEX_TECHNIQUES])
def test_the_back_of_the_surface_gives_nothing(quad_obj, key, params, material):
    """Seen from below, the one-sided quad reflects nothing, though its shading normal faces both the eye
    and a light above: the front-facing half of the rule."""
    gb, img = render(key, params, probe(quad_obj, material, [FROM_ABOVE], BELOW))
    assert gb.mask.sum() > 100 and torch.isfinite(img).all()
    assert (img == 0).all()


def test_the_loop_is_the_reference_point_light_term(quad_obj):
    """direct_delta (the loop with the exact BRDF) equals the reference's deterministic point and
    directional light term to float32 rounding, on the leaning quad seen from above and from below and a
    sphere beside it (lit and unlit sides, a terminator), without shadows."""
    extra = [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.4, "subdivisions": 2},
              "transform": {"translate": [0.0, 0.5, -0.3]}, "material": CT}]
    lights = [{"type": "point", "position": [0.5, 2.0, 1.5], "intensity": [4, 3, 2]}, UNDER_NG]
    for camera in (ABOVE, BELOW):
        scene = sl.load_scene({"objects": [{"name": "quad", "geometry": {"type": "file", "path": quad_obj},
                                            "material": BLINN}, *extra],
                               "lights": lights, "cameras": [camera], "shadows": False})
        gb = sl.rasterize(scene, W, H)
        ref = render_reference(scene, gb, spp=8, replicas=8, cache=False)
        img = gb.pixels().scatter(direct_delta(gb, scene))
        scale = float(ref.radiance.max())
        assert scale > 0
        assert float(ref.variance.max()) < 1e-12 * scale ** 2          # delta lights only: deterministic
        assert torch.allclose(img, ref.radiance, rtol=1e-5, atol=1e-6 * scale)
        back = ~front_facing(gb.pixels().geometric_normal, gb.pixels().view)
        assert back.sum() > 100 if camera is BELOW else back.sum() == 0   # the quad's back is in the probe


def test_the_loop_takes_a_term_a_visibility_and_a_frame(quad_obj):
    """shade_delta's pieces: the term gets local directions in the frame given and the rule's mask; the
    visibility multiplies each light by index; unlit lanes are dropped by torch.where, so a term that is
    NaN there does no harm."""
    scene = probe(quad_obj, BLINN, [FROM_ABOVE, UNDER_NG], ABOVE)
    gb = sl.rasterize(scene, W, H)
    px = gb.pixels()
    seen = []

    def term(wi_l, wo_l, lit):
        seen.append(lit.clone())
        return torch.where(lit[:, None], wi_l[:, 2:3].expand(-1, 3), float("nan"))

    out = shade_delta(gb, scene, term, visibility=lambda i, wi, dist: torch.full_like(dist, 0.5 + i))
    assert torch.isfinite(out).all() and seen[0].all() and not seen[1].any()
    cos = (px.shading_normal[:, 1:2]).expand(-1, 3)                      # n_s . (+y), in n_s's frame
    assert torch.allclose(out, 0.5 * 2.0 * cos, rtol=1e-6)
    # a frame on the geometric normal instead (as a technique with its own normals would pass)
    flat = shading_frame(px.geometric_normal, px.geometric_normal, px.tangent, px.view)
    out = shade_delta(gb, scene, lambda wi_l, wo_l, lit: wi_l[:, 2:3].expand(-1, 3), frame=flat)
    assert torch.allclose(out, torch.full_like(out, 2.0), rtol=1e-6)
    # the same loop at arbitrary points (float64 here) with the BRDF-free term
    pos = px.position.double()
    got = light_loop(scene, pos, flat, px.geometric_normal.double(), px.view.double(),
                     lambda wi_l, wo_l, lit: torch.ones_like(wi_l), dtype=torch.float64)
    assert got.dtype == torch.float64 and torch.allclose(got, torch.full_like(got, 2.0))


# --------------------------------------------------------------------------- the fused Blinn-Phong loop
# techniques._fused.blinn_phong_delta is direct_delta's path where every material is blinn_phong: the
# same sum reassociated (colours factored out of the light sum, tan^2 theta_h from |h x n|^2 instead of
# the tangent frame). Checked against the straightforward loop below (the BRDF module's eval per object
# and light, light_contributes, torch.where), in float64 (to 1e-12 relative: the maths is the same) and
# float32 (to 2e-5 relative, max over the pixels, values above 1e-3 of the brightest).

def straightforward_direct(gb, scene, visibility=None):
    """The oracle: per light and object, BlinnPhong.eval in the pixel frame, masked by light_contributes."""
    from shadelab import brdf as brdf_module
    from shadelab.lighting.lights import incident
    from techniques.common import delta_lights

    px = gb.pixels()
    frame = pixel_frame(px)
    wo_l = torch.stack([(px.view * a).sum(-1) for a in (frame.t, frame.b, frame.n)], -1)
    total = torch.zeros(px.count, 3, dtype=gb.dtype)
    for i, light in enumerate(delta_lights(scene)):
        wi, e, dist = incident(light, px.position)
        wi_l = torch.stack([(wi * a).sum(-1) for a in (frame.t, frame.b, frame.n)], -1)
        lit = light_contributes(frame, px.geometric_normal, px.view, wi)
        for k, obj in enumerate(scene.objects):
            sel = px.instance == k
            uv = px.material_uv()[sel].double() if obj.material.is_textured else None
            params = obj.material.params_at(uv, int(sel.sum()), gb.dtype)
            f = brdf_module.get(obj.material.model).eval(wi_l[sel], wo_l[sel], params) * e[sel]
            if visibility is not None:
                f = f * visibility(i, wi, dist)[sel][:, None]
            total[sel] += torch.where(lit[sel][:, None], f, 0.0)
    return total


TEXTURED_BLINN = {"type": "blinn_phong", "kd": {"type": "checker", "values": [[0.6, 0.2, 0.1], [0.1, 0.3, 0.5]],
                                                "tiling": [4, 4]},
                  "ks": 0.4, "exponent": {"type": "checker", "values": [8, 200], "tiling": [2, 2]}}


GLOSSY_BLINN = {"type": "blinn_phong", "kd": [0.1, 0.2, 0.3], "ks": [0.9, 0.6, 0.3], "exponent": 900}


def fused_probe(quad_obj, ball_material, camera, lights):
    """The leaning quad (BLINN) and a sphere of ``ball_material`` above it."""
    ball = {"name": "ball", "geometry": {"type": "sphere", "radius": 0.4, "subdivisions": 2},
            "transform": {"translate": [0.0, 0.5, -0.3]}, "material": ball_material}
    return sl.load_scene({"objects": [{"name": "quad", "geometry": {"type": "file", "path": quad_obj},
                                       "material": BLINN}, ball],
                          "lights": lights, "cameras": [camera], "shadows": False})


FUSED_LIGHTS = [{"type": "point", "position": [0.5, 2.0, 1.5], "intensity": [4, 3, 2]}, UNDER_NG, FROM_ABOVE,
                {"type": "directional", "direction": [0.3, -0.4, -1.0], "irradiance": [0.5, 1.0, 2.0]}]


@pytest.mark.parametrize("dtype,rel", [(torch.float64, 1e-12), (torch.float32, 2e-5)], ids=["float64", "float32"])
@pytest.mark.parametrize("ball_material", [GLOSSY_BLINN, TEXTURED_BLINN], ids=["constant", "textured"])
@pytest.mark.parametrize("camera", [ABOVE, BELOW], ids=["above", "below"])
def test_fused_blinn_phong_equals_the_straightforward_loop(quad_obj, ball_material, camera, dtype, rel):
    """direct_delta's fused path (two objects, point and directional lights, the leaning quad's
    normals, textured kd and exponent) against the BRDF module's eval per light and object, and
    against direct_delta's generic loop (fused=False); in float64 and float32."""
    scene = fused_probe(quad_obj, ball_material, camera, FUSED_LIGHTS)
    gb = sl.rasterize(scene, W, H, dtype=dtype)
    fused = direct_delta(gb, scene)
    assert fused.dtype == dtype and torch.isfinite(fused).all()
    oracle = straightforward_direct(gb, scene)
    generic = direct_delta(gb, scene, fused=False)
    scale = float(oracle.abs().max())
    assert scale > 0 and (oracle > 0).any(-1).float().mean() > (0.3 if camera is ABOVE else 0.02)
    for other in (oracle, generic):
        err = (fused - other).abs() / other.abs().clamp_min(1e-3 * scale)
        assert float(err.max()) < rel, float(err.max())
    assert torch.equal(fused == 0, oracle == 0) or dtype == torch.float32   # the same lanes lit


def test_fused_blinn_phong_with_visibility_and_explicit_lights(quad_obj):
    """The fused path calls visibility(i, wi, dist) with each light's own index and world direction,
    in the order of the lights given (points and directions mixed), as the generic loop does."""
    scene = fused_probe(quad_obj, GLOSSY_BLINN, ABOVE, FUSED_LIGHTS)
    gb = sl.rasterize(scene, W, H, dtype=torch.float64)
    px = gb.pixels()

    def vis(i, wi, dist):
        assert wi.shape == (px.count, 3) and dist.shape == (px.count,)
        return (0.25 + 0.25 * i) * (wi[:, 1] > 0.5).to(wi.dtype) + 0.1

    fused = direct_delta(gb, scene, visibility=vis)
    assert torch.allclose(fused, straightforward_direct(gb, scene, vis), rtol=1e-12, atol=0)
    from techniques.common import delta_lights
    lights = delta_lights(scene)[::-1]
    assert torch.allclose(direct_delta(gb, scene, lights=lights, visibility=vis),
                          direct_delta(gb, scene, lights=lights, visibility=vis, fused=False), rtol=1e-12, atol=0)


def test_keep_and_select_columns_are_exact():
    """keep drops masked lanes to +0.0 whatever they hold (Inf, NaN) and keeps the others bit for bit;
    select_columns is torch.where, exactly, in float32 and float64."""
    from techniques._fused import keep, lit_bits, select_columns

    for dtype in (torch.float32, torch.float64):
        x = torch.tensor([1.5, float("inf"), float("nan"), -2.0, 1e-30, -0.0], dtype=dtype)
        mask = torch.tensor([True, False, False, True, True, False])
        got = keep(x.clone(), lit_bits(mask, dtype))
        want = torch.where(mask, x, 0.0)
        assert torch.equal(got.view(torch.uint8), want.view(torch.uint8))
        a = tuple(torch.randn(50, dtype=dtype) for _ in range(3))
        b = tuple(torch.randn(50, dtype=dtype) for _ in range(3))
        m = torch.rand(50) > 0.5
        for s, x, y in zip(select_columns(m, a, b), a, b):
            assert torch.equal(s, torch.where(m, x, y))


@pytest.mark.slow
def test_compiled_blinn_phong_equals_eager(quad_obj, tmp_path, monkeypatch):
    """torch.compile of the fused kernel (SHADELAB_COMPILE=1) gives the eager kernel's image to float32
    rounding (2e-6 relative), and the same in float64 (1e-12). Compiles (tens of seconds cold)."""
    from techniques import _fused

    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "inductor"))
    for dtype, rel in ((torch.float32, 2e-6), (torch.float64, 1e-12)):
        scene = fused_probe(quad_obj, GLOSSY_BLINN, ABOVE, FUSED_LIGHTS)
        gb = sl.rasterize(scene, W, H, dtype=dtype)
        eager = direct_delta(gb, scene)
        monkeypatch.setenv(_fused.COMPILE_ENV, "1")
        compiled = direct_delta(gb, scene)
        monkeypatch.setenv(_fused.COMPILE_ENV, "0")
        scale = float(eager.abs().max())
        err = (compiled - eager).abs() / eager.abs().clamp_min(1e-3 * scale)
        assert float(err.max()) < rel, float(err.max())


# ------------------------------------------------- the fused entries of the delta-light family (issue 14)

def bumped_normals(gb):
    """A perturbed unit normal per foreground pixel (a technique's own normal), world [N, 3]."""
    px = gb.pixels()
    wobble = torch.stack([torch.sin(7.0 * px.position[:, 0]), torch.cos(5.0 * px.position[:, 2]),
                          torch.sin(3.0 * px.position[:, 1])], -1)
    n = px.shading_normal + 0.35 * wobble.to(gb.dtype)
    return n / n.norm(dim=-1, keepdim=True)


@pytest.mark.parametrize("dtype,rel", [(torch.float64, 1e-12), (torch.float32, 2e-5)], ids=["float64", "float32"])
@pytest.mark.parametrize("camera", [ABOVE, BELOW], ids=["above", "below"])
def test_blinn_phong_sum_takes_a_techniques_normal_and_kilgards_clamp(quad_obj, camera, dtype, rel):
    """blinn_phong_sum (the fused kernel's entry for bump_blinn_phong's normal and Kilgard's clamp) against
    the generic loop: blinn_phong's eval in shading_frame(normal, n_g, tangent, view), the clamp
    min(1, 8 max(n_0.l, 0)) on the unperturbed normal n_0 as a visibility; float64 1e-12, float32 2e-5."""
    from techniques.common import blinn_phong_columns, blinn_phong_sum, eval_scene_brdf, object_groups

    scene = fused_probe(quad_obj, GLOSSY_BLINN, camera, FUSED_LIGHTS)
    gb = sl.rasterize(scene, W, H, dtype=dtype)
    px = gb.pixels()
    bumped = bumped_normals(gb)
    material, index = blinn_phong_columns(scene, px, dtype)
    fused = blinn_phong_sum(scene, px.position, bumped, px.geometric_normal, px.view, material, index,
                            clamp_normal=px.normal)
    groups = object_groups(scene, px, dtype)
    frame = shading_frame(bumped, px.geometric_normal, px.tangent, px.view)
    oracle = shade_delta(gb, scene, lambda wi_l, wo_l, lit: eval_scene_brdf(groups, wi_l, wo_l),
                         visibility=lambda i, wi, dist: (8.0 * (px.normal * wi).sum(-1)).clamp(0.0, 1.0),
                         frame=frame)
    assert fused.dtype == dtype and torch.isfinite(fused).all()
    scale = float(oracle.abs().max())
    assert scale > 0 and (oracle > 0).any(-1).float().mean() > (0.3 if camera is ABOVE else 0.02)
    err = (fused - oracle).abs() / oracle.abs().clamp_min(1e-3 * scale)
    assert float(err.max()) < rel, float(err.max())
    # the clamp darkens something, and without it the sum is the frame's plain loop
    plain = blinn_phong_sum(scene, px.position, bumped, px.geometric_normal, px.view, material, index)
    assert (plain > fused * (1 + 1e-3)).any() and (plain >= fused * (1 - 1e-6)).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("precision", ["fp32", "fp16", "8bit"])
def test_lookup_layers_is_lookup_2d_per_layer_exactly(precision, dtype):
    """One gather over a stack of tables (each point in its own layer) gives _tables.lookup_2d's values bit
    for bit, points outside the domain and NaN included (clamp to edge), with and without channels."""
    from techniques import _tables as T
    from techniques.common import layered_tables, lookup_layers

    g = torch.Generator().manual_seed(3)
    tables = [T.build_2d(lambda a, b, k=k: torch.stack([torch.cos(a * (k + 1)) + b, a * b - k, a + 2 * b], -1),
                         (7, 5), [-1.0, 0.0], [1.0, 2.0], precision, ends=True) for k in range(3)]
    x = torch.rand(400, generator=g, dtype=torch.float64).to(dtype) * 2.6 - 1.3
    y = torch.rand(400, generator=g, dtype=torch.float64).to(dtype) * 2.4 - 0.2
    x[:3] = torch.tensor([float("nan"), -5.0, 1.0])
    layer = torch.randint(0, 3, (400,), generator=g)
    got = lookup_layers(layered_tables(tables, dtype), x, y, layer)
    want = torch.empty_like(got)
    for k in range(3):
        sel = layer == k
        want[sel] = T.lookup_2d(tables[k], x[sel], y[sel])
    assert got.dtype == dtype and torch.equal(got, want)
    scalar = [dict(t, data=t["data"][..., 1]) for t in tables]                  # [R0, R1] tables
    got1 = lookup_layers(layered_tables(scalar, dtype), x, y, layer)
    want1 = torch.empty_like(got1)
    for k in range(3):
        want1[layer == k] = T.lookup_2d(scalar[k], x[layer == k], y[layer == k])
    assert got1.shape == (400,) and torch.equal(got1, want1)
    assert torch.equal(lookup_layers(layered_tables(scalar[:1], dtype), x, y), T.lookup_2d(scalar[0], x, y))


def test_world_light_sum_is_the_light_loop_without_a_frame(quad_obj):
    """world_light_sum (an isotropic term from world dot products) equals light_loop with the same term in
    the local frame: the hemisphere rule's lanes, the lights' irradiance (float64, 1e-12)."""
    from shadelab.brdf.shading import dot, rule_normal
    from techniques.common import world_light_sum

    scene = fused_probe(quad_obj, GLOSSY_BLINN, ABOVE, FUSED_LIGHTS)
    gb = sl.rasterize(scene, W, H, dtype=torch.float64)
    px = gb.pixels()
    frame = pixel_frame(px)
    n = rule_normal(px.shading_normal, px.geometric_normal, px.view)
    assert torch.equal(n, frame.n)
    nv = dot(n, px.view)

    def iso(nl, nv, lv):                         # any function of the three cosines
        return torch.stack([nl * nv, nl + 0.5 * lv, nl * nl * (1.0 + lv)], -1)

    got = world_light_sum(scene, px.position, n, px.geometric_normal, px.view,
                          lambda wi, cos_n, lit: iso(cos_n, nv, dot(wi, px.view)))
    want = light_loop(scene, px.position, frame, px.geometric_normal, px.view,
                      lambda wi_l, wo_l, lit: iso(wi_l[:, 2], wo_l[:, 2], (wi_l * wo_l).sum(-1)))
    assert (want != 0).any() and torch.allclose(got, want, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_shading_frame_is_orthonormal_right_handed_and_takes_duffs_tangent_when_parallel(dtype):
    """shading_frame (Duff's tangent evaluated only where the tangent is parallel to n, the geometric normal
    written only where the shading normal faces away) against the straightforward Gram-Schmidt with
    torch.where everywhere: bit for bit in float64 and float32 (the reference and most techniques share
    it), orthonormal and right-handed."""
    from shadelab.brdf.shading import PARALLEL
    from shadelab.geometry.frames import orthonormal_tangent

    g = torch.Generator().manual_seed(1)
    m = 3000
    ns = torch.nn.functional.normalize(torch.randn(m, 3, generator=g, dtype=torch.float64), dim=-1)
    ng = torch.nn.functional.normalize(ns + 0.5 * torch.randn(m, 3, generator=g, dtype=torch.float64), dim=-1)
    wo = torch.nn.functional.normalize(ns + 1.2 * torch.randn(m, 3, generator=g, dtype=torch.float64), dim=-1)
    t = torch.randn(m, 3, generator=g, dtype=torch.float64)
    t[:20] = 3.0 * ns[:20]                                   # parallel: Duff's tangent
    t[20:40] = ns[20:40] + 1e-5 * t[20:40]                   # parallel within PARALLEL
    # the straightforward form: torch.where everywhere, Duff's tangent of every normal
    from shadelab.brdf.shading import dot

    ns, ng, t, wo = (x.to(dtype) for x in (ns, ng, t, wo))
    n = torch.where((dot(ns, wo) <= 0)[:, None], ng, ns)
    tiny = torch.finfo(dtype).tiny
    u = t - dot(t, n)[:, None] * n
    length = u.norm(dim=-1, keepdim=True)
    ok = length > PARALLEL * t.norm(dim=-1, keepdim=True)
    u = u / length.clamp_min(tiny)
    u = u - dot(u, n)[:, None] * n
    u = torch.where(ok, u / u.norm(dim=-1, keepdim=True).clamp_min(tiny), orthonormal_tangent(n))
    assert (~ok).sum() >= 10 and ((dot(ns, wo) <= 0).sum() > 100)     # both branches taken
    f = shading_frame(ns, ng, t, wo)
    assert f.t.dtype == dtype and torch.isfinite(f.t).all() and torch.isfinite(f.b).all()
    assert torch.equal(f.n, n) and torch.equal(f.t, u) and torch.equal(f.b, torch.linalg.cross(n, u, dim=-1))
    eps = 1e-12 if dtype == torch.float64 else 1e-6
    for a, b in ((f.t, f.n), (f.b, f.n), (f.t, f.b)):
        assert float((a * b).sum(-1).abs().max()) < eps
    assert float(((f.t * f.t).sum(-1) - 1).abs().max()) < 2 * eps
    assert float((torch.linalg.cross(f.t, f.b) - f.n).abs().max()) < 4 * eps
