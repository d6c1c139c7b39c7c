"""cabral_rsibr: reflection-space image-based rendering with a sparsely sampled 4D environment map
(survey §7.3.5, Eq. 29; [9] Cabral, Olano and Nemec 1999).

What it stores (the survey's text, §7.3.5): "They prefilter an environment map for different fixed
viewing directions, resulting in view-dependent environment maps ... a four dimensional environment
map" L_tab(v, n) = integral f_r(w(v, n, t*), w(l, n, t*)) L_in(l) (n . l) dl (Eq. 29), "sparsely
sampled in v"; for a new viewpoint a 2D map is warped from the stored ones, the warp "based on an
assumption what the central reflection direction of the BRDF is (the reflected viewing direction and
the surface normal are mentioned)".

Choices made here:

* Stored views: the ``views`` vertices of a subdivided icosahedron (12, 42, 162, 642, 2562; nested),
  covering the whole view sphere, as Cabral et al. sample a geodesic view sphere.
* One map per stored view v_k and per object material: an OpenGL sphere map (the paper's format) of
  ``resolution`` x ``resolution`` texels in the frame F_k = [t_k, b_k, v_k] (t_k arbitrary: Eq. 29's
  t*, the BRDF being isotropic), texel = the normal n, value = Eq. 29 with the scene's own BRDF
  (``shadelab.brdf``'s ``eval``), the light restricted to n . l > 0 (the hemisphere rule with n_g =
  n, which a map cannot know). Prefiltering: :mod:`techniques._envview` (a shared BRDF weight matrix
  on a view-frame lat-long quadrature grid of ``grid`` cells, times the environment's power splatted
  exactly into each view's grid).
* Per pixel, batched: its view v (``viewer: local``, the per-pixel vector to the eye, or
  ``distant``, the camera's axis for all its pixels, the paper's infinite viewer) and its
  hemisphere-rule normal n give the reflected view r = 2 (n . v) n - v. The three stored views of the
  view-sphere triangle that holds v are blended with the gnomonic barycentric weights of v in that
  triangle. Warp (``warp``):
  ``reflection`` (default, Cabral's): view k's map is read at the normal n_k = unit(v_k + r) that
  mirrors v_k into the same world r (in the sphere map of view k this is simply r's sphere-map
  coordinate), i.e. each view's map is treated as a function of the reflected direction;
  ``rotation``: the configuration (v, n) is rotated about the axis v x v_k onto (v_k, R n), which
  keeps n . v and the lobe's shape but turns the environment by the angle between v and v_k.
  Either way a pixel whose v equals a stored view reads that view's map at its own n exactly, so the
  only error left is the map's resolution and quadrature (the analytic case).
* Lookups are bilinear in the sphere maps (clamped to the edge texels; rim texels hold the value at
  radius 0.9995).

Shapes: G-buffer channels ``[N, 3]`` world; state ``maps [O, K, M, M, 3]`` (O objects), ``views
[K, 3]``, ``frames [K, 3, 3]``, ``faces [F, 3]``, ``inverses [F, 3, 3]``, ``adjacency [K, 6]``.
No self-shadowing (Figure 11: arbitrary isotropic only); static lighting (the maps read the lights).
"""

from __future__ import annotations

import dataclasses

import torch

from shadelab.schema import Integer, OneOf, String, Vector

from . import _envview as ev
from ._chunk import block_size, chunked
from .common import distinct_materials, environment_of, pixel_frame
from .registry import param, register

F64 = torch.float64
CDT = F64      # the kernel's arithmetic


@dataclasses.dataclass(frozen=True)
class Params:
    views: int = param(42, OneOf(ev.GEODESIC_COUNTS), "stored view directions (geodesic sphere vertex count)")
    resolution: int = param(32, Integer(ge=2, le=1024), "sphere-map side per view")
    grid: tuple = param((128, 64), Vector(2, Integer(ge=2)), "quadrature grid [width, height] about each view")
    warp: str = param("reflection", String(("reflection", "rotation")), "how a stored view is warped to the pixel's")
    viewer: str = param("local", String(("local", "distant")), "per-pixel view, or the camera axis for all pixels")


def pixel_views(gbuffer, px, viewer: str, dtype: torch.dtype = F64) -> torch.Tensor:
    """``[N, 3]`` unit world view directions (surface to eye) in ``dtype``: per pixel (``local``) or the
    camera's axis, -forward, for all of its pixels (``distant``)."""
    if viewer == "local":
        return px.view.to(dtype)
    axes = torch.stack([-c.basis()[2] for c in gbuffer.scene.cameras]).to(dtype)   # [B, 3]
    return axes[px.batch]


