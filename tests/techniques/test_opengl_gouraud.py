"""opengl_gouraud: exact where shading is affine, converges to per-pixel Blinn-Phong with tessellation,
bounded against the reference, finite on stress inputs."""

import copy

import pytest
import torch

import shadelab as sl
from metrics import relmse
from techniques._vertex import interpolate_per_camera, vertex_direct
from techniques.registry import technique
from tests.techniques import probing

SCENE = probing.teapot_on_plane(plane_subdivisions=1)




def teapot_alone(subdivisions, exponent=60.0, cameras=None):
    spec = copy.deepcopy(SCENE)
    spec["objects"] = spec["objects"][:1]
    spec["objects"][0]["geometry"]["subdivisions"] = subdivisions
    spec["objects"][0]["material"]["exponent"] = exponent
    if cameras is not None:
        spec["cameras"] = cameras
    return sl.load_scene(spec)


def test_lambertian_plane_under_a_directional_light_is_exact():
    """Analytic case: ks = 0 and a directional light make the shading constant over a flat plane, so
    interpolating vertex colours is exact; the view (local viewer) does not enter a Lambertian term."""
    spec = {"objects": [{"geometry": {"type": "plane", "size": 2, "subdivisions": 0},
                         "material": {"type": "blinn_phong", "kd": [0.6, 0.4, 0.2], "ks": 0.0, "exponent": 30}}],
            "lights": [{"type": "directional", "direction": [0.4, -1, 0.3], "irradiance": [2, 2, 2]}],
            "cameras": [{"position": [0.3, 1.5, 1.8], "look_at": [0, 0, 0]}], "shadows": False}
    scene = sl.load_scene(spec)
    tech = technique("opengl_gouraud")
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 2e-6)):
        gb = sl.rasterize(scene, 32, 24, dtype=dtype)
        img = tech.shade(gb, scene, tech.precompute(scene))
        assert img.dtype == dtype
        d = torch.tensor([0.4, -1, 0.3], dtype=torch.float64)
        cos = float(-d[1] / d.norm())
        exact = torch.tensor([0.6, 0.4, 0.2], dtype=torch.float64) / torch.pi * 2 * cos
        fg = gb.mask
        assert fg.sum() > 300
        assert ((img[fg].double() - exact).abs() / exact).max() < tol
        assert (img[~fg] == 0).all()


def test_converges_to_per_pixel_blinn_phong_with_tessellation():
    """The error against phong_per_pixel (exact, noiseless) on the teapot falls at every subdivision
    level (nested: each level splits the previous one's patches) and by > 20x between 0 and 3."""
    errs = []
    for s in range(4):
        scene = teapot_alone(s)
        gb = sl.rasterize(scene, 48, 36)
        g = technique("opengl_gouraud").shade(gb, scene, {})
        p = technique("phong_per_pixel").shade(gb, scene, {})
        errs.append(relmse(g, p, gb.mask))
    # measured at 48x36: [0.19, 0.085, 0.011, 0.00065]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 20, errs


def test_error_against_the_reference_is_bounded():
    """Teapot (subdivisions 2) on a plane, point plus directional light, unshadowed: the reference is
    deterministic (delta lights only), so its noise is 0 and the error is interpolation alone.
    Measured relMSE 0.0027 at 64x48; the bound 0.005 leaves a 1.8x margin for platform rounding
    of which triangle a pixel gets at edges."""
    err = probing.reference_error("opengl_gouraud", sl.load_scene(SCENE), 64, 48)
    assert 1e-4 < err < 0.005, err           # not exact (it interpolates a highlight), but bounded


def test_local_viewer_per_camera():
    """The vertex colours are computed per camera (local viewer): each camera's image is close to the
    per-pixel one, and using camera 0's vertex colours for camera 1 is far worse (the highlight moves)."""
    scene = teapot_alone(3)
    gb = sl.rasterize(scene, 48, 36)
    g = technique("opengl_gouraud").shade(gb, scene, {})
    p = technique("phong_per_pixel").shade(gb, scene, {})
    m1 = gb.mask[1:2]
    right = relmse(g[1:2], p[1:2], m1)
    eyes = gb.camera_positions()
    wrong_cols = vertex_direct(scene, torch.stack([eyes[0], eyes[0]]), torch.float32)
    wrong = gb.pixels().scatter(interpolate_per_camera(gb, wrong_cols))
    assert right < 0.005                                 # measured 0.00077 (wrong: 0.28)
    assert relmse(wrong[1:2], p[1:2], m1) > 10 * right


def test_stress_inputs_stay_finite_and_float32_agrees_with_float64():
    """Grazing light and view, exponents 1 to 1e4, intensities 1e-6 to 1e6, a tangent parallel to the
    normal (the plane's tangent frame replaced by Duff's basis where it degenerates)."""
    for scene in probing.grazing_stress_scenes(SCENE):
        probing.assert_precisions_agree(technique("opengl_gouraud"), scene, (32, 24), rtol=0.0, atol_of_max=1e-4)


@pytest.mark.slow
def test_full_tessellation_range_for_sharp_highlights():
    """Subdivisions 0..4 at exponents 20, 100, 500 against phong_per_pixel. Expected shape: from level 1
    on the error never rises (nested refinements) and it falls by > 50x (exponent 20) or > 5x between
    the ends. Level 0 may be better than level 1 for a sharp lobe: at exponent 500 the coarsest mesh
    misses the highlight altogether (error ~0.26), while at level 1 a vertex catches it and smears it
    over large triangles (measured 0.66, then 0.46, 0.20, 0.005)."""
    for exponent in (20.0, 100.0, 500.0):
        errs = []
        for s in range(5):
            scene = teapot_alone(s, exponent)
            gb = sl.rasterize(scene, 96, 72)
            g = technique("opengl_gouraud").shade(gb, scene, {})
            p = technique("phong_per_pixel").shade(gb, scene, {})
            errs.append(relmse(g, p, gb.mask))
        assert all(b <= a * 1.05 for a, b in zip(errs[1:], errs[2:])), (exponent, errs)
        assert errs[-1] < errs[0] / (50 if exponent == 20 else 5), (exponent, errs)


