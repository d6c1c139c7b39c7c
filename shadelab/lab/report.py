"""A run's report: ``DIR/index.html``, one page that shows a run the way a researcher judges it.

The survey (Kautz, "Hardware Lighting and Shading", EG 2003 STAR) compares techniques by their
pictures first and their costs second (its Figures 1-10 put a technique's image beside the ground
truth); DESIGN.md's metrics ("results.csv" definitions: relMSE = mean (x-y)²/(y²+0.01), the tonemap
sRGB(clip(x / p99, 0, 1)) with the reference's p99) give the numbers. The page holds, from a finished or
interrupted run's folder:

- the experiment, the machine (cores, CPU, torch version, thread counts) and the dates (``run.json``);
- a summary: rows planned and done, computed now or kept from an earlier run, skipped rows grouped by
  reason, failed rows with their errors;
- per scene point: the reference beside each technique's image and its relMSE error map, one strip per
  technique (curve) ordered along its knob, the knob value and the scores under each picture, at the one
  exposure of that scene point (the reference's p99 luminance, the white point of every PNG of it),
  small renders enlarged by a whole factor without smoothing (CSS ``image-rendering: pixelated``); a
  click on a technique's picture flips it to the reference in place and back; then the time-against-
  error plot with the Pareto front (``pareto_*.png``);
- the whole results table, sortable by any column (a click on its head) and filterable by technique
  and scene, in a few lines of plain JavaScript inline in the page.

It works offline from ``file://``: no network, images by relative path. Test hooks (the browser test,
``tests/shadelab/lab/test_report.py``): after the page's ``load`` event, ``#report-status`` carries
``data-ready``, ``data-images`` (``<img>`` count), ``data-loaded`` (those with ``naturalWidth > 0``),
``data-broken`` (the others' sources) and ``data-sorted``; ``#report-errors`` holds every JavaScript error
(``window.onerror``, ``console.error``); the URL hash ``#sort=COL`` (``-COL``: descending),
``technique=KEY``, ``scene=NAME`` and ``flip=1`` (every technique picture flipped to the reference) are
applied at load.

Inputs read (each optional but results.csv or rows/ with run.json): ``results.csv``; ``run.json`` (written
by the runner at the start and the end of a run: experiment, machine, dates, planned rows, status;
without results.csv its ``planned_keys`` pick the finished rows from ``rows/``); ``images/`` (the
runner's names: ``{scene}_p{NNN}_reference_cam{b}.png``, ``{stem}_cam{b}.png``,
``{stem}_err-relmse_cam{b}.png``, and the sidecar ``{scene}_p{NNN}_reference.json`` with the
exposure); ``pareto_{scene}_p{NNN}.png``.
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from metrics.tables import format_cell
from shadelab.errors import ConfigError
from shadelab.imageio import atomic_path

__all__ = ["write_report", "is_run_folder", "short_names", "short_params", "format_number", "format_value",
           "skipped_lines", "REPORT_NAME"]

#: The report's file name inside the run folder.
REPORT_NAME = "index.html"

#: Table columns shown at first (the others appear with "every column").
_MAIN_COLUMNS = ("scene", "scene_params", "technique", "params", "knob_value", "relmse", "rmse", "flip", "ssim",
                 "psnr", "ref_noise", "precompute_s", "react_s", "shade_s", "peak_mem_mb", "status", "reason")
#: Scores under each picture: (column, label).
_CARD_SCORES = (("relmse", "relMSE"), ("flip", "FLIP"), ("ssim", "SSIM"), ("psnr", "PSNR"))
#: Display size target: a render narrower than this is enlarged by the whole factor that comes closest.
_TARGET_WIDTH = 256


# ------------------------------------------------------------------------------ text helpers

def format_number(value: Any, digits: int = 3) -> str:
    """A score as a person reads it: ``digits`` significant figures (``.3g``); ints whole; "" for empty."""
    if value is None or value == "":
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if isinstance(value, str) and re.fullmatch(r"[+-]?\d+", value.strip()):
        return value.strip()
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format(v, f".{digits}g")


def format_value(value: Any) -> str:
    """A parameter value as written in ``name=value``: ints whole, floats in the shortest form up to six
    significant figures (``0.05``, ``20``), lists in brackets, strings bare, nested mappings as JSON."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return format(value, ".6g")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


