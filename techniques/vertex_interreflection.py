"""vertex_interreflection: one diffuse bounce through precomputed per-vertex visibility
(survey §6.4.3, Daubert et al. [15], the per-vertex form of Heidrich et al.'s scattering textures [25]).

§6.4.3 (Fig. 10): a fixed set of directions d_i; from every point a ray in each d_i is intersected with
the geometry once, in a precomputation, and the hit q_i = S_i[p] stored; per frame the direct light is
computed into L_d, and the light reflected at p is the sum over i of the BRDF times L_d(q_i). "If it is
unparameterized, the method is only applied per vertex, and the vertex number is used for
characterizing an intersection (which then have to be quantized to lie on vertices)" [15].

Choices made here:

- the directions: D per vertex, cosine-weighted over the vertex normal's hemisphere (Malley's method
  applied to a stratified 2D point set: a Fibonacci lattice, u1 = (i + 1/2)/D, phi = 2 pi frac(i g)
  with g the golden ratio's fraction, rotated about the normal by a seeded random angle per vertex so
  neighbouring vertices' stratification errors decorrelate). The survey's fixed set on the sphere
  wastes the half below each point's horizon; cosine weighting makes the Lambertian gather an average;
- the hits: Embree first hits (:mod:`shadelab.geometry.rays`) from the vertex (offset 2e-5 of the scene's extent
  along its normal, as the reference), quantised to the hit triangle's nearest vertex (its largest
  barycentric), as [15]; a miss, or a hit on the back of a one-sided triangle, stores -1 (no light);
- per light placement (the registry's ``react``, ``react_reads`` lights, timed apart as ``react_s``):
  the visibility of each point and directional light at every vertex, one Embree shadow ray per vertex
  and light when the scene has shadows ([15] precomputes visibility; moving a light costs V shadow
  rays per light, and the directions' hits stay);
- per frame (``shade``): L_d at every vertex from the point and directional lights with the scene's
  Lambertian ``kd`` (:mod:`shadelab.brdf`), the hemisphere rule on the vertex normal and the reaction's
  visibility; then one bounce,
  L_1(p) = kd(p)/D * sum_i L_d(q_i) (the Lambertian f = kd/pi times pi/D for cosine-weighted
  directions), and L = L_d + L_1 per vertex, Gouraud-interpolated with the G-buffer's barycentrics
  (everything per vertex, as [15] does for unparameterised meshes).

The precompute reads geometry only (albedo and lights enter per frame), so a moving light, or a new
albedo, reuses it. Knob ``directions`` (the survey: more than 50 for good quality); the error falls
with D like a stratified estimator's and flattens at the floor of vertex quantisation and
interpolation. Lambertian materials only: L_d(q) must not depend on the direction it is seen from.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from shadelab.raster.surface import SceneArrays
from shadelab.schema import Integer

from ._transfer import cast, cosine_directions, ray_offset, scene_rays
from ._vertex import gouraud, vertex_direct, vertex_surface
from shadelab.lighting.lights import incident

from .common import delta_light_reason, delta_lights, models_of
from .registry import Technique, param, register


@dataclass(frozen=True)
class Params:
    directions: int = param(64, Integer(ge=1), "rays per vertex that gather the bounce")
    seed: int = param(0, Integer(ge=0), "seed of the random rotation of each vertex's directions")


@register("vertex_interreflection")
class VertexInterreflection(Technique):
    """per-vertex precomputed ray hits (quantised to vertices), direct light plus one diffuse bounce"""
    survey = "§6.4.3 [15]"
    # Figure 11: interreflections is not claimed: relMSE 0.015 on interreflections/point_corner but 0.25 on
    # point_heightfield (`shadelab figure11 --compact`; bound 0.05; exact shadows without any bounce score
    # 0.14 there): per vertex of the 33^2-vertex height field, the direct light's shadow edges and the
    # bounce are interpolated across the bumps ([15]: "only applied per vertex").
    capabilities = frozenset()
    Params = Params
    knob = "directions"
    reads = frozenset({"geometry"})
    needs = ("geometric_normal", "view")
    probes = ("diffuse_corner", "textured_diffuse_corner")
    unsupported = ("diffuse_corner_direct", "blinn_phong_teapot", "lambert_sphere_studio")
    extremes = ({"directions": 1}, {"directions": 128, "seed": 7})

    def supports(self, scene) -> str | None:
        others = models_of(scene) - {"lambert"}
        if others:
            return f"needs lambert materials (the gather takes L_d as view-independent); the scene has {', '.join(sorted(others))}"
        reason = delta_light_reason(scene)
        if reason:
            return reason
        if int(scene.bounces) < 1:
            return "the scene asks for no interreflections (bounces: 0); this technique adds one bounce"
        if any(o.material.has_bump for o in scene.objects):
            return "bump or normal maps are not resolved per vertex"
        return None

    def precompute(self, scene) -> dict:
        """Per vertex (all objects, scene order) the quantised first hit of each of D rays:
        ``hit_vertex`` ``[V, D]`` int64 global vertex index, -1 for no light (miss or back face)."""
        vs = vertex_surface(scene)
        d = self.params.directions
        dirs = cosine_directions(vs.normal, vs.tangent, vs.bitangent, d, self.params.seed)   # [V, D, 3]
        hits = cast(scene, vs.position, vs.normal, dirs, desc="vertex_interreflection rays")
        faces = SceneArrays.of(scene).faces
        vid = faces[hits.face.clamp_min(0), hits.barycentric.argmax(-1)]                    # [V, D]
        hit_vertex = torch.where(hits.front, vid, torch.full_like(vid, -1))
        return {"hit_vertex": hit_vertex, "directions": d}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"visibility"``: ``[lights, V]`` float64 (1 lit, 0 occluded) of each point or directional
        light at every vertex, one Embree shadow ray per vertex and light, or None when the scene has
        no shadows. Re-run when a light moves (V rays per light); the hits of the precompute stay."""
        if not scene.shadows:
            return {**state, "visibility": None}
        vs = vertex_surface(scene)
        rays, eps = scene_rays(scene), ray_offset(scene)
        origin = vs.position + eps * vs.normal
        vis = []
        for light in delta_lights(scene):
            wi, _irradiance, dist = incident(light, vs.position)
            vis.append((~rays.occluded(origin, wi, dist - 2.0 * eps)).to(torch.float64))
        return {**state, "visibility": torch.stack(vis) if vis else torch.zeros(0, vs.count, dtype=torch.float64)}

    def vertex_radiance(self, scene, state, dtype) -> tuple[torch.Tensor, torch.Tensor]:
        """(L_d, L_1) per vertex ``[V, 3]`` in ``dtype``: direct light (through the reaction's visibility)
        and the gathered bounce. ``state`` is :meth:`prepare`'s."""
        vs = vertex_surface(scene)
        vis = state["visibility"]
        visibility = None if vis is None else (lambda i, wi, dist: vis[i])
        l_d = vertex_direct(scene, None, dtype, visibility, vs)[0]                       # [V, 3]
        kd = torch.cat([o.material.params_at(vs.uv[int(vs.offsets[k]):int(vs.offsets[k + 1])]
                                             if o.material.is_textured else None,
                                             int(vs.offsets[k + 1] - vs.offsets[k]), dtype)["kd"]
                        for k, o in enumerate(scene.objects)])                           # [V, 3]
        hv = state["hit_vertex"]
        padded = torch.cat([l_d, torch.zeros(1, 3, dtype=dtype)])                        # index -1 -> 0
        gathered = padded[torch.where(hv >= 0, hv, l_d.shape[0])].sum(1)                 # [V, 3]
        l_1 = kd * gathered / float(state["directions"])
        return l_d, l_1

    def shade(self, gbuffer, scene, state):
        """``gbuffer`` of B cameras -> ``[B, H, W, 3]`` radiance in the G-buffer's dtype (0 on the
        background): per-vertex L_d + L_1 ``[V, 3]`` interpolated per pixel (view-independent)."""
        l_d, l_1 = self.vertex_radiance(scene, state, gbuffer.dtype)
        return gouraud(gbuffer, (l_d + l_1)[None])