def lookup_4d(maps: torch.Tensor, state: dict, v: torch.Tensor, n: torch.Tensor, warp: str) -> torch.Tensor:
    """Warp and blend the stored views for each pixel.

    Args:
        maps: ``[K, M, M, 3]`` one object's maps (cast to ``v``'s dtype); state: the precompute.
        v, n: ``[N, 3]`` unit world view and normal, float32 or float64 (the dtype of the arithmetic).
        warp: ``reflection`` or ``rotation``.

    Returns:
        ``[N, 3]`` outgoing radiance in ``v``'s dtype: ``sum_j w_j map_(k_j)(xy_j)`` over the three
        blended views, their frames gathered at once (``[N, 3, 3, 3]``) and their three sphere-map
        lookups made as one (:func:`techniques._envview.sphere_map_bilinear`).
    """
    dtype = v.dtype
    frames = state["frames"].to(dtype)
    kv = frames.shape[0]
    idx, w = ev.blend_weights(v, state["faces"], state["inverses"], state["views"], state.get("adjacency"))
    ndv = (n * v).sum(-1, keepdim=True)
    r = 2 * ndv * n - v
    m = v.shape[0]
    k = idx.reshape(-1)                                                           # [3N], pixel-major
    fk = frames.reshape(kv, 9).index_select(0, k).view(m, 3, 3, 3)                # [N, view j, c, col]
    if warp == "reflection":
        d = r                                                                     # local r: r^T F_k
    else:
        vk = state["views"].to(dtype).index_select(0, k).view(m, 3, 3)
        vv, nn = v[:, None, :].expand(m, 3, 3), n[:, None, :].expand(m, 3, 3)
        axis = torch.linalg.cross(vv, vk)
        sn = axis.norm(dim=-1, keepdim=True)
        c = (vv * vk).sum(-1, keepdim=True)
        a = torch.where(sn > 1e-12, axis / sn.clamp_min(torch.finfo(dtype).tiny), torch.zeros_like(axis))
        # Rodrigues: R n, R the rotation about a taking v onto v_k
        d = nn * c + torch.linalg.cross(a, nn) * sn + a * (a * nn).sum(-1, keepdim=True) * (1 - c)   # [N, 3, 3]
    dd = d[:, None, :] if d.dim() == 2 else d                                     # [N, 1 | 3, c]
    loc = dd[..., 0:1] * fk[:, :, 0]
    loc = loc.add_(dd[..., 1:2] * fk[:, :, 1]).add_(dd[..., 2:3] * fk[:, :, 2])   # [N, 3, 3] in each frame
    xy = ev.reflection_xy(loc.reshape(-1, 3)) if warp == "reflection" else loc.reshape(-1, 3)[:, :2]
    vals = ev.sphere_map_bilinear(maps.to(dtype), k, xy).view(m, 3, -1)
    out = w[:, 0:1] * vals[:, 0]
    return out.add_(w[:, 1:2] * vals[:, 1]).add_(w[:, 2:3] * vals[:, 2])


@register("cabral_rsibr")
class CabralRSIBR(ev.ViewDependentEnvMap):
    """reflection-space IBR: Eq. 29's 4D environment map prefiltered with the scene's BRDF at sparse (geodesic)
    view directions as sphere maps, warped along the reflected view and blended barycentrically over the 3
    nearest views"""
    survey = "§7.3.5 [9]"
    Params = Params
    knob = "views"
    probes = ("glossy_teapot_sky", "lambert_sphere_studio")
    unsupported = ("lambert_sphere_studio_point", "ward_sphere_sky", "banks_torus_studio", "mirror_sphere_sky",
                   "diffuse_corner")
    extremes = ({"views": 12, "resolution": 2, "grid": (16, 8)},
                {"views": 12, "resolution": 8, "grid": (16, 8), "warp": "rotation", "viewer": "distant"},
                {"views": 42, "resolution": 4, "grid": (2, 2)})

    def precompute(self, scene) -> dict:
        """Maps ``[O, K, M, M, 3]`` float64 for every object's material (O objects)."""
        p = self.params
        views, faces = ev.geodesic_sphere(int(p.views))
        env = environment_of(scene)
        materials, index = distinct_materials(scene)
        maps = [ev.tabulate(mat, env, views, int(p.resolution), tuple(p.grid)) for mat in materials]
        return {"maps": torch.stack([maps[i] for i in index]), "views": views, "faces": faces,
                "frames": ev.view_frames(views), "inverses": ev.triangle_inverses(views, faces),
                "adjacency": ev.vertex_faces(faces, views.shape[0])}

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in the G-buffer's dtype, 0 on the background."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        frame = pixel_frame(px)
        n = frame.n.to(CDT)
        v = pixel_views(gbuffer, px, self.params.viewer, CDT)
        facing = (px.geometric_normal.to(F64) * px.view.to(F64)).sum(-1) > 0
        out = torch.zeros(px.count, 3, dtype=CDT)
        for k, sel in px.objects():
            idx = sel.nonzero().squeeze(1)
            maps = state["maps"][k].to(CDT)
            for s in chunked(idx.numel(), block_size()):         # [n, 3, 3, 3] frames per block
                ii = idx[s]
                out[ii] = lookup_4d(maps, state, v[ii], n[ii], self.params.warp)
        out = torch.where(facing[:, None], out, 0.0)
        return px.scatter(out.to(dtype))