def short_names(paths: Iterable[str]) -> dict[str, str]:
    """The shortest dotted suffix of each path that no other path of ``paths`` ends in, never starting with
    a list index: ``scenes.a.objects.0.material.exponent`` -> ``exponent``; two ``...position`` paths ->
    ``lights.0.position`` and ``lights.1.position``."""
    split = {p: str(p).split(".") for p in set(paths)}
    out = {}
    for p, parts in split.items():
        k = 1
        while k < len(parts):
            suffix = parts[-k:]
            if not suffix[0].isdigit() and all(q[-k:] != suffix for o, q in split.items() if o != p):
                break
            k += 1
        out[p] = ".".join(parts[-k:])
    return out


def _as_dict(value: Any) -> dict:
    if isinstance(value, Mapping):
        return dict(value)
    if value in (None, ""):
        return {}
    try:
        parsed = json.loads(value)
    except (TypeError, ValueError):
        return {}
    return parsed if isinstance(parsed, dict) else {}


def short_params(value: Any, names: Mapping[str, str] | None = None) -> str:
    """``{"a.b.exponent": 20, "bias": 0.05}`` (a dict or its JSON) -> ``"exponent=20, bias=0.05"``, with
    ``names`` mapping each key to its short name (default: the key itself)."""
    d = _as_dict(value)
    names = names or {}
    return ", ".join(f"{names.get(k, k)}={format_value(v)}" for k, v in sorted(d.items(), key=lambda kv: kv[0]))


def scene_point_names(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, str]]:
    """``{scene: {dotted path: short name}}``: short names unique among the swept paths of each scene."""
    paths: dict[str, set[str]] = {}
    for r in rows:
        paths.setdefault(str(r.get("scene", "")), set()).update(_as_dict(r.get("scene_params")))
    return {scene: short_names(ps) for scene, ps in paths.items()}


def skipped_lines(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, int, str]]:
    """The skipped rows folded by reason: ``[(reason, count, "technique xN, ...")]`` in order of first
    appearance."""
    groups: dict[str, list[str]] = {}
    for r in rows:
        if r.get("status") == "skipped":
            groups.setdefault(str(r.get("reason", "")), []).append(str(r.get("technique", "")))
    out = []
    for reason, techs in groups.items():
        counts: dict[str, int] = {}
        for t in techs:
            counts[t] = counts.get(t, 0) + 1
        out.append((reason, len(techs), ", ".join(f"{t} x{n}" if n > 1 else t for t, n in counts.items())))
    return out


def _e(text: Any) -> str:
    return html.escape("" if text is None else str(text), quote=True)


# ------------------------------------------------------------------------------ reading a run folder

