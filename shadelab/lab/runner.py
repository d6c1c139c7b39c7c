"""The experiment runner: an experiment file in; results.csv, results.md, images and plots out.

Work is grouped by scene point: each G-buffer, reference and precompute is computed once and cached
(:mod:`shadelab.cache`; the G-buffer by the scene's geometry and cameras and the image size, the
reference by everything it depends on, a precompute by exactly the scene parts its technique
``reads``), and only the G-buffer channels the run's techniques ``need`` are ever derived. A technique
that cannot serve a scene gets a ``skipped`` row with its reason and costs nothing; a precompute that
no pending row needs is never run.

Timing (one at a time, whatever runs in parallel around it: timed sections hold a file lock in the
output folder, and run with the experiment's fixed ``timing.threads``, recorded in every row): a
precompute is timed once (a cache hit reports the time recorded by the run that computed it), and so
is a technique's reaction to its ``react_reads`` (a new environment: ``react_s``, cached by the
precompute's parts and those); shading
is the median of ``timing.repeats`` (>= 5 by default) runs after ``timing.warmup`` warm-up runs. Peak
memory is the largest resident-set growth seen while the technique precomputes and shades.

Where the time goes: every step of the run is clocked by phase (:data:`PHASES`: the workers' start-up,
loading the experiment, the support checks, the G-buffer, the reference, precomputes, reactions, shading
with its warm-up and repeats, waiting for the timing lock, metrics, images and error maps, row files, and
the tables, plots and report at the end), in wall seconds summed over workers; ``run.json`` keeps them
(``phases``) and ``shadelab run`` prints them. A cached step costs its cache lookup only.

Rows are written one file each (``rows/<key>.json``, atomically) as they complete, and results.csv,
results.md, the plots and the report (``index.html``, :mod:`shadelab.lab.report`) are assembled from them
at the end, and also when the run is interrupted (Ctrl-C, SIGTERM); ``resume=True`` finishes an
interrupted run without redoing or duplicating rows. ``run.json`` records the experiment, the machine
(cores, CPU, torch version, thread counts), the dates, the planned rows and the run's status
(``running``, ``complete``, ``interrupted``); each scene point's ``images/{scene}_p{NNN}_reference.json``
its exposure (the reference's p99 luminance, the white point of all its PNGs). Executors: ``local``
(worker processes on this machine) and ``ray``.

Progress: one bar for the whole run, rows done of rows planned with the time left (it counts the row
files as they appear, whatever executor writes them); the reference's and the precomputes' bars sit
under it (``leave=False``): in this process tqdm places them on the next free line, and each local
worker process reserves the line below its number (:func:`_worker_init`).

results.md is for a person: scene points and technique parameters as short ``name=value`` pairs
(:func:`shadelab.lab.report.short_names`), numbers to three significant figures, the skipped rows
folded under the table, one line per reason. results.csv is the exact record.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import hashlib
import io
import json
import math
import os
import platform
import shutil
import statistics
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
import torch

from shadelab.cache import Cache, code_hash
from shadelab.errors import ConfigError
from shadelab.lab.experiment import Experiment, ScenePoint, TechniquePoint, load_experiment
from shadelab.lab.report import scene_point_names, short_params, skipped_lines, write_report
from shadelab.imageio import atomic_path, remove_stale_temporaries
from shadelab.scene import content_hash

__all__ = ["run_experiment", "RunResult", "COLUMNS", "MARKDOWN_COLUMNS", "PHASES", "row_key", "results_markdown",
           "phase_lines", "process_age"]

#: results.csv columns, in order (DESIGN.md's, then the lab's own).
COLUMNS = ("scene", "scene_params", "technique", "params", "rmse", "relmse", "mae", "max_abs", "bias",
           "psnr", "ssim", "flip", "ldr_flip", "ref_noise", "precompute_s", "shade_s", "peak_mem_mb",
           "status", "reason", "knob", "knob_value", "noise_dominated", "shade_mpix_s", "pixels",
           "width", "height", "cameras", "threads", "ref_spp", "precompute_cached", "image", "entry",
           "react_s", "react_cached")
MARKDOWN_COLUMNS = ("scene", "scene_params", "technique", "params", "relmse", "rmse", "flip", "ssim",
                    "ref_noise", "precompute_s", "react_s", "shade_s", "status", "reason")


@dataclass
class RunResult:
    out_dir: Path
    rows: list[dict]
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0
    #: Wall seconds by phase (:data:`PHASES`), summed over workers (run.json's ``phases``).
    phases: dict = field(default_factory=dict)
    workers: int = 1


def row_key(scene: str, scene_params: str, technique: str, params: str) -> str:
    return hashlib.sha256("\x00".join([scene, scene_params, technique, params]).encode()).hexdigest()[:24]


# ---------------------------------------------------------------------------------- helpers

#: The phases a run's time is reported in (run.json's ``phases``), in the order of a scene point's work.
PHASES = ("start", "load", "supports", "gbuffer", "reference", "precompute", "react", "shade", "lock_wait",
          "metrics", "images", "rows", "outputs", "report")


class _Phases:
    """Wall seconds by phase (:data:`PHASES`). ``with phases("shade"):`` clocks a block; time another
    phase claims inside it (:meth:`move`: the wait for the timing lock) is not counted twice."""

    def __init__(self):
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self._claimed: list[float] = []       # per open phase, the seconds inner phases took of it

    @contextlib.contextmanager
    def __call__(self, name: str):
        self._claimed.append(0.0)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - t0
            self.seconds[name] += elapsed - self._claimed.pop()
            if self._claimed:
                self._claimed[-1] += elapsed

    def move(self, name: str, seconds: float) -> None:
        """Count ``seconds`` of the innermost open phase as ``name`` instead."""
        self.seconds[name] += seconds
        if self._claimed:
            self._claimed[-1] += seconds

    def add(self, other: dict) -> None:
        for k, v in other.items():
            self.seconds[k] = self.seconds.get(k, 0.0) + float(v)


class _TimingLock:
    """An exclusive file lock: timed work from all workers of a run happens one at a time. The wait for it
    goes to ``phases``' ``lock_wait``."""

    def __init__(self, path: Path, phases: _Phases | None = None):
        self.path = path
        self.phases = phases

    @contextlib.contextmanager
    def held(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a+") as f:
            t0 = time.perf_counter()
            fcntl.flock(f, fcntl.LOCK_EX)
            if self.phases is not None:
                self.phases.move("lock_wait", time.perf_counter() - t0)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def _output_lock(out_dir: Path):
    """One run at a time per output folder: a second run into it (which would delete the first's rows)
    is refused, naming the holder. The lock is the kernel's (flock): it ends with its process, however
    that process ends."""
    out_dir.mkdir(parents=True, exist_ok=True)
    f = open(out_dir / ".run.lock", "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "another process"
        f.close()
        raise ConfigError("--out", f"{holder} is running into {str(out_dir)!r}; wait for it to finish, or "
                                   "choose another output folder") from None
    f.seek(0)
    f.truncate()
    f.write(f"run pid {os.getpid()}\n")
    f.flush()
    try:
        yield
    finally:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


@contextlib.contextmanager
def _threads(n: int):
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except OSError:
        return 0.0


class _PeakMemory:
    """Largest resident-set growth (MB) over a block, sampled every millisecond by a thread."""

    def __enter__(self):
        self.base = _rss_mb()
        self.peak = self.base
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def _watch(self):
        while not self._stop.wait(0.001):
            self.peak = max(self.peak, _rss_mb())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, _rss_mb())

    @property
    def growth(self) -> float:
        return max(0.0, self.peak - self.base)


def _gbuffer(sp: ScenePoint, cache: Cache, channels: set[str]):
    from shadelab.raster.gbuffer import GBuffer
    from shadelab.raster.rasterize import rasterize
    from shadelab.raster.surface import SceneArrays

    inputs = {"geometry": sp.scene.part("geometry"), "materials": sp.scene.part("materials"),
              "cameras": sp.scene.part("cameras"), "size": [sp.width, sp.height]}
    code = code_hash("shadelab.raster.rasterize")
    hit = cache.get("gbuffer", inputs, code)
    if hit is not None:
        gb = GBuffer.assemble(sp.scene, sp.width, sp.height, hit["gid"], torch.float32, SceneArrays.of(sp.scene))
    else:
        gb = rasterize(sp.scene, sp.width, sp.height)
        gid = torch.where(gb.mask, SceneArrays.of(sp.scene).face_offsets[gb.instance_id.clamp_min(0)] + gb.triangle_id, -1)
        cache.put("gbuffer", inputs, {"gid": gid}, code)
    for name in sorted(channels):
        gb.channel(name)                 # derive what the techniques need, once, outside their timing
    return gb


def _timed_step(kind: str, tp: TechniquePoint, inputs: dict, step, cache: Cache, lock: _TimingLock, threads: int):
    """One cached, timed step of a technique (``kind``: ``precompute`` or ``react``): the cache entry of
    ``inputs`` and the technique's code if there is one, else ``step()`` run under the timing lock and
    kept: ``(state, seconds, cached)`` (a hit reports the time recorded by the run that computed it)."""
    code = code_hash(type(tp.instance).__module__)      # its own file and what it imports, no other technique
    hit = cache.get(kind, inputs, code)
    if hit is not None:
        return hit["state"], float(hit["seconds"]), True
    with lock.held(), _threads(threads):
        t0 = time.perf_counter()
        state = step()
        seconds = time.perf_counter() - t0
    cache.put(kind, inputs, {"state": state, "seconds": seconds}, code)
    return state, seconds, False


def _precompute(tp: TechniquePoint, scene, gb, cache: Cache, lock: _TimingLock, threads: int):
    """The precompute (``gb``: the run's G-buffer, which only a view-bound precompute reads)."""
    return _timed_step("precompute", tp, tp.instance.precompute_inputs(scene, gb),
                       lambda: tp.instance.precompute_for(scene, gb), cache, lock, threads)


def _react(tp: TechniquePoint, scene, gb, state: dict, cache: Cache, lock: _TimingLock, threads: int):
    """The reaction to the parts in ``react_reads`` (the environment), cached and timed apart from the
    precompute; ``("", "")`` for a technique without one."""
    if not type(tp.instance).react_reads:
        return state, "", ""
    return _timed_step("react", tp, tp.instance.react_inputs(scene, gb), lambda: tp.instance.react(scene, state),
                       cache, lock, threads)


#: Metrics computed one by one when a row's scores fail together, so that the one that failed (a
#: library's refusal) empties its own cell only.
_DISPLAY_METRICS = ("psnr", "ssim", "flip", "ldr_flip")


def _scores(M, img, ref, mask, metrics: tuple[str, ...]) -> tuple[dict, list[str]]:
    """The row's metrics: the moments (relMSE and its kin) together, each display metric apart; a display
    metric that raises leaves its cell empty and its reason in the list (the row stays ``ok``)."""
    wanted = tuple(dict.fromkeys(metrics + ("relmse", "ref_noise", "noise_dominated")))
    errors = []
    try:                                        # the common case: every metric in one pass
        scores = M.compare(img, ref.radiance, mask, ref.variance, metrics=wanted)
    except Exception:                           # then one by one, to know which failed
        scores = M.compare(img, ref.radiance, mask, ref.variance,
                           metrics=[m for m in wanted if m not in _DISPLAY_METRICS])
        for name in (m for m in wanted if m in _DISPLAY_METRICS):
            try:
                scores.update(M.compare(img, ref.radiance, mask, ref.variance, metrics=[name]))
            except Exception as exc:
                errors.append(f"{name} failed: {type(exc).__name__}: {exc}"[:200])
    for name, value in scores.items():          # an infinite or NaN score is not a score
        if isinstance(value, float) and not math.isfinite(value) and name != "psnr":
            errors.append(f"{name} is {value}")
            scores[name] = ""
    return scores, errors


def _shade_timed(tp: TechniquePoint, gb, scene, state, lock: _TimingLock, timing: dict):
    with lock.held(), _threads(int(timing["threads"])):
        img = None
        for _ in range(int(timing["warmup"])):
            img = tp.instance.shade(gb, scene, state)
        times = []
        for _ in range(int(timing["repeats"])):
            t0 = time.perf_counter()
            img = tp.instance.shade(gb, scene, state)
            times.append(time.perf_counter() - t0)
    return img, statistics.median(times)


def _base_row(exp: Experiment, sp: ScenePoint, tp: TechniquePoint) -> dict:
    cls = type(tp.instance)
    return {"scene": sp.name, "scene_params": sp.params_json, "technique": tp.key, "params": tp.params_json,
            "knob": cls.knob or "", "knob_value": tp.knob_value if tp.knob_value is not None else "",
            "entry": tp.entry,
            "width": sp.width, "height": sp.height, "cameras": sp.scene.num_cameras,
            "threads": int(exp.timing["threads"]), "ref_spp": int(exp.reference["spp"]),
            "order": [sp.index, tp.index], "inputs": _row_inputs(exp, sp, tp)}


def _row_inputs(exp: Experiment, sp: ScenePoint, tp: TechniquePoint) -> str:
    """The digest of everything a row's values depend on beyond its key (the scene's full spec with its
    files' contents, the image size, the reference's and the timing's settings, the metrics): a resumed
    run keeps a row only if this is unchanged."""
    return content_hash({"scene": sp.scene.spec, "size": [sp.width, sp.height], "reference": exp.reference,
                         "timing": exp.timing, "metrics": list(exp.metrics), "images": exp.images,
                         "technique": tp.key, "params": tp.params_json})


def _kept_row(path: Path, inputs: str) -> bool:
    """Whether the row file at ``path`` is a finished row of these inputs (a resume keeps it)."""
    if not path.is_file():
        return False
    try:
        return json.loads(path.read_text()).get("inputs") == inputs
    except (OSError, ValueError):
        return False


def _write_row(rows_dir: Path, row: dict) -> None:
    key = row_key(row["scene"], row["scene_params"], row["technique"], row["params"])
    with atomic_path(rows_dir / f"{key}.json") as tmp:
        tmp.write_text(json.dumps(row, sort_keys=True))


def _image_stem(sp: ScenePoint, tp: TechniquePoint | None) -> str:
    base = f"{sp.name}_p{sp.index:03d}"
    return base + ("_reference" if tp is None else f"_{tp.key}_t{tp.index:03d}")


def _write_exposure(exp: Experiment, sp: ScenePoint, p99: float) -> None:
    """The scene point's exposure beside its reference images (the report states it)."""
    doc = {"scene": sp.name, "scene_params": sp.params_json, "p99": p99, "width": sp.width, "height": sp.height,
           "cameras": sp.scene.num_cameras,
           "tonemap": "sRGB(clip(x / p99, 0, 1)), p99: the reference's 99th-percentile Rec. 709 luminance"}
    with atomic_path(exp.out_dir / "images" / f"{_image_stem(sp, None)}.json") as tmp:
        tmp.write_text(json.dumps(doc, sort_keys=True))


def _run_scene_point(exp: Experiment, sp: ScenePoint, resume: bool, progress: bool = False) -> dict:
    """Every pending row of one scene point; returns the row counts, cache statistics and the phases'
    seconds. ``progress``: show the reference's bar (under the run's)."""
    cache, phases = Cache(), _Phases()
    stats = _scene_point_rows(exp, sp, resume, progress, cache, phases)
    stats.update({"cache_hits": cache.hits, "cache_misses": cache.misses, "phases": phases.seconds})
    return stats


def _scene_point_rows(exp: Experiment, sp: ScenePoint, resume: bool, progress: bool, cache: Cache,
                      phases: _Phases) -> dict:
    """The rows of :func:`_run_scene_point`, each step clocked into ``phases``."""
    import metrics as M

    from shadelab.reference.renderer import render_reference

    rows_dir = exp.out_dir / "rows"
    lock = _TimingLock(exp.out_dir / ".timing.lock", phases)
    pending = []
    for tp in exp.technique_points:
        if not tp.applies_to(sp.name):
            continue
        key = row_key(sp.name, sp.params_json, tp.key, tp.params_json)
        if resume and _kept_row(rows_dir / f"{key}.json", _row_inputs(exp, sp, tp)):
            continue
        pending.append(tp)
    stats = {"rows": 0, "skipped": 0, "failed": 0}
    if not pending:
        return stats
    scene = sp.scene
    runnable = []
    for tp in pending:
        with phases("supports"):
            reason = tp.instance.supports(scene)
        if reason:
            _write_row(rows_dir, {**_base_row(exp, sp, tp), "status": "skipped", "reason": reason})
            stats["skipped"] += 1
        else:
            runnable.append(tp)
    if runnable:
        channels = set().union(*(type(tp.instance).needs for tp in runnable))
        with phases("gbuffer"):
            gb = _gbuffer(sp, cache, channels)
        if not bool(gb.mask.any()):           # nothing to shade or score: every row says why
            why = (f"no camera sees an object (cameras {', '.join(str(b) for b in range(gb.batch_size))} "
                   f"show only background at {sp.width}x{sp.height})")
            for tp in runnable:
                _write_row(rows_dir, {**_base_row(exp, sp, tp), "status": "skipped", "reason": why})
                stats["skipped"] += 1
            return stats
        with phases("reference"):
            ref = render_reference(scene, gb, spp=int(exp.reference["spp"]), seed=int(exp.reference["seed"]),
                                   replicas=int(exp.reference["replicas"]), cache=cache, progress=progress)
            p99 = M.reference_p99(ref.radiance, gb.mask)
        if exp.images:
            with phases("images"):
                M.write_images(exp.out_dir / "images", _image_stem(sp, None), ref.radiance, p99)
                _write_exposure(exp, sp, p99)
        for tp in runnable:
            row = _base_row(exp, sp, tp)
            try:
                with _PeakMemory() as mem:
                    # the kernel (and a view-bound precompute) sees only the channels it declared
                    view = gb.restricted(type(tp.instance).needs)
                    with phases("precompute"):
                        state, pre_s, pre_cached = _precompute(tp, scene, view, cache, lock,
                                                               int(exp.timing["threads"]))
                    with phases("react"):
                        state, react_s, react_cached = _react(tp, scene, view, state, cache, lock,
                                                              int(exp.timing["threads"]))
                    with phases("shade"):
                        img, shade_s = _shade_timed(tp, view, scene, state, lock, exp.timing)
                img = img.float()
                if img.shape != ref.radiance.shape:
                    raise ValueError(f"shade returned {tuple(img.shape)}, expected {tuple(ref.radiance.shape)}")
                with phases("metrics"):
                    scores, metric_errors = _scores(M, img, ref, gb.mask, exp.metrics)
                pixels = int(gb.mask.sum())
                row.update({k: scores.get(k, "") for k in ("rmse", "relmse", "mae", "max_abs", "bias", "psnr",
                                                            "ssim", "flip", "ldr_flip", "ref_noise", "noise_dominated")})
                row.update({"precompute_s": pre_s, "precompute_cached": pre_cached, "shade_s": shade_s,
                            "react_s": react_s, "react_cached": react_cached,
                            "peak_mem_mb": round(mem.growth, 3), "pixels": pixels,
                            "shade_mpix_s": pixels / shade_s / 1e6 if shade_s > 0 else "",
                            "status": "ok", "reason": "; ".join(metric_errors)})
                if row["relmse"] == "":                 # the primary score is not finite: not a result
                    row["status"] = "failed"
                if exp.images:
                    stem = _image_stem(sp, tp)
                    with phases("images"):
                        M.write_images(exp.out_dir / "images", stem, img, p99)
                        M.write_error_maps(exp.out_dir / "images", stem, img, ref.radiance, gb.mask,
                                           kinds=("relmse", "abs"))
                    row["image"] = f"images/{stem}_cam0.png"
                stats["rows"] += 1
            except Exception as exc:  # a failing technique is a row, not the end of the run
                row.update({"status": "failed", "reason": f"{type(exc).__name__}: {exc}"[:500]})
                row["traceback"] = traceback.format_exc(limit=8)
                stats["failed"] += 1
            with phases("rows"):
                _write_row(rows_dir, row)
    return stats


def _die_with_parent() -> None:
    """Worker initializer: the kernel kills this worker when the run's main process dies, however it dies
    (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), so a killed run leaves no worker writing rows."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))       # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):                                          # not Linux: nothing to set
        return
    if os.getppid() == 1:                                                      # the parent died already
        os._exit(1)


#: The placeholder bars that hold a worker's lines above its own (kept alive for the process's life).
_RESERVED_LINES: list = []


def _worker_init(slots=None) -> None:
    """Local worker initializer: die with the parent (:func:`_die_with_parent`), and take the next worker
    number k from ``slots`` (a shared counter): the bars this worker opens (the reference's, the
    precomputes', which pass no ``position``) go on line k + 1, under the run's bar on line 0, instead
    of over it and each other. Lines 0..k are held by invisible placeholder bars (tqdm puts a bar without
    a position on the first free line)."""
    _die_with_parent()
    if slots is None:
        return
    with slots.get_lock():
        k = slots.value
        slots.value += 1
    from tqdm import tqdm
    _RESERVED_LINES.extend(tqdm(total=0, file=io.StringIO(), position=i, leave=False, mininterval=1e9)
                           for i in range(k + 1))


def _job(args: tuple) -> dict:
    """Worker entry: reload the experiment (validated again) and run one scene point.

    Untimed work in a worker uses its share of the cores (oversubscribed OpenMP threads spin against
    each other: two workers with two threads each on two cores ran the reference 30x slower)."""
    global _STARTED
    started = 0.0 if _STARTED else process_age()          # the worker's start-up, counted by its first job
    _STARTED = True
    source, base_dir, out_dir, index, resume, threads, progress = args
    torch.set_num_threads(threads)
    t0 = time.perf_counter()
    exp = load_experiment(source, out_dir=out_dir, base_dir=base_dir)
    loaded = time.perf_counter() - t0
    stats = _run_scene_point(exp, exp.scene_points[index], resume, progress)
    stats["phases"]["start"] += started
    stats["phases"]["load"] += loaded
    return stats


#: Whether this worker process has run a job (its start-up is counted once).
_STARTED = False


def process_age() -> float:
    """Seconds since this process started (Linux ``/proc``; 0 where it cannot be read)."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])     # field 22, starttime
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def _collect(exp: Experiment) -> list[dict]:
    rows = []
    wanted = {row_key(sp.name, sp.params_json, tp.key, tp.params_json)
              for sp in exp.scene_points for tp in exp.technique_points if tp.applies_to(sp.name)}
    for p in sorted((exp.out_dir / "rows").glob("*.json")):
        if p.stem in wanted:
            rows.append(json.loads(p.read_text()))
    rows.sort(key=lambda r: tuple(r["order"]))
    return rows


#: Columns results.md always keeps (the others are left out where every row leaves them empty).
_MARKDOWN_KEPT = ("scene", "technique", "relmse", "status")


def results_markdown(name: str, rows: list[dict]) -> str:
    """results.md: a heading, the counts, the table of the rows that ran (``ok`` and ``failed``) with
    scene points and parameters as short ``name=value`` pairs and numbers to three significant figures,
    then the skipped rows, one line per reason with their count and techniques."""
    import metrics as M

    names = scene_point_names(rows)
    shown = []
    for r in rows:
        if r.get("status") == "skipped":
            continue
        t = {c: r.get(c, "") for c in MARKDOWN_COLUMNS}
        t["scene_params"] = short_params(r.get("scene_params"), names.get(r.get("scene", ""), {}))
        t["params"] = short_params(r.get("params"))
        shown.append(t)
    counts = {s: sum(1 for r in rows if r.get("status") == s) for s in ("ok", "skipped", "failed")}
    md = f"# {name}\n\n{len(rows)} rows: {counts['ok']} ok, {counts['failed']} failed, {counts['skipped']} skipped.\n\n"
    if shown:
        cols = [c for c in MARKDOWN_COLUMNS if c in _MARKDOWN_KEPT or any(t.get(c) not in ("", None) for t in shown)]
        md += M.markdown_table(shown, cols, floatfmt=".3g")
    skips = skipped_lines(rows)
    if skips:
        md += "\nSkipped, one line per reason:\n\n"
        md += "".join(f"- {n} skipped ({techs}): {reason}\n" for reason, n, techs in skips)
    return md


def _write_outputs(exp: Experiment, rows: list[dict]) -> None:
    import metrics as M

    M.write_csv(rows, exp.out_dir / "results.csv", COLUMNS)
    with atomic_path(exp.out_dir / "results.md") as tmp:
        tmp.write_text(results_markdown(exp.name, rows))
    ok = [r for r in rows if r.get("status") == "ok"]
    names = scene_point_names(rows)
    for sp in exp.scene_points:
        mine = [r for r in ok if r["scene"] == sp.name and r["scene_params"] == sp.params_json]
        if mine:
            swept = short_params(sp.params, names.get(sp.name, {}))
            M.plot_time_vs_error(mine, exp.out_dir / f"pareto_{sp.name}_p{sp.index:03d}.png",
                                 scene=sp.name, knob_key="knob_value",
                                 title=f"{sp.name}" + (f" ({swept})" if swept else "") + ": time against error")


def _now() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def _machine(exp: Experiment, executor: str, workers: int) -> dict:
    cpu = ""
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    return {"cores": os.cpu_count(), "cpu": cpu or platform.processor(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads(), "timing_threads": int(exp.timing["threads"]),
            "workers": workers, "executor": executor, "python": platform.python_version(),
            "platform": platform.platform()}


def _write_run_json(exp: Experiment, meta: dict) -> None:
    with atomic_path(exp.out_dir / "run.json") as tmp:
        tmp.write_text(json.dumps(meta, indent=1, sort_keys=True))


def _planned(exp: Experiment, resume: bool) -> tuple[list[str], set[str]]:
    """The run's row keys in order, and those a resume keeps (finished rows of unchanged inputs)."""
    keys, kept = [], set()
    for sp in exp.scene_points:
        for tp in exp.technique_points:
            if tp.applies_to(sp.name):
                key = row_key(sp.name, sp.params_json, tp.key, tp.params_json)
                keys.append(key)
                if resume and _kept_row(exp.out_dir / "rows" / f"{key}.json", _row_inputs(exp, sp, tp)):
                    kept.add(key)
    return keys, kept


class _RowBar:
    """The run's one progress bar: rows done of rows planned, with the time left. A thread counts the row
    files that appeared (or were rewritten) since the start, so it sees the rows of every executor."""

    def __init__(self, name: str, rows_dir: Path, keys: list[str], kept: set[str], interval: float = 0.5):
        from tqdm import tqdm

        self.paths = [rows_dir / f"{k}.json" for k in keys if k not in kept]
        self.before = {p: self._stamp(p) for p in self.paths}
        self.kept = len(kept)
        self.bar = tqdm(total=len(keys), initial=len(kept), desc=name, unit="row", position=0, disable=None,
                        dynamic_ncols=True)
        self._stop = threading.Event()
        self._thread = None
        if not self.bar.disable:
            self._thread = threading.Thread(target=self._watch, args=(interval,), daemon=True)
            self._thread.start()

    @staticmethod
    def _stamp(p: Path):
        try:
            st = p.stat()
        except OSError:
            return None
        return st.st_ino, st.st_mtime_ns

    def refresh(self) -> None:
        done = self.kept + sum(1 for p in self.paths if (s := self._stamp(p)) is not None and s != self.before[p])
        if done > self.bar.n:
            self.bar.update(done - self.bar.n)

    def _watch(self, interval: float) -> None:
        while not self._stop.wait(interval):
            self.refresh()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self.refresh()
        self.bar.close()


def run_experiment(source: str | Path | dict, out_dir: str | Path | None = None, executor: str = "local",
                   resume: bool = False, workers: int | None = None, base_dir: str | Path | None = None,
                   progress: bool = True) -> RunResult:
    """Validate, then run an experiment; see the module docstring. Returns the rows and cache stats."""
    t0 = time.perf_counter()
    exp = load_experiment(source, out_dir=out_dir, base_dir=base_dir)
    loaded = time.perf_counter() - t0
    with _output_lock(exp.out_dir):
        rows_dir = exp.out_dir / "rows"
        for folder in (exp.out_dir, rows_dir, exp.out_dir / "images"):
            remove_stale_temporaries(folder)       # left by a run killed mid-write (we hold the folder)
        if not resume:
            for p in (rows_dir, exp.out_dir / "images"):
                if p.exists():
                    shutil.rmtree(p)
        rows_dir.mkdir(parents=True, exist_ok=True)
        n = len(exp.scene_points)
        if executor not in ("local", "ray"):
            raise ConfigError("executor", f"unknown executor {executor!r}; known: local, ray")
        workers = max(1, min(workers or (os.cpu_count() or 1), n))
        src = str(Path(source).resolve()) if isinstance(source, (str, Path)) else source
        base = None if isinstance(source, (str, Path)) else str(Path(base_dir or Path.cwd()).resolve())
        share = max(1, (os.cpu_count() or 1) // workers)
        bars = bool(progress) and executor == "local"
        args = [(src, base, str(exp.out_dir), i, resume, share if executor == "local" else 1, bars) for i in range(n)]
        keys, kept = _planned(exp, resume)
        meta = {"experiment": exp.name, "source": str(source) if isinstance(source, (str, Path)) else None,
                "started": _now(), "status": "running", "planned": len(keys), "planned_keys": keys,
                "kept_rows": len(kept), "columns": list(COLUMNS), "resume": bool(resume),
                "machine": _machine(exp, executor, workers),
                "scene_points": [{"index": sp.index, "scene": sp.name, "scene_params": sp.params_json}
                                 for sp in exp.scene_points],
                "loaded_s": loaded}
        _write_run_json(exp, meta)
        stats: list[dict] = []
        bar = _RowBar(exp.name, rows_dir, keys, kept) if progress else None
        try:
            if executor == "local" and workers == 1:
                for sp in exp.scene_points:
                    stats.append(_run_scene_point(exp, sp, resume, bars))
            elif executor == "local":
                import concurrent.futures as cf
                import multiprocessing as mp
                ctx = mp.get_context("spawn")
                with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                            initargs=(ctx.Value("i", 0),)) as pool:
                    for res in pool.map(_job, args):
                        stats.append(res)
            else:
                from shadelab.lab import ray_executor
                for res in ray_executor.run(_job, args, workers):
                    stats.append(res)
        except KeyboardInterrupt:
            # the rows finished so far become the tables, the plots and the report (best effort: the
            # interruption, not a failure while finalising, is what the caller hears about)
            if bar is not None:
                bar.close()
                bar = None
            with contextlib.suppress(Exception):
                _finish(exp, meta, stats, "interrupted", t0)
            raise
        finally:
            if bar is not None:
                bar.close()
        rows = _finish(exp, meta, stats, "complete", t0)
        total = {k: sum(s.get(k, 0) for s in stats) for k in ("rows", "skipped", "failed", "cache_hits", "cache_misses")}
        return RunResult(exp.out_dir, rows, total, time.perf_counter() - t0, dict(meta["phases"]), workers)


def phase_lines(phases: dict, seconds: float, workers: int = 1) -> list[str]:
    """Where a run's time went, a line a phase (those over 0.05 s, in :data:`PHASES`' order): its seconds and
    share of their sum; with several workers the sum is worker-seconds, more than the run's wall time."""
    total = sum(phases.values()) or 1.0
    lines = [f"where the time went ({'worker-' if workers > 1 else ''}seconds; the run took {seconds:.1f} s wall"
             + (f" on {workers} workers)" if workers > 1 else ")")]
    for name in PHASES:
        v = float(phases.get(name, 0.0))
        if v >= 0.05:
            lines.append(f"  {name:<11s}{v:9.1f} s  {100 * v / total:5.1f} %")
    return lines


def _finish(exp: Experiment, meta: dict, stats: list[dict], status: str, t0: float) -> list[dict]:
    """results.csv, results.md, the plots, run.json with the run's end and its phases, and the report;
    returns the rows."""
    phases = _Phases()
    phases.add({"load": meta.get("loaded_s", 0.0)})
    for s in stats:
        phases.add(s.get("phases", {}))
    with phases("outputs"):
        rows = _collect(exp)
        _write_outputs(exp, rows)
    t_report = time.perf_counter()
    meta.update({"status": status, "finished": _now(), "seconds": round(t_report - t0, 3),
                 "stats": {k: sum(s.get(k, 0) for s in stats)
                           for k in ("rows", "skipped", "failed", "cache_hits", "cache_misses")},
                 "phases": {k: round(v, 3) for k, v in phases.seconds.items()}})
    _write_run_json(exp, meta)
    write_report(exp.out_dir)
    # the report's own time joins the phases afterwards; "seconds" stays what the page says, so that
    # regenerating the page from run.json (``shadelab report``) gives the same page
    meta["phases"]["report"] = round(time.perf_counter() - t_report, 3)
    _write_run_json(exp, meta)
    return rows
