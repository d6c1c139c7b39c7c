"""Surface points from (triangle, barycentrics): one construction for G-buffer pixels and ray hits.

The G-buffer (primary hits at pixel centres) and the reference renderer (shadow and bounce rays) both
turn a global face index and barycentrics into the same surface quantities, here, in float64, world
frame, all ``[M, C]``:

- ``position``: barycentric interpolation of the corners;
- ``geometric_normal``: the face's unit normal, on the side of its vertex normals;
- ``normal``: the interpolated vertex normal, renormalised;
- ``shading_normal``: ``normal`` after the material's height or normal map (:mod:`shadelab.brdf.bump`);
- ``tangent``: the interpolated vertex tangent orthonormalised against the shading normal (Duff et
  al.'s basis where it degenerates); ``bitangent`` = shading_normal x tangent (right-handed);
- ``uv``: interpolated texture coordinates (0 for meshes without).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch

from shadelab.geometry.frames import F64, tangent_frame, unit

__all__ = ["SceneArrays", "SurfacePoints", "surface_points", "interpolate", "shading_normals",
           "welded_vertex_faces", "face_rings"]


class SceneArrays:
    """All objects' meshes concatenated (global vertex and face indices), float64.

    ``vertices``, ``normals``, ``tangents`` ``[V, 3]``; ``uvs`` ``[V, 2]``; ``faces`` ``[F, 3]`` (global
    vertex indices); ``face_normals`` ``[F, 3]``; ``face_offsets`` ``[objects + 1]`` (object k owns
    faces ``face_offsets[k]:face_offsets[k+1]``); ``face_instance`` ``[F]``.
    """

    def __init__(self, scene):
        objs = scene.objects
        self.vertex_offsets = scene.vertex_offsets()
        self.face_offsets = scene.face_offsets()
        self.vertices = torch.cat([o.mesh.vertices for o in objs])
        self.normals = torch.cat([o.mesh.normals for o in objs])
        self.tangents = torch.cat([o.mesh.tangents for o in objs])
        self.uvs = torch.cat([o.mesh.uvs if o.mesh.uvs is not None
                              else torch.zeros(o.mesh.num_vertices, 2, dtype=F64) for o in objs])
        self.faces = torch.cat([o.mesh.faces + off for o, off in zip(objs, self.vertex_offsets)])
        self.face_normals = torch.cat([o.mesh.face_normals() for o in objs])
        self.face_instance = torch.repeat_interleave(torch.arange(len(objs)), torch.diff(self.face_offsets))
        self.has_bump = [o.material.has_bump for o in objs]

    @functools.cached_property
    def vertex_faces(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Faces around each position-welded vertex, as CSR (see :func:`welded_vertex_faces`)."""
        return welded_vertex_faces(self)

    @functools.cached_property
    def face_rings(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Faces sharing a welded corner with each face (itself included), as CSR (see :func:`face_rings`)."""
        return face_rings(self)

    @staticmethod
    def of(scene) -> "SceneArrays":
        """The scene's arrays, built once per Scene object."""
        arrays = scene.__dict__.get("_surface_arrays")
        if arrays is None:
            arrays = scene.__dict__["_surface_arrays"] = SceneArrays(scene)
        return arrays


def welded_vertex_faces(arrays: "SceneArrays") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Faces around each welded vertex, as CSR: (welded id per face corner ``[F, 3]``, row pointers
    ``[Wv + 1]``, face indices ``[3F]``).

    Corners are welded by position (to 1e-9 of the scene's extent), so patch seams and collapsed
    poles, where coincident vertices have separate indices, still count as shared.
    """
    v = arrays.vertices
    extent = float((v.max(0).values - v.min(0).values).norm()) or 1.0
    key = torch.round(v / (1e-9 * extent)).to(torch.int64)
    _, welded = torch.unique(key, dim=0, return_inverse=True)
    corner_w = welded[arrays.faces]                                                # [F, 3]
    flat_w = corner_w.reshape(-1)
    order = torch.argsort(flat_w, stable=True)
    faces_sorted = torch.arange(arrays.faces.shape[0]).repeat_interleave(3)[order]
    counts = torch.bincount(flat_w, minlength=int(welded.max()) + 1)
    ptr = torch.cat([torch.zeros(1, dtype=torch.int64), counts.cumsum(0)])
    return corner_w, ptr, faces_sorted


def face_rings(arrays: "SceneArrays") -> tuple[torch.Tensor, torch.Tensor]:
    """The one-ring of every face: the faces sharing a position-welded corner with it, itself included,
    deduplicated and sorted, as CSR (row pointers ``[F + 1]``, face indices ``[R]``): ring of face f is
    ``faces[ptr[f]:ptr[f + 1]]``. Built once per scene from :func:`welded_vertex_faces`."""
    corner_w, ptr, vfaces = arrays.vertex_faces
    nf = int(arrays.faces.shape[0])
    owner = torch.arange(nf).repeat_interleave(3)
    w = corner_w.reshape(-1)
    counts = ptr[w + 1] - ptr[w]
    total = int(counts.sum())
    starts = ptr[w].repeat_interleave(counts)
    within = torch.arange(total) - (counts.cumsum(0) - counts).repeat_interleave(counts)
    key = torch.unique(owner.repeat_interleave(counts) * nf + vfaces[starts + within])
    ring_owner, ring = key // nf, key % nf
    rptr = torch.cat([torch.zeros(1, dtype=torch.int64), torch.bincount(ring_owner, minlength=nf).cumsum(0)])
    return rptr, ring


def interpolate(arrays: SceneArrays, face: torch.Tensor, bary: torch.Tensor,
                per_vertex: torch.Tensor) -> torch.Tensor:
    """Barycentric interpolation of ``per_vertex`` ``[V, C]`` at (face ``[M]``, bary ``[M, 3]``): ``[M, C]`` float64.

    One corner at a time (``(b_0 v_0 + b_1 v_1) + b_2 v_2`` over ``[M, C]`` rows gathered by
    ``index_select``, the fast gather), so that no ``[M, 3, C]`` product is made: it cost half of
    opengl_gouraud's kernel at 512^2."""
    corners = torch.index_select(arrays.faces, 0, face)                         # [M, 3] vertex ids
    values = per_vertex.to(F64)                                                 # [V, C]: cast once, V << M
    w = bary.to(F64)
    out = torch.index_select(values, 0, corners[:, 0]).mul_(w[:, 0:1])
    for k in (1, 2):                    # mul then add, never a fused multiply-add: a value must not depend
        out.add_(torch.index_select(values, 0, corners[:, k]).mul_(w[:, k:k + 1]))   # on its place in a batch
    return out


def shading_normals(scene, arrays: SceneArrays, face: torch.Tensor, normal: torch.Tensor,
                    tangent: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """The shading normals ``[M, 3]``: ``normal`` perturbed where the object's material has a bump or
    normal map (``tangent``: the interpolated, not yet orthonormalised, vertex tangents)."""
    if not any(arrays.has_bump):
        return normal
    from shadelab.brdf.bump import perturb_normal
    inst = arrays.face_instance[face]
    out = normal.clone()
    for k in torch.unique(inst).tolist():
        if not arrays.has_bump[k]:
            continue
        sel = inst == k
        corners = arrays.faces[face[sel]]
        out[sel] = perturb_normal(scene.objects[k].material, normal[sel], tangent[sel], uv[sel],
                                  arrays.vertices[corners], arrays.uvs[corners])
    return out


@dataclass(frozen=True, eq=False)
class SurfacePoints:
    """Surface quantities at ``M`` points (float64, world frame); see the module docstring."""

    face: torch.Tensor
    instance: torch.Tensor
    position: torch.Tensor
    geometric_normal: torch.Tensor
    normal: torch.Tensor
    shading_normal: torch.Tensor
    tangent: torch.Tensor
    bitangent: torch.Tensor
    uv: torch.Tensor


def surface_points(scene, face: torch.Tensor, bary: torch.Tensor) -> SurfacePoints:
    """Every surface quantity at global faces ``[M]`` with barycentrics ``[M, 3]``."""
    a = SceneArrays.of(scene)
    normal = unit(interpolate(a, face, bary, a.normals))
    raw_tangent = interpolate(a, face, bary, a.tangents)
    uv = interpolate(a, face, bary, a.uvs)
    ns = shading_normals(scene, a, face, normal, raw_tangent, uv)
    t, b = tangent_frame(ns, raw_tangent)
    return SurfacePoints(face=face, instance=a.face_instance[face],
                         position=interpolate(a, face, bary, a.vertices),
                         geometric_normal=a.face_normals[face], normal=normal, shading_normal=ns,
                         tangent=t, bitangent=b, uv=uv)
