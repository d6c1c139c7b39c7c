"""shadow_volume: Crow's shadow volumes, depth-pass counting by ray casting (survey §6.4.1, [14]).

Survey §6.4.1: "Shadow volumes create a volume (using a polygonal representation) around the blocker
geometry, which tells you that everything inside this volume is in shadow. Rendering with shadow volumes
can be done quickly by counting how many front- and backfacing polygons defining the shadow volume there
are between the point to be drawn and the eye point." Crow [14] builds the polygons from the
occluders' silhouette edges seen from the light, extruded away from it; the count between the eye and
the point is the stencil buffer's depth pass.

Volumes, for meshes that are not closed 2-manifolds (the Newell teapot's patches, a ground plane):
every triangle T of every object, oriented so that it faces the light (its corners reordered when its
winding faces away; triangles edge-on to the light are dropped: their volume is empty), bounds its own
volume V_T = {X : the segment from X to the light crosses T}, closed by T (the near cap) and by the three
quads extruded from its edges away from the light. A point is in shadow iff it lies in some V_T, so the
shadow is well defined for any triangle soup and equals the reference's shadow-ray visibility. The count
of volumes containing X, sum_T [X in V_T], changes by +-1 across each side quad; where two triangles
share an edge (welded by position across UV seams) their quads coincide, so their signed multiplicities
are summed per edge and the edges whose sum is 0 (interior edges, where the two quads cancel) are
dropped. What remains are the silhouette edges of the light-facing set (for a closed mesh: the
contour edges between front- and back-facing triangles, with multiplicity 2 because the back half,
re-oriented, casts its own nested volume) and the open boundaries (the plane's rim, the teapot's lid
gap): exactly Crow's silhouette volumes, generalised. The precompute stores the edges and their
extrusion directions; the shade extrudes them just past the bounding box of the scene and the eyes
(1.1 times its diagonal), so no segment from an eye to a point reaches a far cap, and Embree's float32
intersection error, which grows with a triangle's size, stays small.

Shade, per light: each pixel's primary ray from its camera is cast against the volume quads (Embree,
``embreex``, repeatedly: after each hit the ray restarts just past it, a batch of all unfinished rays per
round) up to just before the pixel's surface point, and the count starts at the number of volumes that
contain the eye (Carmack's problem: the eye inside a volume; computed per camera as the number of
triangles the segment from the eye to the light crosses, float64). Each crossing adds the quad's
multiplicity times +1 when the quad faces the eye (entering) and -1 otherwise (leaving). The pixel is
lit iff the final count is 0. No near cap is crossed between the eye and a visible point (the caps are
the scene's own triangles), so depth pass is exact here. No knob: the shadows are exact and hard; the
only errors are hits lost or doubled where a ray grazes the line two quads share (Embree is not
watertight in float32), or a second crossing of the same quad within 1e-5 of the scene's diagonal.

The visibility (0 or 1) multiplies each light's exact direct term (:func:`techniques.common.direct_delta`).
:func:`count_bruteforce` is an independent all-pairs oracle (torch, float64) for the tests.
"""

from __future__ import annotations

import numpy as np
import torch

from shadelab.lighting.lights import PointLight

from ._shadow import (F64, ShadowTechnique, light_kind, ray_triangle_hits, scene_extent, segment_hits,
                      world_triangles)
from .common import delta_lights, direct_delta
from .registry import register

RESTART = 1e-9           # first restart offset past a hit, in scene diagonals (doubled on repeats)
SAME = 1e-5              # a hit on the quad just counted within this distance is a repeat
STOP = 1e-5              # the ray stops this far (scene diagonals) before the pixel's surface point


def _weld(tri: torch.Tensor, extent: float) -> torch.Tensor:
    """Vertex ids ``[F, 3]`` shared by corners at the same position (to 1e-9 of the scene's size)."""
    corners = tri.reshape(-1, 3)
    q = torch.round(corners / (1e-9 * max(extent, 1e-12))).to(torch.int64)
    _, ids = torch.unique(q, dim=0, return_inverse=True)
    return ids.reshape(-1, 3)


