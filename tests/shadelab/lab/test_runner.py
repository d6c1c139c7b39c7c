"""The experiment runner: expected rows, skips with reasons, caching, resume, errors, executors."""

from __future__ import annotations

import csv
import json
import math
import os

import pytest
import torch

from shadelab.errors import ConfigError
from shadelab.lab.experiment import load_experiment
from shadelab.lab.runner import COLUMNS, PHASES, _Phases, phase_lines, run_experiment

RES = [24, 18]


#: A technique defined outside the repository: a plugin file named in the experiment's ``plugins:``.
PLUGIN = '''
import dataclasses

import torch

from shadelab.schema import Number
from techniques.common import direct_delta
from techniques.registry import Technique, param, register


@dataclasses.dataclass(frozen=True)
class Params:
    gain: float = param(1.0, Number(ge=0), "radiance multiplier")


@register("test_unlit")
class Unlit(Technique):
    survey = "test"
    Params = Params
    knob = "gain"
    reads = frozenset({"materials"})
    needs = ("position", "geometric_normal", "shading_normal", "tangent", "view")

    def precompute(self, scene):
        return {"gain": torch.tensor(self.params.gain)}

    def shade(self, gb, scene, state):
        px = gb.pixels()
        return px.scatter(direct_delta(gb, scene) * state["gain"])
'''


#: A plugin whose state is split as the §7.4 techniques split theirs: the precompute reads the
#: materials, the reaction the lights.
REACTING = PLUGIN.replace('"test_unlit"', '"test_reacting"').replace(
    'reads = frozenset({"materials"})', 'reads = frozenset({"materials"})\n    react_reads = frozenset({"lights"})').replace(
    "    def shade(self, gb, scene, state):", """    def react(self, scene, state):
        return {**state, "lights": torch.tensor(float(len(scene.lights)))}

    def shade(self, gb, scene, state):""").replace('state["gain"])', 'state["gain"] * state["lights"])')

PLUGIN_PATH = ""


@pytest.fixture(scope="module", autouse=True)
def _plugin_file(tmp_path_factory):
    """The plugin lives in a folder of its own, outside the repository and off sys.path."""
    global PLUGIN_PATH
    path = tmp_path_factory.mktemp("plugins") / "test_unlit.py"
    path.write_text(PLUGIN)
    (path.parent / "test_reacting.py").write_text(REACTING)
    PLUGIN_PATH = str(path)


def _scene(material, light_pos=(1.5, 3.0, 2.0)):
    return {"objects": [{"geometry": {"type": "sphere", "subdivisions": 2}, "material": material}],
            "lights": [{"type": "point", "position": list(light_pos), "intensity": [10, 10, 10]}],
            "cameras": [{"position": [0, 0.5, 3]}]}


def _experiment(**over):
    doc = {"name": "t", "resolution": RES, "reference": {"spp": 16, "seed": 0, "replicas": 8},
           "scenes": {"a": _scene({"type": "blinn_phong", "exponent": 20}),
                      "b": _scene({"type": "blinn_phong", "exponent": 80}, (-2, 2, 2)),
                      "c": _scene({"type": "lambert"})},
           "techniques": [{"type": "phong_per_pixel"}, {"type": "test_unlit", "gain": {"sweep": [1.0, 0.5]}}],
           "metrics": ["rmse", "relmse", "psnr"], "timing": {"repeats": 5, "warmup": 1, "threads": 1},
           "output": {"images": False}, "plugins": [PLUGIN_PATH]}
    doc.update(over)
    return doc


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_three_scenes_by_two_techniques_give_the_expected_rows(tmp_path):
    res = run_experiment(_experiment(), out_dir=tmp_path, workers=1, progress=False)
    rows = _rows(tmp_path / "results.csv")
    assert list(rows[0].keys()) == list(COLUMNS)
    got = [(r["scene"], r["technique"], json.loads(r["params"]).get("gain"), r["status"]) for r in rows]
    assert got == [("a", "phong_per_pixel", None, "ok"), ("a", "test_unlit", 1.0, "ok"), ("a", "test_unlit", 0.5, "ok"),
                   ("b", "phong_per_pixel", None, "ok"), ("b", "test_unlit", 1.0, "ok"), ("b", "test_unlit", 0.5, "ok"),
                   ("c", "phong_per_pixel", None, "skipped"), ("c", "test_unlit", 1.0, "ok"), ("c", "test_unlit", 0.5, "ok")]
    skipped = rows[6]
    assert "needs blinn_phong" in skipped["reason"] and skipped["relmse"] == ""
    ok = [r for r in rows if r["status"] == "ok"]
    # phong_per_pixel is exact against the (shadow-free, convex) reference; halving the light is not
    for r in ok:
        if r["technique"] == "phong_per_pixel" or json.loads(r["params"])["gain"] == 1.0:
            assert float(r["relmse"]) < 1e-9
        else:
            assert float(r["relmse"]) > 1e-3
        assert float(r["shade_s"]) > 0 and r["threads"] == "1"
    md = (tmp_path / "results.md").read_text()                 # the 8 rows that ran, the skip folded under
    assert md.count("\n| ") == 9 and "- 1 skipped (phong_per_pixel): needs blinn_phong" in md
    assert "gain=0.5" in md and "{" not in md
    assert list(tmp_path.glob("pareto_*.png"))
    assert res.stats["rows"] == 8 and res.stats["skipped"] == 1
    # where the time went: every phase, none negative, together most of the run and no more than all of it
    phases = json.loads((tmp_path / "run.json").read_text())["phases"]
    assert set(phases) == set(PHASES) and min(phases.values()) >= 0
    assert phases["reference"] > 0 and phases["shade"] > 0 and phases["metrics"] > 0
    assert 0.5 * res.seconds < sum(phases.values()) <= res.seconds + 0.01
    assert res.phases == phases
    assert any(line.split()[0] == "reference" for line in phase_lines(phases, res.seconds)[1:])


