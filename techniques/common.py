"""Pieces every technique kernel shares: per-pixel frames, per-object BRDF evaluation, delta lights.

Kernels work on the compacted foreground (``gb.pixels()``, ``[N, C]``) in the G-buffer's dtype and
scatter back at the end. The hemisphere rule is :mod:`shadelab.brdf.shading`'s, the BRDFs
:mod:`shadelab.brdf`'s: a technique's error is its own approximation, never a different model.

Point and directional lights are summed by one loop, :func:`light_loop` (over any points: pixels,
vertices, texels) and :func:`shade_delta` (over the G-buffer's foreground); the mask of every light is
:func:`shadelab.brdf.shading.light_contributes`, the rule the reference applies. A technique gives
only its own f_r cos(theta_i) (a ``term``), and the shadow techniques their visibility;
:func:`direct_delta` is the loop with the exact BRDF; where every material is ``blinn_phong`` it runs
the same sum fused (:mod:`techniques._fused`: structure-of-arrays columns, one pass per light, no
tangent frame; torch.compile'd with ``SHADELAB_COMPILE=1``), checked against this loop and the BRDF
module's ``eval`` in tests/techniques/test_common.py (issue 14, goal 2). The same fused sum serves any
points with the caller's own normal (:func:`blinn_phong_sum`: ``bump_blinn_phong``'s bumped normal with
Kilgard's clamp, ``_vertex``'s vertex normals). :func:`world_light_sum` is the loop without a tangent
frame for terms of world dot products (the isotropic table techniques), and :func:`layered_tables` /
:func:`lookup_layers` read one table per object in one gather per tap (``_tables.lookup_2d``'s values).
"""

from __future__ import annotations

import torch

from shadelab import brdf as brdf_module
from shadelab.scene import canonical_json
from shadelab.lighting.lights import DirectionalLight, EnvironmentLight, PointLight, incident, scene_lights
from shadelab.brdf.shading import Frame, contributes, dot, front_facing, shading_frame

from . import _fused

__all__ = ["diffuse_image", "pixel_frame", "object_groups", "indexed_groups", "eval_scene_brdf", "delta_lights", "light_loop", "shade_delta",
           "direct_delta", "world_light_sum", "layered_tables", "lookup_layers", "blinn_phong_sum", "blinn_phong_columns", "blinn_phong_group_columns", "has_environment", "environment_of", "environment_sh", "environment_reason", "material_key", "distinct_materials",
           "models_of", "model_reason", "delta_light_reason", "area_light_reason", "DELTA_LIGHT_TYPES"]


def pixel_frame(px) -> Frame:
    """The hemisphere rule's frame per foreground pixel (world, ``[N, 3]`` each)."""
    return shading_frame(px.shading_normal, px.geometric_normal, px.tangent, px.view)


def object_groups(scene, px, dtype: torch.dtype) -> list[tuple[torch.Tensor, object, dict]]:
    """(pixel selection ``[N]``, BRDF, parameters ``{name: [n_k, C]}``) per object in the foreground
    (the selection a bool mask ``[N]``, :meth:`~shadelab.raster.gbuffer.Pixels.objects`)."""
    out = []
    for k, sel in px.objects():
        mat = scene.objects[k].material
        uv = px.material_uv()[sel].to(torch.float64) if mat.is_textured else None
        count = px.count if len(scene.objects) == 1 else int(sel.sum())
        out.append((sel, brdf_module.get(mat.model), mat.params_at(uv, count, dtype)))
    return out


def _covers(sel, n: int) -> bool:
    """Whether a selection (a mask, an index tensor or a slice) is all of ``n`` points, in order."""
    if isinstance(sel, slice):
        return sel == slice(None)
    if sel.dtype == torch.bool:
        return bool(sel.all())
    return sel.numel() == n and (n == 0 or (int(sel[0]) == 0 and int(sel[-1]) == n - 1))


def indexed_groups(groups, n: int) -> list:
    """``groups`` with their bool masks as index tensors (computed once, for a loop over lights), or
    with the selection ``slice(None)`` where one group is every point."""
    if len(groups) == 1 and _covers(groups[0][0], n):
        return [(slice(None), groups[0][1], groups[0][2])]
    return [(sel.nonzero().flatten() if isinstance(sel, torch.Tensor) and sel.dtype == torch.bool else sel,
             model, params) for sel, model, params in groups]


