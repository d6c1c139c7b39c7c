"""The ``shadelab`` command line.

    shadelab run EXPERIMENT [--out DIR] [--executor local|ray] [--resume] [--workers N]
    shadelab techniques                                 the registry, with Figure 11 capabilities
    shadelab check RESULTS --baseline CSV               the CI gate: relMSE against recorded baselines
    shadelab gbuffers FILE... [--out DIR] [--size W H]   rasterise scenes, write G-buffer pictures
    shadelab bench raster|reference|kernels|memory|load   stage timings and memory, measured side by side
    shadelab report DIR                                 (re)write a run folder's index.html
    shadelab figure11 [--out DIR] [--size WxH] [--spp N] [--compact]   Figure 11 by measurement
    shadelab claims [--out DIR] [--compact] [--scripts NAME...]   the survey's claims, measured: one table

A FILE is a scene file, or an experiment file whose ``scenes`` and ``resolution`` are used.
Errors in input files print one line naming the file and the field, and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shadelab.errors import ConfigError

__all__ = ["main"]


def _scenes_of(path: Path) -> tuple[list[tuple[str, object]], tuple[int, int] | None]:
    """(name, scene) pairs of a scene file or of an experiment file's ``scenes``, and its resolution."""
    from shadelab.scene import load_scene, read_yaml
    from shadelab.schema import Ctx, Integer, Vector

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

    from shadelab.raster.rasterize import rasterize
    from shadelab.lab.visualize import write_gbuffer_images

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


def _cmd_run(args: argparse.Namespace) -> int:
    from shadelab.lab.report import REPORT_NAME
    from shadelab.lab.runner import phase_lines, process_age, results_markdown, run_experiment

    started = process_age()                     # this command's start-up: Python, torch, the CLI's imports
    result = run_experiment(args.experiment, out_dir=args.out, executor=args.executor, resume=args.resume,
                            workers=args.workers)
    md = result.out_dir / "results.md"
    print(md.read_text() if md.is_file() else results_markdown(result.out_dir.name, result.rows))
    s = result.stats
    written = [p for p in ("results.csv", "results.md", "run.json") if (result.out_dir / p).is_file()]
    if (result.out_dir / "images").is_dir():
        written.append("images/")
    if any(result.out_dir.glob("pareto_*.png")):
        written.append("pareto_*.png")
    print(f"{len(result.rows)} rows ({s['rows']} computed now, {s['skipped']} skipped, {s['failed']} failed) "
          f"in {result.seconds:.1f} s; cache {s['cache_hits']} hits, {s['cache_misses']} misses; "
          f"written to {result.out_dir}/ ({', '.join(written)})")
    print("\n".join(phase_lines(result.phases, result.seconds, result.workers)))
    print(f"  (and {started:.1f} s before the run: this command's start-up)")
    print(f"report: {result.out_dir / REPORT_NAME}")
    return 1 if s["failed"] else 0


def _cmd_report(args: argparse.Namespace) -> int:
    from shadelab.lab.report import is_run_folder, write_report

    if not is_run_folder(args.dir):
        print(f"shadelab: error: {args.dir}: not a run folder (no results.csv or run.json in it)", file=sys.stderr)
        return 2
    print(write_report(args.dir))
    return 0


def _cmd_figure11(args: argparse.Namespace) -> int:
    from shadelab.lab import figure11 as F

    size = F.parse_size(args.size) if args.size else (F.COMPACT["size"] if args.compact else (96, 72))
    spp = args.spp if args.spp is not None else (F.COMPACT["spp"] if args.compact else 256)
    try:
        result = F.run_figure11(args.out, size=size, spp=spp, techniques=args.techniques, columns=args.columns,
                                catalogue=args.catalogue, resume=not args.fresh, workers=args.workers,
                                compact=args.compact)
    except KeyboardInterrupt:
        print(f"shadelab: interrupted; the finished cells are in {args.out}/figure11.md (rerun to resume)",
              file=sys.stderr)
        raise
    print((result.out_dir / "figure11.md").read_text())
    print(F.summary(result))
    return 0


