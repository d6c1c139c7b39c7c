"""Experiment files: validation and expansion into work points (DESIGN.md, "The runner").

```yaml
name: roughness_sweep
resolution: [128, 128]                    # [width, height]
reference: {spp: 256, seed: 0, replicas: 8}
scenes:                                   # name -> a scene file or an inline scene
  teapot_sky: scenes/teapot_sky.yaml
sweep:                                    # grid over dotted paths into this file
  scenes.teapot_sky.objects.0.material.roughness: [0.05, 0.2, 0.5]
zip:                                      # these lists are paired (equal lengths), one axis of the grid
  scenes.teapot_sky.cameras.0.fov_deg: [30, 45]
  scenes.teapot_sky.cameras.0.position: [[0, 1, 4], [0, 1, 3]]
plugins: [my_techniques.py]               # out-of-tree techniques: module names or .py files (optional)
techniques:                               # {sweep: [...]} sweeps that parameter; a plain list is a value
  - {type: phong_per_pixel}
  - {type: heidrich_seidel_ct, resolution: {sweep: [16, 64, 256]}}
metrics: [rmse, relmse, flip, ssim]       # default: all
output: {dir: runs/roughness_sweep, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
```

:func:`load_experiment` validates everything before anything runs (every scene point is loaded,
every technique point constructed), raising one :class:`~shadelab.errors.ConfigError` that names the
file and the field. Dotted paths index mappings by key and lists by position; a path into a scene
given as a file reads that file (its relative paths still resolve against its own folder).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shadelab.errors import ConfigError
from shadelab.scene import Scene, canonical_json, load_scene, read_yaml
from shadelab.schema import (OPTIONAL, REQUIRED, Boolean, Ctx, Free, Integer, ListOf, Record, String,
                     Vector)

__all__ = ["Experiment", "ScenePoint", "TechniquePoint", "load_experiment", "EXPERIMENT_SCHEMA"]


def _known_metrics() -> tuple[str, ...]:
    import metrics
    return tuple(metrics.KNOWN_METRICS)


EXPERIMENT_SCHEMA = Record({
    "name": (String(), REQUIRED),
    "description": (String(), OPTIONAL),
    "resolution": (Vector(2, Integer(ge=1, le=8192)), (128, 128)),
    "reference": (Record({"spp": (Integer(ge=8), 256), "seed": (Integer(ge=0), 0),
                          "replicas": (Integer(ge=8), 8)}), {"spp": 256, "seed": 0, "replicas": 8}),
    "scenes": (Free(), REQUIRED),
    "sweep": (Free(), OPTIONAL),
    "zip": (Free(), OPTIONAL),
    "plugins": (ListOf(String()), OPTIONAL),
    "techniques": (ListOf(Free(), min_len=1), REQUIRED),
    "metrics": (ListOf(String()), OPTIONAL),
    "output": (Record({"dir": (String(), OPTIONAL), "images": (Boolean(), True)}), {"images": True}),
    "timing": (Record({"repeats": (Integer(ge=1, le=1000), 5), "warmup": (Integer(ge=0, le=100), 1),
                       "threads": (Integer(ge=1, le=256), 1)}), {"repeats": 5, "warmup": 1, "threads": 1}),
}, name="experiment (a mapping)")


@dataclass
class ScenePoint:
    """One scene at one point of the sweep: its name, the swept values (``params``, dotted path ->
    value, only those that change it) and the loaded scene."""

    index: int
    name: str
    params: dict
    scene: Scene
    width: int
    height: int

    @property
    def params_json(self) -> str:
        return canonical_json(self.params)


@dataclass
class TechniquePoint:
    """One technique at one point of its parameter sweep: key, all parameters resolved, the instance."""

    index: int
    key: str
    params: dict
    instance: Any
    knob_value: Any = None
    scenes: tuple[str, ...] | None = None     # the entry's `scenes:` restriction; None: every scene
    entry: int = 0                            # the index of its entry in the experiment's `techniques`

    @property
    def params_json(self) -> str:
        return canonical_json(self.params)

    def applies_to(self, scene_name: str) -> bool:
        """Whether this point runs on the scene ``scene_name`` (no row at all where it does not)."""
        return self.scenes is None or scene_name in self.scenes


@dataclass
class Experiment:
    name: str
    source: str | None
    spec: dict
    scene_points: list[ScenePoint]
    technique_points: list[TechniquePoint]
    metrics: tuple[str, ...]
    out_dir: Path
    images: bool
    timing: dict = field(default_factory=dict)

    @property
    def reference(self) -> dict:
        return self.spec["reference"]


# ------------------------------------------------------------------------------ dotted paths

def _split(path: str) -> list[str | int]:
    return [int(p) if p.isdigit() else p for p in path.split(".")]


def _set_path(doc: Any, parts: list, value: Any, ctx: Ctx, base_dir: Path) -> None:
    node = doc
    for i, key in enumerate(parts):
        last = i == len(parts) - 1
        here = ".".join(str(p) for p in parts[:i + 1])
        if isinstance(node, dict):
            if key not in node and not last:
                raise ctx.fail(f"path {here!r} does not exist in the experiment")
            if last:
                node[key] = copy.deepcopy(value)
                return
            child = node[key]
            if isinstance(child, str) and parts[:1] == ["scenes"] and i == 1:
                # a scene given as a file: read it, so the path can continue into it
                path = Path(child) if Path(child).is_absolute() else base_dir / child
                loaded = read_yaml(path)
                if not isinstance(loaded, dict):
                    raise ctx.fail(f"{path} is not a scene mapping")
                loaded["__file__"] = str(path.resolve())
                node[key] = loaded
                child = loaded
            node = child
        elif isinstance(node, list):
            if not isinstance(key, int) or not 0 <= key < len(node):
                raise ctx.fail(f"path {here!r}: no list item {key!r} (the list has {len(node)})")
            if last:
                node[key] = copy.deepcopy(value)
                return
            node = node[key]
        else:
            raise ctx.fail(f"path {here!r} goes into a {type(node).__name__}, not a mapping or list")


def _axes(spec: dict, ctx: Ctx) -> list[list[tuple[str, Any]]]:
    """The sweep as a list of points, each a list of (path, value) assignments."""
    axes: list[list[list[tuple[str, Any]]]] = []
    grid = spec.get("sweep") or {}
    if not isinstance(grid, dict):
        raise ctx.key("sweep").fail("expected a mapping of dotted paths to lists of values")
    for path, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ctx.key("sweep").key(path).fail("expected a non-empty list of values")
        axes.append([[(path, v)] for v in values])
    zipped = spec.get("zip") or {}
    if not isinstance(zipped, dict):
        raise ctx.key("zip").fail("expected a mapping of dotted paths to lists of values")
    if zipped:
        lengths = {len(v) if isinstance(v, list) else -1 for v in zipped.values()}
        if -1 in lengths or len(lengths) != 1 or 0 in lengths:
            raise ctx.key("zip").fail("expected non-empty lists of equal length")
        n = lengths.pop()
        axes.append([[(p, vals[i]) for p, vals in zipped.items()] for i in range(n)])
    for axis in axes:
        for assignment in axis:
            for path, _ in assignment:
                parts = _split(path)
                if parts[0] not in ("scenes", "resolution", "reference"):
                    raise ctx.key("sweep").key(path).fail(
                        "a sweep path starts with scenes.<name>., resolution or reference (technique "
                        "parameters sweep with {sweep: [...]} in their own entry)")
    return [list(itertools.chain.from_iterable(p)) for p in itertools.product(*axes)] if axes else [[]]


def _load_plugins(plugins, ctx: Ctx, base: Path) -> None:
    """Import each plugin (a module name, or a ``.py`` file relative to the experiment file) so that its
    techniques are registered; every worker that reloads the experiment loads them again."""
    from techniques.registry import load_plugin

    for i, name in enumerate(plugins):
        try:
            load_plugin(name, base)
        except FileNotFoundError as exc:
            raise ctx.key("plugins").key(i).fail(str(exc)) from None
        except Exception as exc:
            raise ctx.key("plugins").key(i).fail(f"plugin {name!r} failed to load: "
                                                 f"{type(exc).__name__}: {exc}") from None


def _technique_points(entries: list, ctx: Ctx, scene_names: list[str]) -> list[TechniquePoint]:
    """Technique entries expanded along their ``{sweep: [...]}`` parameters. An entry's optional
    ``scenes: [names]`` restricts it to those scenes of the experiment (a sweep file that runs each
    technique on the scenes that suit it, without a skipped row for every other pairing)."""
    from techniques.registry import get_class

    out: list[TechniquePoint] = []
    for i, entry in enumerate(entries):
        c = ctx.key("techniques").key(i)
        if not isinstance(entry, dict) or "type" not in entry:
            raise c.fail("expected a mapping with a 'type' (the technique key)")
        key = entry["type"]
        try:
            cls = get_class(key)
        except KeyError as exc:
            raise c.key("type").fail(str(exc.args[0])) from None
        fields = {f.name for f in dataclasses.fields(cls.Params)}
        swept: dict[str, list] = {}
        fixed: dict[str, Any] = {}
        only = None
        if "scenes" in entry:
            only = entry["scenes"]
            if not isinstance(only, list) or not only or not all(isinstance(n, str) for n in only):
                raise c.key("scenes").fail("expected a non-empty list of scene names")
            for j, n in enumerate(only):
                if n not in scene_names:
                    raise c.key("scenes").key(j).fail(f"unknown scene {n!r}; the experiment's scenes: "
                                                      f"{', '.join(scene_names)}")
            only = tuple(only)
        for name, value in entry.items():
            if name in ("type", "scenes"):
                continue
            if name not in fields:
                raise c.key(name).fail(f"unknown parameter of {key!r}; known: {', '.join(sorted(fields)) or '(none)'}")
            if isinstance(value, dict) and set(value) == {"sweep"}:
                if not isinstance(value["sweep"], list) or not value["sweep"]:
                    raise c.key(name).key("sweep").fail("expected a non-empty list of values")
                swept[name] = value["sweep"]
            else:
                fixed[name] = value
        names = list(swept)
        for combo in itertools.product(*(swept[n] for n in names)) if names else [()]:
            params = dict(fixed, **dict(zip(names, combo)))
            try:
                inst = cls(**params)
            except ConfigError as exc:
                raise (c.key(exc.field) if exc.field else c).fail(exc.message) from None
            except (ValueError, TypeError) as exc:
                bad = next((n for n in params if n in str(exc)), None)
                raise (c.key(bad) if bad else c).fail(str(exc)) from None
            resolved = inst.param_dict()
            same = next((tp for tp in out if tp.key == key and tp.params == resolved), None)
            if same is not None:            # a repeated sweep value, or two entries that resolve alike
                if same.scenes is None or only is None:
                    same.scenes = None
                else:
                    same.scenes = tuple(dict.fromkeys(same.scenes + only))
                continue
            knob = resolved.get(cls.knob) if cls.knob else None
            out.append(TechniquePoint(len(out), key, resolved, inst, knob, only, i))
    return out


def load_experiment(source: str | Path | dict, out_dir: str | Path | None = None,
                    base_dir: str | Path | None = None) -> Experiment:
    """Validate an experiment file (or dict) and expand it into scene and technique points."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        doc = read_yaml(path)
        src, base = str(path), path.resolve().parent
    else:
        doc, src, base = copy.deepcopy(source), None, Path(base_dir or Path.cwd())
    ctx = Ctx("", src, base)
    spec = EXPERIMENT_SCHEMA.check(doc, ctx)
    scenes = doc["scenes"]
    if not isinstance(scenes, dict) or not scenes:
        raise ctx.key("scenes").fail("expected a mapping of scene names to scene files or inline scenes")
    names = [m for m in (spec.get("metrics") or ())]
    known = _known_metrics()
    for i, m in enumerate(names):
        if m not in known:
            raise ctx.key("metrics").key(i).fail(f"unknown metric {m!r}; known: {', '.join(known)}")
    _load_plugins(spec.get("plugins") or (), ctx, base)
    techniques = _technique_points(list(spec["techniques"]), ctx, [str(n) for n in scenes])

    scene_points: list[ScenePoint] = []
    seen: set[tuple[str, str]] = set()
    # The grid is the product of every axis, but a scene point depends only on the global axes and its
    # own scene's: each (scene, its values) is built once, the first time it appears, and a sweep over
    # several scenes never copies the whole experiment per grid point (13^3 x 2^3 points once did).
    # A point's key is its values' canonical JSON, path by path: each value is one object of the sweep's
    # lists, so its JSON is computed once (by identity) rather than once per grid point.
    value_json: dict[int, str] = {}

    def as_json(v: Any) -> str:
        if id(v) not in value_json:
            value_json[id(v)] = canonical_json(v)
        return value_json[id(v)]

    for assignment in _axes(doc, ctx):
        global_assign = [(p, v) for p, v in assignment if not p.startswith("scenes.")]
        global_params = dict(global_assign)
        for name in scenes:
            mine = [(p, v) for p, v in assignment if p.startswith(f"scenes.{name}.")]
            params = dict(global_params, **dict(mine))
            key = (name, tuple(sorted((p, as_json(v)) for p, v in params.items())))
            if key in seen:
                continue
            seen.add(key)
            point_doc = {k: copy.deepcopy(doc[k]) for k in ("resolution", "reference") if k in doc}
            point_doc["scenes"] = {name: copy.deepcopy(scenes[name])}
            try:
                for p, value in global_assign + mine:
                    _set_path(point_doc, _split(p), value, ctx.key("sweep").key(p), base)
            except ConfigError:
                # a dangling sweep path is often a typo in the scene itself: report that root cause first
                _load_scene_entry(name, scenes[name], base, src)
                raise
            w, h = Vector(2, Integer(ge=1, le=8192)).check(point_doc.get("resolution", spec["resolution"]),
                                                           ctx.key("resolution"))
            try:
                scene = _load_scene_entry(name, point_doc["scenes"][name], base, src)
            except ConfigError as exc:
                swept = _swept_cause(exc, name, mine)
                if swept is None:
                    raise
                p, value = swept
                raise ConfigError(f"sweep.{p}", f"the value {value!r}: {exc.message} (scene {name!r})", src) from None
            scene_points.append(ScenePoint(len(scene_points), name, params, scene, int(w), int(h)))
    out = Path(out_dir) if out_dir else Path((spec.get("output") or {}).get("dir") or f"runs/{spec['name']}")
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            field = "--out" if out_dir else "output.dir"
            raise ConfigError(field, f"{str(out)!r} cannot be the output folder: {str(parent)!r} is a file", src)
    return Experiment(name=spec["name"], source=src, spec=spec, scene_points=scene_points,
                      technique_points=techniques, metrics=tuple(names) if names else known,
                      out_dir=out, images=bool(spec["output"]["images"]), timing=dict(spec["timing"]))