def eval_scene_brdf(groups, wi_l: torch.Tensor, wo_l: torch.Tensor) -> torch.Tensor:
    """f_r cos(theta_i) of each point's own material, local directions ``[N, 3]`` -> ``[N, 3]`` (``groups``:
    (selection: a mask, an index tensor or a slice, BRDF, parameters) per object, as
    :func:`object_groups` gives; one group of every point is evaluated without indexing)."""
    if len(groups) == 1 and isinstance(groups[0][0], slice) and groups[0][0] == slice(None):
        _, model, params = groups[0]
        return model.eval(wi_l, wo_l, params)
    out = torch.zeros_like(wi_l)
    for sel, model, params in groups:
        if isinstance(sel, torch.Tensor) and sel.dtype != torch.bool:
            out.index_copy_(0, sel, model.eval(wi_l.index_select(0, sel), wo_l.index_select(0, sel), params))
        else:
            out[sel] = model.eval(wi_l[sel], wo_l[sel], params)
    return out


def delta_lights(scene) -> list:
    """The scene's point and directional lights (never its environment or rect lights); read from the
    spec first, so that a scene with none does not build its environment map to find out."""
    if all(spec["type"] not in DELTA_LIGHT_TYPES for spec in scene.lights):
        return []
    return [light for light in scene_lights(scene) if isinstance(light, (PointLight, DirectionalLight))]


#: The light types of the local-illumination techniques (survey §6, Eq. 8).
DELTA_LIGHT_TYPES = ("point", "directional")


def area_light_reason(scene) -> str | None:
    """Why a technique that serves no area light refuses ``scene`` ("...; the scene has a rect light"),
    or None when it has none: every technique of the survey, until one shades rect lights (ltc_area)."""
    n = sum(1 for spec in scene.lights if spec["type"] == "rect")
    if n == 0:
        return None
    return f"the scene has {'a rect light' if n == 1 else f'{n} rect lights'}"


def has_environment(scene) -> bool:
    return any(isinstance(light, EnvironmentLight) for light in scene_lights(scene))


def models_of(scene) -> set[str]:
    return {o.material.model for o in scene.objects}


def model_reason(scene, allowed, label: str | None = None) -> str | None:
    """None if every object's material model is in ``allowed``, else the reason a technique gives:
    ``"needs {label} materials; the scene has {the others}"`` (label defaults to the allowed keys)."""
    others = models_of(scene) - set(allowed)
    if not others:
        return None
    return f"needs {label or ' or '.join(sorted(allowed))} materials; the scene has {', '.join(sorted(others))}"


def delta_light_reason(scene) -> str | None:
    """None if the scene is lit by point or directional lights alone (at least one), else why not: the
    supports() rule of every local-illumination technique (survey §6, Eq. 8)."""
    others = sorted({spec["type"] for spec in scene.lights} - set(DELTA_LIGHT_TYPES))
    if others:
        named = " and ".join(f"{'an' if t[0] in 'aeiou' else 'a'} {t} light" for t in others)
        return f"point and directional lights only; the scene has {named}"
    if not delta_lights(scene):
        return "needs a point or directional light"
    return None


def light_loop(scene, position: torch.Tensor, frame: Frame, geometric_normal: torch.Tensor, wo: torch.Tensor,
               term, visibility=None, dtype: torch.dtype | None = None, lights: list | None = None) -> torch.Tensor:
    """The one loop over the scene's point and directional lights, at points ``[M]``: ``[M, 3]`` in ``dtype``.

    ``sum_i where(light_contributes(frame, geometric_normal, wo, wi_i), term(...) * E_i * V_i, 0)``, with
    ``(wi_i, E_i, dist_i) = incident(light_i, position)`` (world, in ``position``'s dtype). ``frame`` is
    the BRDF's frame at each point (:func:`shadelab.brdf.shading.shading_frame` with this ``wo``, or a
    technique's own, e.g. on bumped normals); ``wo`` world, unit, towards the eye.

    ``term(wi_l, wo_l, lit) -> [M, 3]``: the technique's f_r cos(theta_i) at the local directions
    (``frame``'s, in ``dtype``) for the mask ``lit`` ``[M]`` of this light; lanes outside ``lit`` are
    discarded with ``torch.where`` (never multiplied by the mask), so they may hold anything, and a
    term may leave them unevaluated. ``visibility(light_index, wi [M, 3], dist [M]) -> [M]`` in [0, 1]
    multiplies each light (shadow maps, shadow volumes, horizon maps); None: unshadowed. ``dtype``
    defaults to ``frame``'s. ``lights``: point and directional lights to loop over instead of the
    scene's own (:func:`delta_lights`), e.g. a technique's stand-in for a light it cannot serve.
    """
    dtype = dtype or frame.n.dtype
    wo_l = frame.to_local(wo.to(dtype))
    front = front_facing(geometric_normal, wo)
    total = torch.zeros(position.shape[0], 3, dtype=dtype)
    for i, light in enumerate(delta_lights(scene) if lights is None else lights):
        wi, irradiance, dist = incident(light, position)
        wi_l = frame.to_local(wi.to(dtype))
        cos_n = wi_l[:, 2] if wi.dtype == dtype else dot(frame.n, wi)
        lit = contributes(front, cos_n, dot(geometric_normal, wi))     # light_contributes, from its parts
        value = term(wi_l, wo_l, lit) * irradiance.to(dtype)
        if visibility is not None:
            value = value * visibility(i, wi, dist)[:, None]
        if value.dtype in (torch.float32, torch.float64) and value.is_contiguous():
            total += _fused.keep(value, _fused.lit_bits(lit, value.dtype)[:, None])    # torch.where, exactly
        else:
            total += torch.where(lit[:, None], value, 0.0)
    return total