def _cmd_claims(args: argparse.Namespace) -> int:
    from shadelab.lab import claims as C

    timings: dict = {}
    names = list(args.scripts or C.SCRIPTS)
    mode = "compact" if args.compact else "full"

    def notes(done: int) -> str:
        state = "" if done == len(names) else f" (partial: {done} of {len(names)} scripts done)"
        return (f"Mode: {mode}{state}; {sum(timings.values()):.0f} s in all (" +
                ", ".join(f"{k.removeprefix('repro_')} {v:.0f} s" for k, v in timings.items()) + ").\n\n" +
                C.unmeasured_markdown())

    def partial(name, rows):                           # an interrupted run leaves the rows finished so far
        C.write_claims(rows, args.out, notes=notes(len(timings)))

    rows = C.run_claims(compact=args.compact, scripts=names, timings=timings, on_script=partial)
    md, cs = C.write_claims(rows, args.out, notes=notes(len(names)))
    print(md.read_text())
    print(f"written to {md} and {cs}")
    return 1 if any(r.verdict == C.FAILED for r in rows) else 0


def _cmd_techniques(args: argparse.Namespace) -> int:
    from techniques.registry import FIGURE11, list_techniques

    table = list_techniques()
    short = {c: c.replace("certain_", "c.").replace("_", " ")[:12] for c in FIGURE11}
    wk = max([len("key")] + [len(k) for k in table])
    ws = max([len("survey")] + [len(info["survey"]) for info in table.values()])
    print(f"{'key':{wk}s} {'survey':{ws}s} " + " ".join(f"{short[c]:>12s}" for c in FIGURE11) + "  knob")
    for key, info in table.items():
        marks = " ".join(f"{'x' if c in info['capabilities'] else '.':>12s}" for c in FIGURE11)
        print(f"{key:{wk}s} {info['survey']:{ws}s} {marks}  {info['knob'] or '-'}")
    print(f"\n{len(table)} techniques")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from shadelab.lab.ci_check import check_against_baseline

    ok, report = check_against_baseline(args.results, args.baseline, update=args.update)
    print(report)
    return 0 if ok else 1


def _cmd_bench(args: argparse.Namespace) -> int:
    from shadelab.lab import bench

    if args.what == "raster":
        bench.bench_raster(sizes=tuple(args.sizes), repeats=args.repeats, scene_path=args.scene,
                           threads=args.threads, out=args.out)
    elif args.what == "reference":
        bench.bench_reference(scene_path=args.scene, threads=args.threads)
    elif args.what == "kernels":
        rows = bench.bench_kernels(sizes=tuple(args.sizes), repeats=args.repeats, scene_path=args.scene,
                                   threads=args.threads, keys=args.techniques, out=args.out, compile=args.compile)
        return 1 if any(r["status"] == "failed" for r in rows) else 0
    elif args.what == "memory":
        rows = bench.bench_memory(size=max(args.sizes) if args.sizes_given else 1024, cameras=args.batch,
                                  keys=args.techniques, out=args.out, threads=args.threads)
        return 1 if any(r["status"] == "failed" for r in rows) else 0
    elif args.what == "load":
        bench.bench_load(paths=[args.scene] if args.scene else None, repeats=args.repeats, threads=args.threads,
                         baseline=args.baseline)
    return 0


