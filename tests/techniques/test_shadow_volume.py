"""shadow_volume: exact hard shadows by depth-pass counting against extruded silhouette quads.

Probe: configs/scenes/shadow_probe_point.yaml and shadow_probe_sun.yaml (teapot: open patches; sphere and
torus knot: closed; ground plane: open). With delta lights the reference is exact (variance 0).
"""

import copy
from pathlib import Path

import pytest
import torch

import shadelab as sl
from shadelab.reference.renderer import render_reference
from techniques import shadow_volume as sv
from techniques._shadow import segment_hits
from techniques.registry import technique
from tests.techniques import probing

ROOT = Path(__file__).resolve().parents[2]
POINT = ROOT / "configs/scenes/shadow_probe_point.yaml"
SUN = ROOT / "configs/scenes/shadow_probe_sun.yaml"
W, H = 48, 36

_cache = {}


def probe(path=POINT, w=W, h=H, dtype=torch.float32):
    key = (str(path), w, h, dtype)
    if key not in _cache:
        scene = sl.load_scene(path)
        gb = sl.rasterize(scene, w, h, dtype=dtype)
        _cache[key] = (scene, gb, render_reference(scene, gb, spp=8, replicas=8))
    return _cache[key]


def relmse(img, ref, mask):
    x, y = img[mask].double(), ref.radiance[mask].double()
    return float(((x - y) ** 2 / (y * y + 0.01) - ref.variance[mask].double() / (y * y + 0.01)).mean())


@pytest.mark.parametrize("path", [POINT, SUN], ids=["point", "sun"])
def test_analytic_case_matches_the_shadowed_reference(path):
    """No knob, no approximation: the image is the exact BRDF times exact visibility. Measured at 48x36
    (both cameras): all but 0-2 pixels equal the reference to float32 rounding; the rest are the
    reference's shadow rays slipping through cracks between the teapot's patches (its mesh is not
    watertight) where the volumes, built from the triangles themselves, have none. Bound: 0.2 % of the
    pixels differ by more than 1e-4 relative, relMSE < 1e-3 (measured <= 2e-4)."""
    scene, gb, ref = probe(path)
    tech = technique("shadow_volume")
    assert tech.supports(scene) is None
    img = tech.shade(gb, scene, tech.precompute(scene))
    assert img.shape == (2, H, W, 3) and img.dtype == torch.float32
    assert (img[~gb.mask] == 0).all()
    x, y = img[gb.mask], ref.radiance[gb.mask]
    off = ((x - y).abs() > 1e-4 * y.abs() + 1e-6).any(-1)
    assert off.float().mean() < 2e-3, int(off.sum())
    assert relmse(img, ref, gb.mask) < 1e-3
    shadowed = (y.sum(-1) == 0) & (x.sum(-1) == 0)
    assert shadowed.float().mean() > 0.03                     # there are shadows to get right


def test_depth_pass_equals_the_all_pairs_oracle():
    """The tiled count (whole-tile decisions where a 1e-9 margin allows, the exact float64 test of each ray
    at the rest) counts what an independent float64 Moller-Trumbore test of every ray against every
    quad counts: measured identical on every pixel of both cameras (the Embree casting it replaced
    differed from the oracle on 1 pixel of the bench scene at 256^2 and 24 at 1024^2)."""
    scene, gb, _ = probe()
    tech = technique("shadow_volume")
    st = tech.precompute(scene)
    fast, slow = tech.counts(gb, st)[0], tech.counts(gb, st, oracle=True)[0]
    assert (fast != slow).sum() == 0
    assert (fast >= 0).all()


def test_quad_test_is_moller_trumbore_on_the_two_triangles():
    """quad_planes' test (edge planes through the eye, the plane's depth) against the float64
    Moller-Trumbore test of the quad's two triangles, on random convex planar quads and random rays from
    one eye, in a random camera frame: the same answer for every pair but those within 1e-9 (relative)
    of an edge or of the stop."""
    g = torch.Generator().manual_seed(3)
    F64 = torch.float64
    eye = torch.tensor([0.1, -0.2, 0.3], dtype=F64)
    # planar convex quads: a trapezoid in a random plane, extruded as the volumes are
    a = torch.randn(200, 3, generator=g, dtype=F64)
    b = a + 0.5 * torch.randn(200, 3, generator=g, dtype=F64)
    light = torch.randn(3, generator=g, dtype=F64) * 3
    da = (a - light) / (a - light).norm(dim=-1, keepdim=True)
    db = (b - light) / (b - light).norm(dim=-1, keepdim=True)
    entry = {"a": a, "b": b, "da": da, "db": db, "normal": torch.linalg.cross(da, b - a),
             "weight": torch.ones(200, dtype=torch.int64)}
    quads = sv.extrude(entry, 4.0)
    q, _ = torch.linalg.qr(torch.randn(3, 3, generator=g, dtype=F64))
    pl = sv.quad_planes(quads, entry["normal"], entry["weight"], eye, q.T)
    d = torch.randn(2000, 3, generator=g, dtype=F64)
    d = d / d.norm(dim=-1, keepdim=True)
    tmax = 4.0 * torch.rand(2000, generator=g, dtype=F64)
    cam = d @ q                                              # camera coordinates
    front = cam[:, 2] > 0.05
    d, tmax, cam = d[front], tmax[front], cam[front]
    s = torch.stack([cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2], torch.ones_like(tmax)], 1)
    edge = torch.einsum("qkc,nc->nqk", pl["G"], s)
    plane = (s @ pl["N"].T) * (tmax * cam[:, 2])[:, None]
    ours = (edge >= 0).all(-1) & (pl["C"][None] < plane)
    tri = torch.cat([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], 0)
    hits = sv.ray_triangle_hits(eye.expand_as(d), d, tmax, tri)
    theirs = hits[:, :200] | hits[:, 200:]
    scale = pl["G"].norm(dim=-1)[None] * s.norm(dim=-1)[:, None, None]
    close = ((edge.abs() < 1e-9 * scale).any(-1) | ((plane - pl["C"][None]).abs() < 1e-9 * plane.abs()))
    assert ours.sum() > 100                                  # rays do cross quads
    assert ((ours != theirs) & ~close).sum() == 0