def shade_delta(gb, scene, term, visibility=None, frame: Frame | None = None,
                dtype: torch.dtype | None = None, lights: list | None = None) -> torch.Tensor:
    """:func:`light_loop` over the G-buffer's foreground pixels: ``[N, 3]`` in ``dtype`` (gb's by default).

    ``frame``: the BRDF's frame per pixel, :func:`pixel_frame` unless given (a technique that perturbs
    its normals passes its own, built by ``shading_frame`` with the pixels' view); the hemisphere rule
    takes the G-buffer's geometric normal and view either way.
    """
    px = gb.pixels()
    dtype = dtype or gb.dtype
    frame = frame if frame is not None else pixel_frame(px)
    return light_loop(scene, px.position, frame, px.geometric_normal, px.view, term, visibility, dtype, lights)


def direct_delta(gb, scene, visibility=None, lights: list | None = None, fused: bool = True) -> torch.Tensor:
    """Exact direct lighting from the point and directional lights ``[N, 3]`` (gb's dtype): the scene's
    own BRDFs in :func:`shade_delta`.

    ``visibility(light_index, wi [N, 3], dist [N]) -> [N]`` in [0, 1] multiplies each light (shadow
    techniques pass theirs); None means unshadowed. ``lights``: instead of the scene's own (see
    :func:`light_loop`). ``fused``: where every material is ``blinn_phong``, the same sum by
    :func:`techniques._fused.blinn_phong_delta` (one pass per light over structure-of-arrays columns;
    torch.compile'd with ``SHADELAB_COMPILE=1``); False: always the generic loop.
    """
    px = gb.pixels()
    if fused and all(o.material.model == "blinn_phong" for o in scene.objects):
        return _blinn_phong_direct(gb, scene, visibility, lights)
    groups = indexed_groups(object_groups(scene, px, gb.dtype), px.count)
    return shade_delta(gb, scene, lambda wi_l, wo_l, lit: eval_scene_brdf(groups, wi_l, wo_l), visibility,
                       lights=lights)


def world_light_sum(scene, position: torch.Tensor, n: torch.Tensor, geometric_normal: torch.Tensor,
                    wo: torch.Tensor, term, lights: list | None = None) -> torch.Tensor:
    """:func:`light_loop` without a tangent frame, for terms that need world dot products only (isotropic
    BRDFs; the tangent for an anisotropic one is the caller's): ``[M, 3]`` in ``n``'s dtype.

    ``sum_i where(contributes(front, n.wi_i, n_g.wi_i), term(wi_i, cos_n_i, lit_i) * E_i, 0)`` with
    ``(wi_i, E_i) = incident(light_i, position)`` (world, ``[M, 3]``, in ``position``'s dtype) over the
    point and directional lights (``lights``, or the scene's own); ``n`` the hemisphere rule's normal
    (:func:`shadelab.brdf.shading.rule_normal`), ``wo`` unit towards the eye, world ``[M, 3]``.
    ``term(wi [M, 3], cos_n [M], lit [M]) -> [M, 3]`` (f_r cos(theta_i), world, ``n``'s dtype); lanes
    outside ``lit`` are dropped exactly as in :func:`light_loop` (so they may hold anything)."""
    dtype = n.dtype
    front = front_facing(geometric_normal, wo)
    total = torch.zeros(position.shape[0], 3, dtype=dtype)
    for light in delta_lights(scene) if lights is None else lights:
        wi, irradiance, _ = incident(light, position)
        wi = wi.to(dtype)
        cos_n = dot(n, wi)
        lit = contributes(front, cos_n, dot(geometric_normal, wi))
        value = term(wi, cos_n, lit).mul_(irradiance.to(dtype))
        total += _fused.keep(value, _fused.lit_bits(lit, dtype)[:, None])
    return total


