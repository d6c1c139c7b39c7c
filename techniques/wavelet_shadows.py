"""wavelet_shadows: all-frequency shadows by a non-linear wavelet approximation of the lighting (survey
§7.5.1, Ng, Ramamoorthi and Hanrahan [60]).

[60] writes the light a Lambertian point reflects under distant lighting as a dot product of the
lighting with a precomputed transport vector, both in a 2D Haar wavelet basis on the six faces of a
cube map, and keeps only the lighting's largest wavelet coefficients (a *non-linear* approximation:
which terms are kept depends on the lighting), so that a small bright source keeps its few
coefficients and casts a sharp shadow, where a linear SH approximation of the same size blurs it.

The discretisation, exact where it can be:

* the cube: six ``resolution x resolution`` faces (:mod:`shadelab.lighting.haar`: the non-standard
  2D Haar basis, one scaling function per face, coefficients in a quadtree; that module says why the
  non-standard decomposition), texel directions ``w_t`` (the centres) and the *exact* solid angles
  ``Omega_t`` of the texels (the closed form by atan, summing to 4 pi);
* the transfer per vertex p, cube texel t: ``T_p(t) = V_p(w_t) max(n_p . w_t, 0) Omega_t``: the
  solid angle is folded into the transfer, so that ``sum_t T_p(t) L(t)`` with ``L(t)`` the texel's
  radiance is the irradiance ``E_p = integral L V_p max(n_p . w, 0) dw`` discretised texel by texel,
  and since the Haar basis is orthonormal, ``sum_t T_p(t) L(t) = sum_k T_pk L_k`` exactly (Parseval)
  with ``T_pk``, ``L_k`` the Haar coefficients of the two texel vectors. ``V_p`` is one Embree
  occlusion ray per texel centre above the vertex's horizon (``n_p . w_t > 0``: about half of the
  ``6 N^2`` texels; no ray below it, where the cosine is 0), from the vertex lifted 2e-5 of the scene's
  extent along its normal (:func:`techniques._transfer.visible_pairs`). Texel centres, not jittered
  points: deterministic, no seed; the aliasing of a shadow edge at the texel scale is part of the cube
  discretisation, which the knob ``resolution`` refines. The vertex normal stands for both n_s and n_g
  of the hemisphere rule. Stored dense, float32, coefficient-major ``[6 N^2, V]`` (the row of a
  lighting term holds every vertex's coefficient, so the k kept terms are k contiguous rows;
  ``storage_bytes`` in the state; [60] quantises and sparsifies it, not done here), and the mean over
  the vertices of ``|T_pk|`` ``[6 N^2]`` for the ``transport`` selection;
* the lighting: the environment (rotation and scale in) sampled into the cube
  (:meth:`shadelab.lighting.envmap.EnvMap.to_cube`): each texel the solid-angle-weighted mean of
  ``s x s`` stratified sub-samples of the bilinear reading the reference integrates, ``s =
  ceil(W / (4 N))`` clamped to [2, 16] (W the lat-long width: at least as many sub-samples as the
  lat-long texels the cube texel covers), then its Haar coefficients ``L_k`` ``[6 N^2, 3]``;
* the non-linear approximation: the ``coefficients`` (k) largest terms by ``selection``
  (:func:`shadelab.lighting.haar.selection_weights`; one choice for the three channels, ranked by
  ``sum_c |L_kc|``):

  - ``unweighted``: the largest ``|L_k|``;
  - ``area``: ``|L_k|`` times the solid angle of basis function k's support (the area-weighted
    selection of [60]: big supports, the low frequencies, first);
  - ``transport`` (the default): ``|L_k|`` times the mean over the vertices of ``|T_pk|`` (the
    transport-weighted selection of [60], the best of the three in its comparison as this lab's
    brief reads it): what a term adds to the image, on average.

  [60] (Ng, Ramamoorthi, Hanrahan, "All-frequency shadows using non-linear wavelet lighting
  approximation", SIGGRAPH 2003) compares the three; its full text was not in the reference corpus
  this module was written from (only its abstract: "approximate the environment map in a wavelet
  basis, keeping only the largest terms (this is known as a non-linear approximation)"), so the
  definitions above are the brief's reading of it, under the names TECHNIQUES.md gives (``selection``:
  unweighted, area-weighted, transport-weighted); a public C++ reimplementation found beside it ranks
  its area-weighted choice by ``|L_k|`` times the number of texels basis k covers, the same as the
  solid angle up to the cube's texel-size variation. Measured here (scripts/repro_wavelet_shadows.py,
  a knot over the ground): both weightings beat the unweighted choice at 9 and 25 terms (1.5x to 27x),
  transport-weighted the best or within 16 % of area-weighted at every count;
* shading: per vertex the sparse dot product over the kept coefficients only, ``E_p = sum_{k in S}
  T_pk L_k`` ``[V, 3]``, interpolated with the G-buffer's exact barycentrics (Gouraud, [60]'s per
  vertex shading), times ``k_d(x)/pi`` with the pixel's own k_d (textured k_d per pixel); 0 where a
  pixel sees a triangle's back; plus the scene's point and directional lights exactly, with one
  shadow ray per pixel and light when the scene has shadows (:func:`techniques.common.direct_delta`).

The technique's steps (the registry's protocol): precompute (``reads`` geometry: the transfer has no
albedo in it, which enters per pixel) the Haar transfer; react (``react_reads`` lights: a turned or
new environment re-runs it alone) the cube sampling, its Haar transform and the selection; shade the
sparse dot product and the interpolation.

Ground planes and other receivers are meshes like any other: each vertex has its own transfer, so a
shadow cast on the ground is resolved as finely as the ground's vertices are spaced (and the cube's
texels), and self-shadowing and cast shadows are one computation.

Approximations, stated: the cube's piecewise-constant texels (both the lighting and the transfer; a
sun smaller than a texel lights as its texel, a shadow edge is quantised to texels: [60]'s "blocky"
shadows at few coefficients); the non-linear truncation to k terms; visibility and cosine at texel
centres; per-vertex sampling and linear interpolation over triangles; no interreflection (a scene
with ``bounces`` is served and scored: the missing bounce is error) and the transfer's visibility is
applied whether or not the scene asks for shadows (on a convex object it is the same). Negative
results of the truncated expansion are not clamped. Lambertian materials only: the transfer holds
``max(n . w, 0)``, a view-independent BRDF's cosine (a glossy BRDF would need a transport matrix per
view); no bump maps (the per-vertex transfer has no texel-scale normal, and the per-pixel one keeps
the same rule).

``sampling: pixel`` is [60]'s own arrangement: the transfer per pixel of a fixed view (the protocol's
view-bound precompute, :meth:`techniques.registry.Technique.binds_view`): the same ``T_x(t)`` at every
foreground pixel x of the run's G-buffer, from its position, with the hemisphere rule's shading normal
in the cosine and both ``n_s . w_t > 0`` and ``n_g . w_t > 0`` (the geometric normal turned to the
viewer, as the reference asks of a reflected direction), the ray lifted along that geometric normal.
Shading is then the sparse dot product per pixel, without interpolation: a shadow edge is as fine as
the pixels (and the cube's texels), not the vertices, and nothing is interpolated across a triangle.
The price is [60]'s: the precompute is the view's, redone when the camera or the image size changes
(its cache key holds them), and its storage grows with the pixels.

Figure 11: ``diffuse``, ``self_shadowing``, ``dynamic_lighting`` (all-frequency: the sun's shadow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from shadelab.brdf.shading import front_facing
from shadelab.errors import ConfigError
from shadelab.lighting import haar
from shadelab.lighting.envmap import EnvMap
from shadelab.schema import Integer, OneOf, String

from ._transfer import ray_offset, scene_rays, visible_pairs
from ._vertex import vertex_surface
from .common import (delta_lights, diffuse_image, direct_delta, environment_of, environment_reason,
                     model_reason, object_groups, pixel_frame)
from .registry import SHADING_CHANNELS, Technique, param, register

__all__ = ["WaveletShadows", "RESOLUTIONS", "SAMPLINGS", "vertex_transfer", "pixel_transfer", "cube_lighting",
           "supersampling", "select", "vertex_irradiance"]

F64 = torch.float64
RESOLUTIONS = (2, 4, 8, 16, 32, 64)
#: Where the transfer lives: per vertex (interpolated) or per pixel of a fixed view ([60]).
SAMPLINGS = ("vertex", "pixel")
#: Texel-transfer values computed at once (vertices x texels), float64: about 16 MB.
_CHUNK = 1 << 21


@dataclass(frozen=True)
class Params:
    resolution: int = param(16, OneOf(RESOLUTIONS), "cube face side N (texels; 6 N^2 Haar coefficients)")
    coefficients: int = param(100, Integer(ge=1), "k: the lighting's Haar coefficients kept (the survey: about 100)")
    selection: str = param("transport", String(haar.SELECTIONS),
                           "how the k are chosen: unweighted, area (-weighted) or transport (-weighted)")
    sampling: str = param("vertex", String(SAMPLINGS),
                          "vertex (transfer per vertex, interpolated) or pixel (per pixel of a fixed view, [60])")

    def validate(self) -> None:
        total = 6 * self.resolution ** 2
        if self.coefficients > total:
            raise ConfigError("coefficients", f"at most 6 N^2 = {total} coefficients at resolution "
                                              f"{self.resolution}, got {self.coefficients}")


# ------------------------------------------------------------------------------ the transfer

def vertex_transfer(scene, resolution: int, basis: str = "haar", dtype: torch.dtype = torch.float32,
                    desc: str = "wavelet_shadows rays") -> tuple[torch.Tensor, torch.Tensor]:
    """The per-vertex transfer of the scene's vertices (all objects, scene order; module docstring).

    Args:
        resolution: N, the cube face side.
        basis: ``haar`` (the Haar coefficients ``T_pk``) or ``texel`` (the texel values
            ``T_p(t) = V max(n . w_t, 0) Omega_t``, flat ``t = f N^2 + row N + col``).
        dtype: of the returned transfer (computed in float64).

    Returns:
        ``(T [V, 6 N^2] in dtype, mean_abs [6 N^2] float64)``: the transfer and the mean over the
        vertices of its absolute value (of the Haar coefficients for ``haar``, of the texel values
        for ``texel``). World frame.
    """
    vs = vertex_surface(scene)
    return _transfer_at(scene, vs.position, vs.normal, None, resolution, basis, dtype, desc)


def pixel_transfer(gbuffer, scene, resolution: int, basis: str = "haar", dtype: torch.dtype = torch.float32,
                   desc: str = "wavelet_shadows pixel rays") -> tuple[torch.Tensor, torch.Tensor]:
    """The transfer per foreground pixel of ``gbuffer`` (``sampling: pixel``, [60]'s fixed view; module
    docstring): ``(T [P, 6 N^2] in dtype, mean_abs [6 N^2] float64)``, P the G-buffer's foreground pixels
    in :meth:`pixels` order (world frame). Reads ``position``, ``geometric_normal``, ``shading_normal``,
    ``tangent`` and ``view``."""
    px = gbuffer.pixels()
    n_s = pixel_frame(px).n.to(F64)
    n_g = px.geometric_normal.to(F64)
    n_g = torch.where(((n_g * px.view.to(F64)).sum(-1, keepdim=True) < 0), -n_g, n_g)   # to the viewer's side
    return _transfer_at(scene, px.position.to(F64), n_s, n_g, resolution, basis, dtype, desc)


def _transfer_at(scene, position: torch.Tensor, normal: torch.Tensor, geometric: torch.Tensor | None,
                 resolution: int, basis: str, dtype: torch.dtype, desc: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The transfer at points ``position`` ``[P, 3]`` with cosine normals ``normal`` ``[P, 3]``; where
    ``geometric`` ``[P, 3]`` is given, a texel also needs ``geometric . w_t > 0`` and the rays leave along
    it (else along ``normal``). See :func:`vertex_transfer` for the rest."""
    if basis not in ("haar", "texel"):
        raise ValueError(f"basis must be haar or texel, got {basis!r}")
    n = int(resolution)
    dirs, omega = haar.cube_texels(n)
    dirs, omega = dirs.reshape(-1, 3), omega.reshape(-1)                                  # [K, 3], [K]
    k = dirs.shape[0]
    v = int(position.shape[0])
    lift = normal if geometric is None else geometric
    out = torch.empty(v, k, dtype=dtype)
    mean_abs = torch.zeros(k, dtype=F64)
    per = max(1, _CHUNK // k)
    eps = ray_offset(scene)
    from tqdm import tqdm
    for lo in tqdm(range(0, v, per), desc=desc, unit="chunk", leave=False, disable=None):
        hi = min(v, lo + per)
        cos = normal[lo:hi].to(F64) @ dirs.T                                              # [v, K]
        up = cos > 0
        if geometric is not None:
            up &= (geometric[lo:hi].to(F64) @ dirs.T) > 0
        pair = up.nonzero()                                                               # [M, 2]
        seen = visible_pairs(scene, position, lift, pair[:, 0] + lo, dirs[pair[:, 1]], eps)
        t = torch.zeros(hi - lo, k, dtype=F64)
        t[up] = seen.to(F64) * cos[up] * omega[pair[:, 1]]
        if basis == "haar":
            t = haar.cube_haar_forward(t.reshape(hi - lo, 6, n, n))
        mean_abs += t.abs().sum(0)
        out[lo:hi] = t.to(dtype)
    return out, mean_abs / max(v, 1)


# ------------------------------------------------------------------------------ the lighting

def supersampling(env: EnvMap, resolution: int) -> int:
    """Sub-samples per cube texel side: ``ceil(W / (4 N))`` clamped to [2, 16] (module docstring)."""
    return int(min(16, max(2, math.ceil(env.width / (4 * int(resolution))))))


def cube_lighting(scene, resolution: int, basis: str = "haar") -> torch.Tensor:
    """The scene's environment (rotation and scale in) on the cube: ``[6 N^2, 3]`` float64, the Haar
    coefficients ``L_k`` (``basis="haar"``) or the texel radiances ``L(t)`` (``"texel"``), flat as
    :func:`vertex_transfer`'s."""
    env = environment_of(scene)
    env64 = EnvMap(env.latlong.to(F64), rotate_deg=env.rotate_deg)
    faces, _ = env64.to_cube(int(resolution), supersample=supersampling(env64, resolution))   # [6, N, N, 3]
    faces = faces.to(F64).permute(3, 0, 1, 2)                                             # [3, 6, N, N]
    if basis == "texel":
        return faces.reshape(3, -1).T.contiguous()
    return haar.cube_haar_forward(faces).T.contiguous()


def select(coeffs: torch.Tensor, k: int, selection: str, resolution: int,
           transport: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
    """The non-linear approximation: ``(indices [k] int64, values [k, 3])`` of the lighting's Haar
    coefficients ``coeffs`` ``[6 N^2, 3]`` kept by ``selection`` (module docstring); ``transport`` the
    mean ``|T_pk|`` ``[6 N^2]`` (for ``transport``)."""
    area = haar.support_solid_angles(resolution).reshape(-1)
    weights = haar.selection_weights(coeffs, selection, area=area, transport=transport)
    return haar.nonlinear_approximation(coeffs, k, weights)


def vertex_irradiance(transfer: torch.Tensor, indices: torch.Tensor, values: torch.Tensor,
                      dtype: torch.dtype | None = None) -> torch.Tensor:
    """The sparse dot product per vertex: ``E_p = sum_j T[indices[j], p] values[j]`` ``[V, 3]``
    (``transfer`` coefficient-major ``[K, V]``, ``indices`` ``[k]``, ``values`` ``[k, 3]``), in
    ``dtype`` (the transfer's by default): only the k kept rows of the transfer are read."""
    dtype = dtype or transfer.dtype
    return (values.to(dtype).T @ transfer.index_select(0, indices).to(dtype)).T


# --------------------------------------------------------------------------------- technique

def _pixel_visibility(gbuffer, scene):
    """Shadow rays from the foreground pixels for :func:`direct_delta` (scene with shadows), or None."""
    if not scene.shadows:
        return None
    px = gbuffer.pixels()
    rays, eps = scene_rays(scene), ray_offset(scene)
    pos = px.position.to(F64)
    ng = px.geometric_normal.to(F64)

    def visibility(i, wi, dist):
        wi = wi.to(F64)
        side = torch.sign((ng * wi).sum(-1, keepdim=True))
        seen = ~rays.occluded(pos + eps * side * ng, wi, dist.to(F64) - 2.0 * eps)
        return seen.to(px.position.dtype)
    return visibility


@register("wavelet_shadows")
class WaveletShadows(Technique):
    """per-vertex transfer in a 2D Haar basis on the cube (Embree visibility, exact texel solid angles), the
    lighting's k largest Haar terms (non-linear approximation), sparse dot product per vertex, interpolated,
    times k_d/pi"""
    survey = "§7.5.1 [60]"
    capabilities = frozenset({"diffuse", "self_shadowing", "dynamic_lighting"})
    Params = Params
    knob = "coefficients"
    reads = frozenset({"geometry"})
    needs = SHADING_CHANNELS
    probes = ("prt_torus_ground_studio", "prt_textured_torus_ground_studio", "lambert_sphere_studio_point")
    unsupported = ("prt_glossy_torus_ground_studio", "prt_ward_torus_ground_studio", "diffuse_corner",
                   "phong_sphere_studio")
    # (the first setting is the one the dynamic-scene checks use; all cheap on a probe)
    extremes = ({"resolution": 8, "coefficients": 100}, {"resolution": 8, "coefficients": 1},
                {"resolution": 8, "coefficients": 384, "selection": "unweighted"},
                {"resolution": 16, "coefficients": 100, "selection": "area"},
                {"resolution": 2, "coefficients": 24}, {"resolution": 4, "coefficients": 6, "selection": "area"})
    invalid = ({"resolution": 12}, {"coefficients": 0}, {"resolution": 8, "coefficients": 385},
               {"selection": "energy"})

    def supports(self, scene) -> str | None:
        reason = model_reason(scene, {"lambert"}, "lambert (the transfer holds a view-independent cosine)")
        reason = reason or environment_reason(scene)
        if reason:
            return reason
        if any(o.material.has_bump for o in scene.objects):
            return "bump or normal maps are not resolved by a per-vertex transfer"
        return None

    def binds_view(self) -> bool:
        """``sampling: pixel`` precomputes per pixel of the run's view."""
        return self.params.sampling == "pixel"

    def precompute(self, scene, gbuffer=None) -> dict:
        """``{"T": [6 N^2, V] float32 Haar transfer (coefficient-major), "transport": [6 N^2] float64
        mean |T_pk|, "resolution": N, "storage_bytes": int}`` (world frame, vertices of all objects in
        scene order); with ``sampling: pixel``, ``T`` is ``[6 N^2, P]`` over the foreground pixels of
        ``gbuffer`` (required then) and ``"view": [B, H, W]`` is the shape it was computed for."""
        n = self.params.resolution
        if self.binds_view():
            gb = self._bound_view(gbuffer)
            t, mean_abs = pixel_transfer(gb, scene, n)
            view = {"view": list(gb.mask.shape), "pixels": int(t.shape[0])}
        else:
            t, mean_abs = vertex_transfer(scene, n)
            view = {}
        t = t.T.contiguous()
        return {"T": t, "transport": mean_abs, "resolution": n,
                "storage_bytes": int(t.numel() * t.element_size()), **view}

    def react(self, scene, state: dict) -> dict:
        """Adds ``"L"`` ``[6 N^2, 3]`` float64 (the lighting's Haar coefficients, world cube),
        ``"indices"`` ``[k]`` and ``"values"`` ``[k, 3]`` (the kept terms)."""
        n = state["resolution"]
        coeffs = cube_lighting(scene, n)
        idx, vals = select(coeffs, self.params.coefficients, self.params.selection, n, state["transport"])
        return {**state, "L": coeffs, "indices": idx, "values": vals}

    def shade(self, gbuffer, scene, state) -> torch.Tensor:
        """``[B, H, W, 3]`` in the G-buffer's dtype: ``k_d(x)/pi E(x)`` with ``E`` the per-vertex sparse
        dot product ``[V, 3]`` interpolated with the exact barycentrics, plus the delta lights."""
        dtype = gbuffer.dtype
        if "view" in state:                    # sampling: pixel: the transfer is the view's own
            shape, count = list(gbuffer.mask.shape), int(gbuffer.mask.sum())
            if shape != state["view"] or count != state["pixels"]:
                raise ValueError(f"wavelet_shadows (sampling: pixel) was precomputed for a view of shape "
                                 f"{state['view']} with {state['pixels']} foreground pixels; this G-buffer has "
                                 f"{shape} and {count}: precompute it for this view")
            e_pixel = vertex_irradiance(state["T"], state["indices"], state["values"], dtype)   # [P, 3]
        else:
            e_vertex = vertex_irradiance(state["T"], state["indices"], state["values"], dtype)   # [V, 3]
            e_pixel = gbuffer.interpolate_compact(e_vertex)                                       # [N, 3]
        if not (scene.shadows and delta_lights(scene)):
            return diffuse_image(gbuffer, scene, e_pixel)
        px = gbuffer.pixels()
        kd = torch.zeros(px.count, 3, dtype=dtype)
        for sel, _model, params in object_groups(scene, px, dtype):
            kd[sel] = params["kd"].to(dtype).expand(int(sel.sum()), 3)
        ok = front_facing(px.geometric_normal, px.view)
        out = torch.where(ok[:, None], kd * e_pixel / math.pi, torch.zeros((), dtype=dtype))
        return px.scatter(out + direct_delta(gbuffer, scene, _pixel_visibility(gbuffer, scene)))
