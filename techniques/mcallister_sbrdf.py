"""mcallister_sbrdf: spatial BRDFs as textures of Lafortune lobes (survey §6.3.2, [50] McAllister et al. 2002).

§6.3.2: spatially varying BRDFs are rendered per pixel by evaluating an analytic model whose parameters
are read from textures; McAllister, Lastra and Heidrich [50] store, per texel, k_d and the parameters of
several Lafortune lobes (survey Eq. 33-35: rho_i max(c_x v_x l_x + c_y v_y l_y + c_z v_z l_z, 0)^(n_i)),
fitted per texel, and a fragment program sums the lobes.

What is implemented, and the choices made:

- Precompute (per object): an SBRDF texture of ``resolution`` x ``resolution`` texels over the unit UV
  square (``resolution`` None: the material's own, i.e. the largest image texture among its parameters
  times its tiling; 64 texels for procedural textures; one texel for an untextured material). At every
  texel centre the scene's own material (any model but the delta ``mirror``, parameters from its
  textures) is sampled as f_r cos(theta_i) at a fixed set of 937 local (wi, wo) pairs
  (:func:`techniques._bump.fit_directions`: 10 views up to 70 degrees, per view 64 Fibonacci light
  directions plus rings about the mirror direction), and k_d plus ``lobes`` Lafortune lobes (rho RGB,
  c = (c_x, c_y, c_z), n) are fitted by weighted non-linear least squares in torch, batched over the
  texels: colours by non-negative least squares inside (variable projection), axes and exponents by
  Levenberg-Marquardt, each lobe count initialised from the fit with one lobe fewer, so adding a lobe
  is never worse. The paper fits measured data; here the data are the scene's own BRDF. Texels with
  identical parameters are fitted once. The fit (:func:`techniques._bump.fit_lafortune`) is batched
  over texels with the analytic Jacobian of the projected residual (the colours' derivative through
  their active set included) and its Gauss-Newton system assembled from one Gram matrix; converged
  texels leave the batch. Measured with scripts/bench_precompute_outliers.py (32 x 32 distinct texels,
  one thread, CPU seconds on a shared two-core machine at load ~24): lobes 1 / 2 / 3 took 16.6 / 72.3 /
  173.2 s with the forward-difference Jacobian it replaced, 4.1 / 12.4 / 38.1 s batched (at load 8-16);
  side by side at the same load, 64 texels at lobes 3, 13.0 s -> 3.2 s. The same steps then cost less:
  chunks of 64 texels (the batch's temporaries stay in cache), each LM candidate's Gauss-Newton system
  built only where its step is accepted, the weights' square root folded into the columns, the grid
  start's 48 losses from the normal equations (explicit residuals only for the near-best): side by
  side, 1,024 texels at lobes 3, 43.6 s -> 26.2 s CPU at load ~20 (2.3-2.7x on 64 texels at lower
  loads), the per-texel losses equal to 3e-9 relative. Third pass, the same steps again: the lobe
  columns without masks (log(u/u_max) is -inf where u <= 0), the colours' normal equations and
  right-hand sides from one product and their loss from the normal equations (explicit below 1e-6),
  the Jacobian's rows n B x / u with the u_max term mapped in by a small matrix after the Gram product
  (no [T, L, 3, K] difference), the gradient from the same product, nothing gathered while every texel
  is in the batch: side by side, 1,024 texels at lobes 3, 26.7-29.0 s -> 15.9-18.2 s CPU at load 20-27,
  per-texel losses new / old 1 to the printed 6 digits (|new / old - 1| <= 1.1e-12 on 128 texels).
  The batched fit reaches the forward-difference fit's per-texel losses (new / old in [0.9996,
  1.00002] on 64 texels, lobes 1-3). If the material already is a Lafortune model with ``lobes`` lobes or fewer, the fit
  reproduces it (to the solver's precision, 1e-20 in loss). Texels are stored as float32 (the paper's float textures).
- Shade: per pixel, bilinear lookups (repeat, as the material's textures) of the k_d, rho, c and n
  textures, and the Lafortune lobes of :mod:`shadelab.brdf.lafortune` evaluated in the frame of the
  hemisphere rule, for every point and directional light. Fused (issue 14, goal 2; :class:`_Lobes`):
  every texture in one ``[R, R, 3 + 7L]`` image read by one lookup (none for a one-texel SBRDF), the
  lobes' per-view part (axes, log s) once a frame, the per-light part on planar columns in pixel
  blocks, the same formulas as ``Lafortune.eval`` (float32 images within ~2e-7 of the image's maximum
  of it, float64 ~5e-16). Bench scene (ward_torus, lobes 2) at 1024^2, one thread, side by side:
  568 -> 136 ms CPU (medians of 4 at load ~25); of the 136, the frame and the light loop
  (:func:`techniques._bump.mapped_frame`, :func:`techniques.common.shade_delta`) are about 60 %.
  Where the material has a height or normal map (Figure 11's bump mapping), the normal comes from a
  tangent-space normal map baked at ``normal_resolution`` in ``normal_encoding`` and filtered
  bilinearly (:mod:`techniques._bump`, as ``bump_blinn_phong``), not from the G-buffer's exactly
  perturbed normal: the filtering of normal maps that §6.3.2 cautions about is part of the error.
  Bilinear filtering blends parameters, not BRDFs, between texels (the paper's, and the survey's caveat on
  filtering non-linear data). No shadows.

Knob ``lobes`` (1, 2, 3): the fit error per lobe count is in the state (``fit_error``).
"""

