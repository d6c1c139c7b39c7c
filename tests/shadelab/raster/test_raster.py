"""G-buffers against Embree ray casting at pixel centres, interpolation exactness, batching, laziness."""

import copy

import pytest
import torch

import shadelab as sl
from shadelab.geometry.rays import RayScene
from tests.conftest import ROOT, teapot_on_plane

W, H = 96, 72


def _scenes():
    knot = {"objects": [{"geometry": {"type": "torus_knot", "subdivisions": 2}},
                        {"geometry": {"type": "bumpy_sphere", "subdivisions": 3, "radius": 0.5},
                         "transform": {"translate": [0, 0, -1.0]}}],
            "cameras": [{"position": [0, 0.5, 2.2]}, {"position": [1.5, -1, 1.5]}]}
    vase = str(ROOT / "configs" / "scenes" / "vase_file.yaml")
    return {"teapot_plane_ball": teapot_on_plane(), "knot_bumpy": knot, "vase_file": vase}


SCENES = _scenes()


def _embree_reference(scene, w, h):
    rs = RayScene([o.mesh for o in scene.objects])
    b = scene.num_cameras
    o = torch.stack([c.origin() for c in scene.cameras])[:, None, None].expand(b, h, w, 3).reshape(-1, 3)
    d = torch.stack([c.ray_directions(w, h) for c in scene.cameras]).reshape(-1, 3)
    return o, d, rs.intersect(o, d)


@pytest.fixture(scope="module", params=list(SCENES))
def raster_case(request):
    spec = SCENES[request.param]
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, W, H, dtype=torch.float64)
    return scene, gb, _embree_reference(scene, W, H)


def test_mask_matches_embree(raster_case):
    _, gb, (_, _, hits) = raster_case
    assert gb.mask.any()
    assert torch.equal(gb.mask.reshape(-1), hits.hit)


def test_positions_lie_on_the_first_embree_hit(raster_case):
    _, gb, (o, d, hits) = raster_case
    fg = gb.mask.reshape(-1)
    pos = gb.position.reshape(-1, 3)[fg]
    ref = o[fg] + hits.t[fg, None] * d[fg]
    rel = (pos - ref).norm(dim=-1) / hits.t[fg]
    assert rel.max() < 1e-5
    assert torch.allclose(gb.depth.reshape(-1)[fg], hits.t[fg], rtol=1e-5)


def test_triangle_ids_match_embree(raster_case):
    _, gb, (_, _, hits) = raster_case
    fg = gb.mask.reshape(-1)
    same = (gb.instance_id.reshape(-1)[fg] == hits.instance[fg]) & (gb.triangle_id.reshape(-1)[fg] == hits.triangle[fg])
    assert same.double().mean() >= 0.995
    # where they differ, Embree's own hit lies on an edge of its triangle (float32 ties)
    differ = ~same
    if differ.any():
        assert hits.barycentric[fg][differ].min(-1).values.max() < 1e-4


def test_normals_are_the_hit_triangles(raster_case):
    scene, gb, (_, _, hits) = raster_case
    fg = gb.mask.reshape(-1)
    same = fg & (gb.instance_id.reshape(-1) == hits.instance) & (gb.triangle_id.reshape(-1) == hits.triangle)
    inst, tri = hits.instance[same], hits.triangle[same]
    ng = torch.empty(int(same.sum()), 3, dtype=torch.float64)
    nv = torch.empty_like(ng)
    for k, obj in enumerate(scene.objects):
        sel = inst == k
        m = obj.mesh
        ng[sel] = m.face_normals()[tri[sel]]
        corner = m.normals[m.faces[tri[sel]]]
        nv[sel] = torch.nn.functional.normalize((hits.barycentric[same][sel, :, None] * corner).sum(1), dim=-1)
    assert (gb.geometric_normal.reshape(-1, 3)[same] - ng).norm(dim=-1).max() < 1e-12
    assert (gb.normal.reshape(-1, 3)[same] - nv).norm(dim=-1).max() < 1e-6