class _Sizes(argparse.Action):
    """``--sizes``, remembering that it was given (``bench memory`` defaults to 1024 alone)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace.sizes_given = True


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shadelab", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run an experiment file: results.csv, results.md, images, plots")
    r.add_argument("experiment", help="experiment YAML file")
    r.add_argument("--out", default=None, help="output folder (default: the file's output.dir or runs/<name>)")
    r.add_argument("--executor", choices=["local", "ray"], default="local")
    r.add_argument("--resume", action="store_true", help="finish an interrupted run (rows already written are kept)")
    r.add_argument("--workers", type=int, default=None, help="parallel scene points (default: cores)")
    r.set_defaults(func=_cmd_run)
    t = sub.add_parser("techniques", help="list the registered techniques and their Figure 11 capabilities")
    t.set_defaults(func=_cmd_techniques)
    c = sub.add_parser("check", help="compare a results.csv with recorded baselines (the CI gate)")
    c.add_argument("results")
    c.add_argument("--baseline", required=True)
    c.add_argument("--update", action="store_true", help="rewrite the baseline from these results (on purpose only)")
    c.set_defaults(func=_cmd_check)
    g = sub.add_parser("gbuffers", help="rasterise scenes and write G-buffer pictures")
    g.add_argument("files", nargs="+", help="scene or experiment YAML files")
    g.add_argument("--out", default="runs/gbuffers", help="output folder (default runs/gbuffers)")
    g.add_argument("--size", nargs=2, type=int, metavar=("W", "H"), help="image size (default: the file's)")
    g.set_defaults(func=_cmd_gbuffers)
    b = sub.add_parser("bench", help="benchmarks, measured side by side in one run")
    b.add_argument("what", choices=["raster", "reference", "kernels", "memory", "load"])
    b.add_argument("--sizes", nargs="+", type=int, default=[256, 512, 1024], action=_Sizes,
                   help="square image sizes (default 256 512 1024; memory: the largest given, default 1024)")
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--scene", default=None, help="scene file (default: raster configs/bench/raster_teapot.yaml; "
                                                 "kernels each technique's bench scene, "
                                                 "configs/bench/kernels/catalogue.yaml)")
    b.add_argument("--out", default=None, metavar="DIR",
                   help="kernels: DIR/kernels.csv; raster: DIR/raster.csv; memory: DIR/memory.csv")
    b.add_argument("--techniques", nargs="+", default=None, metavar="KEY",
                   help="kernels, memory: a subset of the registered techniques (default: all)")
    b.add_argument("--batch", type=int, default=4, help="memory: cameras in the G-buffer (default 4)")
    b.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    b.add_argument("--compile", action="store_true",
                   help="kernels: the fused kernels through torch.compile (SHADELAB_COMPILE=1), after measuring "
                        "the cold compile and the warm start once")
    b.add_argument("--baseline", default=None, metavar="DIR",
                   help="load: another checkout of the project, timed beside this one (before/after)")
    b.set_defaults(func=_cmd_bench, sizes_given=False)
    f11 = sub.add_parser("figure11", help="the survey's Figure 11 by measurement: DIR/figure11.{md,csv,png}")
    f11.add_argument("--out", default="runs/figure11", help="output folder (default runs/figure11)")
    f11.add_argument("--size", default=None, help="probe image size WxH (default 96x72; --compact 48x36)")
    f11.add_argument("--spp", type=int, default=None, help="reference samples per pixel, a multiple of 8 "
                                                          "(default 256; --compact 32)")
    f11.add_argument("--compact", action="store_true", help="the small CI run (48x36, 32 spp, fewer probe versions per "
                                                                 "column)")
    f11.add_argument("--techniques", nargs="+", default=None, help="a subset of the registered techniques")
    f11.add_argument("--columns", nargs="+", default=None, help="a subset of the Figure 11 columns")
    f11.add_argument("--catalogue", default=None, help="TECHNIQUES.md (default: found beside the repository)")
    f11.add_argument("--fresh", action="store_true", help="recompute every row (caches still serve)")
    f11.add_argument("--workers", type=int, default=None, help="parallel probe scenes (default: cores)")
    f11.set_defaults(func=_cmd_figure11)
    cl = sub.add_parser("claims", help="the survey's claims, measured by scripts/repro_*.py: DIR/claims.{md,csv}")
    cl.add_argument("--out", default="runs/claims", help="output folder (default runs/claims)")
    cl.add_argument("--compact", action="store_true", help="small sizes (the CI run); default: the scripts' own")
    cl.add_argument("--scripts", nargs="+", default=None, metavar="NAME",
                    help="a subset of the claim scripts (repro_sh_irradiance ...)")
    cl.set_defaults(func=_cmd_claims)
    rp = sub.add_parser("report", help="(re)write a run folder's report, DIR/index.html")
    rp.add_argument("dir", metavar="DIR", help="a run's output folder (results.csv, images/, run.json)")
    rp.set_defaults(func=_cmd_report)
    return p


def _terminate(signum, frame) -> None:
    """SIGTERM stops a run as Ctrl-C does (rows finished so far stay; ``--resume`` completes it)."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    import signal

    args = _parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"shadelab: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = "; finish it with --resume" if args.func is _cmd_run else ""
        print(f"shadelab: interrupted{hint}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