def layered_tables(tables: list[dict], dtype: torch.dtype) -> dict:
    """Tables of :mod:`techniques._tables` of one shape and domain (one per object), dequantised into
    one ``[K, R0, R1, ...]`` stack in ``dtype`` for :func:`lookup_layers`: ``{"data", "lo", "hi"}``.
    Dequantising the texels once gives the very values a lookup's taps read (texture.dequantize)."""
    from shadelab.brdf.texture import dequantize

    first = tables[0]
    if any(t["data"].shape != first["data"].shape or t["lo"] != first["lo"] or t["hi"] != first["hi"]
           for t in tables):
        raise ValueError("layered tables need one shape and one domain")
    data = torch.stack([dequantize(t["data"], dtype, t["scale"], t["offset"]) for t in tables])
    return {"data": data, "lo": list(first["lo"]), "hi": list(first["hi"])}


def _taps(s: torch.Tensor, count: int):
    """:func:`shadelab.brdf.texture.taps_1d` (clamp, linear) at texel indices ``s`` ``[M]``: (i0, i1, w)."""
    s = torch.nan_to_num(s, nan=0.0).clamp_(0.0, float(count - 1))
    i0 = torch.floor(s).clamp_(max=max(count - 2, 0)).long()
    return i0, (i0 + 1).clamp_(max=count - 1), s.sub_(i0.to(s.dtype))


def lookup_layers(stack: dict, x: torch.Tensor, y: torch.Tensor, layer: torch.Tensor | None = None) -> torch.Tensor:
    """Bilinear lookup (clamp to edge) of a :func:`layered_tables` stack at (``x`` on axis 0, ``y`` on
    axis 1) ``[M]``, each point in its ``layer`` ``[M]`` (int64; None: layer 0): ``[M]`` or ``[M, C]``.
    The arithmetic of :func:`techniques._tables.lookup_2d` (texel coordinates, taps and lerps in the same
    order, so the same values) with one flat gather per tap over every layer."""
    data = stack["data"]
    k, r0, r1 = data.shape[:3]
    flat = data.reshape(k * r0 * r1, -1)
    row = (x - stack["lo"][0]) / (stack["hi"][0] - stack["lo"][0]) * r0 - 0.5
    col = (y - stack["lo"][1]) / (stack["hi"][1] - stack["lo"][1]) * r1 - 0.5
    y0, y1, wy = _taps(row, r0)
    x0, x1, wx = _taps(col, r1)
    y0.mul_(r1)
    y1.mul_(r1)
    if layer is not None and k > 1:
        base = layer * (r0 * r1)
        y0.add_(base)
        y1.add_(base)

    def tap(a, b):
        return torch.index_select(flat, 0, torch.add(a, b))

    a, b, c, d = tap(y0, x0), tap(y0, x1), tap(y1, x0), tap(y1, x1)
    wx, wy = wx[:, None], wy[:, None]
    top = b.sub_(a).mul_(wx).add_(a)
    bottom = d.sub_(c).mul_(wx).add_(c)
    out = bottom.sub_(top).mul_(wy).add_(top)
    return out if data.dim() > 3 else out[:, 0]


def blinn_phong_columns(scene, px, dtype: torch.dtype) -> tuple:
    """The ``blinn_phong`` materials of the foreground as :func:`techniques._fused.kernel` takes them:
    ``((k_d / pi (3), k_s (3), -N/2, c_N), index)``. Each entry a float where one value serves every
    pixel; else, untextured, a table ``[K]`` over the scene's objects in ``dtype`` with ``index`` the
    pixels' instance ids ``[N]``; with a textured object, ``[N]`` per pixel (textures sampled at the
    pixels' uv) and ``index`` None."""
    from shadelab.brdf.phong import blinn_phong_normalization

    def row(P):                                          # [n, 8]: kd / pi, ks, -N/2, c_N
        e = P["exponent"]
        return torch.cat([P["kd"] * (1.0 / torch.pi), P["ks"], -0.5 * e, blinn_phong_normalization(e)], dim=-1)

    objects = scene.objects
    if not any(o.material.is_textured for o in objects):
        table = torch.cat([row(o.material.params_at(None, 1, dtype)) for o in objects])         # [K, 8]
        cols, seen = [], {}
        for j in range(8):
            values = table[:, j]
            if bool((values == values[0]).all()):
                cols.append(float(values[0]))
            else:
                cols.append(seen.setdefault(tuple(values.tolist()), values.contiguous()))
        index = px.instance if any(isinstance(c, torch.Tensor) for c in cols) else None
        return (tuple(cols[0:3]), tuple(cols[3:6]), cols[6], cols[7]), index
    values = torch.zeros(8, px.count, dtype=dtype)
    for sel, _model, params in object_groups(scene, px, dtype):
        values[:, sel] = row(params).t()
    cols = list(values.unbind(0))
    return (tuple(cols[0:3]), tuple(cols[3:6]), cols[6], cols[7]), None