def test_large_volumes_counted_by_whole_tiles_equal_the_oracle(monkeypatch):
    """A broad square occluder near a point light casts a volume whose side quads cover much of the
    image, so that whole tiles are counted at once (asserted), at two cameras (one inside the volume);
    rays grouped by their pixels and, without them, binned by screen point: the counts equal the
    all-pairs oracle's on every pixel."""
    spec = {"objects": [{"geometry": {"type": "plane", "size": 1.2}, "transform": {"translate": [0, 1.2, 0]},
                         "material": {"type": "lambert", "kd": 0.5}},
                        {"geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 1},
                         "transform": {"translate": [0.4, -0.2, 0.2]}, "material": {"type": "lambert", "kd": 0.7}},
                        {"geometry": {"type": "plane", "size": 6}, "transform": {"translate": [0, -0.5, 0]},
                         "material": {"type": "lambert", "kd": 0.6}}],
            "lights": [{"type": "point", "position": [0.1, 2.0, 0.05], "intensity": [20, 20, 20]}],
            "cameras": [{"position": [2.5, 0.6, 2.0], "look_at": [0, 0, 0], "fov_deg": 60},
                        {"position": [0.1, 0.2, 0.1], "look_at": [1.5, -0.5, 1.0], "fov_deg": 70}]}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 32, 24)
    tech = technique("shadow_volume")
    st = tech.precompute(scene)
    whole = []
    classify = sv._classify

    def spy(*args):
        out = classify(*args)
        whole.append(int(out[0].numel()))
        return out

    monkeypatch.setattr(sv, "_classify", spy)
    entry = st["lights"][0]
    o, d, dist = tech.rays(gb)
    tmax = dist - sv.STOP * st["extent"]
    eyes = gb.camera_positions().double()
    px = gb.pixels()
    start = tech.eye_counts(st, entry, eyes)[px.batch]
    assert int(start.max()) >= 1                             # the second eye lies in the volume
    quads = sv.extrude(entry, 20.0)
    want = sv.count_bruteforce(entry, quads, o, d, tmax, start)
    by_pixel = sv.count_depth_pass(entry, quads, o, d, tmax, start, st["extent"], px.batch, eyes,
                                   sv._pixel_cells(px.index, gb.height, gb.width))
    assert sum(whole) >= 5                                   # measured: 7 whole-tile counts
    binned = sv.count_depth_pass(entry, quads, o, d, tmax, start, st["extent"])
    assert (by_pixel != want).sum() == 0 and (binned != want).sum() == 0


def test_counts_equal_the_number_of_volumes_containing_the_point():
    """The depth-pass count at a point is the number of triangles between it and the light (the
    per-triangle volumes' definition): checked on points along the eye rays, not only at surfaces."""
    scene, gb, _ = probe()
    tech = technique("shadow_volume")
    st = tech.precompute(scene)
    entry = st["lights"][0]
    o, d, dist = tech.rays(gb)
    g = torch.Generator().manual_seed(0)
    pick = torch.randperm(o.shape[0], generator=g)[:300]
    frac = torch.rand(pick.numel(), generator=g, dtype=torch.float64) * 0.98
    o, d, t = o[pick], d[pick], dist[pick] * frac
    eyes = gb.camera_positions().double()
    start = tech.eye_counts(st, entry, eyes)[gb.pixels().batch[pick]]
    quads = sv.extrude(entry, 50.0)
    got = sv.count_depth_pass(entry, quads, o, d, t, start, st["extent"])
    pts = o + t[:, None] * d
    want = segment_hits(pts, entry["target"][None].expand_as(pts), st["triangles"], directional=False)
    assert (got == want).float().mean() > 0.99