def is_run_folder(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a run: its ``results.csv`` or its ``run.json``."""
    d = Path(run_dir)
    return d.is_dir() and ((d / "results.csv").is_file() or (d / "run.json").is_file())


def _read_json(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _read_rows(d: Path, meta: dict) -> tuple[list[dict], list[str], str]:
    """(rows as text dicts, columns, where they came from)."""
    csv_path = d / "results.csv"
    if csv_path.is_file():
        with open(csv_path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            return rows, list(reader.fieldnames or []), "results.csv"
    keys = meta.get("planned_keys") or []
    rows = []
    for k in keys:
        doc = _read_json(d / "rows" / f"{k}.json")
        if doc:
            rows.append(doc)
    rows.sort(key=lambda r: tuple(r.get("order") or (0, 0)))
    cols = list(meta.get("columns") or dict.fromkeys(k for r in rows for k in r if k not in ("order", "inputs", "traceback")))
    # a row-file value as results.csv writes it (the report reads both alike)
    return [{c: format_cell(r.get(c)) for c in cols} for r in rows], cols, "rows/"


def _canon(sp: Any) -> str:
    return json.dumps(_as_dict(sp), sort_keys=True)


class _Point:
    """One scene point of the run: name, swept values, index (image names), rows."""

    def __init__(self, scene: str, params: str, index: int | None):
        self.scene, self.params, self.index = scene, params, index
        self.rows: list[dict] = []

    @property
    def stem(self) -> str | None:
        return None if self.index is None else f"{self.scene}_p{self.index:03d}"


def _points(rows: list[dict], meta: dict) -> list[_Point]:
    known = {(str(p.get("scene")), _canon(p.get("scene_params"))): int(p["index"])
             for p in meta.get("scene_points") or [] if "index" in p}
    points: dict[tuple[str, str], _Point] = {}
    for r in rows:
        key = (r.get("scene", ""), _canon(r.get("scene_params")))
        if key not in points:
            index = known.get(key)
            if index is None and r.get("image"):
                m = re.match(r"images/" + re.escape(key[0]) + r"_p(\d{3,})_", r["image"])
                index = int(m.group(1)) if m else None
            points[key] = _Point(key[0], r.get("scene_params", ""), index)
        points[key].rows.append(r)
    # the scene points that never got a row still name their images (an interrupted run)
    return sorted(points.values(), key=lambda p: (p.index if p.index is not None else 10 ** 9))


# ------------------------------------------------------------------------------ page parts

def _legend() -> str:
    """The relMSE error maps' colour scale: magma over log10 [1e-5, 1] (metrics.error_maps)."""
    try:
        import numpy as np

        from metrics.error_maps import ERROR_MAP_SCALES, apply_colormap
        scale, lo, hi = ERROR_MAP_SCALES["relmse"]
        s = np.linspace(0.0, 1.0, 9)
        e = 10.0 ** (math.log10(lo) + s * (math.log10(hi) - math.log10(lo)))
        cols = apply_colormap(e, scale, lo, hi)
        stops = ", ".join(f"rgb({int(round(c[0] * 255))},{int(round(c[1] * 255))},{int(round(c[2] * 255))})"
                          for c in cols)
        low, high = f"{lo:g}", f"{hi:g}"
    except Exception:                      # no matplotlib: the legend is words only
        stops, low, high = "#000, #fff", "1e-05", "1"
    return (f'<span class="legend">relMSE per pixel, (x-y)²/(y²+0.01), on a log scale from {low} '
            f'<span class="ramp" style="background: linear-gradient(to right, {stops})"></span> to {high}; '
            f'grey: the background</span>')


def _scale(width: int) -> int:
    return max(1, _TARGET_WIDTH // max(1, width)) if width < _TARGET_WIDTH else 1


def _int(value: Any, default: int = 0) -> int:
    try:
        return int(float(value))
    except (TypeError, ValueError):
        return default


def _img(d: Path, rel: str, w: int, h: int, alt: str, extra: str = "") -> str:
    """An ``<img>`` if the file exists, else a same-sized box saying it is missing (no broken image)."""
    if (d / rel).is_file():
        return f'<img class="px" src="{_e(rel)}" width="{w}" height="{h}" alt="{_e(alt)}"{extra}>'
    return f'<span class="missing" style="width:{w}px;height:{h}px">{_e(alt)}: not written</span>'


def _scores_line(r: Mapping[str, Any]) -> str:
    parts = [f"{label} {format_number(r.get(col))}" for col, label in _CARD_SCORES if r.get(col, "") != ""]
    shade = r.get("shade_s", "")
    if shade != "":
        parts.append(f"shade {format_number(float(shade) * 1e3)} ms")
    pre = r.get("precompute_s", "")
    if pre != "" and float(pre) > 0:
        cached = " (cached)" if r.get("precompute_cached") == "true" else ""
        parts.append(f"precompute {format_number(pre)} s{cached}")
    return " · ".join(parts)


def _knob_label(r: Mapping[str, Any]) -> str:
    knob = r.get("knob", "")
    if knob:
        value = r.get("knob_value", "")
        try:
            value = format_value(json.loads(value))
        except (TypeError, ValueError):
            pass
        return f"{knob}={value}"
    return ""


def _strips(d: Path, pt: _Point, cams: int, w: int, h: int, s: int, legend: str) -> str:
    """One strip per technique curve: the reference, then the technique along its knob."""
    from metrics.plots import curve_names, knob_order

    shown = [r for r in pt.rows if r.get("status") in ("ok", "failed")]
    if not shown:
        return ""
    names = curve_names(shown)
    curves: dict[str, list[dict]] = {}
    for r, n in zip(shown, names):
        curves.setdefault(n, []).append(r)
    W, H = w * s, h * s
    ref_imgs = [f"images/{pt.stem}_reference_cam{b}.png" for b in range(cams)] if pt.stem else []
    out = []
    for name, rows in curves.items():
        order, _ = knob_order(rows, knob_key="knob_value")
        cards = []
        ref_cells = "".join(_img(d, ref_imgs[b], W, H, f"reference, camera {b}") for b in range(cams)) if ref_imgs else ""
        key = (f'<div class="legendbox" style="width:{W * cams}px;min-height:{H}px">under each picture: its error '
               f'map. {legend}</div>')
        cards.append(f'<figure class="card ref"><div class="cams" style="grid-template-columns: repeat({cams}, auto)">'
                     f'{ref_cells}</div>{key}<figcaption><b>reference</b>, {_e(pt.rows[0].get("ref_spp", ""))} spp'
                     f'</figcaption></figure>')
        for i in order:
            r = rows[i]
            label = _knob_label(r)
            params = short_params(r.get("params"))
            if r.get("status") != "ok" or not r.get("image"):
                why = r.get("reason", "") if r.get("status") != "ok" else "images off"
                cards.append(f'<figure class="card failed" data-knob="{_e(r.get("knob_value", ""))}">'
                             f'<div class="why" style="width:{W * cams}px">{_e(r.get("status"))}: {_e(why)}</div>'
                             f'<figcaption><b>{_e(r.get("technique"))}</b> {_e(label)}</figcaption></figure>')
                continue
            base = r["image"][:-len("_cam0.png")] if r["image"].endswith("_cam0.png") else r["image"].rsplit(".", 1)[0]
            cells = []
            for b in range(cams):
                rel = f"{base}_cam{b}.png"
                extra = ""
                if ref_imgs and (d / ref_imgs[b]).is_file():
                    extra = (f' data-flip="1" data-own="{_e(rel)}" data-ref="{_e(ref_imgs[b])}"'
                             f' title="click: flip to the reference and back"')
                cells.append(_img(d, rel, W, H, f"{r.get('technique')} {label}, camera {b}", extra))
            errs = [_img(d, f"{base}_err-relmse_cam{b}.png", W, H, f"relMSE map, camera {b}") for b in range(cams)]
            flip_note = '<br><span class="showing">click the picture: the reference</span>' if ref_imgs else ""
            cards.append(f'<figure class="card" data-knob="{_e(r.get("knob_value", ""))}">'
                         f'<div class="cams" style="grid-template-columns: repeat({cams}, auto)">'
                         f'{"".join(cells)}{"".join(errs)}</div>'
                         f'<figcaption><b>{_e(r.get("technique"))}</b> {_e(label)}'
                         + (f'<br><span class="params">{_e(params)}</span>' if params else "")
                         + f'<br>{_e(_scores_line(r))}{flip_note}</figcaption></figure>')
        out.append(f'<div class="curve"><h3>{_e(name)}</h3><div class="strip">{"".join(cards)}</div></div>')
    return "".join(out)


def _summary(rows: list[dict], meta: dict, source: str) -> str:
    by = {s: [r for r in rows if r.get("status") == s] for s in ("ok", "skipped", "failed")}
    planned = meta.get("planned")
    status = meta.get("status", "")
    lines = []
    head = f"{len(rows)} rows"
    if planned is not None:
        head = f"{len(rows)} of {planned} planned rows"
    head += f": {len(by['ok'])} ok, {len(by['skipped'])} skipped, {len(by['failed'])} failed"
    if status and status != "complete":
        head += f" — the run is <b>{_e(status)}</b>"
        if status == "interrupted":
            head += " (finish it with <code>shadelab run EXPERIMENT --resume</code>)"
    lines.append(f"<p>{head} (read from {_e(source)}).</p>")
    stats = meta.get("stats") or {}
    if stats:
        kept = meta.get("kept_rows", 0)
        lines.append(f"<p>This run computed {int(stats.get('rows', 0))} rows (and skipped "
                     f"{int(stats.get('skipped', 0))}, failed {int(stats.get('failed', 0))}); "
                     f"{int(kept)} rows were kept from an earlier run (--resume). Cache: "
                     f"{int(stats.get('cache_hits', 0))} hits, {int(stats.get('cache_misses', 0))} misses.</p>")
    pre = sum(1 for r in by["ok"] if r.get("precompute_cached") == "true")
    react = sum(1 for r in by["ok"] if r.get("react_cached") == "true")
    if by["ok"]:
        lines.append(f"<p>{pre} of the {len(by['ok'])} ok rows took their precompute from the cache"
                     + (f", {react} their reaction" if react else "") + ".</p>")
    if by["skipped"]:
        items = "".join(f"<li>{n} skipped ({_e(techs)}): {_e(reason)}</li>" for reason, n, techs in skipped_lines(rows))
        lines.append(f"<p>Skipped, by reason:</p><ul>{items}</ul>")
    if by["failed"]:
        items = "".join(f"<li><b>{_e(r.get('technique'))}</b> on {_e(r.get('scene'))} "
                        f"{_e(short_params(r.get('scene_params')))} {_e(short_params(r.get('params')))}: "
                        f"<code>{_e(r.get('reason'))}</code></li>" for r in by["failed"])
        lines.append(f'<p class="bad">Failed:</p><ul class="bad">{items}</ul>')
    return "".join(lines)


def _machine(meta: dict) -> str:
    m = meta.get("machine") or {}
    if not m:
        return "<p>Machine and date: not recorded (no run.json).</p>"
    parts = [f"{m.get('cores', '?')} cores"]
    if m.get("cpu"):
        parts.append(_e(m["cpu"]))
    parts.append(f"torch {_e(m.get('torch', '?'))}")
    parts.append(f"timing threads {_e(m.get('timing_threads', '?'))} (torch threads of the main process "
                 f"{_e(m.get('torch_threads', '?'))}, workers {_e(m.get('workers', '?'))}, executor "
                 f"{_e(m.get('executor', '?'))})")
    if m.get("python"):
        parts.append(f"Python {_e(m['python'])}")
    if m.get("platform"):
        parts.append(_e(m["platform"]))
    dates = f"started {_e(meta.get('started', '?'))}"
    if meta.get("finished"):
        dates += f", finished {_e(meta['finished'])}"
    if meta.get("seconds") is not None:
        dates += f" ({format_number(meta['seconds'])} s)"
    return f"<p>Machine: {'; '.join(parts)}.</p><p>Date: {dates}.</p>"


def _table(rows: list[dict], columns: list[str], names: dict[str, dict[str, str]]) -> str:
    cols = [c for c in columns if c not in ("image",)]
    main = set(_MAIN_COLUMNS)
    head = "".join(f'<th data-col="{_e(c)}" class="{"" if c in main else "extra"}" title="click: sort">{_e(c)}</th>'
                   for c in cols)
    body = []
    numeric_like = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "") or ""
            if c == "scene_params":
                shown = short_params(v, names.get(r.get("scene", ""), {}))
            elif c == "params":
                shown = short_params(v)
            elif numeric_like.match(v) and c not in ("knob_value",):
                shown = format_number(v)
            else:
                shown = v
            cls = "" if c in main else ' class="extra"'
            tip = f' title="{_e(v)}"' if shown != v else ""
            cells.append(f'<td data-v="{_e(v)}"{cls}{tip}>{_e(shown)}</td>')
        body.append(f'<tr data-technique="{_e(r.get("technique", ""))}" data-scene="{_e(r.get("scene", ""))}" '
                    f'class="{_e(r.get("status", ""))}">{"".join(cells)}</tr>')
    techs = sorted({r.get("technique", "") for r in rows})
    scenes = list(dict.fromkeys(r.get("scene", "") for r in rows))
    opts = lambda xs: "".join(f'<option value="{_e(x)}">{_e(x)}</option>' for x in xs)
    return (f'<p class="filters">technique <select id="f-technique"><option value="">all</option>{opts(techs)}'
            f'</select> scene <select id="f-scene"><option value="">all</option>{opts(scenes)}</select> '
            f'<label><input type="checkbox" id="f-all"> every column</label> '
            f'<span id="f-count">{len(rows)} rows</span> (click a column head to sort; the exact value of a '
            f'cell is its tooltip, and in results.csv)</p>'
            f'<div class="scroll"><table id="results"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; background: #f6f6f4; }
h1 { margin: 0 0 .3em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ccc; } h3 { margin: .8em 0 .3em; font-size: 1em; }
code { background: #eee; padding: 0 .2em; }
.bad { color: #a00; }
.strip { display: flex; flex-wrap: wrap; gap: 10px; align-items: flex-start; }
.card { margin: 0; padding: 6px; background: #fff; border: 1px solid #ddd; border-radius: 4px; width: min-content; }
.legendbox { font-size: 12px; color: #555; margin-top: 3px; box-sizing: border-box; padding: 4px; }
.card.ref { border-color: #8a8; } .card.failed { border-color: #c88; }
.cams { display: grid; gap: 3px; }
img.px { image-rendering: pixelated; image-rendering: crisp-edges; display: block; background: #808080; }
img[data-flip] { cursor: pointer; }
.missing, .blank, .why { display: inline-block; box-sizing: border-box; font-size: 12px; color: #777; }
.missing { border: 1px dashed #bbb; padding: 4px; } .why { color: #a00; padding: 4px; white-space: normal; }
figcaption { font-size: 12px; min-width: 14em; margin-top: 4px; }
.params { color: #666; } .showing { color: #476; }
.legend { font-size: 12px; } .ramp { display: inline-block; width: 100px; height: 10px; vertical-align: middle; border: 1px solid #999; }
img.plot { max-width: 100%; margin-top: 8px; background: #fff; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; font-size: 12px; background: #fff; }
th, td { border: 1px solid #ddd; padding: 2px 6px; text-align: right; white-space: nowrap; }
th { background: #eee; cursor: pointer; user-select: none; position: sticky; top: 0; }
th[aria-sort=ascending]::after { content: " \\25B2"; } th[aria-sort=descending]::after { content: " \\25BC"; }
td:nth-child(-n+4) { text-align: left; }
tr.skipped td { color: #999; } tr.failed td { color: #a00; }
.extra { display: none; } table.all .extra { display: table-cell; }
#report-errors:empty { display: none; } #report-errors { color: #a00; }
nav a { margin-right: 1em; }
"""

_HEAD_JS = """window.reportErrors = [];
window.onerror = function (msg, src, line, col) {
  window.reportErrors.push(String(msg) + " (" + (src || "page").split("/").pop() + ":" + line + ":" + col + ")");
  var el = document.getElementById("report-errors"); if (el) el.textContent = window.reportErrors.join("\\n");
};
(function () { var err = console.error; console.error = function () {
  window.reportErrors.push("console.error: " + Array.prototype.join.call(arguments, " "));
  var el = document.getElementById("report-errors"); if (el) el.textContent = window.reportErrors.join("\\n");
  return err.apply(console, arguments); }; })();"""

_JS = """(function () {
  var status = document.getElementById("report-status");
  var table = document.getElementById("results"), body = table.tBodies[0], heads = table.tHead.rows[0].cells;
  function flip(img) {
    var toRef = img.getAttribute("src") === img.getAttribute("data-own");
    img.setAttribute("src", img.getAttribute(toRef ? "data-ref" : "data-own"));
    var label = img.closest("figure").querySelector(".showing");
    if (label) label.textContent = toRef ? "showing the reference (click: back)" : "click the picture: the reference";
  }
  Array.prototype.forEach.call(document.querySelectorAll("img[data-flip]"), function (img) {
    img.addEventListener("click", function () { flip(img); });
  });
  function sortBy(name, desc) {
    var c = -1;
    for (var i = 0; i < heads.length; i++) if (heads[i].getAttribute("data-col") === name) c = i;
    if (c < 0) throw new Error("no column " + name);
    var rows = Array.prototype.slice.call(body.rows);
    function v(tr) { return tr.cells[c].getAttribute("data-v"); }
    var numeric = rows.every(function (tr) { return v(tr) === "" || !isNaN(Number(v(tr))); });
    rows.sort(function (a, b) {
      var x = v(a), y = v(b);
      if (x === "" || y === "") return (x === "") - (y === "");      /* empty cells last, either way */
      var d = numeric ? Number(x) - Number(y) : (x < y ? -1 : x > y ? 1 : 0);
      return desc ? -d : d;
    });
    rows.forEach(function (tr) { body.appendChild(tr); });
    for (var j = 0; j < heads.length; j++) heads[j].removeAttribute("aria-sort");
    heads[c].setAttribute("aria-sort", desc ? "descending" : "ascending");
    status.setAttribute("data-sorted", (desc ? "-" : "") + name);
  }
  Array.prototype.forEach.call(heads, function (th) {
    th.addEventListener("click", function () { sortBy(th.getAttribute("data-col"), th.getAttribute("aria-sort") === "ascending"); });
  });
  var ft = document.getElementById("f-technique"), fs = document.getElementById("f-scene");
  function filter() {
    var n = 0;
    Array.prototype.forEach.call(body.rows, function (tr) {
      var show = (!ft.value || tr.getAttribute("data-technique") === ft.value) && (!fs.value || tr.getAttribute("data-scene") === fs.value);
      tr.style.display = show ? "" : "none"; n += show ? 1 : 0;
    });
    document.getElementById("f-count").textContent = n + " rows";
  }
  ft.addEventListener("change", filter); fs.addEventListener("change", filter);
  document.getElementById("f-all").addEventListener("change", function (ev) { table.classList.toggle("all", ev.target.checked); });
  window.addEventListener("load", function () {
    var imgs = document.images, ok = 0, broken = [];
    for (var i = 0; i < imgs.length; i++) {
      if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++; else broken.push(imgs[i].getAttribute("src"));
    }
    status.setAttribute("data-images", imgs.length);
    status.setAttribute("data-loaded", ok);
    status.setAttribute("data-broken", broken.join(" "));
    var hash = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
      if (!kv) return;
      var k = kv.indexOf("=");
      hash[decodeURIComponent(k < 0 ? kv : kv.slice(0, k))] = k < 0 ? "" : decodeURIComponent(kv.slice(k + 1));
    });
    if (hash.technique) { ft.value = hash.technique; }
    if (hash.scene) { fs.value = hash.scene; }
    if (hash.technique || hash.scene) filter();
    if (hash.sort) sortBy(hash.sort.replace(/^-/, ""), hash.sort.charAt(0) === "-");
    if (hash.flip === "1") Array.prototype.forEach.call(document.querySelectorAll("img[data-flip]"), flip);
    document.getElementById("report-errors").textContent = window.reportErrors.join("\\n");
    status.setAttribute("data-ready", "1");
  });
})();"""


def _page(d: Path, rows: list[dict], columns: list[str], meta: dict, source: str) -> str:
    name = meta.get("experiment") or d.name
    names = scene_point_names(rows)
    pts = _points(rows, meta)
    sections, nav = [], []
    legend = _legend()
    for pt in pts:
        first = pt.rows[0]
        cams = max(1, _int(first.get("cameras"), 1))
        w, h = _int(first.get("width"), 0), _int(first.get("height"), 0)
        swept = short_params(pt.params, names.get(pt.scene, {}))
        title = pt.scene + (f" ({swept})" if swept else "")
        anchor = f"p{pt.index:03d}" if pt.index is not None else re.sub(r"\W", "_", title)
        nav.append(f'<a href="#{_e(anchor)}">{_e(title)}</a>')
        side = _read_json(d / "images" / f"{pt.stem}_reference.json") if pt.stem else {}
        spp = first.get("ref_spp", "")
        if side.get("p99"):
            exposure = (f"Exposure: every picture of this scene point is sRGB(clip(x / {format_number(side['p99'], 4)}, "
                        f"0, 1)): the white point is the reference's 99th-percentile luminance, "
                        f"{format_number(side['p99'], 4)} W sr⁻¹ m⁻²; the same for the reference and every technique.")
        else:
            exposure = ("Exposure: the reference's 99th-percentile luminance is the white point of every picture of "
                        "this scene point (its value was not recorded).")
        info = (f"{w}x{h}, {cams} camera{'s' if cams > 1 else ''}, reference {_e(spp)} spp"
                + (f", shown at {_scale(w)}x (nearest-neighbour)" if _scale(w) > 1 else ""))
        strips = _strips(d, pt, cams, w, h, _scale(w), legend) if w and h else ""
        has_images = any(r.get("image") for r in pt.rows)
        if not has_images and any(r.get("status") == "ok" for r in pt.rows):
            strips = "<p>No pictures: the experiment has <code>output: {images: false}</code>.</p>" + strips
        plot = f"pareto_{pt.stem}.png" if pt.stem else ""
        plot_html = (f'<img class="plot" src="{_e(plot)}" alt="time against error, {_e(title)}">'
                     if plot and (d / plot).is_file() else "")
        skips = skipped_lines(pt.rows)
        skip_html = "".join(f"<li>{n} skipped ({_e(t)}): {_e(reason)}</li>" for reason, n, t in skips)
        sections.append(f'<section class="point" id="{_e(anchor)}"><h2>{_e(title)}</h2>'
                        f'<p>{info}. {_e(exposure)}</p>{strips}{plot_html}'
                        + (f"<ul class=\"skips\">{skip_html}</ul>" if skip_html else "") + "</section>")
    source_line = f"<p>Experiment file: <code>{_e(meta['source'])}</code>.</p>" if meta.get("source") else ""
    return (f'<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<title>shadelab: {_e(name)}</title><style>{_CSS}</style><script>{_HEAD_JS}</script></head><body>'
            f'<h1>{_e(name)}</h1>{source_line}{_machine(meta)}'
            f'<pre id="report-errors"></pre>'
            f'<section id="summary"><h2>Summary</h2>{_summary(rows, meta, source)}</section>'
            f'<nav>{"".join(nav)}<a href="#table">the table</a></nav>'
            f'{"".join(sections)}'
            f'<section id="table"><h2>Results</h2>{_table(rows, columns, names)}</section>'
            f'<div id="report-status" hidden></div>'
            f'<script>{_JS}</script></body></html>\n')


def write_report(run_dir: str | Path) -> Path:
    """Write ``run_dir/index.html`` from a finished or interrupted run's folder; returns its path.

    Args:
        run_dir: a run's output folder (``results.csv``, or ``run.json`` with ``rows/``; ``images/``,
            ``pareto_*.png`` where written).

    Raises:
        ConfigError: ``run_dir`` is not a run folder (field ``DIR``, naming the folder).
    """
    d = Path(run_dir)
    if not is_run_folder(d):
        raise ConfigError("DIR", f"{str(d)!r} is not a run folder (no results.csv or run.json)")
    meta = _read_json(d / "run.json")
    rows, columns, source = _read_rows(d, meta)
    page = _page(d, rows, columns, meta, source)
    path = d / REPORT_NAME
    with atomic_path(path) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return path
