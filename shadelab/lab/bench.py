"""Benchmarks that print, side by side in one run, what each stage costs.

``shadelab bench reference``: on ``configs/bench/reference_scene.yaml`` (64² by default), our reference
and Mitsuba 3 (scalar_rgb, its ``path`` integrator) at increasing sample counts: samples per second,
and relMSE against each renderer's own high-sample image (each converges to its own pixel filter:
ours samples pixel centres, Mitsuba box-filters), so that the time each needs to reach the same error
can be read off, interpolated log-log, and compared.

``shadelab bench kernels``: every registered technique, each on the probe scene it serves first
(``type(tech).probes[0]``, restated for the package in ``configs/bench/kernels/catalogue.yaml``, one
camera), or all on one scene given, at 256² to 1024², each technique in a fresh process: its kernel's
median time and throughput (foreground pixels per second), the fraction of the machine's memory
bandwidth it reaches (the bytes it must move at the least, its G-buffer channels in and its image out,
over a copy bandwidth measured in the same run), the ratio to pyrender's own per-pixel OpenGL shading
(llvmpipe) of the same scene with one GLSL Blinn-Phong shader
(:meth:`shadelab.raster.gl.GLRenderer.forward_blinn_phong`, one sample per pixel, rasterisation and
read-back included; for a scene it cannot shade, the same geometry, camera and delta lights with a
stand-in blinn_phong material, plus a stand-in point light where the scene has none: the frame's cost
does not depend on the material's values), and the process's peak resident memory;
``DIR/kernels.csv`` with ``--out``.

``shadelab bench memory``: issue 14's goal 6, the peak resident memory (VmHWM) of a fresh process that
holds a 1024², B = 4 G-buffer of a technique's bench scene (its camera turned about +Y four times) with
the channels it reads, and runs its kernel: one row per technique, the heaviest against 4 GB.

``shadelab bench raster``: on the teapot scene of ``configs/bench/raster_teapot.yaml``, for 256², 512²
and 1024²: the visibility pass (pyrender/OSMesa), the per-camera triangle forms, the float64 hits with
edge resolution, the G-buffer assembly, the derivation time of every G-buffer channel, and Embree casting the same primary rays
(``DIR/raster.csv`` with ``--out``). Each figure is
the median of ``repeats`` runs after a warm-up, with a fixed thread count that is printed.

``shadelab bench load``: every shipped scene file with a teapot, loaded in a new process (median of a
few processes): ``import torch``, ``import shadelab`` and ``load_scene``, wall and CPU seconds, and the
whole process; ``baseline`` times another checkout beside it in the same run (before and after).
Benchmarks report; no test asserts a time.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

__all__ = ["best_time", "bench_raster", "bench_reference", "bench_kernels", "bench_memory", "bench_load", "teapot_configs", "run_child",
           "gl_blinn_phong", "gl_stand_in", "copy_bandwidth", "median_time", "measure_technique", "bench_catalogue",
           "bench_probe", "bench_scene", "bench_scene_spec", "bench_techniques", "orbit_cameras", "KERNEL_CATALOGUE",
           "KERNEL_COLUMNS", "MEMORY_COLUMNS", "RASTER_COLUMNS", "GL_STAND_IN", "compile_startup"]

_ROOT = Path(__file__).resolve().parents[2]


def _times(fn: Callable[[], object], repeats: int, warmup: int) -> list[float]:
    """Wall times of ``fn()`` in seconds over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def best_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """The fastest wall time of ``fn()`` in seconds over ``repeats`` runs after ``warmup`` runs (the run
    least disturbed by other load on a shared machine)."""
    return min(_times(fn, repeats, warmup))