def test_interpolation_is_exact_for_linear_functions(raster_case):
    scene, gb, _ = raster_case
    a = torch.tensor([[0.3, -1.2], [2.0, 0.5], [-0.7, 1.1]], dtype=torch.float64)
    c = torch.tensor([0.25, -3.0], dtype=torch.float64)
    values = [o.mesh.vertices @ a + c for o in scene.objects]
    got = gb.interpolate(values)[gb.mask]
    expected = gb.position[gb.mask] @ a + c
    assert (got - expected).abs().max() < 1e-9
    assert torch.equal(gb.interpolate(values)[~gb.mask], torch.zeros_like(gb.interpolate(values)[~gb.mask]))


def test_frame_is_orthonormal_and_right_handed(raster_case):
    _, gb, _ = raster_case
    px = gb.pixels()
    t, b, n = px.tangent, px.bitangent, px.shading_normal
    one = torch.ones(px.count, dtype=torch.float64)
    for v in (t, b, n):
        assert torch.allclose(v.norm(dim=-1), one, atol=1e-12)
    assert (t * n).sum(-1).abs().max() < 1e-12
    assert torch.allclose(torch.linalg.cross(t, b), n, atol=1e-12)
    assert torch.allclose(px.view.norm(dim=-1), one, atol=1e-12)


@pytest.mark.parametrize("name", ["teapot_plane_ball", "knot_bumpy"])
def test_batched_equals_single_camera(name):
    scene = sl.load_scene(SCENES[name])
    gb = sl.rasterize(scene, W, H)
    for b in range(scene.num_cameras):
        spec = copy.deepcopy(SCENES[name])
        spec["cameras"] = [spec["cameras"][b]]
        single = sl.rasterize(sl.load_scene(spec), W, H)
        assert torch.equal(gb.mask[b], single.mask[0])
        assert torch.equal(gb.triangle_id[b], single.triangle_id[0])
        for ch in sl.CHANNELS:
            assert torch.equal(gb.channel(ch)[b], single.channel(ch)[0]), ch


def test_channels_are_derived_only_when_asked():
    gb = sl.rasterize(sl.load_scene(SCENES["knot_bumpy"]), 32, 24)
    assert gb.computed == set()
    _ = gb.uv
    assert gb.computed == {"uv"}
    _ = gb.pixels().view
    assert gb.computed == {"uv", "view"}
    _ = gb.bitangent
    assert gb.computed == {"uv", "view", "bitangent", "tangent", "shading_normal", "normal"}
    assert "position" not in gb.computed


def test_every_channel_is_a_declared_documented_attribute():
    from shadelab.raster.gbuffer import CHANNEL_SPECS, GBuffer, Pixels

    assert list(CHANNEL_SPECS) == list(sl.CHANNELS)
    for name, spec in CHANNEL_SPECS.items():
        for owner in (GBuffer, Pixels):
            doc = getattr(owner, name).__doc__          # a class attribute, visible to IDEs and help()
            assert f"[B, H, W, {spec.components}]" in doc and f"[N, {spec.components}]" in doc, (owner, name)
            assert spec.frame in doc and spec.doc in doc
    gb = sl.rasterize(sl.load_scene(SCENES["knot_bumpy"]), 16, 12)
    with pytest.raises(AttributeError):
        gb.albedo
    with pytest.raises(KeyError, match="unknown G-buffer channel 'albedo'"):
        gb.channel("albedo")


def test_a_restricted_g_buffer_refuses_undeclared_channels_and_shares_the_cache():
    from shadelab.raster.gbuffer import UndeclaredChannelError

    gb = sl.rasterize(sl.load_scene(SCENES["knot_bumpy"]), 16, 12)
    view = gb.restricted(("shading_normal", "view"))
    n = view.pixels().shading_normal
    assert view.view.shape == gb.view.shape
    with pytest.raises(UndeclaredChannelError, match="'uv' was read but not declared"):
        view.pixels().uv
    with pytest.raises(UndeclaredChannelError):
        view.channel("position")
    assert gb.pixels().shading_normal is n                 # derived once, for both
    assert "normal" in gb.computed                         # what shading_normal derives from stays internal
    with pytest.raises(KeyError, match="unknown G-buffer channel"):
        gb.restricted(("albedo",))


