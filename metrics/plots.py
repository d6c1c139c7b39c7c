"""Time against error: each technique's curve over its knob and the Pareto front of a scene (DESIGN.md "Metrics").

``pareto_front(points)`` returns the points no other point beats in both time and error (both minimised):
point i is dominated when some j has t_j <= t_i and e_j <= e_i with at least one strict; equal points do not
dominate each other, so duplicates on the front are all kept.

``plot_time_vs_error(rows, path, scene)`` draws, for one scene point (a scene name and its swept values), on
log-log axes, one line per technique through its rows in the order of its knob, and the Pareto front over
all techniques as a step line: at time t the front is at the best error any point with time <= t reaches
(``steps-post``). The knob of a row is, in order of
preference: the value of ``row[knob_key]`` (or, when that value names a key of the row's parameters, that
parameter's value); else the parameters of ``row[knob_label_key]`` (JSON) that vary within the technique.
Points are labelled with those varying parameters. Rows whose ``status`` is not ``ok``, or whose time or
error is missing, zero or negative (not drawable on log axes), are left out and counted in a footnote.

matplotlib's object API with the Agg canvas: no display, no global pyplot state (safe in worker processes);
the PNG is written atomically.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from shadelab.imageio import atomic_path

__all__ = ["pareto_front", "plot_time_vs_error", "knob_order", "curve_names", "scene_point_rows", "AXIS_LABELS"]

#: Axis labels, with units, of the usual keys (others are labelled by their key).
AXIS_LABELS = {
    "shade_s": "shading time per frame, median [s]",
    "precompute_s": "precompute time [s]",
    "relmse": "relMSE, mean (x-y)²/(y²+0.01) [unitless]",
    "rmse": "RMSE [radiance, W sr⁻¹ m⁻²]",
    "mae": "MAE [radiance, W sr⁻¹ m⁻²]",
    "max_abs": "max |x-y| [radiance, W sr⁻¹ m⁻²]",
    "flip": "HDR-FLIP [unitless, 0-1]",
    "ldr_flip": "LDR-FLIP [unitless, 0-1]",
    "peak_mem_mb": "peak memory [MB]",
}
_HIGHER_IS_BETTER = ("psnr", "ssim")


def pareto_front(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the non-dominated ``(time, error)`` pairs, both minimised, sorted by time then error.

    Args:
        points: ``[N, 2]`` (a sequence of pairs or an array); pairs holding NaN are never on the front.
    """
    pts = [(float(p[0]), float(p[1])) for p in points]
    order = sorted((i for i, (t, e) in enumerate(pts) if not (math.isnan(t) or math.isnan(e))),
                   key=lambda i: (pts[i][0], pts[i][1]))
    front: list[int] = []
    best = math.inf
    for i in order:
        t, e = pts[i]
        if e < best:
            front.append(i)
            best = e
        elif front and pts[front[-1]] == (t, e):
            front.append(i)                                 # an exact duplicate of a front point
    return front


def _params(row: Mapping[str, Any], key: str | None) -> dict:
    if key is None or key not in row or row[key] in (None, ""):
        return {}
    value = row[key]
    if isinstance(value, Mapping):
        return dict(value)
    try:
        parsed = json.loads(value)
    except (TypeError, ValueError):
        return {}
    return parsed if isinstance(parsed, dict) else {}


def _sort_key(value: Any) -> tuple:
    try:
        return (0, float(value), "")
    except (TypeError, ValueError):
        return (1, 0.0, json.dumps(value, sort_keys=True, default=str))


def knob_order(rows: Sequence[Mapping[str, Any]], knob_key: str | None = None,
               knob_label_key: str | None = "params") -> tuple[list[int], list[str]]:
    """The order of one technique's rows along its knob, and a label per row (module docstring).

    Returns:
        ``(indices into rows in knob order, labels aligned with rows)``; a stable sort, so rows with equal
        knobs (or no knob) keep their given order.
    """
    params = [_params(r, knob_label_key) for r in rows]
    keys = sorted({k for p in params for k in p})
    varying = [k for k in keys if len({json.dumps(p.get(k), sort_keys=True, default=str) for p in params}) > 1]
    labels = [", ".join(f"{k}={p.get(k)}" for k in varying) for p in params]
    if knob_key is not None and any(knob_key in r and r[knob_key] not in (None, "") for r in rows):
        values = []
        for r, p in zip(rows, params):
            v = r.get(knob_key)
            if isinstance(v, str) and v in p:
                v = p[v]
            values.append(v)
        if not varying:
            labels = [f"{knob_key}={v}" if v not in (None, "") else "" for v in values]
        keyf = [_sort_key(v) for v in values]
    else:
        keyf = [tuple(_sort_key(p.get(k)) for k in varying) for p in params]
    order = sorted(range(len(rows)), key=lambda i: keyf[i])
    return order, labels