def _blinn_phong_direct(gb, scene, visibility, lights) -> torch.Tensor:
    """:func:`direct_delta` of a scene of ``blinn_phong`` materials through :mod:`techniques._fused`."""
    px = gb.pixels()
    material, index = blinn_phong_columns(scene, px, gb.dtype)
    return blinn_phong_sum(scene, px.position, px.shading_normal, px.geometric_normal, px.view, material, index,
                           visibility, lights)


def blinn_phong_sum(scene, position, shading_normal, geometric_normal, view, material, index=None,
                    visibility=None, lights: list | None = None, clamp_normal=None) -> torch.Tensor:
    """The fused Blinn-Phong light sum (:func:`techniques._fused.blinn_phong_delta`) at any points ``[M]``
    (pixels, vertices) with the caller's normals: radiance ``[M, 3]`` in ``position``'s dtype.

    World ``[M, 3]`` each: ``position``, ``shading_normal`` (the BRDF's normal before the hemisphere
    rule: the G-buffer's, a technique's bumped one, a vertex normal), ``geometric_normal`` (the rule's
    n_g), ``view`` (unit, towards the eye). ``material``, ``index``: :func:`blinn_phong_columns` or
    :func:`blinn_phong_group_columns`. ``visibility(light_index, wi [M, 3], dist [M]) -> [M]`` as in
    :func:`light_loop`; ``lights`` instead of the scene's own; ``clamp_normal`` ``[M, 3]``: Kilgard's
    self-shadowing clamp min(1, 8 max(n_0.l, 0)) on it per light (``bump_blinn_phong``), or None.
    The same sum as :func:`light_loop` with ``blinn_phong``'s ``eval`` (tests/techniques/test_common.py)."""
    dtype = position.dtype
    lights = delta_lights(scene) if lights is None else lights
    points = [(tuple(float(x) for x in lt.position), tuple(float(x) for x in lt.intensity))
              for lt in lights if isinstance(lt, PointLight)]
    dirs = [(tuple(-float(x) for x in lt.direction), tuple(float(x) for x in lt.irradiance))
            for lt in lights if isinstance(lt, DirectionalLight)]
    if len(points) + len(dirs) != len(lights):
        raise TypeError("the Blinn-Phong light sum takes point and directional lights only")
    vis = None
    if visibility is not None:                          # in the kernel's order: points, then directions
        order = [i for i, lt in enumerate(lights) if isinstance(lt, PointLight)] + \
                [i for i, lt in enumerate(lights) if isinstance(lt, DirectionalLight)]
        vis = []
        for i in order:
            wi, _, dist = incident(lights[i], position)
            vis.append(visibility(i, wi, dist).to(dtype).contiguous())
    return _fused.blinn_phong_delta(position, shading_normal, geometric_normal, view, points, dirs,
                                    material, index, vis, clamp_normal=clamp_normal)


def blinn_phong_group_columns(groups, count: int, dtype: torch.dtype) -> tuple:
    """:func:`blinn_phong_columns` of any points ``[count]`` from their groups (selection: a mask, an
    index tensor or a slice; the ``blinn_phong`` BRDF; parameters ``{name: [n_k, C]}``, as
    :func:`object_groups` or :func:`techniques._vertex.vertex_groups` give): ``(material, None)``, each
    entry a float where one value serves every point, else a column ``[count]``."""
    values = torch.empty(8, count, dtype=dtype)
    for sel, _model, params in groups:
        values[:, sel] = _blinn_phong_row(params, dtype).t()
    cols = []
    for col in values.unbind(0):
        cols.append(float(col[0]) if count and bool((col == col[0]).all()) else col)
    return (tuple(cols[0:3]), tuple(cols[3:6]), cols[6], cols[7]), None