def silhouette_quads(tri: torch.Tensor, light, extent: float) -> dict:
    """Volume quads of the triangles ``[F, 3, 3]`` (world, float64) for one light.

    Returns the edges ``a``, ``b`` ``[Q, 3]`` and their unit extrusion directions ``da``, ``db`` ``[Q, 3]``
    away from the light (:func:`extrude` makes the quads), ``normal`` ``[Q, 3]`` the outward normal of a volume whose light-facing triangle has the edge a -> b
    (counter-clockwise seen from the light), ``weight`` ``[Q]`` the summed signed multiplicity, and
    ``edges`` (= Q).
    """
    ids = _weld(tri, extent)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    n = torch.linalg.cross(e1, e2)
    centroid = tri.mean(1)
    if isinstance(light, PointLight):
        towards = light.position.to(F64)[None] - centroid
    else:
        towards = (-light.direction.to(F64))[None].expand_as(centroid)
    s = (n * towards).sum(-1)
    scale = n.norm(dim=-1) * towards.norm(dim=-1)
    keep = s.abs() > 1e-12 * scale                                          # edge-on: empty volume
    tri, ids, s = tri[keep], ids[keep], s[keep]
    flip = s < 0                                                            # reorder to face the light
    tri = torch.where(flip[:, None, None], tri[:, [0, 2, 1]], tri)
    ids = torch.where(flip[:, None], ids[:, [0, 2, 1]], ids)
    a_id = ids.reshape(-1)
    b_id = ids[:, [1, 2, 0]].reshape(-1)
    a_p = tri.reshape(-1, 3)
    b_p = tri[:, [1, 2, 0]].reshape(-1, 3)
    lo, hi = torch.minimum(a_id, b_id), torch.maximum(a_id, b_id)
    sign = torch.where(a_id < b_id, 1, -1)
    keys, inv = torch.unique(torch.stack([lo, hi], 1), dim=0, return_inverse=True)
    net = torch.zeros(keys.shape[0], dtype=torch.int64).index_add_(0, inv, sign)
    # one representative corner pair per edge, in canonical order (lo -> hi)
    first = torch.full((keys.shape[0],), a_id.numel(), dtype=torch.int64).scatter_reduce_(
        0, inv, torch.arange(a_id.numel()), reduce="amin")
    pa, pb = a_p[first], b_p[first]
    swap = (a_id[first] > b_id[first])[:, None]
    pa, pb = torch.where(swap, pb, pa), torch.where(swap, pa, pb)
    live = net != 0
    pa, pb, net = pa[live], pb[live], net[live]
    if isinstance(light, PointLight):
        lp = light.position.to(F64)[None]
        da = (pa - lp) / (pa - lp).norm(dim=-1, keepdim=True).clamp_min(1e-300)
        db = (pb - lp) / (pb - lp).norm(dim=-1, keepdim=True).clamp_min(1e-300)
    else:
        da = db = light.direction.to(F64)[None].expand_as(pa)
    normal = torch.linalg.cross(da, pb - pa)                                 # outward for a -> b CCW from the light
    return {"a": pa, "b": pb, "da": da, "db": db, "normal": normal, "weight": net, "edges": int(net.numel())}


def extrude(entry: dict, length: float) -> torch.Tensor:
    """The volume quads ``[Q, 4, 3]`` (a, b, b + length db, a + length da) of one light's edges."""
    a, b, da, db = entry["a"], entry["b"], entry["da"], entry["db"]
    return torch.stack([a, b, b + length * db, a + length * da], dim=1)


def _embree(quads: torch.Tensor):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh
    scene = rtcore_scene.EmbreeScene()
    q = quads.numpy().astype(np.float32)
    verts = q.reshape(-1, 3)
    base = np.arange(q.shape[0], dtype=np.int32)[:, None] * 4
    faces = np.concatenate([base + np.array([0, 1, 2], np.int32), base + np.array([0, 2, 3], np.int32)], 0)
    if len(faces):
        TriangleMesh(scene=scene, vertices=verts, indices=faces.astype(np.int32))
    return scene