from __future__ import annotations

import dataclasses
import math

import torch

from shadelab import brdf as brdf_module
from shadelab.brdf.base import INV_PI
from shadelab.brdf.lafortune import _LOG_MAX
from shadelab.brdf.texture import ImageTexture, Texture
from shadelab.schema import Integer, Nullable, String

from . import _fused
from ._bump import ENCODINGS, fit_directions, fit_lafortune, mapped_frame, normal_maps, texel_centres
from ._chunk import chunked
from .common import delta_light_reason, shade_delta
from .registry import Technique, param, register

__all__ = ["McAllisterSBRDF", "Params", "fit_object", "own_resolution", "pixel_parameters", "sample_material",
           "texel_stack"]

PROCEDURAL_RESOLUTION = 64


@dataclasses.dataclass(frozen=True)
class Params:
    lobes: int = param(2, Integer(ge=1, le=3), "Lafortune lobes per texel")
    resolution: int | None = param(None, Nullable(Integer(ge=1, le=4096)),
                                   "SBRDF texels per side; null: the material's own")
    normal_resolution: int = param(256, Integer(ge=1, le=8192), "normal-map texels per side (bumped materials)")
    normal_encoding: str = param("rgb8", String(tuple(ENCODINGS)), "normal-map texels: rgb8 or float")


def _textures(material) -> list[Texture]:
    vals = list(material.params.values()) + [v for lobe in material.lobes for v in lobe.values()]
    return [v for v in vals if isinstance(v, Texture)]


def own_resolution(material) -> int:
    """Texels per side of the SBRDF texture for ``material`` when ``resolution`` is None."""
    tex = _textures(material)
    if not tex:
        return 1
    best = 0
    for t in tex:
        if isinstance(t, ImageTexture):
            h, w, _ = t.image.shape
            best = max(best, int(round(w * t.tiling[0])), int(round(h * t.tiling[1])))
        else:
            best = max(best, PROCEDURAL_RESOLUTION)
    return best


def sample_material(material, uv: torch.Tensor | None, count: int, wi: torch.Tensor, wo: torch.Tensor):
    """f_r cos(theta_i) ``[T, K, 3]`` of ``material`` at ``count`` texels (uv ``[T, 2]`` or None) and the
    local pairs (wi, wo) ``[K, 3]``; texels with equal parameters are evaluated once.
    Returns (unique targets ``[U, K, 3]``, inverse index ``[T]``)."""
    params = material.params_at(uv, count, torch.float64)
    names = sorted(params)
    flat = torch.cat([params[k].reshape(count, -1) for k in names], 1)
    uniq, inverse = torch.unique(flat, dim=0, return_inverse=True)
    U, K = uniq.shape[0], wi.shape[0]
    widths = [params[k].reshape(count, -1).shape[1] for k in names]
    parts = torch.split(uniq, widths, dim=1)
    P = {k: v.reshape(U, *params[k].shape[1:]).repeat_interleave(K, 0) for k, v in zip(names, parts)}
    model = brdf_module.get(material.model)
    g = model.eval(wi.repeat(U, 1), wo.repeat(U, 1), P).reshape(U, K, 3)
    return g, inverse