def test_phases_count_an_inner_phase_once():
    """Seconds an inner phase claims (the timing lock's wait) leave the phase around it."""
    import time
    ph = _Phases()
    with ph("shade"):
        time.sleep(0.02)
        ph.move("lock_wait", 0.015)
        with ph("metrics"):
            time.sleep(0.02)
    assert ph.seconds["lock_wait"] == 0.015
    assert 0.02 <= ph.seconds["metrics"] < 0.04 and 0.0 < ph.seconds["shade"] < 0.02
    assert ph.seconds["shade"] + ph.seconds["metrics"] + ph.seconds["lock_wait"] >= 0.04


def test_a_technique_entry_restricted_to_some_scenes_has_rows_there_only(tmp_path):
    doc = _experiment(techniques=[{"type": "phong_per_pixel", "scenes": ["b"]},
                                  {"type": "test_unlit", "gain": {"sweep": [1.0, 0.5]}, "scenes": ["a", "c"]}])
    res = run_experiment(doc, out_dir=tmp_path, workers=1, progress=False)
    got = [(r["scene"], r["technique"], json.loads(r["params"]).get("gain")) for r in _rows(tmp_path / "results.csv")]
    assert got == [("a", "test_unlit", 1.0), ("a", "test_unlit", 0.5), ("b", "phong_per_pixel", None),
                   ("c", "test_unlit", 1.0), ("c", "test_unlit", 0.5)]
    assert res.stats["skipped"] == 0 and all(json.loads(r["params"]).get("scenes") is None for r in res.rows)


def test_second_run_hits_every_cache_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELAB_CACHE", str(tmp_path / "cache"))
    first = run_experiment(_experiment(), out_dir=tmp_path / "1", workers=1, progress=False)
    second = run_experiment(_experiment(), out_dir=tmp_path / "2", workers=1, progress=False)
    assert second.stats["cache_misses"] == 0 and second.stats["cache_hits"] > 0
    assert first.stats["cache_misses"] > 0
    for r1, r2 in zip(first.rows, second.rows):
        for k in ("relmse", "rmse", "psnr", "precompute_s"):
            assert r1.get(k) == r2.get(k)


def test_a_moved_light_reuses_precomputes_that_do_not_read_lights(tmp_path):
    exp = _experiment()
    run_experiment(exp, out_dir=tmp_path / "1", workers=1, progress=False)
    moved = _experiment()
    moved["scenes"]["a"]["lights"][0]["position"] = [0.0, 4.0, 1.0]
    res = run_experiment(moved, out_dir=tmp_path / "2", workers=1, progress=False)
    a_rows = [r for r in res.rows if r["scene"] == "a" and r["technique"] == "test_unlit"]
    assert all(r["precompute_cached"] for r in a_rows)