def count_depth_pass(entry: dict, quads: torch.Tensor, origins: torch.Tensor, dirs: torch.Tensor,
                     tmax: torch.Tensor, start: torch.Tensor, extent: float) -> torch.Tensor:
    """Depth-pass counts ``[N]`` int64: ``start`` ``[N]`` plus the signed crossings of the volume quads
    by the rays (``origins``, unit ``dirs``) ``[N, 3]`` (world, float64) on (0, ``tmax`` ``[N]``)."""
    count = start.clone()
    nq = quads.shape[0]
    if nq == 0 or origins.shape[0] == 0:
        return count
    scene = _embree(quads)
    normal, weight = entry["normal"], entry["weight"]
    tri = torch.cat([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], 0)       # [2Q, 3, 3], index = primID
    n = origins.shape[0]
    t0 = torch.zeros(n, dtype=F64)                      # restart distance along each ray
    last_q = torch.full((n,), -1, dtype=torch.int64)    # the quad counted last, and where
    last_t = torch.full((n,), -1.0, dtype=F64)
    bump = torch.full((n,), RESTART * extent, dtype=F64)
    same = SAME * extent
    active = torch.arange(n)
    for _ in range(100000):
        if active.numel() == 0:
            break
        o, d = origins[active], dirs[active]
        start_pt = o + t0[active, None] * d
        span = (tmax[active] - t0[active]).clamp_min(0.0)
        res = scene.run(np.ascontiguousarray(start_pt.numpy(), np.float32), np.ascontiguousarray(d.numpy(), np.float32),
                        dists=np.ascontiguousarray(span.numpy(), np.float32), output=1)
        prim = torch.from_numpy(res["primID"].astype(np.int64))
        hit = prim >= 0
        idx, prim = active[hit], prim[hit]
        if idx.numel() == 0:
            break
        # exact float64 distance of the hit along the original ray (Moller-Trumbore on its plane)
        tr = tri[prim]
        e1, e2 = tr[:, 1] - tr[:, 0], tr[:, 2] - tr[:, 0]
        oo, dd = origins[idx], dirs[idx]
        p = torch.linalg.cross(dd, e2)
        det = (e1 * p).sum(-1)
        det = torch.where(det.abs() < 1e-300, torch.full_like(det, 1e-300), det)
        th = (e2 * torch.linalg.cross(oo - tr[:, 0], e1)).sum(-1) / det
        q = prim % nq                                   # both halves of a quad are one face
        # The float32 restart point may lie a hair before the face just counted: Embree then finds it
        # again. Such a repeat (same quad, same place) is not counted; the ray restarts a little further
        # on, the step doubling while repeats go on; a new face resets the step to RESTART.
        repeat = (q == last_q[idx]) & ((th - last_t[idx]).abs() <= same)
        new = ~repeat & (th < tmax[idx])
        facing = (normal[q] * dd).sum(-1)
        step = torch.where(facing < 0, weight[q], -weight[q])
        count.index_add_(0, idx[new], step[new])
        last_q[idx[new]], last_t[idx[new]] = q[new], th[new]
        bump[idx[new]] = RESTART * extent
        rep = idx[repeat]
        bump[rep] = bump[rep] * 2.0
        t0[idx] = torch.maximum(th, t0[idx]) + bump[idx]
        active = idx[t0[idx] < tmax[idx]]
    return count