def test_eye_inside_a_shadow_volume_carmack():
    """A camera standing in the shadow of a big sphere: its eye lies in volumes (count > 0), and only
    the initial count makes the image right; with the count started at 0 every shadow would invert."""
    spec = {"objects": [{"geometry": {"type": "sphere", "radius": 0.8, "subdivisions": 3},
                         "transform": {"translate": [0, 2.0, 0]}, "material": {"type": "lambert", "kd": 0.5}},
                        {"geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 2},
                         "transform": {"translate": [1.2, -0.2, -0.5]}, "material": {"type": "lambert", "kd": 0.7}},
                        {"geometry": {"type": "plane", "size": 6}, "transform": {"translate": [0, -0.5, 0]},
                         "material": {"type": "lambert", "kd": 0.6}}],
            "lights": [{"type": "point", "position": [0, 4.0, 0], "intensity": [20, 20, 20]}],
            "cameras": [{"position": [0.05, 0.4, 0.1], "look_at": [1.2, -0.5, -0.6], "fov_deg": 70}]}
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, W, H)
    ref = render_reference(scene, gb, spp=8)
    tech = technique("shadow_volume")
    st = tech.precompute(scene)
    eye_count = tech.eye_counts(st, st["lights"][0], gb.camera_positions().double())
    assert int(eye_count[0]) >= 1
    img = tech.shade(gb, scene, st)
    x, y = img[gb.mask], ref.radiance[gb.mask]
    assert ((x - y).abs() > 1e-4 * y.abs() + 1e-6).any(-1).float().mean() < 2e-3
    # the same rays counted from 0: wrong wherever the eye's volumes are not left again
    o, d, dist = tech.rays(gb)
    quads = sv.extrude(st["lights"][0], 30.0)
    naive = sv.count_depth_pass(st["lights"][0], quads, o, d, dist - 1e-5 * st["extent"],
                                torch.zeros(o.shape[0], dtype=torch.int64), st["extent"])
    right = tech.counts(gb, st)[0]
    assert ((naive > 0) != (right > 0)).float().mean() > 0.3


def test_volumes_are_silhouette_edges_only():
    """Interior edges cancel: a closed sphere's volume keeps only its contour edges (weight 2, the back
    half nesting its own volume), far fewer than its edges; an open plane keeps its rim (weight 1)."""
    spec = {"objects": [{"geometry": {"type": "sphere", "radius": 0.5, "subdivisions": 3}, "material": {"type": "lambert"}}],
            "lights": [{"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}],
            "cameras": [{"position": [0, 0, 3]}]}
    scene = sl.load_scene(spec)
    st = technique("shadow_volume").precompute(scene)
    e = st["lights"][0]
    faces = scene.objects[0].mesh.num_faces
    assert 0 < e["edges"] < 0.1 * 1.5 * faces
    assert set(e["weight"].abs().unique().tolist()) == {2}
    plane = copy.deepcopy(spec)
    plane["objects"][0]["geometry"] = {"type": "plane", "size": 2, "subdivisions": 3}
    ps = sl.load_scene(plane)
    e = technique("shadow_volume").precompute(ps)["lights"][0]
    assert set(e["weight"].abs().unique().tolist()) == {1}
    n = round((ps.objects[0].mesh.num_faces / 2) ** 0.5)          # an n x n grid of quads, two triangles each
    assert e["edges"] == 4 * n


def test_float32_and_float64_agree_and_stress_inputs_stay_finite():
    spec = {"objects": [{"geometry": {"type": "teapot", "subdivisions": 1},
                         "material": {"type": "blinn_phong", "kd": 0.3, "ks": 0.5, "exponent": 1e4}},
                        {"geometry": {"type": "plane", "size": 4}, "transform": {"translate": [0, -0.49, 0]},
                         "material": {"type": "ward", "kd": 0.2, "ks": 0.5, "alpha_x": 1e-3, "alpha_y": 1.0}}],
            "cameras": [{"position": [0, -0.48, 3], "look_at": [0, -0.3, 0]}, {"position": [0, 2, 2.5]}]}
    for scene in probing.shadow_stress_scenes(spec, ground_y=-0.49):
        # depth ties at a texel may flip in float32
        probing.assert_precisions_agree(technique("shadow_volume"), scene, (32, 24), rtol=1e-4,
                                        atol_of_max=1e-6, fraction=0.995)


@pytest.mark.slow
@pytest.mark.parametrize("path", [POINT, SUN], ids=["point", "sun"])
def test_larger_probe_matches_the_reference(path):
    """96x72, both cameras: measured relMSE 1.2e-4 (point) and 2e-15 (sun); 5 and 0 pixels off."""
    scene, gb, ref = probe(path, 96, 72)
    tech = technique("shadow_volume")
    img = tech.shade(gb, scene, tech.precompute(scene))
    x, y = img[gb.mask], ref.radiance[gb.mask]
    assert ((x - y).abs() > 1e-4 * y.abs() + 1e-6).any(-1).float().mean() < 2e-3
    assert relmse(img, ref, gb.mask) < 1e-3