def _blinn_phong_row(P, dtype) -> torch.Tensor:
    """``[n, 8]``: k_d / pi (3), k_s (3), -N/2, c_N of ``blinn_phong`` parameters ``{name: [n, C]}``."""
    from shadelab.brdf.phong import blinn_phong_normalization

    e = P["exponent"].to(dtype)
    n = max(P["kd"].shape[0], P["ks"].shape[0], e.shape[0])
    return torch.cat([(P["kd"].to(dtype) * (1.0 / torch.pi)).expand(n, 3), P["ks"].to(dtype).expand(n, 3),
                      (-0.5 * e).expand(n, 1), blinn_phong_normalization(e).expand(n, 1)], dim=-1)


def diffuse_image(gb, scene, irradiance: torch.Tensor) -> torch.Tensor:
    """``[B, H, W, 3]`` in gb's dtype: a Lambertian surface's ``k_d(x)/pi E`` at the foreground pixels,
    ``irradiance`` ``E`` ``[N, 3]`` computed by the caller at the hemisphere rule's normal
    (``pixel_frame(px).n``, world), zero where the pixel sees a triangle's back, plus the scene's point
    and directional lights exactly (:func:`direct_delta`, unshadowed)."""
    px = gb.pixels()
    dtype = gb.dtype
    kd = torch.zeros(px.count, 3, dtype=dtype)
    for sel, _model, params in object_groups(scene, px, dtype):
        kd[sel] = params["kd"].to(dtype).expand(int(sel.sum()), 3)
    ok = front_facing(px.geometric_normal, px.view)
    out = torch.where(ok[:, None], kd * irradiance.to(dtype) / torch.pi, torch.zeros((), dtype=dtype))
    if delta_lights(scene):
        out = out + direct_delta(gb, scene)
    return px.scatter(out)


def environment_of(scene):
    """The EnvMap (world-frame lookups) of the scene's environment light, or None if it has none (a
    scene has at most one: :mod:`shadelab.scene`)."""
    envs = [lt for lt in scene_lights(scene) if isinstance(lt, EnvironmentLight)]
    return envs[0].envmap if envs else None


def environment_sh(scene, bands: int) -> torch.Tensor:
    """The scene's environment projected on ``bands`` SH bands ``[bands**2, 3]`` (float64, world): the
    exact integrals of the bilinear reading the reference integrates (:func:`shadelab.lighting.sh.
    sh_project_envmap`, ``bilinear``), from a float64 copy of the texels (rotation and scale applied)."""
    from shadelab.lighting.envmap import EnvMap
    from shadelab.lighting.sh import sh_project_envmap

    env = environment_of(scene)
    env64 = EnvMap(env.latlong.to(torch.float64), rotate_deg=env.rotate_deg)
    return sh_project_envmap(env64, bands, mode="bilinear")


def environment_reason(scene, alone: bool = False) -> str | None:
    """None if the scene has exactly one environment light, no rect light (and, with ``alone``, no other
    light), else why not: the supports() rule of every environment-map technique (read from the spec,
    so that no map is built)."""
    n = sum(1 for spec in scene.lights if spec["type"] == "environment")
    rect = area_light_reason(scene)
    if rect:
        served = ("needs an environment light" if n == 0 else "environment light only" if alone
                  else "environment, point and directional lights only")
        return f"{served}; {rect}"
    if n == 0:
        return "needs an environment light"
    if n > 1:
        return f"one environment light only; the scene has {n}"
    if alone and len(scene.lights) > n:
        return "environment light only; the scene also has point or directional lights"
    return None


def material_key(material) -> str:
    """The dedup key of a material: identical materials (equal specs) share one precompute. The
    canonical JSON of its spec (:func:`shadelab.scene.canonical_json`, as the scene's content hashes);
    a material built without a spec (in Python) is only itself."""
    if not material.spec:
        return f"id:{id(material)}"
    return canonical_json(material.spec)


def distinct_materials(scene) -> tuple[list, list[int]]:
    """The distinct materials of the scene (by :func:`material_key`, in object order) and, per object,
    the index of its material among them."""
    keys: dict[str, int] = {}
    materials, index = [], []
    for obj in scene.objects:
        key = material_key(obj.material)
        if key not in keys:
            keys[key] = len(materials)
            materials.append(obj.material)
        index.append(keys[key])
    return materials, index
