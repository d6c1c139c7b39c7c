"""Per-vertex shading helpers shared by ``opengl_gouraud``, ``vertex_analytic`` and
``vertex_interreflection`` (survey §6.1, §6.2.1, §6.4.3).

Everything here works on the scene's vertices, all objects concatenated in scene order (the order
``gb.interpolate`` expects, ``[V, C]``), float64 geometry converted to the requested dtype:

- :func:`vertex_surface`: position, vertex normal, tangent frame, uv and object of every vertex;
- :func:`vertex_direct`: the exact BRDF of each vertex's material (:mod:`shadelab.brdf`, parameters at
  the vertex's uv) under the point and directional lights, per camera (local viewer: the view vector
  from each eye to the vertex), through the one light loop (:func:`techniques.common.light_loop`) with
  the hemisphere rule applied at the vertex with its vertex normal (a vertex has no geometric normal:
  the vertex normal stands for both n_s and n_g), and an optional visibility per (light, vertex); where
  every material is ``blinn_phong``, the fused sum of :func:`techniques.common.blinn_phong_sum` on the
  vertex normals instead (in float64, then the requested dtype; issue 14);
- :func:`interpolate_per_camera`: Gouraud interpolation of per-camera vertex values ``[B, V, 3]`` with
  the G-buffer's exact barycentrics, each pixel taking its own camera's values, ``[N, 3]``.

A vertex whose normal faces away from the eye (n . v <= 0) gets 0: the BRDF models are defined on
the upper hemisphere only and no model other than the scene's is used. This darkens triangles at the
silhouette, as part of the interpolation error the technique is measured for.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.shading import Frame
from shadelab.raster.surface import SceneArrays
from shadelab.geometry.frames import tangent_frame

from .common import blinn_phong_group_columns, blinn_phong_sum, eval_scene_brdf, light_loop

__all__ = ["VertexSurface", "vertex_surface", "vertex_groups", "vertex_direct", "interpolate_per_camera",
           "front_facing_pixels"]


@dataclass(frozen=True, eq=False)
class VertexSurface:
    """The scene's vertices (all objects, scene order). ``position``, ``normal`` (unit), ``tangent``,
    ``bitangent`` ``[V, 3]`` world frame; ``uv`` ``[V, 2]``; ``instance`` ``[V]`` int64; ``offsets``
    ``[objects + 1]`` (object k owns vertices ``offsets[k]:offsets[k+1]``). float64."""

    position: torch.Tensor
    normal: torch.Tensor
    tangent: torch.Tensor
    bitangent: torch.Tensor
    uv: torch.Tensor
    instance: torch.Tensor
    offsets: torch.Tensor

    @property
    def count(self) -> int:
        return int(self.position.shape[0])

    def frame(self, dtype: torch.dtype) -> Frame:
        return Frame(self.tangent.to(dtype), self.bitangent.to(dtype), self.normal.to(dtype))


def vertex_surface(scene) -> VertexSurface:
    """Per-vertex surface quantities of ``scene`` (see :class:`VertexSurface`)."""
    a = SceneArrays.of(scene)
    n = a.normals / a.normals.norm(dim=-1, keepdim=True).clamp_min(1e-300)
    t, b = tangent_frame(n, a.tangents)
    offs = a.vertex_offsets
    inst = torch.repeat_interleave(torch.arange(len(scene.objects)), torch.diff(offs))
    return VertexSurface(a.vertices, n, t, b, a.uvs, inst, offs)


def vertex_groups(scene, vs: VertexSurface, dtype: torch.dtype) -> list[tuple[slice, object, dict]]:
    """(vertex slice, BRDF model, parameters ``{name: [V_k, C]}`` at the vertices' uv) per object."""
    out = []
    for k, obj in enumerate(scene.objects):
        lo, hi = int(vs.offsets[k]), int(vs.offsets[k + 1])
        mat = obj.material
        uv = vs.uv[lo:hi] if mat.is_textured else None
        out.append((slice(lo, hi), brdf_module.get(mat.model), mat.params_at(uv, hi - lo, dtype)))
    return out


def vertex_direct(scene, eyes: torch.Tensor | None, dtype: torch.dtype, visibility=None,
                  vs: VertexSurface | None = None, fused: bool = True) -> torch.Tensor:
    """Direct radiance of the point and directional lights at every vertex, per camera.

    ``eyes`` ``[B, 3]`` world eye positions (local viewer), or None for a view-independent evaluation
    with wo = the vertex normal (exact for Lambertian materials): then the result has B = 1.
    ``visibility(light_index, wi [V, 3] float64, dist [V]) -> [V]`` in [0, 1], or None (unshadowed).
    Returns ``[B, V, 3]`` in ``dtype``. ``fused``: where every material is ``blinn_phong``, the fused
    Blinn-Phong sum (:func:`techniques.common.blinn_phong_sum`, float64, then ``dtype``); False: always
    the generic light loop with each material's ``eval`` (its oracle in tests/techniques/test_opengl_gouraud.py).
    """
    vs = vs or vertex_surface(scene)
    frame = vs.frame(dtype)
    groups = vertex_groups(scene, vs, dtype)
    pos = vs.position
    if eyes is None:
        wo_list = [vs.normal]
    else:
        wo_list = []
        for eye in eyes.to(torch.float64):
            d = eye - pos
            wo_list.append(d / d.norm(dim=-1, keepdim=True).clamp_min(1e-300))
    seen = {}

    def once(i, wi, dist):
        # a light's visibility at the vertices is the same for every camera: computed once
        if i not in seen:
            seen[i] = visibility(i, wi, dist)
        return seen[i]

    vis = once if visibility is not None else None
    if fused and all(o.material.model == "blinn_phong" for o in scene.objects):
        material, _ = blinn_phong_group_columns(vertex_groups(scene, vs, torch.float64), vs.count, torch.float64)
        return torch.stack([blinn_phong_sum(scene, pos, vs.normal, vs.normal, wo, material, visibility=vis).to(dtype)
                            for wo in wo_list])
    term = lambda wi_l, wo_l, lit: eval_scene_brdf(groups, wi_l, wo_l)           # noqa: E731
    return torch.stack([light_loop(scene, pos, frame, vs.normal, wo, term, vis, dtype)
                        for wo in wo_list])


def interpolate_per_camera(gb, values: torch.Tensor) -> torch.Tensor:
    """Gouraud: per-camera vertex values ``[B, V, C]`` (or ``[1, V, C]``: the same for every camera)
    interpolated with the exact barycentrics at the foreground pixels, ``[N, C]`` in values' dtype."""
    px = gb.pixels()
    nb, nv, c = values.shape
    if nb == 1:
        return gb.interpolate_compact(values[0])
    stacked = values.permute(1, 0, 2).reshape(nv, nb * c)                       # [V, B*C]
    all_cams = gb.interpolate_compact(stacked).reshape(-1, nb, c)               # [N, B, C]
    return all_cams[torch.arange(px.count), px.batch]


def front_facing_pixels(gb) -> torch.Tensor:
    """Bool ``[N]``: the pixel sees the geometric front of its triangle (the back of a one-sided
    surface reflects nothing, as in the reference)."""
    px = gb.pixels()
    return (px.geometric_normal * px.view).sum(-1) > 0


def gouraud(gbuffer, values: torch.Tensor) -> torch.Tensor:
    """Gouraud shading of per-vertex values ``[B, V, C]`` (or ``[1, V, C]``, the same for every camera)
    -> ``[B, H, W, C]`` in their dtype: interpolated per pixel (:func:`interpolate_per_camera`), zero
    where the pixel sees a triangle's back and on the background."""
    out = interpolate_per_camera(gbuffer, values)                                   # [N, C]
    out = out * front_facing_pixels(gbuffer)[:, None].to(out.dtype)
    return gbuffer.pixels().scatter(out)


def shade_gouraud(gbuffer, scene) -> torch.Tensor:
    """``[B, H, W, 3]`` in the G-buffer's dtype: the scene's BRDF under its delta lights per vertex and
    camera (:func:`vertex_direct`, world frame), Gouraud-interpolated (:func:`gouraud`)."""
    return gouraud(gbuffer, vertex_direct(scene, gbuffer.camera_positions(), gbuffer.dtype))