def test_pixels_scatter_round_trip_and_background():
    gb = sl.rasterize(sl.load_scene(SCENES["teapot_plane_ball"]), W, H)
    px = gb.pixels()
    assert px.count == int(gb.mask.sum())
    img = px.scatter(px.normal)
    assert torch.equal(img, gb.normal)
    assert (gb.normal[~gb.mask] == 0).all() and (gb.depth[~gb.mask] == 0).all()
    assert gb.normal.shape == (3, H, W, 3) and gb.depth.shape == (3, H, W, 1) and gb.uv.shape == (3, H, W, 2)
    assert gb.normal.dtype == torch.float32


def test_material_parameters_by_object_and_texture():
    scene = sl.load_scene(str(ROOT / "configs" / "scenes" / "vase_file.yaml"))
    gb = sl.rasterize(scene, 64, 48, dtype=torch.float64)
    px = gb.pixels()
    kd = px.material("kd")
    vase = px.instance == 0
    ground = px.instance == 1
    assert torch.allclose(kd[ground], torch.full_like(kd[ground], 0.4))
    # the checker: exactly its two colours on the vase, chosen by the pixel's uv
    uv = px.uv[vase]
    odd = ((torch.floor(uv[:, 0] * 8) + torch.floor(uv[:, 1] * 4)) % 2 == 1)[:, None]
    expected = torch.where(odd, torch.tensor([0.1, 0.3, 0.6], dtype=torch.float64),
                           torch.tensor([0.6, 0.2, 0.1], dtype=torch.float64))
    assert torch.equal(kd[vase], expected)
    exponent = px.material("exponent")
    assert torch.equal(exponent[vase], torch.full_like(exponent[vase], 40.0))
    assert torch.equal(exponent[ground], torch.full_like(exponent[ground], 50.0))     # the default
    ks = px.material("ks")
    assert torch.equal(ks[ground], torch.zeros_like(ks[ground]))
    with pytest.raises(KeyError):
        px.material("roughness")


def test_camera_matches_pixel_centre_convention():
    """Pixel (0, 0) is the top-left: a sphere above the view axis lands in the upper rows."""
    spec = {"objects": [{"geometry": {"type": "sphere", "radius": 0.2}, "transform": {"translate": [0.5, 0.5, 0]}}],
            "cameras": [{"position": [0, 0, 3], "look_at": [0, 0, 0]}]}
    gb = sl.rasterize(sl.load_scene(spec), 64, 64)
    rows, cols = gb.mask[0].nonzero(as_tuple=True)
    assert rows.double().mean() < 32 and cols.double().mean() > 32


def test_near_plane_is_tight_so_depth_precision_orders_close_surfaces():
    """The z-buffer's resolution is ~ z^2 / (near 2^24): a near plane from the bounding sphere (3.6e-4
    for this scene) let GL order the teapot's overlapping handle and body patches wrongly by 1e-3 of the
    depth at 512^2. near must be a large fraction of the nearest visible depth, and never beyond it."""
    from shadelab.raster.rasterize import _near_far
    scene = sl.load_scene(teapot_on_plane())
    _, _, hits = _embree_reference(scene, 128, 96)
    depth = sl.rasterize(scene, 128, 96, dtype=torch.float64).depth[..., 0]
    for b, (near, far) in enumerate(_near_far(scene)):
        visible = depth[b][depth[b] > 0]
        assert 0.3 * visible.min() < near < visible.min() and far > visible.max()


def test_overlapping_patches_resolve_to_the_nearest_at_higher_resolution():
    spec = teapot_on_plane(cameras=[{"position": [-3, 0.3, 0.2]}])
    scene = sl.load_scene(spec)
    gb = sl.rasterize(scene, 512, 512, dtype=torch.float64)
    o, d, hits = _embree_reference(scene, 512, 512)
    fg = gb.mask.reshape(-1)
    rel = (gb.position.reshape(-1, 3)[fg] - (o[fg] + hits.t[fg, None] * d[fg])).norm(dim=-1) / hits.t[fg]
    assert rel.max() < 1e-5


def test_material_textures_are_sampled_without_declaring_uv():
    """Sampling a textured material is the G-buffer's service: a restricted view still serves it."""
    gb = sl.rasterize(sl.load_scene(SCENES["knot_bumpy"]), 16, 12)
    view = gb.restricted(("view",))
    assert torch.equal(view.pixels().material_uv(), gb.pixels().uv)
