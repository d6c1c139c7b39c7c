"""The delta-light loop fused for Blinn-Phong materials (survey §6.1, Eq. 8 with DESIGN.md's blinn_phong).

:func:`techniques.common.direct_delta` is ``sum_i where(lit_i, f_r cos(theta_i) E_i V_i, 0)`` over the
point and directional lights (:func:`techniques.common.light_loop` with each object's BRDF ``eval``).
Where every material of the scene is ``blinn_phong`` it runs :func:`blinn_phong_delta` instead: the
same maths, reassociated, on structure-of-arrays columns (three ``[M]`` tensors per vector) in the
G-buffer's dtype, with no ``[M, 3]`` reductions, no per-object indexing and no tangent frame:

- ``eval`` = k_d/pi (n.l) + k_s c_N (1 + tan^2 theta_h)^(-N/2) (n.l) (:class:`shadelab.brdf.phong.
  BlinnPhong`, tan^2 theta_h from the unnormalised half vector h = l + v) depends on the frame only
  through n.l and tan^2 theta_h = (h_x^2 + h_y^2)/h_z^2, and h_x^2 + h_y^2 = |h x n|^2 for any
  orthonormal frame about n: so the loop needs n (the hemisphere rule's, :func:`shadelab.brdf.shading.
  shading_frame`), never t and b (a cross product has the same absolute rounding, eps |h|, as the
  projections on t and b it replaces);
- the colours factor out of the sum over lights: ``D_c = sum_i lit_i E_ic V_i (n.l_i)``,
  ``S_c = sum_i lit_i E_ic V_i c_N (1 + tan^2)^(-N/2) (n.l_i)`` per channel c, and the radiance is
  ``k_d/pi D + k_s S`` at the end (one pass over the pixels per light, the materials read once);
- ``E_i = I_i / r^2`` for a point light, ``E_i`` constant for a directional one; the mask is
  :func:`shadelab.brdf.shading.contributes` (front-facing, n.l > 0, n_g.l > 0), the reference's rule.

Lanes outside the mask are dropped exactly, never multiplied by it: in eager mode by :func:`keep`, a
bitwise AND of the IEEE words with an all-ones or all-zeros mask (eager ``torch.where`` on the CPU
costs about fifteen elementwise operations here), under torch.compile by ``torch.where`` (fused).

torch.compile (opt-in: ``SHADELAB_COMPILE=1``, or ``shadelab bench kernels --compile``) compiles the
same function (:func:`compiled_kernel`) with inductor, its artefacts cached across processes under
the shadelab cache root (:func:`compile_cache_dir`: ``TORCHINDUCTOR_CACHE_DIR`` and inductor's FX
graph cache), dynamic in the number of pixels. Checked against eager and against the BRDF module's
``eval`` by tests/techniques/test_common.py (the compiled form behind ``slow``).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from shadelab.brdf.shading import contributes

from ._chunk import block_size, chunked

__all__ = ["blinn_phong_delta", "kernel", "keep", "lit_bits", "columns", "planar", "select_columns",
           "compile_enabled", "compile_cache_dir", "compiled_kernel", "COMPILE_ENV"]

#: The environment variable that turns torch.compile on for the fused kernels ("1", "true", "yes").
COMPILE_ENV = "SHADELAB_COMPILE"
_INT = {torch.float32: torch.int32, torch.float64: torch.int64, torch.float16: torch.int16,
        torch.bfloat16: torch.int16}


def keep(x: torch.Tensor, bits: torch.Tensor) -> torch.Tensor:
    """``x`` ``[M]`` where ``bits`` (an integer mask of :func:`lit_bits`) is all ones, +0.0 where it is
    0, exactly (a bitwise AND of x's IEEE words, in place): ``torch.where(mask, x, 0)`` without its
    cost, and without multiplying by a mask (an Inf or NaN outside the mask gives 0 too)."""
    x.view(bits.dtype).bitwise_and_(bits)
    return x


def lit_bits(mask: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """A bool mask ``[M]`` as the integer mask :func:`keep` takes for floats of ``dtype`` (-1: all ones)."""
    return mask.to(_INT[dtype]).neg_()


def _where_keep(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return torch.where(mask, x, torch.zeros((), dtype=x.dtype))


def _dot(a, b) -> torch.Tensor:
    """a . b ``[M]`` of column triples: tensors ``[M]`` both, or ``b`` three floats."""
    if isinstance(b[0], float):
        return torch.mul(a[0], b[0]).add_(a[1], alpha=b[1]).add_(a[2], alpha=b[2])
    return torch.mul(a[0], b[0]).addcmul_(a[1], b[1]).addcmul_(a[2], b[2])


def _scaled(x: torch.Tensor, s) -> torch.Tensor:
    """``x * s`` in place (``s`` a float or a tensor ``[M]``)."""
    return x.mul_(s)


def kernel(position, shading_normal, geometric_normal, view, points, dirs, kd, ks, neg_half_n, c_n,
           index=None, vis=None, eager: bool = True, clamp_normal=None) -> torch.Tensor:
    """The fused loop (see the module docstring): radiance ``[M, 3]`` in the inputs' dtype.

    ``position``, ``shading_normal``, ``geometric_normal``, ``view``: world ``[M, 3]`` (the view unit,
    towards the eye); the BRDF's normal is the hemisphere rule's, the shading normal or, where it faces
    away from the view, the geometric one (:func:`shadelab.brdf.shading.shading_frame`). ``points``:
    ``(position (3 floats), intensity (3 floats))`` per point light; ``dirs``: ``(wi (3 floats, unit,
    towards the light), irradiance (3 floats))`` per directional light. The material: ``kd`` = k_d/pi
    and ``ks`` = k_s (three entries each), ``neg_half_n`` = -N/2, ``c_n`` = c_N
    (:func:`shadelab.brdf.phong.blinn_phong_normalization`); each entry a float, a tensor ``[M]`` per
    pixel, or, with ``index`` ``[M]`` (int64, each pixel's row), a table ``[K]`` read at ``index``.
    ``vis``: ``[M]`` visibility per light (points first, then directions) or None. ``eager``: contiguous
    columns and masks by :func:`keep` (eager torch); False: strided columns and ``torch.where``, for
    torch.compile (:func:`compiled_kernel`), which fuses them into one loop. ``clamp_normal``: world
    ``[M, 3]`` or None; given, each light is also multiplied by Kilgard's self-shadowing clamp
    s = min(1, 8 max(n_0.l, 0)) on that (unperturbed) normal n_0 (survey §6.3.1, ``bump_blinn_phong``).
    """
    if eager:
        ns, ng, v = columns(shading_normal), columns(geometric_normal), columns(view)
        away = _dot(ns, v) <= 0                          # shading_frame's rule
        n = select_columns(away, ng, ns) if bool(away.any()) else ns
        p = tuple(position.unbind(-1))
        n0 = None if clamp_normal is None else columns(clamp_normal)
    else:
        ns, ng, v, p = (tuple(x.unbind(-1)) for x in (shading_normal, geometric_normal, view, position))
        away = _dot(ns, v) <= 0
        n = tuple(torch.where(away, a, b) for a, b in zip(ng, ns))
        n0 = None if clamp_normal is None else tuple(clamp_normal.unbind(-1))
    gathered = {}

    def at(x):
        if isinstance(x, float) or index is None:
            return x
        if id(x) not in gathered:                         # a table column shared by entries is read once
            gathered[id(x)] = torch.index_select(x, 0, index) if eager else x[index]
        return gathered[id(x)]

    kd, ks = [at(x) for x in kd], [at(x) for x in ks]
    neg_half_n, c_n = at(neg_half_n), at(c_n)
    m = p[0].shape[0]
    tiny = torch.finfo(p[0].dtype).tiny
    front = _dot(ng, v) > 0
    D, S = [], []
    lights = [(pos, rgb, True) for pos, rgb in points] + [(w, rgb, False) for w, rgb in dirs]
    for i, (vec, rgb, point) in enumerate(lights):
        if point:
            w = [torch.rsub(p[k], vec[k]) for k in range(3)]             # light - x
            r2 = torch.mul(w[0], w[0]).addcmul_(w[1], w[1]).addcmul_(w[2], w[2])
            inv_r = torch.rsqrt(r2)
            scale = r2.reciprocal_()                                     # E = I / r^2
            for k in range(3):
                w[k].mul_(inv_r)                                         # wi, unit
            cos_n, cos_g = _dot(w, n), _dot(w, ng)
            clamp = None if n0 is None else _dot(w, n0)
            h = [w[k].add_(v[k]) for k in range(3)]                      # l + v, in place of wi
        else:
            scale = None
            cos_n, cos_g = _dot(n, vec), _dot(ng, vec)
            clamp = None if n0 is None else _dot(n0, vec)
            h = [torch.add(v[k], vec[k]) for k in range(3)]
        lit = contributes(front, cos_n, cos_g)                           # the hemisphere rule
        hz = _dot(h, n)
        cx = torch.mul(h[1], n[2]).addcmul_(h[2], n[1], value=-1.0)      # |h x n|^2 = h_x^2 + h_y^2 (local)
        cy = torch.mul(h[2], n[0]).addcmul_(h[0], n[2], value=-1.0)
        cz = torch.mul(h[0], n[1]).addcmul_(h[1], n[0], value=-1.0)
        t2 = cx.mul_(cx).addcmul_(cy, cy).addcmul_(cz, cz)
        t2 = t2.div_(hz.mul_(hz).clamp_min_(tiny)).clamp_max_(1e30)     # tan^2 theta_h
        spec = _scaled(t2.log1p_(), neg_half_n).exp_()                    # (1 + tan^2)^(-N/2)
        spec = _scaled(_scaled(spec, c_n), cos_n)
        diff = cos_n
        if scale is not None:
            spec.mul_(scale)
            diff.mul_(scale)
        if vis is not None:
            spec.mul_(vis[i])
            diff.mul_(vis[i])
        if clamp is not None:                                            # Kilgard: min(1, 8 max(n_0.l, 0))
            clamp = clamp.mul_(8.0).clamp_(0.0, 1.0)
            spec.mul_(clamp)
            diff.mul_(clamp)
        # the mask covers eval's valid set too: wo.n > 0 where front-facing (n = n_s only where n_s.v > 0)
        if eager:
            bits = lit_bits(lit, diff.dtype)
            diff, spec = keep(diff, bits), keep(spec, bits)
        else:
            diff, spec = _where_keep(diff, lit), _where_keep(spec, lit)
        for c in range(3):
            if i == 0:
                D.append(torch.mul(diff, rgb[c]))
                S.append(torch.mul(spec, rgb[c]))
            elif eager:
                D[c].add_(diff, alpha=rgb[c])
                S[c].add_(spec, alpha=rgb[c])
            else:
                D[c] = D[c] + diff * rgb[c]
                S[c] = S[c] + spec * rgb[c]
    out = torch.zeros(m, 3, dtype=p[0].dtype, device=p[0].device)
    if not D:
        return out
    if not eager:
        return torch.stack([D[c] * kd[c] + S[c] * ks[c] for c in range(3)], dim=-1)
    for c in range(3):
        col = out[:, c]
        torch.mul(D[c], kd[c], out=col)
        col.add_(S[c], alpha=ks[c]) if isinstance(ks[c], float) else col.addcmul_(S[c], ks[c])
    return out


def select_columns(mask: torch.Tensor, a, b):
    """Columns ``where(mask, a, b)`` (three ``[M]`` contiguous tensors each), exactly, by the IEEE bits."""
    bits = lit_bits(mask, a[0].dtype)
    out = []
    for x, y in zip(a, b):
        xi, yi = x.view(bits.dtype), y.view(bits.dtype)
        out.append(torch.bitwise_xor(yi, xi).bitwise_and_(bits).bitwise_xor_(yi).view(x.dtype))
    return tuple(out)


def compile_enabled() -> bool:
    """Whether ``SHADELAB_COMPILE`` asks for torch.compile of the fused kernels."""
    return os.environ.get(COMPILE_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def compile_cache_dir() -> Path:
    """Where inductor keeps its compiled artefacts across processes: ``inductor/`` under the shadelab
    cache root (:class:`shadelab.cache.Cache`'s), unless ``TORCHINDUCTOR_CACHE_DIR`` is set already."""
    if os.environ.get("TORCHINDUCTOR_CACHE_DIR"):
        return Path(os.environ["TORCHINDUCTOR_CACHE_DIR"])
    from shadelab.cache import Cache

    return Path(Cache().root) / "inductor"


_COMPILED = {}


def _compiled_entry(position, shading_normal, geometric_normal, view, points, dirs, table, index, vis,
                    clamp_normal=None):
    """:func:`kernel` (``eager=False``) with tensor arguments only, so that the compiled graph is keyed
    by shapes, not values: the vectors planar ``[3, M]``, ``points``, ``dirs`` ``[P, 6]``, ``[D, 6]``
    (position or direction, then colour), ``table`` ``[8, K]`` (read at ``index``) or ``[8, M]``
    (``index`` None), ``clamp_normal`` planar ``[3, M]`` or None."""
    pts = [((r[0], r[1], r[2]), (r[3], r[4], r[5])) for r in points.unbind(0)]
    drs = [((r[0], r[1], r[2]), (r[3], r[4], r[5])) for r in dirs.unbind(0)]
    t = table.unbind(0)
    return kernel(position.t(), shading_normal.t(), geometric_normal.t(), view.t(), pts, drs, t[0:3], t[3:6],
                  t[6], t[7], index, vis, eager=False, clamp_normal=None if clamp_normal is None else clamp_normal.t())


def compiled_kernel():
    """:func:`_compiled_entry` through ``torch.compile`` (inductor, dynamic sizes), its artefacts cached in
    :func:`compile_cache_dir` (set as ``TORCHINDUCTOR_CACHE_DIR`` before the first compile, with the
    FX graph cache on), built once per process."""
    if "kernel" not in _COMPILED:
        os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(compile_cache_dir()))
        import torch._inductor.config as inductor_config

        inductor_config.fx_graph_cache = True
        _COMPILED["kernel"] = torch.compile(_compiled_entry, dynamic=True)
    return _COMPILED["kernel"]


def blinn_phong_delta(position, shading_normal, geometric_normal, view, points, dirs, material, index=None,
                      vis=None, compiled: bool | None = None, clamp_normal=None) -> torch.Tensor:
    """:func:`kernel` (eager) or :func:`compiled_kernel` (``compiled``; default :func:`compile_enabled`)
    on world ``[M, 3]`` tensors, in their dtype: radiance ``[M, 3]``. ``material``: ``(kd / pi, ks,
    -N/2, c_N)`` and ``index`` as :func:`kernel` takes them; ``vis``: a list of ``[M]`` per light or None;
    ``clamp_normal``: Kilgard's clamp normal ``[M, 3]`` (world) or None (:func:`kernel`)."""
    kd, ks, nh, cn = material
    compiled = compile_enabled() if compiled is None else compiled
    if not compiled:
        return _blocked_kernel(position, shading_normal, geometric_normal, view, points, dirs, material, index, vis,
                               clamp_normal)
    dtype, m = position.dtype, position.shape[0]
    # contiguous columns and per-pixel materials: strided or indirect loads would keep inductor from
    # vectorising the loop (its exp and log1p then run scalar, about six times slower)
    cols = [planar(x) for x in (position, shading_normal, geometric_normal, view)]
    table = torch.empty(8, m, dtype=dtype)
    done = {}
    for row, x in zip(table, (*kd, *ks, nh, cn)):
        if not isinstance(x, torch.Tensor):
            row.fill_(x)
        elif id(x) in done:                               # a table column shared by entries is read once
            row.copy_(done[id(x)])
        else:
            done[id(x)] = torch.index_select(x, 0, index, out=row) if index is not None else row.copy_(x)
    pts = torch.tensor([[*a, *b] for a, b in points], dtype=dtype).reshape(-1, 6)
    drs = torch.tensor([[*a, *b] for a, b in dirs], dtype=dtype).reshape(-1, 6)
    return compiled_kernel()(*cols, pts, drs, table, None, vis, None if clamp_normal is None else planar(clamp_normal))


#: Default blocks (:data:`techniques._chunk.DEFAULT_BLOCK`) per pass of the eager kernel: 2^18 pixels.
#: Measured on the bench teapot (phong_per_pixel, ms at 512^2 / 1024^2): 2^14 pixels 14.6 / 54.7, 2^16
#: 9.5 / 32.1, 2^18 8.1 / 29.9, the whole image at once 7.9 / 74.8 (its columns leave the cache).
BLOCKS_PER_PASS = 4


def _blocked_kernel(position, shading_normal, geometric_normal, view, points, dirs, material, index, vis,
                    clamp_normal=None):
    """The eager :func:`kernel` over blocks of :data:`BLOCKS_PER_PASS` default blocks of pixels, so that its
    column temporaries stay in cache (at 1024^2 the whole image's columns do not: one pass took 8x the
    time of a 512^2 pass for 4x the pixels); per pixel the same arithmetic, so the same bits. Arguments
    as :func:`blinn_phong_delta`'s: per-pixel entries (``[M]`` material columns where ``index`` is
    None, ``index`` itself, each light's visibility) are sliced with the block, tables are not."""
    m = position.shape[0]
    size = BLOCKS_PER_PASS * block_size()
    if m <= size:
        return kernel(position, shading_normal, geometric_normal, view, points, dirs, *material, index, vis,
                      clamp_normal=clamp_normal)
    out = torch.empty(m, 3, dtype=position.dtype, device=position.device)

    def cut(x, s):
        return x[s] if isinstance(x, torch.Tensor) and index is None else x

    for s in chunked(m, size):
        kd, ks, nh, cn = ((tuple(cut(x, s) for x in e) if isinstance(e, tuple) else cut(e, s)) for e in material)
        out[s] = kernel(position[s], shading_normal[s], geometric_normal[s], view[s], points, dirs, kd, ks, nh, cn,
                        None if index is None else index[s], None if vis is None else [v[s] for v in vis],
                        clamp_normal=None if clamp_normal is None else clamp_normal[s])
    return out


def planar(x: torch.Tensor) -> torch.Tensor:
    """``[M, 3]`` as a contiguous ``[3, M]`` (three column copies)."""
    out = torch.empty(3, x.shape[0], dtype=x.dtype, device=x.device)
    for k in range(3):
        out[k].copy_(x[:, k])
    return out


def columns(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The three columns of ``[M, 3]`` as contiguous ``[M]`` tensors."""
    return tuple(c.contiguous() for c in x.unbind(-1))
