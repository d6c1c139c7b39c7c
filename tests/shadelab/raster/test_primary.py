"""The closed-form primary hits and the edge resolution against exhaustive float64 ray casting.

- :class:`PrimaryRays` (three affine forms per camera and triangle) against Moller-Trumbore with the
  camera's own unit rays, and its directions against ``Camera.ray_directions``;
- the rasteriser against a float64-everywhere path: every pixel's ray tested against every triangle,
  the nearest containing one winning: the suspect criterion and the one-ring candidates must find
  exactly what the exhaustive search finds (ids identical, positions to 1e-6 relative);
- a visibility buffer corrupted the way GL's snapping corrupts it (a pixel given to the neighbouring
  triangle, a silhouette pixel lost to the background, a background pixel covered) is repaired;
- a G-buffer rebuilt from cached ids (the runner's path) equals the rasterised one bit for bit.
"""

import pytest
import torch

import shadelab as sl
from shadelab.geometry.rays import moller_trumbore
from shadelab.raster import rasterize as R
from shadelab.raster.gbuffer import GBuffer
from shadelab.raster.primary import PrimaryRays, barycentrics
from shadelab.raster.surface import SceneArrays

W, H = 40, 30

SPEC = {"objects": [{"geometry": {"type": "torus_knot", "subdivisions": 1}},
                    {"geometry": {"type": "sphere", "subdivisions": 1, "radius": 0.45},
                     "transform": {"translate": [0.2, 0.1, -0.9]}},
                    {"geometry": {"type": "plane", "size": 4}, "transform": {"translate": [0, -1.2, 0]}}],
        "cameras": [{"position": [0, 0.6, 2.6]}, {"position": [2.0, -0.4, 1.4], "fov_deg": 60}]}


@pytest.fixture(scope="module")
def scene():
    return sl.load_scene(SPEC)


@pytest.fixture(scope="module")
def exhaustive(scene):
    """Float64 everywhere: each pixel's ray against every triangle (Moller-Trumbore with the camera's
    unit rays, broadcast over all pairs), the nearest containing one winning, on a tie the smallest
    face id. ``(face [B * H * W], -1 on a miss; t [B * H * W])``."""
    a = SceneArrays.of(scene)
    v0, v1, v2 = (a.vertices[a.faces[:, k]][None] for k in range(3))           # [1, F, 3]
    e1, e2 = v1 - v0, v2 - v0
    faces, dists = [], []
    for cam in scene.cameras:
        d = cam.ray_directions(W, H).reshape(-1, 1, 3)
        p = torch.linalg.cross(d.expand(-1, e2.shape[1], 3), e2.expand(d.shape[0], -1, 3))
        det = (e1 * p).sum(-1)
        sv = cam.origin() - v0
        u = (sv * p).sum(-1) / det
        q = torch.linalg.cross(sv, e1)
        v = (d * q).sum(-1) / det
        t = (e2 * q).sum(-1) / det
        ok = (torch.minimum(torch.minimum(u, v), 1 - u - v) >= -R._TOL) & (t > 0)
        tmin, arg = torch.where(ok, t, float("inf")).min(1)      # first minimum: the smallest face on a tie
        faces.append(torch.where(torch.isfinite(tmin), arg, -1))
        dists.append(tmin)
    return torch.cat(faces), torch.cat(dists)


def test_affine_forms_match_moller_trumbore(scene):
    a = SceneArrays.of(scene)
    rays = PrimaryRays.of(scene.cameras, W, H, a.vertices, a.faces)
    g = torch.Generator().manual_seed(0)
    flat = torch.randint(0, 2 * W * H, (4000,), generator=g)
    face = torch.randint(0, a.faces.shape[0], (4000,), generator=g)
    cam, x, y = rays.coords(flat)
    t, u, v = rays.hits(cam, x, y, face)
    d = torch.stack([c.ray_directions(W, H) for c in scene.cameras]).reshape(-1, 3)[flat]
    assert torch.equal(rays.directions(cam, x, y), d)                             # the camera's own rays
    tri = a.vertices[a.faces[face]]
    t_mt, b_mt = moller_trumbore(rays.origins[cam], d, tri)
    cos = (d * a.face_normals[face]).sum(-1).abs()
    good = (t_mt > 1e-2) & (cos > 0.05) & (b_mt.abs().max(-1).values < 10)     # planes in front, not grazing
    assert good.sum() > 1000
    assert ((t - t_mt).abs() / t_mt)[good].max() < 1e-12
    p_new = (barycentrics(u, v)[..., None] * tri).sum(1)
    p_mt = (b_mt[..., None] * tri).sum(1)
    assert ((p_new - p_mt).norm(dim=-1) / t_mt)[good].max() < 1e-12