def median_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` runs after ``warmup`` runs."""
    return statistics.median(_times(fn, repeats, warmup))


RASTER_COLUMNS = ("width", "height", "cameras", "pixels", "triangles", "rasterize_ms", "embree_ms",
                  "rasterize_over_embree", "visibility_ms", "forms_ms", "edges_ms", "assembly_ms",
                  "embree_refined_ms")


def bench_raster(sizes=(256, 512, 1024), repeats: int = 5, scene_path: str | None = None,
                 threads: int | None = None, out: str | Path | None = None) -> list[dict]:
    """Measure and print the raster stages; returns one dict of seconds per size (and, with ``out``,
    writes ``out/raster.csv`` with :data:`RASTER_COLUMNS`: ``rasterize_ms`` is the visibility pass, the
    per-camera triangle forms (:class:`shadelab.raster.primary.PrimaryRays`), the float64 hits with
    edge resolution and the G-buffer assembly; ``embree_ms`` Embree's raw first hits of the same
    primary rays). The scene's face one-rings, like Embree's BVH, are built once per scene before
    timing (their build time is printed)."""
    from shadelab.raster import gl as _gl
    from shadelab.raster.gbuffer import CHANNELS, GBuffer
    from shadelab.raster.primary import PrimaryRays
    from shadelab.raster.rasterize import _near_far, _resolve_edges
    from shadelab.raster.surface import SceneArrays
    from shadelab.geometry.rays import RayScene
    from shadelab.scene import load_scene

    if threads:
        torch.set_num_threads(threads)
    path = scene_path or str(_ROOT / "configs" / "bench" / "raster_teapot.yaml")
    scene = load_scene(path)
    meshes = [(o.mesh.vertices.numpy(), o.mesh.faces.numpy()) for o in scene.objects]
    poses = [c.world_from_camera().numpy() for c in scene.cameras]
    yfovs = [float(np.radians(c.fov_deg)) for c in scene.cameras]
    arrays = SceneArrays.of(scene)
    t0 = time.perf_counter()
    _ = arrays.face_rings
    rings = time.perf_counter() - t0
    t0 = time.perf_counter()
    rays = RayScene([o.mesh for o in scene.objects])
    build = time.perf_counter() - t0
    ntri = sum(o.mesh.num_faces for o in scene.objects)
    print(f"raster benchmark: {Path(path).name}, {ntri} triangles, {scene.num_cameras} camera(s), "
          f"torch threads {torch.get_num_threads()}, median of {repeats} after a warm-up "
          f"(once per scene: face one-rings {rings * 1e3:.1f} ms, Embree scene build {build * 1e3:.1f} ms)")
    rows = []
    for n in sizes:
        nf = _near_far(scene)
        gl = _gl.renderer()
        ids_holder = {}

        def visibility():
            ids_holder["ids"] = torch.from_numpy(gl.visibility(meshes, poses, yfovs, n, n, nf)) - 1

        t_vis = median_time(visibility, repeats)
        ids = ids_holder["ids"] + 1
        origins = torch.stack([c.origin() for c in scene.cameras])
        dirs = torch.stack([c.ray_directions(n, n) for c in scene.cameras])

        def forms():
            return PrimaryRays.of(scene.cameras, n, n, arrays.vertices, arrays.faces)

        t_dirs = median_time(forms, repeats)
        primary = forms()
        res = {}

        def resolve():
            res["hits"] = _resolve_edges(arrays, primary, ids)

        t_edges = median_time(resolve, repeats)
        hits = res["hits"]

        def assemble():
            return GBuffer.from_hits(scene, n, n, *hits, torch.float32, arrays, primary)

        t_bary = median_time(assemble, repeats)
        channel_t = {}
        for name in CHANNELS:
            def derive(name=name):
                gb = assemble()
                t1 = time.perf_counter()
                gb.channel(name)
                return time.perf_counter() - t1
            derive()
            channel_t[name] = statistics.median(derive() for _ in range(repeats))
        o = origins[:, None, None].expand(-1, n, n, 3).reshape(-1, 3)
        d = dirs.reshape(-1, 3)
        t_embree = median_time(lambda: rays.intersect(o, d), repeats)
        t_embree_raw = median_time(lambda: rays._scene.run(rays._np(o), rays._np(d)), repeats)
        total = t_vis + t_dirs + t_edges + t_bary
        pixels = n * n * scene.num_cameras
        rows.append({"size": n, "visibility": t_vis, "rays": t_dirs, "edges": t_edges,
                     "barycentrics": t_bary, "raster_total": total, "channels": channel_t,
                     "embree": t_embree, "embree_raw": t_embree_raw})
        print(f"\n{n}x{n} ({pixels} pixels)")
        print(f"  {'stage':32s} {'ms':>9s} {'Mpix/s':>8s}")
        for label, t in [("GL visibility pass (pyrender)", t_vis), ("triangle forms (per camera)", t_dirs),
                         ("float64 hits + edge resolution", t_edges), ("G-buffer assembly", t_bary),
                         ("rasterize total", total)]:
            print(f"  {label:32s} {t * 1e3:9.2f} {pixels / t / 1e6:8.2f}")
        for name, t in channel_t.items():
            print(f"  {'channel ' + name + ' (with deps)':32s} {t * 1e3:9.2f} {pixels / t / 1e6:8.2f}")
        print(f"  {'Embree first hits (raw, float32)':32s} {t_embree_raw * 1e3:9.2f} {pixels / t_embree_raw / 1e6:8.2f}")
        print(f"  {'Embree + float64 hit refinement':32s} {t_embree * 1e3:9.2f} {pixels / t_embree / 1e6:8.2f}")
        print(f"  ratio rasterize / Embree raw: {total / t_embree_raw:.2f}")
    if out is not None:
        table = [{"width": r["size"], "height": r["size"], "cameras": scene.num_cameras,
                  "pixels": r["size"] ** 2 * scene.num_cameras, "triangles": ntri,
                  "rasterize_ms": r["raster_total"] * 1e3, "embree_ms": r["embree_raw"] * 1e3,
                  "rasterize_over_embree": r["raster_total"] / r["embree_raw"], "visibility_ms": r["visibility"] * 1e3,
                  "forms_ms": r["rays"] * 1e3, "edges_ms": r["edges"] * 1e3, "assembly_ms": r["barycentrics"] * 1e3,
                  "embree_refined_ms": r["embree"] * 1e3} for r in rows]
        print(f"wrote {_write_csv(Path(out) / 'raster.csv', RASTER_COLUMNS, table)}")
    return rows


def _relmse(x: np.ndarray, y: np.ndarray, mask: np.ndarray, y_var: np.ndarray) -> float:
    """relMSE of x against the high-sample image y, less y's own noise (metrics.compare's definition)."""
    import metrics
    return metrics.compare(x, y, mask, y_var, metrics=["relmse"])["relmse"]


def _time_to(target: float, times: list[float], errors: list[float]) -> float:
    """Time at which the error curve (log-log, piecewise linear) first reaches ``target``; nan if never."""
    for (t0, e0), (t1, e1) in zip(zip(times, errors), zip(times[1:], errors[1:])):
        if e0 >= target >= e1 and e0 > 0 and e1 > 0:
            a = (np.log(target) - np.log(e0)) / (np.log(e1) - np.log(e0))
            return float(np.exp(np.log(t0) + a * (np.log(t1) - np.log(t0))))
    return float(times[0]) if errors and errors[0] <= target else float("nan")


def bench_reference(size: int = 64, spps=(16, 32, 64, 128, 256, 512, 1024, 2048, 4096), truth_spp: int = 8192,
                    target: float = 1e-3, scene_path: str | None = None, threads: int | None = None) -> dict:
    """Measure and print our reference against Mitsuba 3 on the same scene; returns the numbers."""
    import tempfile

    from shadelab.reference import mitsuba as mitsuba_bridge
    from shadelab.raster.rasterize import rasterize
    from shadelab.reference.renderer import render_reference
    from shadelab.scene import load_scene

    if threads:
        torch.set_num_threads(threads)
    path = scene_path or str(_ROOT / "configs" / "bench" / "reference_scene.yaml")
    scene = load_scene(path)
    gb = rasterize(scene, size, size)
    mask = gb.mask[0].numpy()
    pixels = int(mask.sum())
    print(f"reference benchmark: {Path(path).name}, {size}x{size} ({pixels} foreground pixels), "
          f"torch threads {torch.get_num_threads()}; Mitsuba {mitsuba_bridge.version()} scalar_rgb, path integrator")
    work = Path(tempfile.mkdtemp(prefix="shadelab-bench-"))
    t0 = time.perf_counter()
    truth = render_reference(scene, gb, spp=truth_spp, seed=99, replicas=8, cache=False)
    ours_truth, ours_truth_var = truth.radiance[0].double().numpy(), truth.variance[0].double().numpy()
    t_truth_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    mi_truth, mi_truth_var = (x[0] for x in mitsuba_bridge.render(scene, size, size, spp=truth_spp // 8, runs=8,
                                                                   workdir=work, seed=99))
    t_truth_mi = time.perf_counter() - t0
    print(f"high-sample images: {truth_spp} spp (Mitsuba as 8 runs, for its variance), ours {t_truth_ours:.1f} s, "
          f"Mitsuba {t_truth_mi:.1f} s; errors below have each image's own noise subtracted")
    rows = []
    nan = float("nan")
    for spp in spps:
        t_ours, e_ours = nan, nan
        if not rows or rows[-1]["e_ours"] > 0.1 * target:        # ours stops once well past the target
            t0 = time.perf_counter()
            ours = render_reference(scene, gb, spp=max(spp, 8), seed=1, replicas=8, cache=False).radiance[0].double().numpy()
            t_ours = time.perf_counter() - t0
            e_ours = _relmse(ours, ours_truth, mask, ours_truth_var)
        t0 = time.perf_counter()
        mits = mitsuba_bridge.render(scene, size, size, spp=spp, runs=1, workdir=work, seed=1)[0][0]
        t_mi = time.perf_counter() - t0
        rows.append({"spp": spp, "t_ours": t_ours, "t_mi": t_mi, "e_ours": e_ours, "e_mi": _relmse(mits, mi_truth, mask, mi_truth_var)})
    print(f"\n  {'spp':>5s} | {'ours s':>8s} {'Msamples/s':>10s} {'relMSE':>10s} | {'Mitsuba s':>9s} "
          f"{'Msamples/s':>10s} {'relMSE':>10s} | {'time ratio':>10s}")
    for r in rows:
        print(f"  {r['spp']:5d} | {r['t_ours']:8.3f} {pixels * r['spp'] / r['t_ours'] / 1e6:10.3f} {r['e_ours']:10.3e} | "
              f"{r['t_mi']:9.3f} {size * size * r['spp'] / r['t_mi'] / 1e6:10.3f} {r['e_mi']:10.3e} | "
              f"{r['t_ours'] / r['t_mi']:10.2f}")
    done = [r for r in rows if r["e_ours"] == r["e_ours"]]
    t_o = _time_to(target, [r["t_ours"] for r in done], [r["e_ours"] for r in done])
    t_m = _time_to(target, [r["t_mi"] for r in rows], [r["e_mi"] for r in rows])
    print(f"\n  time to relMSE {target:g} against its own {truth_spp}-spp image: ours {t_o:.3f} s, "
          f"Mitsuba {t_m:.3f} s, ratio ours/Mitsuba {t_o / t_m:.2f}")
    print("  samples/s count our foreground pixels only (the background is never shaded) and all of "
          "Mitsuba's; Mitsuba's independent sampler converges as 1/N, our scrambled Sobol replicas faster")
    return {"rows": rows, "time_to_target": {"ours": t_o, "mitsuba": t_m}, "pixels": pixels}


def copy_bandwidth(megabytes: int = 256, repeats: int = 5) -> float:
    """Bytes per second of a large float32 tensor copy (read + write), the kernels' roofline."""
    n = megabytes * 2 ** 20 // 4
    src = torch.rand(n)
    dst = torch.empty_like(src)
    t = median_time(lambda: dst.copy_(src), repeats)
    return 2 * n * 4 / t


def gl_blinn_phong(scene, width: int, height: int, camera: int = 0, exposure: float = 1.0,
                   stand_in: dict | None = None, lights: list[dict] | None = None) -> np.ndarray:
    """pyrender's GLSL Blinn-Phong image of a scene of blinn_phong materials and delta lights
    (display sRGB ``[H, W, 3]`` uint8 of clip(radiance * exposure), camera ``camera``'s view).

    ``stand_in`` (``{kd, ks, exponent}``) shades every object with that material instead of its own,
    and ``lights`` (point and directional light dicts, world frame) replaces the scene's: the frame of
    the same geometry for a scene the GLSL shader cannot shade (its cost does not depend on the values)."""
    from shadelab.raster import gl as _gl
    from shadelab.raster.rasterize import _near_far

    objs = []
    for o in scene.objects:
        if stand_in is not None:
            p = {k: np.broadcast_to(np.asarray(stand_in[k], dtype=np.float64), (3,)) for k in ("kd", "ks")}
            p["exponent"] = stand_in["exponent"]
        elif o.material.model != "blinn_phong" or o.material.is_textured:
            raise ValueError("the GLSL pass shades untextured blinn_phong materials only")
        else:
            p = o.material.params
        objs.append({"vertices": o.mesh.vertices.numpy(), "faces": o.mesh.faces.numpy(),
                     "normals": o.mesh.normals.numpy(), "kd": np.asarray(p["kd"]).tolist(),
                     "ks": np.asarray(p["ks"]).tolist(), "exponent": float(p["exponent"])})
    lights = scene.lights if lights is None else lights
    points = [(light["position"], light["intensity"]) for light in lights if light["type"] == "point"]
    dirs = [(light["direction"], light["irradiance"]) for light in lights if light["type"] == "directional"]
    cam = scene.cameras[camera]
    znear, zfar = _near_far(scene)[camera]
    return _gl.renderer().forward_blinn_phong(objs, points, dirs, cam.world_from_camera().numpy(),
                                              float(np.radians(cam.fov_deg)), width, height, znear, zfar, exposure)


# ------------------------------------------------------------------------------ bench scenes

#: The catalogue of bench scenes (configs/bench/kernels/catalogue.yaml; its header says the format).
KERNEL_CATALOGUE = _ROOT / "configs" / "bench" / "kernels" / "catalogue.yaml"
_SCENES = _ROOT / "configs" / "scenes"
#: The material pyrender's GLSL frame shades a scene with when its own are not untextured blinn_phong.
GL_STAND_IN = {"kd": [0.5, 0.5, 0.5], "ks": [0.3, 0.3, 0.3], "exponent": 30.0}
_ENTRY_KEYS = {"file", "scene", "set", "max_subdivisions", "only_materials", "env_resolution"}


def bench_catalogue(path: str | Path | None = None) -> dict:
    """The bench-scene catalogue: ``{"probes": {probe: entry}, "techniques": {key: probe}}``, checked
    (an entry names exactly one of ``file`` and ``scene``, and only known keys; every technique entry
    names a listed probe)."""
    from shadelab.errors import ConfigError
    from shadelab.scene import read_yaml

    path = Path(path) if path is not None else KERNEL_CATALOGUE
    doc = read_yaml(path)
    probes, techs = doc.get("probes") or {}, doc.get("techniques") or {}
    for name, entry in probes.items():
        unknown = sorted(set(entry) - _ENTRY_KEYS)
        if unknown or ("file" in entry) == ("scene" in entry):
            raise ConfigError(f"probes.{name}", f"needs exactly one of file, scene and only the keys "
                              f"{', '.join(sorted(_ENTRY_KEYS))}" + (f" (unknown: {', '.join(unknown)})" if unknown else ""),
                              str(path))
    for key, name in techs.items():
        if name not in probes:
            raise ConfigError(f"techniques.{key}", f"names the probe {name!r}, which is not under probes", str(path))
    return {"probes": probes, "techniques": techs, "path": path}


def bench_probe(key: str, catalogue: dict | None = None) -> str:
    """The probe scene technique ``key`` is benchmarked on: the catalogue's ``techniques`` entry, else
    the first probe it serves (``probes[0]`` of its class); KeyError if the catalogue lacks it."""
    from techniques.registry import get_class

    cat = catalogue or bench_catalogue()
    name = cat["techniques"].get(key)
    if name is None:
        served = get_class(key).probes
        if not served:
            raise KeyError(f"technique {key!r} serves no probe scene and has no entry under techniques in "
                           f"{cat['path'].name}")
        name = served[0]
    if name not in cat["probes"]:
        raise KeyError(f"technique {key!r}: its bench probe {name!r} is not in {cat['path'].name}; add it "
                       f"(the probe's scene from tests/techniques/conftest.py)")
    return name


def orbit_cameras(camera: dict, count: int) -> list[dict]:
    """``count`` cameras: ``camera`` (a scene-file camera dict) turned by 360°/count steps about the
    world +Y axis through its look-at point (world frame); the first is ``camera`` itself."""
    import copy
    import math

    look = np.asarray(camera.get("look_at", [0.0, 0.0, 0.0]), dtype=np.float64)
    pos = np.asarray(camera["position"], dtype=np.float64) - look
    out = []
    for i in range(count):
        a = 2 * math.pi * i / count
        c, s = math.cos(a), math.sin(a)
        p = np.array([c * pos[0] + s * pos[2], pos[1], -s * pos[0] + c * pos[2]]) + look
        out.append(dict(copy.deepcopy(camera), position=p.tolist(), look_at=look.tolist()))
    return out


def bench_scene_spec(probe: str, catalogue: dict | None = None, cameras: int = 1) -> tuple[dict, Path]:
    """(scene dict, base folder) of bench probe ``probe`` with ``cameras`` cameras (B: its first camera
    alone, or :func:`orbit_cameras` of it)."""
    import copy

    from shadelab.scene import read_yaml

    cat = catalogue or bench_catalogue()
    entry = cat["probes"][probe]
    if "file" in entry:
        file = (cat["path"].parent / entry["file"]).resolve()
        spec, base = read_yaml(file), file.parent
    else:
        spec, base = entry["scene"], _SCENES
    spec = copy.deepcopy(spec)
    spec.update(copy.deepcopy(entry.get("set") or {}))
    if "max_subdivisions" in entry:
        for o in spec["objects"]:
            if "subdivisions" in o["geometry"]:
                o["geometry"]["subdivisions"] = min(int(o["geometry"]["subdivisions"]), int(entry["max_subdivisions"]))
    if "only_materials" in entry:
        spec["objects"] = [o for o in spec["objects"] if o["material"]["type"] in entry["only_materials"]]
    if "env_resolution" in entry:
        for light in spec.get("lights", []):
            if light["type"] == "environment" and isinstance(light.get("map"), dict) and light["map"].get("type") != "file":
                light["map"]["resolution"] = list(entry["env_resolution"])
    spec["cameras"] = orbit_cameras(spec["cameras"][0], cameras) if cameras > 1 else spec["cameras"][:1]
    spec.setdefault("name", probe)
    return spec, base


def bench_scene(probe: str, catalogue: dict | None = None, cameras: int = 1):
    """The :class:`~shadelab.scene.Scene` of bench probe ``probe`` (:func:`bench_scene_spec`)."""
    from shadelab.scene import load_scene

    cat = catalogue or bench_catalogue()
    spec, base = bench_scene_spec(probe, cat, cameras)
    entry = cat["probes"][probe]
    source = (cat["path"].parent / entry["file"]).resolve() if "file" in entry else cat["path"]
    return load_scene(spec, base_dir=base, source=f"{source}", field_prefix=f"probes.{probe}")


def bench_techniques() -> list[str]:
    """The registered techniques, in registry order (catalogue entries of unregistered keys are skipped)."""
    from techniques.registry import list_techniques

    return list(list_techniques())


def gl_stand_in(scene) -> tuple[dict | None, list[dict] | None, str]:
    """(stand-in material, stand-in lights, note) with which pyrender's GLSL frame renders ``scene``:
    its own materials and lights where they are untextured blinn_phong and point or directional lights;
    the stand-in light, where the scene has no delta light, is a point light at camera 0 (world frame)."""
    own = all(o.material.model == "blinn_phong" and not (o.material.is_textured or o.material.has_bump)
              for o in scene.objects)
    delta = [light for light in scene.lights if light["type"] in ("point", "directional")]
    if own and delta and len(delta) == len(scene.lights):
        return None, None, "own"
    if delta:
        return GL_STAND_IN, None, "stand-in material"
    eye = scene.cameras[0].origin().tolist()
    return GL_STAND_IN, [{"type": "point", "position": eye, "intensity": [20.0, 20.0, 20.0]}], \
        "stand-in material and point light"


# ------------------------------------------------------------------------------ kernels, memory

def _peak_rss_mb() -> float:
    """This process's peak resident set size so far, in MiB: ``VmHWM`` of ``/proc/self/status`` (the
    high-water mark of its own address space), else ru_maxrss. (On Linux ru_maxrss survives fork and
    exec: a child started from a large parent reports at least the parent's size.)"""
    import resource
    import sys

    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2 ** 20 if sys.platform == "darwin" else peak / 1024


def _prepare_cached(tech, scene, gb, out: dict, cache: bool) -> dict:
    """``tech.prepare(scene, gb)`` through the runner's on-disk cache (:mod:`shadelab.cache`, the same
    keys as :mod:`shadelab.lab.runner`'s, so that runs and benches share entries) when ``cache``; records
    the seconds computed now in ``out["prepare_s"]`` (0 on a hit)."""
    from shadelab.cache import Cache, code_hash

    t0 = time.perf_counter()
    if not cache:
        state = tech.prepare(scene, gb)
    else:
        store, code = Cache(), code_hash(type(tech).__module__)
        inputs = tech.precompute_inputs(scene, gb)
        hit = store.get("precompute", inputs, code)
        state = hit["state"] if hit is not None else tech.precompute_for(scene, gb)
        if hit is None:
            store.put("precompute", inputs, {"state": state, "seconds": time.perf_counter() - t0}, code)
        if type(tech).react_reads:
            r_inputs = tech.react_inputs(scene, gb)
            r_hit = store.get("react", r_inputs, code)
            if r_hit is not None:
                state = r_hit["state"]
            else:
                t1 = time.perf_counter()
                state = tech.react(scene, state)
                store.put("react", r_inputs, {"state": state, "seconds": time.perf_counter() - t1}, code)
        out["cache_hits"] = out.get("cache_hits", 0) + store.hits
    out["prepare_s"] = out.get("prepare_s", 0.0) + time.perf_counter() - t0
    return state


def measure_technique(key: str, sizes=(256, 512, 1024), repeats: int = 5, cameras: int = 1,
                      scene_path: str | None = None, threads: int | None = None, gl: bool = True,
                      cache: bool = True) -> dict:
    """Measure technique ``key``'s kernel in this process, on its bench scene (or ``scene_path``) at each
    size, ascending: ``{"technique", "scene", "status", "reason", "setup_rss_mb", "rows": [...]}`` with per
    size the kernel's median seconds, the foreground pixels, the bytes it must move (its G-buffer channels
    in, ``[N, 3]`` out, float32), the GL frame's median seconds and the peak RSS (MiB) after the G-buffer
    and after the kernel (:func:`_peak_rss_mb`: this process's peak so far, so run it in a fresh process).

    The G-buffer's channels that the kernel reads are derived before timing (derivation is the raster
    benchmark's); the GL frame is timed after the kernel. ``cache``: the precompute and reaction come
    from (or go to) the runner's on-disk cache (they are not what this measures; their time is the run's)."""
    from techniques.registry import technique

    from shadelab.raster.gbuffer import CHANNELS
    from shadelab.raster.rasterize import rasterize
    from shadelab.scene import load_scene

    if threads:
        torch.set_num_threads(threads)
    sizes = sorted(int(n) for n in sizes)
    tech = technique(key)
    if scene_path:
        scene = load_scene(scene_path)
        if cameras > 1:
            scene = scene.with_spec(cameras=orbit_cameras(scene.spec["cameras"][0], cameras))
        name = Path(scene_path).stem
    else:
        name = bench_probe(key)
        scene = bench_scene(name, cameras=cameras)
    out = {"technique": key, "scene": name, "status": "ok", "reason": "", "rows": [],
           "threads": torch.get_num_threads()}
    reason = tech.supports(scene)
    if reason:
        return dict(out, status="skipped", reason=str(reason))
    bound = tech.binds_view()
    state = None if bound else _prepare_cached(tech, scene, None, out, cache)
    out["setup_rss_mb"] = _peak_rss_mb()
    needs = type(tech).needs
    stand_in, gl_lights, note = gl_stand_in(scene)
    out["gl_note"] = note
    for n in sizes:
        gb = rasterize(scene, n, n)
        if bound:                                   # a view-bound precompute: one per view and size
            state = _prepare_cached(tech, scene, gb, out, cache)
        for ch in needs:
            gb.channel(ch)
        gbuffer_rss = _peak_rss_mb()
        t0 = time.perf_counter()
        tech.shade(gb, scene, state)                # the first call: a compile or a cache load with --compile
        t_first = time.perf_counter() - t0
        t = median_time(lambda: tech.shade(gb, scene, state), repeats)
        kernel_rss = _peak_rss_mb()
        pixels = int(gb.mask.sum())
        gb = None                                   # freed before the GL frame
        t_gl = (median_time(lambda: gl_blinn_phong(scene, n, n, stand_in=stand_in, lights=gl_lights), repeats)
                if gl else float("nan"))
        out["rows"].append({"width": n, "height": n, "cameras": scene.num_cameras, "pixels": pixels,
                            "kernel_s": t, "first_s": t_first,
                            "bytes": pixels * 4 * (sum(CHANNELS[c] for c in needs) + 3),
                            "gl_s": t_gl, "gbuffer_rss_mb": gbuffer_rss, "peak_rss_mb": kernel_rss})
    return out


_CHILD = "@@shadelab-bench "


#: A bench child whose resident set passes this many MiB stops (a failed row saying so): the bench
#: machine is shared, and a kernel that large has failed issue 14's 4 GB goal several times over.
RSS_CAP_MB = 12288


def _rss_watchdog(key: str, cap_mb: float, every_s: float = 0.05) -> None:
    """Stop this process with a failed result line once its resident set passes ``cap_mb`` MiB."""
    import json
    import os
    import threading

    def watch():
        while True:
            try:
                rss = next(int(line.split()[1]) / 1024 for line in Path("/proc/self/status").read_text().splitlines()
                           if line.startswith("VmRSS:"))
            except (OSError, StopIteration):
                return
            if rss > cap_mb:
                print(_CHILD + json.dumps({"technique": key, "scene": "", "status": "failed", "rows": [],
                                           "reason": f"resident set above {cap_mb:.0f} MiB: stopped"}), flush=True)
                os._exit(3)
            time.sleep(every_s)

    threading.Thread(target=watch, daemon=True).start()


def _child(arg: str) -> None:
    """Entry point of the fresh process :func:`_run_isolated` starts: one :func:`measure_technique`
    (stopped past ``rss_cap_mb``, default :data:`RSS_CAP_MB`)."""
    import json
    import traceback

    kw = json.loads(arg)
    cap = kw.pop("rss_cap_mb", RSS_CAP_MB)
    if cap:
        _rss_watchdog(kw.get("key", "?"), float(cap))
    try:
        result = measure_technique(**kw)
    except Exception as exc:                    # reported as a failed row, with its traceback on stderr
        traceback.print_exc()
        result = {"technique": kw["key"], "scene": "", "status": "failed",
                  "reason": f"{type(exc).__name__}: {exc}".splitlines()[0][:300], "rows": []}
    print(_CHILD + json.dumps(result), flush=True)


def run_child(args: list[str], env: dict, timeout: float | None = None, cwd=None) -> tuple[int, str, str]:
    """Run ``args`` to its exit: ``(status, stdout, stderr)``. Its output goes to temporary files, not
    pipes: a pipe stays open while anything the child started (a compile worker, a daemon) holds it, and
    reading it to its end would wait for those too, however long after the child itself has exited.
    ``subprocess.TimeoutExpired`` past ``timeout`` seconds (the child is killed)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(args, cwd=cwd, env=env, stdout=out, stderr=err, stdin=subprocess.DEVNULL, text=True)
        try:
            status = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
        out.seek(0)
        err.seek(0)
        return status, out.read(), err.read()


def _run_isolated(timeout: float | None = None, **kw) -> dict:
    """:func:`measure_technique` in a fresh Python process (so that its peak RSS is this technique's)."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    if kw.get("threads"):                       # the GL frame (llvmpipe) gets the kernel's thread count
        env.update(LP_NUM_THREADS=str(kw["threads"]), OMP_NUM_THREADS=str(kw["threads"]))
    code = "import sys; from shadelab.lab.bench import _child; _child(sys.argv[1])"
    try:
        status, stdout, stderr = run_child([sys.executable, "-c", code, json.dumps(kw)], env, timeout, cwd=_ROOT)
    except subprocess.TimeoutExpired:
        return {"technique": kw["key"], "scene": "", "status": "failed", "reason": f"timed out after {timeout} s",
                "rows": []}
    for line in reversed(stdout.splitlines()):
        if line.startswith(_CHILD):
            return json.loads(line[len(_CHILD):])
    tail = (stderr.strip().splitlines() or ["no output"])[-1]
    return {"technique": kw["key"], "scene": "", "status": "failed",
            "reason": f"child process exited with status {status}: {tail[:300]}", "rows": []}


KERNEL_COLUMNS = ("technique", "scene", "width", "height", "pixels", "kernel_ms", "mpix_s", "gb_s",
                  "bandwidth_fraction", "gl_ms", "kernel_over_gl", "gl_note", "peak_rss_mb", "first_ms", "compiled",
                  "status", "reason")
MEMORY_COLUMNS = ("technique", "scene", "width", "height", "cameras", "pixels", "setup_rss_mb",
                  "gbuffer_rss_mb", "peak_rss_mb", "status", "reason")


def _write_csv(path: Path, columns, rows: list[dict]) -> Path:
    import csv

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: (f"{r[c]:.6g}" if isinstance(r.get(c), float) else r.get(c, "")) for c in columns})
    tmp.replace(path)
    return path


def _measure_all(keys, isolate: bool, timeout: float | None, **kw):
    for key in keys:
        yield _run_isolated(timeout=timeout, key=key, **kw) if isolate else measure_technique(key, **kw)


def bench_kernels(sizes=(256, 512, 1024), repeats: int = 5, scene_path: str | None = None,
                  threads: int | None = None, keys: list[str] | None = None, out: str | Path | None = None,
                  isolate: bool = True, timeout: float | None = 1800, compile: bool = False) -> list[dict]:
    """Measure and print every registered technique's kernel (or ``keys``), each on its bench scene
    (:func:`bench_probe`; or all on ``scene_path``, skipping those that refuse it), one camera, at each
    ``[size, size]``; returns one dict per (technique, size) with :data:`KERNEL_COLUMNS`; with ``out``
    also ``out/kernels.csv``. ``isolate``: each technique in a fresh process (its peak RSS is its own).

    ``compile``: the fused kernels through torch.compile (``SHADELAB_COMPILE=1`` in each child; isolate
    only), after :func:`compile_startup` has measured the cold compile (a new cache folder) and the warm
    start (a second process on it) once; ``first_ms`` is each size's first call (the compile or the
    cache load, then the first run), which the median leaves out."""
    import os

    keys = list(keys) if keys else bench_techniques()
    if compile:
        if not isolate:
            raise ValueError("bench_kernels(compile=True) runs each technique in a fresh process (isolate)")
        start = compile_startup(threads=threads)
        print(f"torch.compile of the fused Blinn-Phong loop: cold compile {start['cold_s']:.1f} s (a new cache "
              f"folder), warm start {start['warm_s']:.1f} s (a second process, artefacts from "
              f"{start['cache']}); each a fresh process's first shade at {start['size']}², the kernel included")
    env_before = os.environ.get("SHADELAB_COMPILE")
    os.environ["SHADELAB_COMPILE"] = "1" if compile else "0"
    try:
        return _bench_kernels(sizes, repeats, scene_path, threads, keys, out, isolate, timeout, compile)
    finally:
        if env_before is None:
            os.environ.pop("SHADELAB_COMPILE", None)
        else:
            os.environ["SHADELAB_COMPILE"] = env_before


def compile_startup(size: int = 64, threads: int | None = None, key: str = "phong_per_pixel") -> dict:
    """What a user of ``SHADELAB_COMPILE=1`` pays once: technique ``key``'s first shade at ``size``² in a
    fresh process with a new, empty inductor cache folder (``cold_s``: dynamo, inductor and the C++
    compiler), then in a second fresh process on the same folder (``warm_s``: artefacts loaded from the
    FX graph cache). The users' folder is :func:`techniques._fused.compile_cache_dir` (under the
    shadelab cache root); this measures in a temporary one, removed after."""
    import json
    import os
    import shutil
    import sys
    import tempfile

    code = ("import sys, time, json, torch; from shadelab.lab.bench import bench_scene, bench_probe; "
            "from shadelab.raster.rasterize import rasterize; from techniques.registry import technique; "
            "key, n = sys.argv[1], int(sys.argv[2]); scene = bench_scene(bench_probe(key)); "
            "gb = rasterize(scene, n, n); tech = technique(key); state = tech.prepare(scene); "
            "[gb.channel(c) for c in type(tech).needs]; t0 = time.perf_counter(); tech.shade(gb, scene, state); "
            "print('@@first', json.dumps(time.perf_counter() - t0))")
    folder = tempfile.mkdtemp(prefix="shadelab-inductor-")
    env = dict(os.environ, SHADELAB_COMPILE="1", TORCHINDUCTOR_CACHE_DIR=folder,
               PYTHONPATH=os.pathsep.join([str(_ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    if threads:
        env.update(OMP_NUM_THREADS=str(threads))
    times = []
    try:
        for _ in range(2):
            _, stdout, stderr = run_child([sys.executable, "-c", code, key, str(size)], env, cwd=_ROOT)
            lines = [ln for ln in stdout.splitlines() if ln.startswith("@@first ")]
            if not lines:
                raise RuntimeError(f"compile_startup: the child failed: {stderr.strip()[-500:]}")
            times.append(json.loads(lines[-1].split(" ", 1)[1]))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    from techniques._fused import compile_cache_dir

    return {"cold_s": times[0], "warm_s": times[1], "size": size, "cache": str(compile_cache_dir())}


def _bench_kernels(sizes, repeats, scene_path, threads, keys, out, isolate, timeout, compile) -> list[dict]:
    bw = copy_bandwidth()
    print(f"kernel benchmark: {len(keys)} technique(s), each on its bench scene "
          f"({KERNEL_CATALOGUE.relative_to(_ROOT)}), " if not scene_path else f"kernel benchmark: {Path(scene_path).name}, ",
          end="")
    print(f"one camera, torch threads {threads or torch.get_num_threads()}, median of {repeats} after a warm-up"
          f"{', a fresh process per technique' if isolate else ''}; copy bandwidth {bw / 1e9:.1f} GB/s "
          f"(float32, read + write){'; torch.compile (SHADELAB_COMPILE=1)' if compile else ''}")
    rows, nan = [], float("nan")
    for res in _measure_all(keys, isolate, timeout, sizes=sizes, repeats=repeats, scene_path=scene_path,
                            threads=threads, gl=True):
        key = res["technique"]
        if res["status"] != "ok":
            print(f"  {key}: {res['status']} ({res['reason']})")
            rows.append({"technique": key, "scene": res["scene"], "status": res["status"], "reason": res["reason"],
                         **{c: nan for c in KERNEL_COLUMNS if c not in ("technique", "scene", "status", "reason",
                                                                         "gl_note")}, "gl_note": ""})
            continue
        for r in res["rows"]:
            t = r["kernel_s"]
            rows.append({"technique": key, "scene": res["scene"], "width": r["width"], "height": r["height"],
                         "pixels": r["pixels"], "kernel_ms": t * 1e3, "mpix_s": r["pixels"] / t / 1e6,
                         "gb_s": r["bytes"] / t / 1e9, "bandwidth_fraction": r["bytes"] / t / bw,
                         "gl_ms": r["gl_s"] * 1e3, "kernel_over_gl": t / r["gl_s"], "gl_note": res["gl_note"],
                         "peak_rss_mb": r["peak_rss_mb"], "first_ms": r.get("first_s", nan) * 1e3,
                         "compiled": int(bool(compile)), "status": "ok", "reason": "",
                         # the names of the earlier bench rows
                         "size": r["width"], "kernel_s": t, "gl_s": r["gl_s"]})
        print(f"  {key}: done ({res['scene']}, precompute {res['prepare_s']:.1f} s"
              f"{', cached' if res.get('cache_hits') else ''}): " +
              ", ".join(f"{r['width']}² {r['kernel_s'] * 1e3:.1f} ms, x{r['kernel_s'] / r['gl_s']:.2f} GL"
                        for r in res["rows"]), flush=True)
        if out is not None:                         # rewritten after each technique: a partial run keeps its rows
            _write_csv(Path(out) / "kernels.csv", KERNEL_COLUMNS, rows)
    ok = [r for r in rows if r["status"] == "ok"]
    for n in sorted({r["width"] for r in ok}):
        print(f"\n{n}x{n}")
        print(f"  {'technique':28s} {'scene':32s} {'pixels':>8s} {'kernel ms':>10s} {'Mpix/s':>7s} {'GB/s':>6s} "
              f"{'of copy':>7s} {'GL ms':>7s} {'kernel/GL':>9s} {'peak MiB':>8s} {'1st ms':>8s}")
        for r in (r for r in ok if r["width"] == n):
            star = "" if r["gl_note"] == "own" else "*"
            print(f"  {r['technique']:28s} {r['scene']:32s} {r['pixels']:8d} {r['kernel_ms']:10.2f} {r['mpix_s']:7.2f} "
                  f"{r['gb_s']:6.2f} {r['bandwidth_fraction']:7.1%} {r['gl_ms']:7.2f} {r['kernel_over_gl']:8.2f}{star:1s} "
                  f"{r['peak_rss_mb']:8.0f} {r['first_ms']:8.1f}")
    if any(r["gl_note"] != "own" for r in ok):
        print("\n  * pyrender's GLSL Blinn-Phong frame of the same geometry and camera with a stand-in blinn_phong "
              "material (and a stand-in point light where the scene has no point or directional one): the GLSL "
              "pass shades untextured blinn_phong and delta lights only; the frame's cost does not depend on the "
              "material's values")
    print("  pixels: foreground pixels shaded; GB/s: the bytes the kernel must move (its G-buffer channels in, "
          "its image out, float32) over its time; peak MiB: the process's peak RSS after that size's kernel; "
          "1st ms: the first call at that size (with --compile: the compile or the cache load)")
    if out is not None:
        print(f"wrote {_write_csv(Path(out) / 'kernels.csv', KERNEL_COLUMNS, rows)}")
    return rows


def bench_memory(size: int = 1024, cameras: int = 4, keys: list[str] | None = None, out: str | Path | None = None,
                 threads: int | None = None, limit_mb: float = 4096, timeout: float | None = 1800) -> list[dict]:
    """Measure and print each technique's peak resident memory (VmHWM of a fresh process: imports,
    its bench scene with ``cameras`` cameras (:func:`orbit_cameras`), its precompute, a
    ``[size, size]`` G-buffer of B = ``cameras`` with the channels it reads, and one warm-up and one timed
    kernel call); returns one dict per technique with :data:`MEMORY_COLUMNS`; with ``out`` also
    ``out/memory.csv``. The issue's goal: the heaviest under ``limit_mb``."""
    keys = list(keys) if keys else bench_techniques()
    print(f"memory benchmark: {len(keys)} technique(s), a fresh process each: its bench scene with B = {cameras} "
          f"cameras, a {size}x{size} G-buffer and its kernel; peak RSS (VmHWM, the kernel's high-water mark of the "
          f"process's resident set) in MiB")
    rows, nan = [], float("nan")
    for res in _measure_all(keys, True, timeout, sizes=(size,), repeats=1, cameras=cameras, threads=threads, gl=False):
        if res["status"] != "ok":
            rows.append({"technique": res["technique"], "scene": res["scene"], "status": res["status"],
                         "reason": res["reason"], **{c: nan for c in MEMORY_COLUMNS[2:-2]}})
            print(f"  {res['technique']}: {res['status']} ({res['reason']})")
            continue
        r = res["rows"][0]
        rows.append({"technique": res["technique"], "scene": res["scene"], "width": r["width"],
                     "height": r["height"], "cameras": r["cameras"], "pixels": r["pixels"],
                     "setup_rss_mb": res["setup_rss_mb"], "gbuffer_rss_mb": r["gbuffer_rss_mb"],
                     "peak_rss_mb": r["peak_rss_mb"], "status": "ok", "reason": ""})
        print(f"  {res['technique']}: done ({res['scene']}, peak {r['peak_rss_mb']:.0f} MiB)", flush=True)
        if out is not None:
            _write_csv(Path(out) / "memory.csv", MEMORY_COLUMNS, rows)
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"\n  {'technique':28s} {'scene':32s} {'pixels':>8s} {'setup':>7s} {'G-buffer':>8s} {'peak':>7s}")
    for r in ok:
        print(f"  {r['technique']:28s} {r['scene']:32s} {r['pixels']:8d} {r['setup_rss_mb']:7.0f} "
              f"{r['gbuffer_rss_mb']:8.0f} {r['peak_rss_mb']:7.0f}")
    print("  setup: imports, scene and precompute; G-buffer: after rasterising and deriving the channels the kernel "
          "reads; peak: after the kernel (each the process's peak so far)")
    if ok:
        worst = max(ok, key=lambda r: r["peak_rss_mb"])
        verdict = "under" if worst["peak_rss_mb"] < limit_mb else "OVER"
        print(f"  heaviest: {worst['technique']} {worst['peak_rss_mb']:.0f} MiB, {verdict} the {limit_mb:.0f} MiB goal")
    if out is not None:
        print(f"wrote {_write_csv(Path(out) / 'memory.csv', MEMORY_COLUMNS, rows)}")
    return rows


_LOAD_PROBE = r"""
import json, resource, sys, time
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
t0, c0 = time.perf_counter(), cpu()
import torch
t1 = time.perf_counter()
import shadelab
t2, c2 = time.perf_counter(), cpu()
if int(sys.argv[2]) > 0:
    torch.set_num_threads(int(sys.argv[2]))
scene = shadelab.load_scene(sys.argv[1])
t3, c3 = time.perf_counter(), cpu()
teapots = [o["geometry"].get("subdivisions") for o in scene.spec["objects"] if o["geometry"]["type"] == "teapot"]
print(json.dumps({"torch_import_s": t1 - t0, "import_s": t2 - t0, "import_cpu_s": c2 - c0, "load_s": t3 - t2,
                  "load_cpu_s": c3 - c2, "triangles": sum(o.mesh.num_faces for o in scene.objects),
                  "subdivisions": teapots, "threads": torch.get_num_threads()}))
"""


def teapot_configs(root: str | Path | None = None) -> list[Path]:
    """The shipped scene files with a teapot: ``configs/scenes/*.yaml`` and ``configs/bench/*.yaml``."""
    import re

    base = Path(root) if root is not None else _ROOT
    files = sorted((base / "configs" / "scenes").glob("*.yaml")) + sorted((base / "configs" / "bench").glob("*.yaml"))
    return [p for p in files if re.search(r"type:\s*teapot\b", p.read_text())]


def _load_once(path: Path, root: Path, threads: int) -> dict:
    import json
    import os
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    t0 = time.perf_counter()
    status, stdout, stderr = run_child([sys.executable, "-c", _LOAD_PROBE, str(path), str(threads)], env, cwd=root)
    if status != 0:
        raise RuntimeError(f"bench load: the child failed (status {status}): {stderr.strip()[-500:]}")
    row = json.loads(stdout.strip().splitlines()[-1])
    row["process_s"] = time.perf_counter() - t0
    return row


def bench_load(paths=None, repeats: int = 3, threads: int | None = None, baseline: str | Path | None = None) -> list[dict]:
    """Measure and print the time to load each shipped teapot scene (:func:`teapot_configs`, or ``paths``)
    in a new process: ``import torch``, ``import shadelab`` and ``load_scene`` timed inside a fresh
    interpreter (wall and CPU seconds, the CPU figure being what the machine's load does not inflate),
    and the whole process; each the median of ``repeats`` processes. ``threads`` sets torch's threads
    before the load (default: torch's). ``baseline``, a checkout of the project (e.g. the commit before
    a change), is measured in the same run, alternating process by process, for a side-by-side table."""
    if repeats < 1:
        raise ValueError("repeats must be at least 1")
    roots = {"this": _ROOT} | ({"baseline": Path(baseline).resolve()} if baseline is not None else {})
    files = [Path(p).resolve() for p in paths] if paths else teapot_configs()
    keys = ("torch_import_s", "import_s", "import_cpu_s", "load_s", "load_cpu_s", "process_s")
    print(f"load benchmark: {len(files)} scene file(s), a new process each, median of {repeats}; "
          f"torch threads {threads or 'default'}" + (f"; baseline {roots['baseline']}" if baseline else ""))
    print(f"  {'scene':40s} {'teapot s':>8s} {'tris':>7s} {'code':>8s} {'import torch':>12s} "
          f"{'import':>7s} {'load':>7s} {'load cpu':>8s} {'process':>8s}")
    rows = []
    for path in files:
        targets = {}
        for label, root in roots.items():
            targets[label] = path               # the baseline's own copy of a shipped file, where it has one
            if label == "baseline" and path.is_relative_to(_ROOT) and (root / path.relative_to(_ROOT)).is_file():
                targets[label] = root / path.relative_to(_ROOT)
        runs = {label: [] for label in roots}
        for _ in range(repeats):                # alternating, so that both see the same machine
            for label, root in roots.items():
                runs[label].append(_load_once(targets[label], root, threads or 0))
        for label, got in runs.items():
            row = {k: statistics.median(r[k] for r in got) for k in keys}
            row.update(scene=path.name, code=label, subdivisions=got[0]["subdivisions"],
                       triangles=got[0]["triangles"], threads=got[0]["threads"])
            rows.append(row)
            subdiv = ",".join(str(s) for s in row["subdivisions"]) or "-"
            print(f"  {path.name:40s} {subdiv:>8s} {row['triangles']:7d} {label:>8s} {row['torch_import_s']:12.3f} "
                  f"{row['import_s']:7.3f} {row['load_s']:7.3f} {row['load_cpu_s']:8.3f} {row['process_s']:8.3f}")
    this = [r for r in rows if r["code"] == "this"]
    worst = max(this, key=lambda r: r["load_s"])
    print(f"  seconds; 'import' includes 'import torch'. Slowest load: {worst['scene']} {worst['load_s']:.3f} s "
          f"(cpu {worst['load_cpu_s']:.3f} s); median load {statistics.median(r['load_s'] for r in this):.3f} s")
    return rows