def test_matches_a_per_pixel_loop_oracle():
    """Oracle: for 40 foreground pixels, a scalar loop recomputes fixed-function lighting by hand (the
    three corners' Blinn-Phong, kd/pi + ks c_N (n.h)^N times E n.l with the Giesen c_N, local viewer
    from the pixel's own camera) and blends it with the pixel's barycentrics."""
    import math
    scene = sl.load_scene(SCENE)
    gb = sl.rasterize(scene, 32, 24, dtype=torch.float64)
    img = technique("opengl_gouraud").shade(gb, scene, {})
    px = gb.pixels()
    a = gb._arrays
    eyes = gb.camera_positions()
    g = torch.Generator().manual_seed(3)
    picks = torch.randperm(px.count, generator=g)[:40].tolist()
    lights = [(torch.tensor([2.0, 3, 2]), torch.tensor([20.0, 20, 20]), "point"),
              (-torch.nn.functional.normalize(torch.tensor([0.3, -1, -0.2], dtype=torch.float64), dim=0),
               torch.tensor([1, 0.8, 0.6], dtype=torch.float64), "directional")]
    for i in picks:
        if float((px.geometric_normal[i] * px.view[i]).sum()) <= 0:
            continue
        inst = int(px.instance[i])
        mat = SCENE["objects"][inst]["material"]
        kd = torch.as_tensor(mat["kd"], dtype=torch.float64).expand(3)
        ks = torch.as_tensor(mat["ks"], dtype=torch.float64).expand(3)
        n_exp = float(mat["exponent"])
        c_n = (n_exp + 2) * (n_exp + 4) / (8 * math.pi * (2 ** (-n_exp / 2) + n_exp))
        face = int(a.face_offsets[inst] + px.triangle[i])
        bary = gb.barycentric.reshape(-1, 3)[int(px.index[i])]
        want = torch.zeros(3, dtype=torch.float64)
        for corner in range(3):
            v = int(a.faces[face, corner])
            x, nrm = a.vertices[v], torch.nn.functional.normalize(a.normals[v], dim=0)
            wo = torch.nn.functional.normalize(eyes[int(px.batch[i])] - x, dim=0)
            colour = torch.zeros(3, dtype=torch.float64)
            for pos_or_dir, power, kind in lights:
                if kind == "point":
                    d = pos_or_dir.double() - x
                    wi, e = d / d.norm(), power.double() / float(d.norm()) ** 2
                else:
                    wi, e = pos_or_dir, power
                ndl, ndv = float(nrm @ wi), float(nrm @ wo)
                if ndl <= 0 or ndv <= 0:
                    continue
                ndh = float(nrm @ torch.nn.functional.normalize(wi + wo, dim=0))
                colour += (kd / math.pi + ks * c_n * max(ndh, 0.0) ** n_exp) * e * ndl
            want += float(bary[corner]) * colour
        got = img.reshape(-1, 3)[int(px.index[i])]
        assert torch.allclose(got, want, rtol=1e-9, atol=1e-12), (i, got, want)


def test_fused_vertex_colours_equal_the_generic_loop():
    """vertex_direct's fused Blinn-Phong sum on the vertex normals (issue 14) equals the generic light loop
    with blinn_phong's eval (fused=False), per camera and view-independent (eyes None), with a visibility:
    float64 to 1e-12, float32 to 2e-5, relative to each vertex's value above 1e-3 of the brightest."""
    ball = {"name": "ball", "geometry": {"type": "sphere", "radius": 0.5, "subdivisions": 2},
            "material": {"type": "blinn_phong", "kd": [0.5, 0.3, 0.2], "ks": [0.4, 0.5, 0.6], "exponent": 300}}
    ground = {"name": "ground", "geometry": {"type": "plane", "size": 3, "subdivisions": 2},
              "transform": {"translate": [0, -0.5, 0]},
              "material": {"type": "blinn_phong", "kd": 0.4, "ks": 0.2, "exponent": 8}}
    scene = sl.load_scene({"objects": [ball, ground],
                           "lights": [{"type": "point", "position": [1, 2, 1.5], "intensity": [5, 4, 3]},
                                      {"type": "directional", "direction": [0.3, -1, -0.2], "irradiance": [1, 1, 1]}],
                           "cameras": [{"position": [0, 0.5, 2.5]}, {"position": [2, 1, -1]}]})
    eyes = torch.tensor([[0, 0.5, 2.5], [2, 1, -1]], dtype=torch.float64)

    def vis(i, wi, dist):
        return 0.5 + 0.25 * i + 0.2 * wi[:, 1]

    for dtype, rel in ((torch.float64, 1e-12), (torch.float32, 2e-5)):
        for e, v in ((eyes, None), (None, vis), (eyes, vis)):
            fused = vertex_direct(scene, e, dtype, v)
            generic = vertex_direct(scene, e, dtype, v, fused=False)
            assert fused.dtype == dtype and fused.shape == generic.shape and torch.isfinite(fused).all()
            scale = float(generic.abs().max())
            assert scale > 0 and (generic > 0).any(-1).float().mean() > 0.2
            err = (fused - generic).abs() / generic.abs().clamp_min(1e-3 * scale)
            assert float(err.max()) < rel, (dtype, float(err.max()))