def count_bruteforce(entry: dict, quads: torch.Tensor, origins: torch.Tensor, dirs: torch.Tensor,
                     tmax: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
    """The same count as :func:`count_depth_pass` by testing every ray against every quad (torch,
    float64, all pairs; an oracle for the tests, ``[N]`` int64)."""
    normal, weight = entry["normal"], entry["weight"]
    count = start.clone()
    tri = torch.cat([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], 0)
    nq = quads.shape[0]
    for s in range(0, origins.shape[0], 256):
        d = dirs[s:s + 256, None]
        hit = ray_triangle_hits(origins[s:s + 256], dirs[s:s + 256], tmax[s:s + 256], tri)
        # a ray through a quad's diagonal hits both halves: count each quad once
        hq = hit[:, :nq] | hit[:, nq:]
        facing = (normal[None] * d).sum(-1)
        step = torch.where(facing < 0, weight[None], -weight[None])
        count[s:s + 256] += (hq * step).sum(-1)
    return count


@register("shadow_volume")
class ShadowVolume(ShadowTechnique):
    """Crow's shadow volumes: silhouette edges extruded away from each light, depth-pass counting of front- minus
    back-facing volume faces by ray casting; exact hard shadows"""
    survey = "§6.4.1 [14]"
    knob = None                          # no parameters (Technique's NoParams): shadow volumes are exact

    def precompute(self, scene) -> dict:
        """Per delta light: the volume quads of :func:`silhouette_quads` (float64 tensors), the light's
        ``kind``, and ``target`` ``[3]``: the point light's position or the direction towards a
        directional light; plus ``triangles`` ``[F, 3, 3]`` (the caps, for the eye's initial count) and
        ``extent``."""
        tri = world_triangles(scene)
        extent = scene_extent(scene)
        lights = []
        for light in delta_lights(scene):
            entry = silhouette_quads(tri, light, extent)
            entry["kind"] = light_kind(light)
            entry["target"] = (light.position if isinstance(light, PointLight) else -light.direction).to(F64)
            lights.append(entry)
        return {"lights": lights, "triangles": tri, "extent": extent}

    def eye_counts(self, state: dict, entry: dict, eyes: torch.Tensor) -> torch.Tensor:
        """Volumes containing each eye ``[B, 3]`` -> ``[B]`` int64 (Carmack's initial count)."""
        target = entry["target"][None].expand_as(eyes)
        return segment_hits(eyes, target, state["triangles"], directional=entry["kind"] == "directional")

    def rays(self, gbuffer):
        """(origins, unit directions ``[N, 3]``, stopping distances ``[N]``) of the primary rays, float64."""
        px = gbuffer.pixels()
        eyes = gbuffer.camera_positions().to(F64)
        o = eyes[px.batch]
        x = px.position.to(F64)
        d = x - o
        dist = d.norm(dim=-1)
        return o, d / dist.clamp_min(1e-300)[:, None], dist

    def counts(self, gbuffer, state: dict, oracle: bool = False) -> list[torch.Tensor]:
        """Per light, the final depth-pass count of every foreground pixel ``[N]`` int64."""
        px = gbuffer.pixels()
        o, d, dist = self.rays(gbuffer)
        extent = float(state["extent"])
        tmax = dist - STOP * extent
        eyes = gbuffer.camera_positions().to(F64)
        # quads long enough to leave the hull of the scene and the eyes (no far cap is ever reached), and no
        # longer: Embree intersects in float32, and its error grows with the triangles' size
        tri = state["triangles"].reshape(-1, 3)
        pts = torch.cat([tri.min(0).values[None], tri.max(0).values[None], eyes], 0)
        length = 1.1 * float((pts.max(0).values - pts.min(0).values).norm()) + 1e-3 * extent
        out = []
        for entry in state["lights"]:
            start = self.eye_counts(state, entry, eyes)[px.batch]
            quads = extrude(entry, length)
            if oracle:
                out.append(count_bruteforce(entry, quads, o, d, tmax, start))
            else:
                out.append(count_depth_pass(entry, quads, o, d, tmax, start, extent))
        return out

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype: exact direct light, 0 where the count > 0."""
        px = gbuffer.pixels()
        counts = self.counts(gbuffer, state)
        dtype = gbuffer.dtype
        return px.scatter(direct_delta(gbuffer, scene, visibility=lambda i, wi, dist: (counts[i] <= 0).to(dtype)))