def test_a_new_light_reruns_the_reaction_alone_and_times_it_apart(tmp_path, monkeypatch):
    """``react_reads``: a moved light hits the precompute's cache entry and misses the reaction's; the
    reaction's time is its own column; the same scene again hits both."""
    monkeypatch.setenv("SHADELAB_CACHE", str(tmp_path / "cache"))
    plugins = [PLUGIN_PATH, os.path.join(os.path.dirname(PLUGIN_PATH), "test_reacting.py")]
    techs = [{"type": "test_reacting"}, {"type": "test_unlit"}]
    first = run_experiment(_experiment(techniques=techs, plugins=plugins), out_dir=tmp_path / "1", workers=1,
                           progress=False)
    moved = _experiment(techniques=techs, plugins=plugins)
    for sc in moved["scenes"].values():
        sc["lights"][0]["position"] = [0.0, 4.0, 1.0]
    second = run_experiment(moved, out_dir=tmp_path / "2", workers=1, progress=False)
    third = run_experiment(moved, out_dir=tmp_path / "3", workers=1, progress=False)
    for rows, pre, react in ((first.rows, False, False), (second.rows, True, False), (third.rows, True, True)):
        reacting = [r for r in rows if r["technique"] == "test_reacting"]
        assert len(reacting) == 3 and all(r["status"] == "ok" for r in reacting)
        assert [r["precompute_cached"] for r in reacting] == [pre] * 3
        assert [r["react_cached"] for r in reacting] == [react] * 3
        assert all(isinstance(r["react_s"], float) and r["react_s"] >= 0 for r in reacting)
        unlit = [r for r in rows if r["technique"] == "test_unlit"]
        assert all(r["react_s"] == "" and r["react_cached"] == "" for r in unlit)
    # the reacted state is the changed scene's: the row matches a run that never saw the old light
    monkeypatch.setenv("SHADELAB_CACHE", str(tmp_path / "fresh_cache"))
    fresh = run_experiment(moved, out_dir=tmp_path / "4", workers=1, progress=False)
    assert fresh.stats["cache_hits"] == 0
    assert [r["relmse"] for r in second.rows] == [r["relmse"] for r in fresh.rows]


def test_interrupted_run_resumed_equals_uninterrupted(tmp_path):
    full = run_experiment(_experiment(), out_dir=tmp_path / "full", workers=1, progress=False)
    part = tmp_path / "part"
    run_experiment(_experiment(), out_dir=part, workers=1, progress=False)
    rows_dir = part / "rows"
    files = sorted(rows_dir.glob("*.json"))
    for f in files[::2]:                               # as if interrupted: some rows never written
        f.unlink()
    (part / "results.csv").unlink()
    resumed = run_experiment(_experiment(), out_dir=part, resume=True, workers=1, progress=False)
    assert resumed.stats["rows"] + resumed.stats["skipped"] == len(files[::2])
    keys = ["scene", "scene_params", "technique", "params", "status", "reason", "relmse", "rmse", "psnr"]
    strip = lambda rows: [{k: r.get(k) for k in keys} for r in rows]
    assert strip(resumed.rows) == strip(full.rows)
    assert len(_rows(part / "results.csv")) == len(full.rows)


def test_scene_sweeps_by_grid_and_zip(tmp_path):
    exp = _experiment(scenes={"a": _scene({"type": "blinn_phong"})},
                      sweep={"scenes.a.objects.0.material.exponent": [10, 40]},
                      zip={"scenes.a.lights.0.position": [[1, 3, 2], [-1, 3, 2]],
                           "scenes.a.lights.0.intensity": [[5, 5, 5], [9, 9, 9]]},
                      techniques=[{"type": "phong_per_pixel"}])
    e = load_experiment(exp)
    assert [sp.params for sp in e.scene_points] == [
        {"scenes.a.objects.0.material.exponent": 10, "scenes.a.lights.0.position": [1, 3, 2], "scenes.a.lights.0.intensity": [5, 5, 5]},
        {"scenes.a.objects.0.material.exponent": 10, "scenes.a.lights.0.position": [-1, 3, 2], "scenes.a.lights.0.intensity": [9, 9, 9]},
        {"scenes.a.objects.0.material.exponent": 40, "scenes.a.lights.0.position": [1, 3, 2], "scenes.a.lights.0.intensity": [5, 5, 5]},
        {"scenes.a.objects.0.material.exponent": 40, "scenes.a.lights.0.position": [-1, 3, 2], "scenes.a.lights.0.intensity": [9, 9, 9]}]
    assert e.scene_points[3].scene.objects[0].material.params["exponent"].item() == 40
    res = run_experiment(exp, out_dir=tmp_path, workers=1, progress=False)
    assert len(res.rows) == 4 and len({r["scene_params"] for r in res.rows}) == 4