def fit_object(material, resolution: int, lobes: int) -> dict:
    """The SBRDF textures of one material: ``kd`` ``[R, R, 3]``, ``rho``/``c`` ``[L, R, R, 3]``, ``n``
    ``[L, R, R, 1]`` (float32), and ``fit_error`` (mean loss over texels, per lobe count 1..L)."""
    wi, wo = fit_directions()
    if not material.is_textured:
        uv, count, resolution = None, 1, 1
    else:
        uv = texel_centres(resolution, resolution)
        count = uv.shape[0]
    g, inverse = sample_material(material, uv, count, wi, wo)
    fits = fit_lafortune(g, wi, wo, lobes)
    R = resolution
    last = fits[-1]
    grid = lambda t: t[inverse].reshape(R, R, *t.shape[1:]).to(torch.float32)      # noqa: E731
    return {"kd": grid(last["kd"]),
            "rho": grid(last["rho"]).permute(2, 0, 1, 3).contiguous(),
            "c": grid(last["c"]).permute(2, 0, 1, 3).contiguous(),
            "n": grid(last["n"]).permute(2, 0, 1)[..., None].contiguous(),
            "fit_error": [float(f["loss"][inverse].mean()) for f in fits],
            "fit_error_max": [float(f["loss"].max()) for f in fits],
            "resolution": R}


_TEXEL_KEYS = ("kd", "rho", "c", "n")


def texel_stack(state_obj: dict) -> torch.Tensor:
    """The SBRDF textures of one object (:func:`fit_object`) as one ``[R, R, 3 + 7L]`` float32 image:
    k_d (3), then rho (3 per lobe), c (3 per lobe), n (1 per lobe), so that one bilinear lookup reads
    every parameter (per channel the same arithmetic as a lookup of each texture alone)."""
    rho, c, n = state_obj["rho"], state_obj["c"], state_obj["n"]
    parts = [state_obj["kd"]] + [rho[i] for i in range(rho.shape[0])] + [c[i] for i in range(c.shape[0])] \
        + [n[i] for i in range(n.shape[0])]
    return torch.cat(parts, -1)


def pixel_parameters(state_obj: dict, uv: torch.Tensor | None, dtype: torch.dtype) -> torch.Tensor:
    """The Lafortune parameters of :func:`texel_stack`'s channels per pixel, planar: ``[3 + 7L, n]`` in
    ``dtype`` (uv ``[n, 2]``, bilinear with repeat as :class:`ImageTexture`); ``[3 + 7L, 1]`` for a
    one-texel texture (every lookup of it is its texel, exactly)."""
    stack = texel_stack(state_obj).to(dtype)
    if stack.shape[:2] == (1, 1):
        return stack.reshape(-1, 1)
    texture = ImageTexture(stack)
    out = torch.empty(stack.shape[-1], uv.shape[0], dtype=dtype)
    for s in chunked(uv.shape[0]):                  # the lookup's [n, 3 + 7L] temporaries a block at a time
        out[:, s] = texture.sample(uv[s].to(dtype)).t()
    return out


