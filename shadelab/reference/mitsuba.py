"""The same scene rendered by Mitsuba 3 (variant scalar_rgb): for validation tests and benchmarks.

Mitsuba is a test dependency only (the `test` extra); this module imports it on first use.

Meshes go over as PLY files in world space with their vertex normals and UVs (so both renderers
shade the same interpolated normals), cameras as ``perspective`` sensors with ``fov_axis: y`` and the
same look-at, pixels box-filtered (``rfilter: box``: Mitsuba averages over each pixel's area).
Materials: ``lambert`` -> ``diffuse``; ``cook_torrance`` with f0 = 1 -> ``roughconductor``
(``distribution: beckmann``, ``material: none``, ``specular_reflectance`` k_s) when k_d = 0, or a
``blendbsdf`` of that and a ``diffuse`` (weight w = max ks / (max kd + max ks), each lobe divided
by its weight) otherwise. Lights: ``point``,
``directional``, ``constant`` and ``envmap`` emitters (procedural maps written to EXR first). The
integrator is ``path`` with ``max_depth = bounces + 2`` and hidden emitters (our background is 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_VARIANT = "scalar_rgb"


def _mi():
    import mitsuba as mi
    if mi.variant() != _VARIANT:
        mi.set_variant(_VARIANT)
    return mi


def version() -> str:
    import mitsuba
    return mitsuba.__version__


def _rgb(v):
    return {"type": "rgb", "value": [float(x) for x in v]}


def _bsdf(material) -> dict:
    p = {k: v.reshape(-1).tolist() for k, v in material.params.items() if not hasattr(v, "sample")}
    if material.model == "lambert":
        return {"type": "diffuse", "reflectance": _rgb(p["kd"])}
    if material.model == "cook_torrance":
        if "f0" not in p or any(abs(x - 1.0) > 0 for x in p["f0"]):
            raise ValueError("Mitsuba comparison needs cook_torrance with f0 = 1 (conductor 'none')")
        cond = {"type": "roughconductor", "distribution": "beckmann", "alpha": float(p["roughness"][0]),
                "material": "none", "specular_reflectance": _rgb(p["ks"])}
        if all(x == 0.0 for x in p["kd"]):
            return cond
        # f = (1 - w) f_diffuse + w f_conductor with w = s / (d + s) (d, s the largest kd, ks), so both
        # scaled reflectances (kd / (1 - w), ks / w) stay in [0, 1] as Mitsuba requires when d + s <= 1
        d, s_ = max(p["kd"]), max(p["ks"])
        if s_ == 0.0:
            return {"type": "diffuse", "reflectance": _rgb(p["kd"])}
        w = s_ / (d + s_)
        if d + s_ > 1.0:
            raise ValueError("Mitsuba's blendbsdf comparison needs max(kd) + max(ks) <= 1")
        cond["specular_reflectance"] = _rgb([x / w for x in p["ks"]])
        return {"type": "blendbsdf", "weight": w,
                "bsdf_0": {"type": "diffuse", "reflectance": _rgb([x / (1 - w) for x in p["kd"]])},
                "bsdf_1": cond}
    raise ValueError(f"no Mitsuba equivalent for {material.model}")


def scene_dict(scene, width: int, height: int, camera: int, workdir: Path) -> dict:
    import trimesh

    from shadelab.imageio import write_exr
    from shadelab.lighting.lights import EnvironmentLight, scene_lights

    mi = _mi()
    T = mi.ScalarTransform4f
    cam = scene.cameras[camera]
    d: dict = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": int(scene.bounces) + 2, "hide_emitters": True},
        "sensor": {"type": "perspective", "fov": float(cam.fov_deg), "fov_axis": "y",
                   "to_world": T().look_at(origin=list(cam.position), target=list(cam.look_at), up=list(cam.up)),
                   "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": 1}},
    }
    workdir.mkdir(parents=True, exist_ok=True)
    for i, obj in enumerate(scene.objects):
        m = obj.mesh
        tm = trimesh.Trimesh(m.vertices.numpy(), m.faces.numpy(), vertex_normals=m.normals.numpy(), process=False)
        path = workdir / f"obj{i}.ply"
        tm.export(str(path))
        d[f"obj{i}"] = {"type": "ply", "filename": str(path), "bsdf": _bsdf(obj.material), "face_normals": False}
    for i, (spec, light) in enumerate(zip(scene.lights, scene_lights(scene))):
        if spec["type"] == "point":
            d[f"light{i}"] = {"type": "point", "position": list(spec["position"]), "intensity": _rgb(spec["intensity"])}
        elif spec["type"] == "directional":
            d[f"light{i}"] = {"type": "directional", "direction": list(spec["direction"]),
                              "irradiance": _rgb(spec["irradiance"])}
        elif isinstance(light, EnvironmentLight):
            mspec = spec["map"]
            if mspec["type"] == "constant":
                d[f"light{i}"] = {"type": "constant", "radiance": _rgb([x * spec["scale"] for x in mspec["radiance"]])}
            else:
                if mspec["type"] == "file":
                    filename, scale = mspec["path"], float(spec["scale"])
                else:                    # our procedural map, its scale already applied
                    filename, scale = str(workdir / f"env{i}.exr"), 1.0
                    write_exr(filename, light.envmap.latlong.numpy())
                d[f"light{i}"] = {"type": "envmap", "filename": filename, "scale": scale,
                                  "to_world": T().rotate([0, 1, 0], float(spec["rotate_deg"]))}
    return d


def render(scene, width: int, height: int, spp: int, runs: int, workdir: Path, seed: int = 0):
    """Mean ``[B, H, W, 3]`` and variance of the mean over ``runs`` independent Mitsuba renders of
    ``spp`` samples per pixel each, float64."""
    mi = _mi()
    means, variances = [], []
    for b in range(scene.num_cameras):
        loaded = mi.load_dict(scene_dict(scene, width, height, b, workdir / f"cam{b}"))
        imgs = np.stack([np.array(mi.render(loaded, spp=spp, seed=seed * 1000 + r), dtype=np.float64)
                         for r in range(runs)])
        means.append(imgs.mean(0))
        variances.append(imgs.var(0, ddof=1) / runs if runs > 1 else np.full_like(imgs[0], np.nan))
    return np.stack(means), np.stack(variances)
