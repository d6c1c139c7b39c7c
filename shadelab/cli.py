"""The ``shadelab`` command line.

    shadelab gbuffers FILE... [--out DIR] [--size W H]   rasterise scenes, write G-buffer pictures
    shadelab bench raster [--sizes 256 512 1024]        raster stage timings beside Embree's

A FILE is a scene file, or an experiment file whose ``scenes`` and ``resolution`` are used.
Errors in input files print one line naming the file and the field, and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ConfigError

__all__ = ["main"]


def _scenes_of(path: Path) -> tuple[list[tuple[str, object]], tuple[int, int] | None]:
    """(name, scene) pairs of a scene file or of an experiment file's ``scenes``, and its resolution."""
    from .scene import load_scene, read_yaml
    from .schema import Ctx, Integer, Vector

    doc = read_yaml(path)
    if isinstance(doc, dict) and "scenes" in doc and "objects" not in doc:
        ctx = Ctx("", str(path), path.resolve().parent)
        res = None
        if "resolution" in doc:
            res = tuple(int(x) for x in Vector(2, Integer(ge=1)).check(doc["resolution"], ctx.key("resolution")))
        if not isinstance(doc["scenes"], dict) or not doc["scenes"]:
            raise ConfigError("scenes", "expected a mapping of scene names to scene files or scenes", str(path))
        out = []
        for name, entry in doc["scenes"].items():
            if isinstance(entry, str):
                out.append((name, load_scene(path.resolve().parent / entry)))
            else:
                out.append((name, load_scene(entry, base_dir=path.resolve().parent, source=str(path),
                                             field_prefix=f"scenes.{name}")))
        return out, res
    return [(path.stem, load_scene(path))], None


def _cmd_gbuffers(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .raster import rasterize
    from .visualize import write_gbuffer_images

    out = Path(args.out)
    jobs = []
    for f in args.files:
        scenes, res = _scenes_of(Path(f))
        size = tuple(args.size) if args.size else (res or (256, 256))
        jobs += [(name, scene, size) for name, scene in scenes]
    written = []
    for name, scene, (w, h) in tqdm(jobs, desc="rasterising", unit="scene", disable=None):
        gb = rasterize(scene, w, h)
        written += write_gbuffer_images(gb, out, name)
        cover = gb.mask.float().mean().item()
        tqdm.write(f"{name}: {scene.num_cameras} camera(s) at {w}x{h}, "
                   f"{sum(o.mesh.num_faces for o in scene.objects)} triangles, {cover:.1%} foreground")
    sheets = [p for p in written if p.name.endswith("_sheet.png")]
    print(f"wrote {len(written)} images to {out}/ (contact sheets: {', '.join(p.name for p in sheets)})")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from . import bench

    if args.what == "raster":
        bench.bench_raster(sizes=tuple(args.sizes), repeats=args.repeats, scene_path=args.scene,
                           threads=args.threads)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shadelab", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    g = sub.add_parser("gbuffers", help="rasterise scenes and write G-buffer pictures")
    g.add_argument("files", nargs="+", help="scene or experiment YAML files")
    g.add_argument("--out", default="runs/gbuffers", help="output folder (default runs/gbuffers)")
    g.add_argument("--size", nargs=2, type=int, metavar=("W", "H"), help="image size (default: the file's)")
    g.set_defaults(func=_cmd_gbuffers)
    b = sub.add_parser("bench", help="benchmarks, measured side by side in one run")
    b.add_argument("what", choices=["raster"])
    b.add_argument("--sizes", nargs="+", type=int, default=[256, 512, 1024])
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--scene", default=None, help="scene file (default configs/bench/raster_teapot.yaml)")
    b.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    b.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"shadelab: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
