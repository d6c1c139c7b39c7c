"""Procedural meshes: outward, exact normals; no degenerate triangles; nested subdivision."""

import numpy as np
import pytest
import torch
import trimesh

from shadelab.geometry import shapes

ALL = {
    "sphere": lambda s: shapes.sphere(1.0, s),
    "torus": lambda s: shapes.torus(1.0, 0.35, s),
    "teapot": lambda s: shapes.teapot(s),
    "torus_knot": lambda s: shapes.torus_knot(subdivisions=s),
    "bumpy_sphere": lambda s: shapes.bumpy_sphere(subdivisions=s),
    "heightfield": lambda s: shapes.heightfield(subdivisions=s),
    "plane": lambda s: shapes.plane(subdivisions=s),
}


@pytest.mark.parametrize("name", list(ALL))
def test_no_degenerate_triangles_and_consistent_frames(name):
    m = ALL[name](1)
    scale = float((m.vertices.max(0).values - m.vertices.min(0).values).norm())
    assert m.face_areas().min() > 1e-10 * scale ** 2
    assert torch.allclose(m.normals.norm(dim=-1), torch.ones(m.num_vertices, dtype=torch.float64))
    assert (m.tangents * m.normals).sum(-1).abs().max() < 1e-12
    # the winding agrees with the vertex normals on every face (at every corner, but for the teapot's
    # spout lip, a fold where corner normals of a coarse face point different ways)
    wind = torch.nn.functional.normalize(m.face_cross(), dim=-1)
    assert ((m.normals[m.faces].sum(1) * wind).sum(-1) > 0).all()
    corners_agree = ((m.normals[m.faces] * wind[:, None]).sum(-1) > 0).all(-1)
    assert corners_agree.double().mean() > 0.99 if name == "teapot" else corners_agree.all()
    assert m.uvs is not None and torch.isfinite(m.uvs).all()


@pytest.mark.parametrize("name", ["sphere", "torus", "torus_knot", "bumpy_sphere"])
def test_closed_shapes_point_outward(name):
    """Points pushed a little along each face normal are outside (even ray-crossing parity)."""
    m = ALL[name](1)
    tm = trimesh.Trimesh(m.vertices.numpy(), m.faces.numpy(), process=False)
    pts = (m.triangles().mean(1) + 1e-5 * m.face_normals()).numpy()
    d = np.array([0.31, 0.9, 0.12]) / np.linalg.norm([0.31, 0.9, 0.12])
    _, ray = tm.ray.intersects_id(pts, np.repeat(d[None], len(pts), 0), multiple_hits=True)
    crossings = np.bincount(ray, minlength=len(pts))
    assert (crossings % 2 == 0).mean() > 0.999


def test_teapot_points_outward_where_it_is_closed():
    """The teapot is not closed (lid gap, spout) and its handle and spout pierce the body, so parity
    is only meaningful on most faces: all 32 patches must point outward on the whole."""
    m = shapes.teapot(1)
    tm = trimesh.Trimesh(m.vertices.numpy(), m.faces.numpy(), process=False)
    pts = (m.triangles().mean(1) + 1e-5 * m.face_normals()).numpy()
    d = np.array([0.31, 0.9, 0.12]) / np.linalg.norm([0.31, 0.9, 0.12])
    _, ray = tm.ray.intersects_id(pts, np.repeat(d[None], len(pts), 0), multiple_hits=True)
    outside = np.bincount(ray, minlength=len(pts)) % 2 == 0
    assert outside.mean() > 0.95


def test_sphere_normals_are_exact():
    m = shapes.sphere(2.0, 2)
    assert torch.allclose(m.vertices.norm(dim=-1), torch.full((m.num_vertices,), 2.0, dtype=torch.float64))
    assert (m.normals - m.vertices / 2.0).norm(dim=-1).max() < 1e-8       # poles: limit normal, 1e-9 step


def test_torus_normals_are_exact():
    m = shapes.torus(1.0, 0.3, 2)
    v = m.vertices
    ring = torch.nn.functional.normalize(v * torch.tensor([1.0, 0.0, 1.0], dtype=torch.float64), dim=-1)
    expected = torch.nn.functional.normalize(v - ring, dim=-1)
    assert (m.normals - expected).norm(dim=-1).max() < 1e-10


def test_plane_frame():
    m = shapes.plane(3.0, 1)
    assert torch.equal(m.normals, torch.tensor([[0.0, 1.0, 0.0]], dtype=torch.float64).expand_as(m.normals))
    assert torch.allclose(m.tangents, torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64).expand_as(m.tangents))
    assert torch.allclose(m.face_areas().sum(), torch.tensor(9.0, dtype=torch.float64))


@pytest.mark.parametrize("name", ["sphere", "torus", "heightfield", "teapot"])
def test_subdivision_levels_are_nested(name):
    coarse, fine = ALL[name](1), ALL[name](2)
    d = torch.cdist(coarse.vertices, fine.vertices, compute_mode="donot_use_mm_for_euclid_dist").min(dim=1).values
    assert d.max() < 1e-12
    assert fine.num_faces > 3 * coarse.num_faces


def test_heightfield_normals_match_the_height_gradient():
    """Against finite differences of the height function (independent of the autograd path)."""
    m = shapes.heightfield(size=2.0, amplitude=0.2, function="sines", frequency=2.0, subdivisions=2)
    u, v = m.uvs[:, 0], m.uvs[:, 1]
    h = 1e-6
    f = shapes.HEIGHT_FUNCTIONS["sines"]
    dhdu = 0.2 * (f(u + h, v, 2.0, 0) - f(u - h, v, 2.0, 0)) / (2 * h)
    dhdv = 0.2 * (f(u, v + h, 2.0, 0) - f(u, v - h, 2.0, 0)) / (2 * h)
    # P = (2(u - 1/2), a h, 2(1/2 - v)): n ~ (-dh/dx, 1, -dh/dz) with x = 2u - 1, z = 1 - 2v
    n = torch.nn.functional.normalize(torch.stack([-dhdu / 2.0, torch.ones_like(u), dhdv / 2.0], -1), dim=-1)
    assert (m.normals - n).norm(dim=-1).max() < 1e-6
