"""cabral_rsibr (§7.3.5, [9], Eq. 29): exact at a stored view up to map resolution, converges with the
number of stored views, bounded error against the reference, finite on stress inputs."""

import copy

import pytest
import torch

import shadelab as sl
from shadelab import brdf
from shadelab.geometry.frames import tangent_frame
from techniques import _envview as ev
from techniques.common import environment_of, pixel_frame
from techniques.registry import technique
from tests.techniques import probing
from tests.techniques.probing import relmse_minus_noise

F64 = torch.float64
SKY, PROBE = probing.SHARP_SKY, probing.GLOSSY_TEAPOT_SKY
FAST = {"resolution": 24, "grid": (64, 32)}          # CI-sized maps and quadrature


@pytest.fixture(scope="module")
def probe():
    scene = sl.load_scene(PROBE)
    gb = sl.rasterize(scene, 48, 36)
    return scene, gb, sl.render_reference(scene, gb, spp=256, seed=0)


def oracle(scene, gb, v):
    """Slow, independent quadrature of Eq. 29 per pixel at view v: the environment's own texels with
    their exact bilinear integration weights, the scene's BRDF, n . l > 0."""
    px = gb.pixels()
    n = pixel_frame(px).n.to(F64)
    env = environment_of(scene)
    d = env.texel_directions().to(F64).reshape(-1, 3)
    w = (env.latlong.to(F64) * env.integration_weights().to(F64)[..., None]).reshape(-1, 3)
    mat = scene.objects[0].material
    model = brdf.get(mat.model)
    out = torch.zeros(px.count, 3, dtype=F64)
    for i in range(px.count):                                        # one pixel at a time
        nn = n[i:i + 1]
        t, b = tangent_frame(nn, torch.tensor([[1.0, 0.0, 0.0]], dtype=F64))
        wo = torch.stack([(t * v).sum(-1), (b * v).sum(-1), (nn * v).sum(-1)], -1).expand(d.shape[0], 3)
        wi = torch.stack([d @ t[0], d @ b[0], d @ nn[0]], -1)
        f = model.eval(wi, wo, mat.params_at(None, d.shape[0], F64))
        out[i] = (torch.where((wi[:, 2] > 0)[:, None], f, 0.0) * w).sum(0)
    return out


def test_exact_at_a_stored_view_up_to_map_resolution():
    """Analytic case: a distant viewer exactly along stored view 5 of the 12-view sphere blends that
    view alone with an identity warp, so against the exact per-pixel quadrature of Eq. 29 only the
    sphere map's bilinear resolution (and the quadrature grid) is left: it must shrink about 4x per
    doubling of the map side (second order) and be small at 32."""
    views, _ = ev.geodesic_sphere(12)
    vk = views[5]
    spec = {"objects": [{"geometry": {"type": "sphere", "subdivisions": 4},
                         "material": {"type": "cook_torrance", "kd": [0, 0, 0], "ks": [0.8, 0.8, 0.8],
                                      "roughness": 0.3, "f0": [1, 1, 1]}}],
            "lights": [{"type": "environment", "map": SKY}],
            "cameras": [{"position": (100 * vk).tolist(), "fov_deg": 1.3}], "shadows": False}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 16, 16, dtype=F64)
    exact = oracle(scene, gb, vk)
    errs = []
    for m in (16, 32):
        tech = technique("cabral_rsibr", views=12, resolution=m, grid=(64, 32), viewer="distant")
        x = tech.shade(gb, scene, tech.precompute(scene))[gb.mask]
        errs.append(float(((x - exact) ** 2 / (exact ** 2 + 0.01)).mean()))
    # measured 0.043, 0.0087, 0.0018 at 16, 32, 64 (24x24 pixels): ratios ~4.9 per doubling; require
    # > 3x and 32 below 0.015 (1.7x the measured value: the 16x16 image has other pixels)
    assert errs[0] > 3 * errs[1], errs
    assert errs[1] < 0.015, errs