def curve_names(rows: Sequence[Mapping[str, Any]], group_key: str = "technique",
                knob_label_key: str | None = "params", knob_name_key: str = "knob",
                entry_key: str = "entry") -> list[str]:
    """The curve each row belongs to: its ``group_key`` value (and experiment entry), split by its
    parameters other than the knob.

    Rows group by ``group_key`` and, where present, ``row[entry_key]`` (the technique entry of the
    experiment file that produced them). A group whose knob (``row[knob_name_key]`` names it, as
    results.csv's ``knob`` column) varies is split into one curve per value of its other varying
    parameters, named e.g. ``"heidrich_seidel_ct (precision=8bit)"``; a group whose knob is fixed (an
    entry sweeping another parameter, such as a shadow map's bias) is one curve along what varies.
    Without a knob name every parameter counts as the knob (one curve per group).
    """
    groups: dict[tuple, list[int]] = {}
    for i, r in enumerate(rows):
        groups.setdefault((str(r.get(group_key, "")), str(r.get(entry_key, ""))), []).append(i)

    def dumps(v: Any) -> str:
        return json.dumps(v, sort_keys=True, default=str)

    info = {}                                   # group -> (split?, varying keys, fixed params, others)
    for g, members in groups.items():
        knobs, others = [], []
        for i in members:
            knob = rows[i].get(knob_name_key)
            params = _params(rows[i], knob_label_key) if knob not in (None, "") else {}
            knobs.append(dumps(params.get(knob)))
            others.append({k: v for k, v in params.items() if k != knob})
        keys = sorted({k for o in others for k in o})
        varying = [k for k in keys if len({dumps(o.get(k)) for o in others}) > 1]
        fixed = {k: others[0].get(k) for k in keys if k not in varying}
        info[g] = (len(set(knobs)) > 1, varying, fixed, others)
    names = [""] * len(rows)
    for g, members in groups.items():
        split, varying, fixed, others = info[g]
        siblings = [info[h] for h in groups if h[0] == g[0] and h != g]
        # the fixed settings that tell this entry from the technique's other entries
        apart = [k for k in fixed if any(k in sib[1] or dumps(sib[2].get(k)) != dumps(fixed[k]) for sib in siblings)]
        for i, o in zip(members, others):
            parts = [f"{k}={o.get(k)}" for k in varying] if split else [f"{k} swept" for k in varying if siblings]
            parts += [f"{k}={fixed[k]}" for k in apart]
            names[i] = f"{g[0]} ({', '.join(parts)})" if parts else g[0]
    return names


def _positive(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) and v > 0.0 else None


def _canon(sp: Any) -> str:
    """scene_params (JSON text or dict) in one canonical text."""
    if isinstance(sp, Mapping):
        return json.dumps(sp, sort_keys=True)
    try:
        return json.dumps(json.loads(sp), sort_keys=True)
    except (TypeError, ValueError):
        return "" if sp is None else str(sp)


def scene_point_rows(rows: Sequence[Mapping[str, Any]], scene: str,
                     scene_params: str | Mapping | None = None) -> list[Mapping[str, Any]]:
    """The rows of one scene point, as :func:`plot_time_vs_error` picks them (its ``rows`` argument).

    ``scene_params`` (if given) keeps the rows with those values; then, if the rows hold several scene points
    (distinct ``scene``, ``scene_params`` pairs), those whose ``"scene"`` is ``scene`` are kept. Raises
    ValueError if more than one scene point is left.
    """
    def point(r: Mapping[str, Any]) -> tuple[str, str]:
        return str(r.get("scene", "")), _canon(r.get("scene_params"))

    mine = list(rows)
    if scene_params is not None:
        mine = [r for r in mine if _canon(r.get("scene_params")) == _canon(scene_params)]
    if len({point(r) for r in mine}) > 1:
        mine = [r for r in mine if r.get("scene", scene) == scene]
    left = sorted({point(r) for r in mine})
    if len(left) > 1:
        raise ValueError(f"scene {scene!r}: rows of {len(left)} scene points "
                         f"({'; '.join(f'{a} {b}' for a, b in left)}); pass scene_params= (or only one scene "
                         f"point's rows) to pick one")
    return mine