@pytest.mark.parametrize("change, field, words", [
    ({"techniques": [{"type": "nope"}]}, "techniques[0].type", "unknown technique 'nope'"),
    ({"techniques": [{"type": "phong_per_pixel", "resolution": 4}]}, "techniques[0].resolution", "unknown parameter"),
    ({"techniques": [{"type": "test_unlit", "gain": {"sweep": []}}]}, "techniques[0].gain.sweep", "non-empty"),
    ({"metrics": ["rmse", "sharpness"]}, "metrics[1]", "unknown metric 'sharpness'"),
    ({"resolution": [24]}, "resolution", "list of 2"),
    ({"reference": {"spp": 4}}, "reference.spp", ">= 8"),
    ({"scenes": {"a": "missing.yaml"}}, "scenes.a", "not found"),
    ({"scenes": {"a": {"objects": [{"geometry": {"type": "cube"}}], "cameras": [{"position": [0, 0, 3]}]}}},
     "scenes.a.objects[0].geometry.type", "unknown geometry type"),
    ({"scenes": {"a": _scene({"type": "plastic"})}}, "scenes.a.objects[0].material.type", "unknown material model"),
    ({"sweep": {"scenes.a.objects.3.material.exponent": [1, 2]}}, "sweep.scenes.a.objects.3.material.exponent", "no list item"),
    ({"sweep": {"techniques.0.gain": [1]}}, "sweep.techniques.0.gain", "a sweep path starts with"),
    ({"zip": {"scenes.a.objects.0.material.exponent": [1, 2], "scenes.b.objects.0.material.exponent": [3]}}, "zip",
     "equal length"),
    ({"colour": "red"}, "colour", "unknown key"),
    ({"techniques": [{"type": "test_unlit", "scenes": ["a", "z"]}]}, "techniques[0].scenes[1]", "unknown scene 'z'"),
    ({"techniques": [{"type": "test_unlit", "scenes": "a"}]}, "techniques[0].scenes", "list of scene names"),
])
def test_malformed_experiments_give_one_message_and_write_nothing(tmp_path, change, field, words):
    out = tmp_path / "out"
    with pytest.raises(ConfigError) as info:
        run_experiment(_experiment(**change), out_dir=out, workers=1, progress=False)
    assert info.value.field == field, str(info.value)
    assert words in str(info.value), str(info.value)
    assert not out.exists()


def test_experiment_file_errors_name_the_file(tmp_path):
    p = tmp_path / "e.yaml"
    p.write_text("name: x\nscenes: {a: nope.yaml}\ntechniques: [{type: phong_per_pixel}]\n")
    with pytest.raises(ConfigError) as info:
        load_experiment(p)
    assert str(p) in str(info.value) and "scenes.a" in str(info.value)


def _plain_experiment():
    """A technique of the repository and the out-of-tree plugin: worker processes and Ray tasks load
    the registry afresh, and the plugin through the experiment's ``plugins:``."""
    return _experiment(techniques=[{"type": "phong_per_pixel"}, {"type": "test_unlit", "gain": 0.5}])


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_parallel_executors_give_the_same_rows_as_inline(tmp_path, executor):
    if executor == "ray":
        pytest.importorskip("ray")
    inline = run_experiment(_plain_experiment(), out_dir=tmp_path / "inline", workers=1, progress=False)
    other = run_experiment(_plain_experiment(), out_dir=tmp_path / executor, executor=executor, workers=2,
                           progress=False)
    keys = ["scene", "scene_params", "technique", "params", "status", "reason", "relmse", "rmse", "psnr", "ref_noise"]
    assert [{k: r.get(k) for k in keys} for r in other.rows] == [{k: r.get(k) for k in keys} for r in inline.rows]