def test_error_converges_with_views(probe):
    """Nested knob (geodesic levels 12 -> 42 -> 162 keep every earlier view): never worse beyond the
    reference's noise, strictly better from 12 to 162."""
    scene, gb, ref = probe
    noise = probing.ref_noise(ref, gb.mask)
    errs = []
    for k in (12, 42, 162):
        tech = technique("cabral_rsibr", views=k, **FAST)
        errs.append(relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
    for a, b in zip(errs, errs[1:]):
        assert b <= a + 3 * noise
    assert errs[-1] < 0.5 * errs[0]


def test_error_bound_against_the_reference(probe):
    """Measured relMSE - ref noise 0.0052 at views 162, resolution 32 (48x36, spp 256); the bound
    is 2x that: the floor is the 17-degree view spacing of the warp plus the sphere map's rim."""
    scene, gb, ref = probe
    tech = technique("cabral_rsibr", views=162, resolution=32, grid=(64, 32))
    img = tech.shade(gb, scene, tech.precompute(scene))
    assert img.shape == (2, 36, 48, 3) and img.dtype == torch.float32
    assert (img[~gb.mask] == 0).all()
    assert relmse_minus_noise(img, ref, gb.mask) < 0.011


@pytest.mark.parametrize("material,scale", [
    ({"type": "cook_torrance", "kd": 0.1, "ks": 0.8, "roughness": 1e-3, "f0": [1, 1, 1]}, 1e6),
    ({"type": "cook_torrance", "kd": 0.1, "ks": 0.8, "roughness": 1.0, "f0": [1, 1, 1]}, 1e-6),
    ({"type": "blinn_phong", "kd": 0.2, "ks": 0.5, "exponent": 1e4}, 1.0),
    ({"type": "blinn_phong", "kd": 0.2, "ks": 0.5, "exponent": 1.0}, 1.0),
    ({"type": "ward", "kd": 0.1, "ks": 0.5, "alpha_x": 0.05, "alpha_y": 0.05}, 1.0)])
def test_stress_inputs_stay_finite_and_float64_agrees(material, scale):
    """Grazing view over a plane and a sphere's silhouette, extreme lobes, radiance 1e-6 .. 1e6."""
    scene = sl.load_scene(probing.sphere_on_plane(material, SKY, scale))
    for viewer in ("local", "distant"):
        tech = technique("cabral_rsibr", views=12, resolution=8, grid=(16, 8), viewer=viewer, warp="rotation")
        state = tech.precompute(scene)
        img32 = tech.shade(sl.rasterize(scene, 24, 16), scene, state)
        img64 = tech.shade(sl.rasterize(scene, 24, 16, dtype=F64), scene, state)
        assert torch.isfinite(img32).all() and (img32 >= 0).all() and img64.dtype == F64
        assert torch.allclose(img32.double(), img64, rtol=1e-4, atol=1e-4 * scale)


def test_geodesic_views_are_nested_and_blend_weights_interpolate():
    v12, _ = ev.geodesic_sphere(12)
    v42, f42 = ev.geodesic_sphere(42)
    assert torch.allclose(v42[:12], v12)
    inv = ev.triangle_inverses(v42, f42)
    idx, w = ev.blend_weights(v42, f42, inv)                         # at the vertices: weight 1 on itself
    top = w.argmax(-1)
    assert torch.equal(idx[torch.arange(42), top], torch.arange(42)) and torch.allclose(w.max(-1).values, torch.ones(42, dtype=F64))
    g = torch.randn(500, 3, dtype=F64, generator=torch.Generator().manual_seed(1))
    g = g / g.norm(dim=-1, keepdim=True)
    idx, w = ev.blend_weights(g, f42, inv)
    idx2, w2 = ev.blend_weights(g, f42, inv, v42, ev.vertex_faces(f42, 42))   # the fast search agrees
    assert torch.equal(idx2, idx) and torch.allclose(w2, w)
    assert (w >= 0).all() and torch.allclose(w.sum(-1), torch.ones(500, dtype=F64))
    recon = (v42[idx] * w[..., None]).sum(1)                         # the blend lies on the ray along g
    assert torch.allclose(recon / recon.norm(dim=-1, keepdim=True), g, atol=1e-12)


def test_isotropic_capability_on_other_isotropic_models(probe):
    """Arbitrary isotropic BRDFs: the same prefilter serves Ward (a_x = a_y) and Lafortune (c_x = c_y)
    without a model-specific lobe; both converge from 12 to 162 views on the probe."""
    for mat in ({"type": "ward", "kd": 0.1, "ks": 0.3, "alpha_x": 0.25, "alpha_y": 0.25},
                {"type": "lafortune", "kd": 0.1, "lobes": [{"rho": 0.5, "c": [-1, -1, 1], "n": 20}]}):
        spec = copy.deepcopy(PROBE)
        spec["objects"][0]["material"] = mat
        scene = sl.load_scene(spec)
        gb = sl.rasterize(scene, 32, 24)
        ref = sl.render_reference(scene, gb, spp=128, seed=0)
        errs = []
        for k in (12, 162):
            tech = technique("cabral_rsibr", views=k, resolution=16, grid=(64, 32))
            assert tech.supports(scene) is None
            errs.append(relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
        assert errs[1] < errs[0], (mat["type"], errs)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["envview_teapot_sky", "envview_torus_studio", "envview_bumpy_sky"])
def test_full_view_range_on_the_probe_scenes(root, name):
    """The full knob range 12 .. 642 on each probe scene (64x48, spp 512).

    ``rotation`` warp (keeps n . v): never worse beyond noise from 42 on, better from 12 to 642.
    ``reflection`` warp (Cabral's): better from 12 to 642, but not monotone: at silhouettes (n . v ~
    0.02) a stored view's n_k . v_k is larger than the pixel's, and Cook-Torrance's masking there
    differs by up to 10x, so single grazing pixels dominate relMSE at some K (measured at 96x72 on the
    teapot: 0.018, 0.127, 0.012 at 42, 162, 642, one pixel carrying 0.05 of the 0.127). The survey:
    the assumption "fails for BRDFs that have off-specular reflections"."""
    scene = sl.load_scene(root / "configs" / "scenes" / f"{name}.yaml")
    gb = sl.rasterize(scene, 64, 48)
    ref = sl.render_reference(scene, gb, spp=512, seed=0)
    noise = probing.ref_noise(ref, gb.mask)
    for warp in ("rotation", "reflection"):
        errs = []
        for k in (12, 42, 162, 642):
            tech = technique("cabral_rsibr", views=k, resolution=32, grid=(64, 32), warp=warp)
            errs.append(relmse_minus_noise(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
        if warp == "rotation":
            for a, b in zip(errs[1:], errs[2:]):
                assert b <= a + 3 * noise, (warp, errs)
        assert errs[-1] < 0.5 * errs[0], (warp, errs)


@pytest.mark.slow
def test_shadowed_scene_shows_what_it_misses(root):
    """No self-shadowing: on the shadowed teapot-on-ground scene the error is far above the same scene
    without shadows (the ground under the teapot and the teapot's own occlusion are lit anyway)."""
    scene = sl.load_scene(root / "configs" / "scenes" / "envview_teapot_ground_shadowed.yaml")
    open_scene = scene.with_spec(shadows=False)
    errs = []
    for s in (open_scene, scene):
        gb = sl.rasterize(s, 48, 36)
        ref = sl.render_reference(s, gb, spp=256, seed=0)
        tech = technique("cabral_rsibr", views=162, resolution=32, grid=(64, 32))
        errs.append(relmse_minus_noise(tech.shade(gb, s, tech.precompute(s)), ref, gb.mask))
    assert errs[1] > 3 * errs[0], errs


# ------------------------------------------------------------------------------ blocks (issue 14)


def _lookup_4d_per_view(maps, state, v, n, warp):
    """The per-view loop lookup_4d replaced (float64 einsums, one sphere-map read per blended view)."""
    frames, views = state["frames"].to(F64), state["views"].to(F64)
    idx, w = ev.blend_weights(v, state["faces"], state["inverses"].to(F64), views, state.get("adjacency"))
    r = 2 * (n * v).sum(-1, keepdim=True) * n - v
    out = torch.zeros(v.shape[0], 3, dtype=F64)
    for j in range(3):
        k = idx[:, j]
        fk = frames[k]
        if warp == "reflection":
            xy = ev.reflection_xy(torch.einsum("nc,ncj->nj", r, fk))
        else:
            vk = views[k]
            axis = torch.linalg.cross(v, vk)
            s = axis.norm(dim=-1, keepdim=True)
            c = (v * vk).sum(-1, keepdim=True)
            a = torch.where(s > 1e-12, axis / s.clamp_min(1e-300), torch.zeros_like(axis))
            nk = n * c + torch.linalg.cross(a, n) * s + a * (a * n).sum(-1, keepdim=True) * (1 - c)
            xy = torch.einsum("nc,ncj->nj", nk, fk)[:, :2]
        out += w[:, j:j + 1] * ev.sphere_map_bilinear(maps.to(F64), k, xy)
    return out


@pytest.mark.parametrize("warp", ["reflection", "rotation"])
def test_the_batched_lookup_is_the_per_view_loop(warp):
    """lookup_4d (the three views' frames and sphere-map reads at once, in the pixels' dtype) against the
    per-view float64 loop: float64 to 1e-12 of the maps' largest value; float32 within float32 rounding of
    the loop at the same (float32) directions, and the float32 blend weights those of float64."""
    from techniques import cabral_rsibr as C
    views, faces = ev.geodesic_sphere(42)
    state = {"views": views, "faces": faces, "frames": ev.view_frames(views),
             "inverses": ev.triangle_inverses(views, faces), "adjacency": ev.vertex_faces(faces, 42)}
    gen = torch.Generator().manual_seed(11)
    maps = torch.rand(42, 8, 8, 3, generator=gen, dtype=F64) * 5
    v = torch.nn.functional.normalize(torch.randn(3000, 3, generator=gen, dtype=F64), dim=-1)
    n = torch.nn.functional.normalize(v + 0.8 * torch.randn(3000, 3, generator=gen, dtype=F64), dim=-1)
    want = _lookup_4d_per_view(maps, state, v, n, warp)
    assert float((C.lookup_4d(maps, state, v, n, warp) - want).abs().max()) <= 1e-12 * 5
    v32, n32 = v.float(), n.float()
    got32 = C.lookup_4d(maps, state, v32, n32, warp)
    assert got32.dtype == torch.float32
    ref = _lookup_4d_per_view(maps, state, v32.double(), n32.double(), warp)
    err = (got32.double() - ref).abs()
    assert float(err.mean()) <= 1e-6 * 5 and float(err.max()) <= 1e-4 * 5
    i32, w32 = ev.blend_weights(v32, faces, state["inverses"], views, state["adjacency"])
    i64, w64 = ev.blend_weights(v32.double(), faces, state["inverses"], views, state["adjacency"])
    same = (i32 == i64).all(-1)
    assert w32.dtype == torch.float32 and float(same.float().mean()) > 0.99
    assert float((w32.double() - w64).abs()[same].max()) <= 1e-5