def plot_time_vs_error(rows: Sequence[Mapping[str, Any]], path: str | Path, scene: str, error_key: str = "relmse",
                       time_key: str = "shade_s", group_key: str = "technique", knob_label_key: str = "params",
                       knob_key: str | None = None, scene_params: str | Mapping | None = None,
                       title: str | None = None) -> Path:
    """Plot one scene point's time against error, log-log, with its Pareto front; write a PNG atomically.

    Args:
        rows: result rows (dicts, as in results.csv; values may be numbers or their CSV text): either the
            rows of one scene point, or rows of several, from which those of ``scene`` are picked.
        path: the PNG to write.
        scene: the scene's name, or any label of it: the title. When ``rows`` hold more than one scene point
            (distinct ``scene``, ``scene_params`` pairs), only those whose ``"scene"`` equals this are kept.
        error_key, time_key: the y and x columns (an error: PSNR and SSIM are higher-is-better and refused).
        group_key: one curve per value of this column.
        knob_label_key: the column holding each row's parameters as JSON (labels and default knob).
        knob_key: optional column naming the knob, or holding its value (module docstring).
        scene_params: keep only the rows with this ``scene_params`` (JSON text or dict). The rows left must
            belong to one scene point: a front across different scene points means nothing, so rows of
            several raise ValueError.
        title: the plot title (default: ``scene``, and its scene_params unless ``scene`` already shows them).

    Returns:
        ``path`` as a Path.
    """
    from matplotlib.figure import Figure

    if error_key in _HIGHER_IS_BETTER:
        raise ValueError(f"{error_key!r} is higher-is-better; plot an error (rmse, relmse, mae, flip, ldr_flip, ...)")

    mine = scene_point_rows(rows, scene, scene_params)
    points = {_canon(r.get("scene_params")) for r in mine}
    drawn, left_out = [], 0
    for r in mine:
        if str(r.get("status", "ok")) != "ok":
            left_out += 1
            continue
        t, e = _positive(r.get(time_key)), _positive(r.get(error_key))
        if t is None or e is None:
            left_out += 1
            continue
        drawn.append((r, t, e))

    fig = Figure(figsize=(7.0, 5.0), dpi=120)
    ax = fig.add_subplot(1, 1, 1)
    groups: dict[str, list] = {}
    names = curve_names([it[0] for it in drawn], group_key, knob_label_key)
    for item, name in zip(drawn, names):
        groups.setdefault(name, []).append(item)
    for name in sorted(groups):
        items = groups[name]
        order, labels = knob_order([it[0] for it in items], knob_key, knob_label_key)
        ts = [items[i][1] for i in order]
        es = [items[i][2] for i in order]
        (line,) = ax.plot(ts, es, marker="o", markersize=4, linewidth=1.2, label=name)
        for i in order:
            if labels[i]:
                ax.annotate(labels[i], (items[i][1], items[i][2]), textcoords="offset points", xytext=(4, 3),
                            fontsize=6, color=line.get_color())
    if drawn:
        front = pareto_front([(t, e) for _, t, e in drawn])
        ax.plot([drawn[i][1] for i in front], [drawn[i][2] for i in front], drawstyle="steps-post", color="black",
                linestyle="--", linewidth=1.0, alpha=0.8, label="Pareto front (all techniques)", zorder=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no drawable rows", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(AXIS_LABELS.get(time_key, time_key))
    ax.set_ylabel(AXIS_LABELS.get(error_key, error_key))
    sp = next(iter(points)) if points else ""
    if title is None:
        title = f"{scene}  {sp}" if sp and sp != "{}" and sp not in scene else scene
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", linewidth=0.3, alpha=0.5)
    if left_out:
        fig.text(0.01, 0.01, f"{left_out} row(s) not shown: not ok, or {time_key}/{error_key} missing or <= 0",
                 fontsize=6, color="0.4")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path