def test_a_grid_over_several_scenes_builds_each_scene_point_once(monkeypatch):
    """Axes of different scenes multiply into a grid, but a scene point depends only on its own axes:
    the expansion must apply each point's values once, not once per grid point (13^3 x 2^3 grid points
    took minutes to expand, in every worker, before any row ran)."""
    import shadelab.lab.experiment as E
    calls = []
    real = E._set_path
    monkeypatch.setattr(E, "_set_path", lambda *a, **k: (calls.append(a[1]), real(*a, **k))[1])
    values = [10, 20, 30, 40, 50, 60]
    doc = _experiment(sweep={f"scenes.{n}.objects.0.material.exponent": values for n in ("a", "b")})
    e = load_experiment(doc, out_dir="unused")
    assert [sp.name for sp in e.scene_points[:3]] == ["a", "b", "c"] and len(e.scene_points) == 13
    assert [sp.scene.objects[0].material.params["exponent"].item() for sp in e.scene_points[:2]] == [10, 10]
    assert sorted(sp.scene.objects[0].material.params["exponent"].item() for sp in e.scene_points
                  if sp.name == "b") == values
    assert len(calls) == 12                                  # one assignment per swept scene point, not 6^2 x 2


def test_a_nearly_black_scene_scores_flip_instead_of_killing_the_run(tmp_path):
    """Issue 15 (1): a point light of 1e-9 makes the reference's brightest luminance ~1e-10; HDR-FLIP's
    exposures were then out of order and flip-evaluator exited the whole process. Every row is ``ok``
    now, with a finite FLIP."""
    dark = _scene({"type": "blinn_phong", "exponent": 20})
    dark["lights"][0]["intensity"] = [1e-9, 1e-9, 1e-9]
    res = run_experiment(_experiment(scenes={"dark": dark}, techniques=[{"type": "phong_per_pixel"}],
                                     metrics=["rmse", "relmse", "flip"]),
                         out_dir=tmp_path, workers=1, progress=False)
    (row,) = res.rows
    assert row["status"] == "ok" and row["reason"] == "", row
    assert math.isfinite(float(row["flip"])) and float(row["flip"]) >= 0.0


def test_a_metric_that_raises_empties_its_cell_and_says_why(tmp_path, monkeypatch):
    """A display metric that fails leaves its own cell empty with the reason in the row; the other
    scores stand."""
    import metrics as M

    real = M.compare

    def compare(*args, metrics=None, **kw):
        if metrics is not None and "ssim" in metrics:           # as a real failing metric would
            raise RuntimeError("ssim exploded")
        return real(*args, metrics=metrics, **kw)

    monkeypatch.setattr(M, "compare", compare)
    res = run_experiment(_experiment(techniques=[{"type": "phong_per_pixel"}], metrics=["relmse", "ssim", "psnr"]),
                         out_dir=tmp_path, workers=1, progress=False)
    ok = [r for r in res.rows if r["status"] == "ok"]
    assert ok and all(r["ssim"] == "" and "ssim failed: RuntimeError: ssim exploded" in r["reason"] for r in ok)
    assert all(isinstance(r["psnr"], float) and isinstance(r["relmse"], float) for r in ok)


def test_a_scene_whose_cameras_see_nothing_gets_rows_that_say_why(tmp_path):
    """Issue 15 (4): a camera looking away from every object ended in a traceback
    ("reference_p99: the mask has no foreground pixels"); its rows are skipped with the reason now."""
    away = _scene({"type": "blinn_phong", "exponent": 20})
    away["cameras"] = [{"position": [0, 0.5, 3], "look_at": [0, 0.5, 6]}]
    res = run_experiment(_experiment(scenes={"away": away, "a": _scene({"type": "blinn_phong", "exponent": 20})},
                                     techniques=[{"type": "phong_per_pixel"}]),
                         out_dir=tmp_path, workers=1, progress=False)
    by_scene = {r["scene"]: r for r in res.rows}
    assert by_scene["away"]["status"] == "skipped" and "no camera sees an object" in by_scene["away"]["reason"]
    assert by_scene["a"]["status"] == "ok"


def test_a_second_run_into_a_busy_output_folder_is_refused(tmp_path):
    """Issue 15 (9): two runs into one folder interfered (the second deleted the first's rows). While
    one run holds the folder, another is refused naming the holder; afterwards the folder is free."""
    from shadelab.lab.runner import _output_lock

    with _output_lock(tmp_path):
        with pytest.raises(ConfigError, match="is running into") as info:
            run_experiment(_experiment(techniques=[{"type": "phong_per_pixel"}]), out_dir=tmp_path, workers=1,
                           progress=False)
        assert info.value.field == "--out" and f"pid {os.getpid()}" in str(info.value)
    res = run_experiment(_experiment(techniques=[{"type": "phong_per_pixel"}]), out_dir=tmp_path, workers=1,
                         progress=False)
    assert len(res.rows) == 3