class _Lobes:
    """The Lafortune lobes of :mod:`shadelab.brdf.lafortune` (survey Eq. 33-35) fused on planar columns,
    for one object's pixels and every light of a frame: the per-view part (unit axes a_i and log s_i,
    ``Lafortune._axes``) once, the per-light part (``Lafortune._lobe_values`` and the sum of the terms)
    per light, both in blocks of pixels (:func:`techniques._chunk.chunked`). The same formulas and
    order per lane as ``Lafortune.eval``, so images agree to rounding (float32 ~2e-7 of the image's
    maximum, float64 ~5e-16), without its ``[N, L, 3]`` temporaries or the per-light axes."""

    def __init__(self, params: torch.Tensor, wo: torch.Tensor):
        """params ``[3 + 7L, n or 1]`` (:func:`pixel_parameters`), wo ``[n, 3]`` local (the frame's)."""
        self.P = params
        self.L = (params.shape[0] - 3) // 7
        self.per_pixel = params.shape[1] != 1
        n = wo.shape[0]
        self.wo_pos = wo[:, 2] > 0
        self.axes = torch.empty(self.L, 4, n, dtype=wo.dtype)           # a_x, a_y, a_z, log s per lobe
        for s in chunked(n):
            self._axes(wo[s], self.wo_pos[s], self.params(s), self.axes[:, :, s])

    def params(self, s: slice) -> torch.Tensor:
        return self.P[:, s] if self.per_pixel else self.P

    def _axes(self, wo, wo_pos, P, out):
        """``Lafortune._axes`` on a block: wo ``[m, 3]`` (z where wo_z <= 0, as its sanitised pair) ->
        ``out`` ``[L, 4, m]``: the unit lobe axes (0 where s = 0) and log s (-inf where s = 0)."""
        L, dtype = self.L, wo.dtype
        tiny = torch.finfo(dtype).tiny
        w = _fused.planar(wo)
        w[0].masked_fill_(~wo_pos, 0.0)
        w[1].masked_fill_(~wo_pos, 0.0)
        w[2].masked_fill_(~wo_pos, 1.0)
        w2 = w * w
        v2 = (w2[0] + w2[1] + w2[2]).clamp_min_(tiny)
        for i in range(L):
            c = P[3 + 3 * L + 3 * i: 6 + 3 * L + 3 * i]                 # [3, m or 1]
            u = c * w
            s = torch.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
            torch.div(u, s.clamp_min(tiny), out=out[i, :3])
            e = (c - 1.0) * (c + 1.0) * w2
            excess = e[0].add_(e[1]).add_(e[2]).div_(v2)
            logs = out[i, 3]
            torch.log1p(excess.clamp_min(-0.5), out=logs).mul_(0.5)
            low = excess <= -0.5
            if bool(low.any()):                      # s^2 < |v|^2 / 2: log(|c o v| / |v|), exact there
                logs.copy_(torch.where(low, torch.log(s.clamp_min(tiny)) - 0.5 * torch.log(v2), logs))
            logs.masked_fill_(~(s > 0), -math.inf)

    def __call__(self, wi: torch.Tensor) -> torch.Tensor:
        """f_r cos(theta_i) ``[n, 3]`` of the fitted Lafortune BRDF at local wi ``[n, 3]`` (0 where wi_z <= 0
        or wo_z <= 0)."""
        n, L = wi.shape[0], self.L
        out = torch.empty(n, 3, dtype=wi.dtype)
        for s in chunked(n):
            P, axes = self.params(s), self.axes[:, :, s]
            w = _fused.planar(wi[s])
            cos_i = w[2]
            valid = (cos_i > 0) & self.wo_pos[s]
            acc = P[0:3] * (cos_i * INV_PI)                              # [3, m]
            for i in range(L):
                a = axes[i]
                d = a[:3] - w
                d.mul_(d)
                d2 = d[0].add_(d[1]).add_(d[2])
                # log1p(-min(d2 / 2, 1)) = log(a.l); d2 >= 2 (a.l <= 0) gives -inf, so the lobe's 0
                val = torch.log1p(d2.mul_(0.5).clamp_(max=1.0).neg_())
                val.add_(a[3]).mul_(P[3 + 6 * L + i]).clamp_(max=_LOG_MAX).exp_().mul_(cos_i)
                acc.addcmul_(P[3 + 3 * i: 6 + 3 * i], val)
            bits = _fused.lit_bits(valid, acc.dtype)
            for k in range(3):
                _fused.keep(acc[k], bits)
            out[s] = acc.t()
        return out