def test_rasterize_equals_exhaustive_float64_ray_casting(scene, exhaustive):
    gb = sl.rasterize(scene, W, H, dtype=torch.float64)
    face, t = exhaustive
    assert torch.equal(gb.mask.reshape(-1), face >= 0)
    got = torch.where(gb.mask, SceneArrays.of(scene).face_offsets[gb.instance_id.clamp_min(0)] + gb.triangle_id, -1)
    assert torch.equal(got.reshape(-1), face)
    fg = face >= 0
    o = torch.stack([c.origin() for c in scene.cameras])[:, None].expand(-1, W * H, 3).reshape(-1, 3)
    d = torch.stack([c.ray_directions(W, H) for c in scene.cameras]).reshape(-1, 3)
    ref = o[fg] + t[fg, None] * d[fg]
    rel = (gb.position.reshape(-1, 3)[fg] - ref).norm(dim=-1) / t[fg]
    assert rel.max() < 1e-6
    assert torch.allclose(gb.depth.reshape(-1)[fg], t[fg], rtol=1e-9, atol=0)


def test_a_corrupted_visibility_buffer_is_repaired(scene, exhaustive):
    """GL's errors, made by hand: the edge resolution must restore exactly the exhaustive answer."""
    ids = R._visibility(scene, W, H)
    face, _ = exhaustive
    truth = (face + 1).reshape(ids.shape)
    assert torch.equal(ids, truth)                      # at this size GL is right everywhere: corrupt it
    bad = ids.clone()
    b, h, w = bad.shape
    right = bad[:, :, 1:]
    # 1. a pixel given to the triangle of its right-hand neighbour (an edge GL misjudged)
    edge = ((bad[:, :, :-1] != right) & (bad[:, :, :-1] > 0) & (right > 0)).nonzero()[::3]
    bad[edge[:, 0], edge[:, 1], edge[:, 2]] = right[edge[:, 0], edge[:, 1], edge[:, 2]]
    # 2. a silhouette pixel lost to the background (one whose triangle another pixel centre of its 3x3
    # got: the sliver assumption), 3. a background pixel covered by its neighbour
    pad = torch.nn.functional.pad(ids, (1, 1, 1, 1))
    shared = torch.zeros_like(ids, dtype=torch.bool)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            if (dr, dc) != (1, 1):
                shared |= pad[:, dr:dr + h, dc:dc + w] == ids
    sil = ((ids[:, :, :-1] > 0) & (right == 0) & shared[:, :, :-1]).nonzero()[::2]
    bad[sil[:, 0], sil[:, 1], sil[:, 2]] = 0
    rim = ((ids[:, :, :-1] == 0) & (right > 0)).nonzero()[1::2]
    bad[rim[:, 0], rim[:, 1], rim[:, 2]] = right[rim[:, 0], rim[:, 1], rim[:, 2]]
    assert len(edge) > 20 and len(sil) > 5 and len(rim) > 5
    a = SceneArrays.of(scene)
    rays = PrimaryRays.of(scene.cameras, W, H, a.vertices, a.faces)
    mask, fg, f, t, bary = R._resolve_edges(a, rays, bad)
    good_mask, good_fg, good_f, good_t, good_bary = R._resolve_edges(a, rays, ids)
    assert torch.equal(mask, truth > 0) and torch.equal(fg, good_fg) and torch.equal(f, good_f)
    assert torch.equal(t, good_t) and torch.equal(bary, good_bary)


def test_a_g_buffer_from_cached_ids_equals_the_rasterised_one(scene):
    gb = sl.rasterize(scene, W, H)
    gid = torch.where(gb.mask, SceneArrays.of(scene).face_offsets[gb.instance_id.clamp_min(0)] + gb.triangle_id, -1)
    again = GBuffer.assemble(scene, W, H, gid, torch.float32)
    assert torch.equal(again.barycentric, gb.barycentric)
    assert torch.equal(again.triangle_id, gb.triangle_id) and torch.equal(again.instance_id, gb.instance_id)
    for name in sl.CHANNELS:
        assert torch.equal(again.channel(name), gb.channel(name)), name