def test_resume_recomputes_rows_whose_inputs_changed(tmp_path):
    """Issue 15 (3): a resume into the output of a changed experiment (other resolution and spp) kept
    the old rows ("20 rows (0 computed now)", width 48). Rows now carry the digest of what they depend
    on; a resume keeps only rows whose digest is unchanged."""
    techs = [{"type": "phong_per_pixel"}]
    run_experiment(_experiment(techniques=techs), out_dir=tmp_path, workers=1, progress=False)
    same = run_experiment(_experiment(techniques=techs), out_dir=tmp_path, workers=1, progress=False, resume=True)
    assert same.stats["rows"] + same.stats["skipped"] == 0                 # nothing changed: all kept
    changed = _experiment(techniques=techs, resolution=[20, 16], reference={"spp": 8, "seed": 0, "replicas": 8})
    res = run_experiment(changed, out_dir=tmp_path, workers=1, progress=False, resume=True)
    assert res.stats["rows"] + res.stats["skipped"] == 3
    assert all(r["width"] == 20 and r["ref_spp"] == 8 for r in res.rows)


def test_repeated_sweep_values_are_one_technique_point(tmp_path):
    """Issue 15 (10): ``{sweep: [16, 16]}`` computed the same row twice and wrote both image sets; the
    experiment now holds each distinct technique setting once (entries restricted to different scenes
    that resolve alike are merged, with the union of their scenes)."""
    exp = load_experiment(_experiment(techniques=[
        {"type": "heidrich_seidel_ct", "resolution": {"sweep": [16, 16, 32]}, "scenes": ["a"]},
        {"type": "heidrich_seidel_ct", "resolution": 16, "scenes": ["b"]}]), out_dir=tmp_path)
    points = [(tp.params["resolution"], tp.scenes) for tp in exp.technique_points]
    assert points == [(16, ("a", "b")), (32, ("a",))]


def test_a_run_removes_the_temporaries_a_killed_run_left(tmp_path):
    """Issue 15 (10): a run killed mid-write left ``.<name>.<random><suffix>`` temporaries behind; the
    next run into the folder (resumed or not) removes them, and nothing else."""
    run_experiment(_experiment(techniques=[{"type": "phong_per_pixel"}]), out_dir=tmp_path, workers=1, progress=False)
    (tmp_path / "images").mkdir(exist_ok=True)
    stale = [tmp_path / "images" / ".a_p000_cam0.png.k2j3h4g5.png", tmp_path / "rows" / ".abc.json.x1y2z3w4.json"]
    for p in stale:
        p.write_bytes(b"half")
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")
    run_experiment(_experiment(techniques=[{"type": "phong_per_pixel"}]), out_dir=tmp_path, workers=1,
                   progress=False, resume=True)
    assert not any(p.exists() for p in stale) and keep.read_text() == "mine"


def test_a_bad_swept_value_is_blamed_on_the_sweep_entry(tmp_path):
    """Issue 15 (5): a sweep value that the scene refuses was reported against the scene file; it names
    the sweep path and the value now."""
    scene = tmp_path / "s.yaml"
    scene.write_text("objects: [{geometry: {type: sphere}, material: {type: blinn_phong}}]\n"
                     "lights: [{type: point, position: [0, 2, 2]}]\ncameras: [{position: [0, 0, 3]}]\n")
    doc = _experiment(scenes={"a": str(scene)}, techniques=[{"type": "phong_per_pixel"}],
                      sweep={"scenes.a.objects.0.material.exponent": [10, -5]})
    with pytest.raises(ConfigError) as info:
        load_experiment(doc, out_dir=tmp_path / "out")
    assert info.value.field == "sweep.scenes.a.objects.0.material.exponent"
    assert "the value -5" in str(info.value) and "> 0" in str(info.value)


def test_a_typo_under_a_swept_path_reports_the_typo_first(tmp_path):
    """Issue 15 (5): ``materal`` under objects[0], with a sweep over ``...material.exponent``, was
    reported as a dangling sweep path; the root cause, the unknown key, comes first now."""
    scene = _scene({"type": "blinn_phong"})
    scene["objects"][0]["materal"] = scene["objects"][0].pop("material")
    doc = _experiment(scenes={"a": scene}, techniques=[{"type": "phong_per_pixel"}],
                      sweep={"scenes.a.objects.0.material.exponent": [10, 20]})
    with pytest.raises(ConfigError, match="unknown key 'materal'") as info:
        load_experiment(doc, out_dir=tmp_path / "out")
    assert info.value.field == "scenes.a.objects[0].materal"