def _swept_cause(exc: ConfigError, name: str, assignments: list) -> tuple[str, Any] | None:
    """The sweep assignment ``(path, value)`` that a scene's error is about, if any: its field (e.g.
    ``objects[0].material.exponent``, or with the inline scene's ``scenes.<name>.`` prefix) is the
    swept path or below it."""
    field = re.sub(r"\[(\d+)\]", r".\1", exc.field or "")
    field = field.removeprefix(f"scenes.{name}.")
    for p, value in assignments:
        rel = p.removeprefix(f"scenes.{name}.")
        if field == rel or field.startswith(rel + "."):
            return p, value
    return None


def _load_scene_entry(name: str, entry: Any, base: Path, src: str | None) -> Scene:
    field_name = f"scenes.{name}"
    if isinstance(entry, str):
        path = Path(entry) if Path(entry).is_absolute() else base / entry
        if not path.is_file():
            raise ConfigError(field_name, f"scene file not found: {entry!r} (looked for {path})", src)
        scene = load_scene(path)
    elif isinstance(entry, dict):
        entry = dict(entry)
        file = entry.pop("__file__", None)
        if file:
            scene = load_scene(entry, base_dir=Path(file).parent, source=file)
        else:
            scene = load_scene(entry, base_dir=base, source=src, field_prefix=field_name)
    else:
        raise ConfigError(field_name, "expected a scene file path or an inline scene mapping", src)
    scene.name = name
    return scene


def describe(exp: Experiment) -> str:
    return json.dumps({"name": exp.name, "scene_points": len(exp.scene_points),
                       "technique_points": len(exp.technique_points)})
