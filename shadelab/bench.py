"""Benchmarks that print, side by side in one run, what each stage costs.

``shadelab bench raster``: on the teapot scene of ``configs/bench/raster_teapot.yaml``, for 256², 512²
and 1024²: the visibility pass (pyrender/OSMesa), the float64 edge resolution and barycentrics, the
derivation time of every G-buffer channel, and Embree casting the same primary rays. Each figure is
the median of ``repeats`` runs after a warm-up, with a fixed thread count that is printed.
Benchmarks report; no test asserts a time.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

__all__ = ["bench_raster", "median_time"]

_ROOT = Path(__file__).resolve().parent.parent


def median_time(fn: Callable[[], object], repeats: int = 5, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_raster(sizes=(256, 512, 1024), repeats: int = 5, scene_path: str | None = None,
                 threads: int | None = None) -> list[dict]:
    """Measure and print the raster stages; returns one dict of seconds per size."""
    from . import _gl
    from .raster import CHANNELS, _SceneArrays, _assemble, _near_far, _resolve_edges
    from .rays import RayScene
    from .scene import load_scene

    if threads:
        torch.set_num_threads(threads)
    path = scene_path or str(_ROOT / "configs" / "bench" / "raster_teapot.yaml")
    scene = load_scene(path)
    meshes = [(o.mesh.vertices.numpy(), o.mesh.faces.numpy()) for o in scene.objects]
    poses = [c.world_from_camera().numpy() for c in scene.cameras]
    yfovs = [float(np.radians(c.fov_deg)) for c in scene.cameras]
    arrays = _SceneArrays.of(scene)
    _ = arrays.vertex_faces
    t0 = time.perf_counter()
    rays = RayScene([o.mesh for o in scene.objects])
    build = time.perf_counter() - t0
    ntri = sum(o.mesh.num_faces for o in scene.objects)
    print(f"raster benchmark: {Path(path).name}, {ntri} triangles, {scene.num_cameras} camera(s), "
          f"torch threads {torch.get_num_threads()}, median of {repeats} after a warm-up "
          f"(Embree scene build {build * 1e3:.1f} ms)")
    rows = []
    for n in sizes:
        nf = _near_far(scene)
        gl = _gl.renderer()
        ids_holder = {}

        def visibility():
            ids_holder["ids"] = torch.from_numpy(gl.visibility(meshes, poses, yfovs, n, n, nf)) - 1

        t_vis = median_time(visibility, repeats)
        ids = ids_holder["ids"]
        origins = torch.stack([c.origin() for c in scene.cameras])
        dirs = torch.stack([c.ray_directions(n, n) for c in scene.cameras])
        t_dirs = median_time(lambda: torch.stack([c.ray_directions(n, n) for c in scene.cameras]), repeats)
        gid_holder = {}

        def resolve():
            gid_holder["gid"] = _resolve_edges(arrays, ids, origins, dirs)

        t_edges = median_time(resolve, repeats)
        gid = gid_holder["gid"]
        t_bary = median_time(lambda: _assemble(scene, n, n, gid, torch.float32, arrays), repeats)
        channel_t = {}
        for name in CHANNELS:
            def derive(name=name):
                gb = _assemble(scene, n, n, gid, torch.float32, arrays)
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
        for label, t in [("GL visibility pass (pyrender)", t_vis), ("pixel-centre rays", t_dirs),
                         ("float64 edge resolution", t_edges), ("float64 barycentrics", t_bary),
                         ("rasterize total", total)]:
            print(f"  {label:32s} {t * 1e3:9.2f} {pixels / t / 1e6:8.2f}")
        for name, t in channel_t.items():
            print(f"  {'channel ' + name + ' (with deps)':32s} {t * 1e3:9.2f} {pixels / t / 1e6:8.2f}")
        print(f"  {'Embree first hits (raw, float32)':32s} {t_embree_raw * 1e3:9.2f} {pixels / t_embree_raw / 1e6:8.2f}")
        print(f"  {'Embree + float64 hit refinement':32s} {t_embree * 1e3:9.2f} {pixels / t_embree / 1e6:8.2f}")
        print(f"  ratio rasterize / Embree raw: {total / t_embree_raw:.2f}")
    return rows