@register("mcallister_sbrdf")
class McAllisterSBRDF(Technique):
    """McAllister et al.'s SBRDF: k_d and 1-3 Lafortune lobes fitted per texel to the scene's own spatially varying
    material, stored as textures, looked up bilinearly per pixel"""
    survey = "§6.3.2 [50]"
    # Figure 11: certain_anisotropic is not claimed: relMSE 0.134 on certain_anisotropic/point_banks and
    # 0.096 on point_ward (`shadelab figure11 --compact`; bound 0.05): two Lafortune lobes fitted per texel
    # do not reproduce Banks' fibre cone nor Ward's sharp anisotropic lobe (its own model, an anisotropic
    # Lafortune, is served: 7.7e-05 on anisotropic/point_lafortune).
    capabilities = frozenset({"shift_variant", "bump_mapping"})
    Params = Params
    knob = "lobes"
    reads = frozenset({"geometry", "materials"})
    needs = ("position", "geometric_normal", "normal", "shading_normal", "tangent", "uv", "view")
    probes = ("ward_torus", "sbrdf_sphere")
    unsupported = ("mirror_sphere_point", "lambert_sphere_studio", "unlit_teapot")
    extremes = ({"lobes": 1, "resolution": 1},)                  # (more lobes fit for tens of seconds)

    def supports(self, scene) -> str | None:
        for o in scene.objects:
            if brdf_module.get(o.material.model).is_delta:
                return f"needs non-delta materials to fit lobes to; object {o.name!r} is {o.material.model}"
        return delta_light_reason(scene)

    def precompute(self, scene) -> dict:
        """``{"objects": {index (str): SBRDF textures (see :func:`fit_object`)}, "fit_error": per object,
        "maps": normal maps of the bumped objects}``."""
        p = self.params
        objs = {}
        for k, o in enumerate(scene.objects):
            res = p.resolution if p.resolution is not None else own_resolution(o.material)
            objs[str(k)] = fit_object(o.material, res, p.lobes)
        return {"objects": objs, "lobes": p.lobes,
                "fit_error": {scene.objects[int(k)].name: v["fit_error"] for k, v in objs.items()},
                "maps": normal_maps(scene, p.normal_resolution, p.normal_encoding)}

    def lobe_params(self, state_obj: dict, uv: torch.Tensor, dtype: torch.dtype) -> dict:
        """Lafortune parameters per pixel from bilinear texture lookups: ``kd`` ``[n, 3]``, ``lobes_rho``
        and ``lobes_c`` ``[n, L, 3]``, ``lobes_n`` ``[n, L, 1]``."""
        look = lambda img: ImageTexture(img.to(dtype)).sample(uv)                   # noqa: E731
        L = state_obj["rho"].shape[0]
        return {"kd": look(state_obj["kd"]),
                "lobes_rho": torch.stack([look(state_obj["rho"][i]) for i in range(L)], 1),
                "lobes_c": torch.stack([look(state_obj["c"][i]) for i in range(L)], 1),
                "lobes_n": torch.stack([look(state_obj["n"][i]) for i in range(L)], 1)}

    def shade(self, gbuffer, scene, state):
        """``[B, H, W, 3]`` radiance in gb's dtype, 0 on the background (no shadows): the fitted lobes of
        each object by :class:`_Lobes` (the parameters read once per pixel, the per-view part once per
        frame), the frame and light loop :func:`techniques.common.shade_delta`'s."""
        px = gbuffer.pixels()
        dtype = gbuffer.dtype
        present = list(px.objects())
        groups = []
        for k, sel in present:
            st = state["objects"][str(k)]
            index = slice(None) if len(present) == 1 else sel.nonzero().flatten()
            uv = None if st["kd"].shape[:2] == (1, 1) else px.uv[index]
            groups.append((index, pixel_parameters(st, uv, dtype)))
        lobes: list = []

        def term(wi_l, wo_l, lit):
            if not lobes or lobes[0] is not wo_l:               # the per-view part, once per frame
                lobes[:] = [wo_l] + [_Lobes(params, wo_l[index]) for index, params in groups]
            if len(groups) == 1 and isinstance(groups[0][0], slice):
                return lobes[1](wi_l)
            f = torch.zeros(px.count, 3, dtype=dtype)
            for (index, _), lob in zip(groups, lobes[1:]):
                f.index_copy_(0, index, lob(wi_l.index_select(0, index)))
            return f

        return px.scatter(shade_delta(gbuffer, scene, term, frame=mapped_frame(gbuffer, scene, state["maps"])))
