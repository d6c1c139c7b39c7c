"""The benchmarks run end to end and report every stage (they report times; nothing asserts one)."""

import pytest

from shadelab.lab import bench


def _csv(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_raster_benchmark_reports_every_stage(capsys, tmp_path):
    rows = bench.bench_raster(sizes=(32,), repeats=1, out=tmp_path)
    assert rows[0]["size"] == 32
    assert set(rows[0]["channels"]) == {"position", "geometric_normal", "normal", "shading_normal", "tangent",
                                        "bitangent", "uv", "view", "depth"}
    assert "Embree" in capsys.readouterr().out
    (row,) = _csv(tmp_path / "raster.csv")
    assert {"width", "height", "rasterize_ms", "embree_ms"} <= set(row)
    assert (int(row["width"]), int(row["height"])) == (32, 32)
    assert float(row["rasterize_ms"]) > 0 and float(row["embree_ms"]) > 0
    assert abs(float(row["rasterize_over_embree"]) - float(row["rasterize_ms"]) / float(row["embree_ms"])) < 1e-3 * \
        float(row["rasterize_over_embree"])


def test_reference_benchmark_reports_both_renderers(capsys):
    pytest.importorskip("mitsuba")
    out = bench.bench_reference(size=16, spps=(8, 16), truth_spp=64)
    assert len(out["rows"]) == 2 and out["pixels"] > 0
    text = capsys.readouterr().out
    assert "Mitsuba" in text and "time to relMSE" in text


def test_every_registered_technique_has_a_bench_scene_it_supports():
    """Each technique's bench scene (its first probe, or its catalogue entry) loads and is served by it;
    a new technique fails here until configs/bench/kernels/catalogue.yaml has its probe. Scenes only."""
    from techniques.registry import list_techniques, technique

    cat = bench.bench_catalogue()
    keys = bench.bench_techniques()
    assert keys == list(list_techniques())
    scenes, refused = {}, {}
    for key in keys:
        probe = bench.bench_probe(key, cat)
        if probe not in scenes:
            scenes[probe] = bench.bench_scene(probe, cat)
        assert scenes[probe].num_cameras == 1
        reason = technique(key).supports(scenes[probe])
        if reason:
            refused[key] = (probe, reason)
    assert not refused


def test_the_catalogue_restates_the_probe_scenes():
    """Every catalogue probe that tests/techniques/conftest.py defines is that probe (first camera), as
    the scene validator normalises both: the bench shades what the protocol suite shades."""
    from shadelab.scene import validate_scene
    from tests.techniques.conftest import PROBES, SCENES

    cat = bench.bench_catalogue()
    compared = 0
    for name in cat["probes"]:
        if name not in PROBES:
            continue
        mine, base = bench.bench_scene_spec(name, cat)
        theirs = PROBES[name]()
        theirs["cameras"] = theirs["cameras"][:1]
        a, b = validate_scene(mine, None, base), validate_scene(theirs, None, SCENES)
        a.pop("name", None), b.pop("name", None)
        assert a == b, name
        compared += 1
    assert compared == len(cat["probes"])          # no bench scene the protocol suite does not know


def test_the_catalogue_maps_techniques_to_listed_probes(tmp_path):
    from shadelab.errors import ConfigError

    cat = bench.bench_catalogue()
    assert {"ltc_area", "split_sum", "sg_lighting"} <= set(cat["techniques"])    # skipped until registered
    moved = dict(cat, techniques={"phong_per_pixel": "shadow_point"})
    assert bench.bench_probe("phong_per_pixel", moved) == "shadow_point"
    assert bench.bench_probe("phong_per_pixel", cat) == "blinn_phong_teapot"    # its probes[0]
    bad = tmp_path / "catalogue.yaml"
    bad.write_text("probes:\n  a: {file: x.yaml}\ntechniques:\n  phong_per_pixel: b\n")
    with pytest.raises(ConfigError, match="techniques.phong_per_pixel"):
        bench.bench_catalogue(bad)
    bad.write_text("probes:\n  a: {file: x.yaml, scene: {}}\n")
    with pytest.raises(ConfigError, match="probes.a"):
        bench.bench_catalogue(bad)
    with pytest.raises(KeyError, match="not in"):
        bench.bench_probe("phong_per_pixel", dict(cat, probes={}))


def test_orbit_cameras_turn_about_world_y_through_the_look_at_point():
    import numpy as np

    cams = bench.orbit_cameras({"position": [1.0, 2.0, 4.0], "look_at": [1.0, 0.5, 1.0], "fov_deg": 30}, 4)
    assert len(cams) == 4 and all(c["fov_deg"] == 30 for c in cams)
    p = np.array([c["position"] for c in cams])
    np.testing.assert_allclose(p[0], [1.0, 2.0, 4.0])
    np.testing.assert_allclose(p[1], [4.0, 2.0, 1.0], atol=1e-12)     # +90 degrees about +Y takes +z to +x
    np.testing.assert_allclose(p[2], [1.0, 2.0, -2.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p - [1.0, 0.5, 1.0], axis=1), np.sqrt(2.25 + 9.0))


def _numeric(row, columns):
    import math

    for c in columns:
        assert math.isfinite(float(row[c])) and float(row[c]) > 0, (c, row[c])


def test_kernel_benchmark_writes_kernels_csv(tmp_path, capsys):
    """Two sizes of two techniques, in this process: one on a blinn_phong scene (its own GL frame), one
    under an environment (the stand-in GL frame); every column present, the numbers finite and positive."""
    rows = bench.bench_kernels(sizes=(24, 16), repeats=1, keys=["phong_per_pixel", "sh_irradiance"], out=tmp_path,
                               isolate=False)
    assert [(r["technique"], r["width"]) for r in rows] == [("phong_per_pixel", 16), ("phong_per_pixel", 24),
                                                            ("sh_irradiance", 16), ("sh_irradiance", 24)]
    got = _csv(tmp_path / "kernels.csv")
    assert list(got[0]) == list(bench.KERNEL_COLUMNS)
    for r in got:
        assert r["status"] == "ok" and r["width"] == r["height"]
        _numeric(r, ["width", "height", "pixels", "kernel_ms", "mpix_s", "bandwidth_fraction", "gl_ms",
                     "kernel_over_gl", "peak_rss_mb", "first_ms"])
        assert r["compiled"] == "0"
        assert abs(float(r["kernel_over_gl"]) - float(r["kernel_ms"]) / float(r["gl_ms"])) < 1e-3 * float(r["kernel_over_gl"])
        assert abs(float(r["mpix_s"]) - int(r["pixels"]) / float(r["kernel_ms"]) / 1e3) < 1e-3 * float(r["mpix_s"])
    assert {r["scene"]: r["gl_note"] for r in got} == {"blinn_phong_teapot": "own",
                                                       "lambert_sphere_studio": "stand-in material and point light"}
    out = capsys.readouterr().out
    assert "stand-in blinn_phong material" in out and "kernels.csv" in out


def test_the_compiled_kernel_bench_needs_fresh_processes_and_the_cli_flag(monkeypatch):
    """``--compile`` reaches bench_kernels; compile=True without isolation is refused before anything is
    compiled (each child sets SHADELAB_COMPILE=1; compilation stays out of the default tests)."""
    from shadelab.lab import cli

    with pytest.raises(ValueError, match="fresh process"):
        bench.bench_kernels(sizes=(16,), repeats=1, keys=["phong_per_pixel"], isolate=False, compile=True)
    seen = {}
    monkeypatch.setattr(bench, "bench_kernels", lambda **kw: seen.update(kw) or [])
    assert cli.main(["bench", "kernels", "--sizes", "16", "--techniques", "phong_per_pixel", "--compile"]) == 0
    assert seen["compile"] is True and seen["sizes"] == (16,)


@pytest.mark.slow
def test_compile_startup_measures_a_cold_and_a_warm_process():
    """The cold compile (a new cache folder) costs more than the warm start that loads its artefacts."""
    start = bench.compile_startup(size=16)
    assert start["cold_s"] > start["warm_s"] > 0


def test_memory_benchmark_measures_a_fresh_process(tmp_path, capsys):
    """``shadelab bench memory``: one technique in a child process at B = 2; the peaks only grow from
    setup to G-buffer to kernel."""
    from shadelab.lab.cli import main

    assert main(["bench", "memory", "--sizes", "32", "--batch", "2", "--techniques", "phong_per_pixel",
                 "--out", str(tmp_path)]) == 0
    (ok,) = _csv(tmp_path / "memory.csv")
    assert (ok["technique"], ok["status"], ok["cameras"], ok["width"]) == ("phong_per_pixel", "ok", "2", "32")
    _numeric(ok, ["pixels", "setup_rss_mb", "gbuffer_rss_mb", "peak_rss_mb"])
    assert float(ok["setup_rss_mb"]) <= float(ok["gbuffer_rss_mb"]) <= float(ok["peak_rss_mb"]) < 4096
    assert "heaviest: phong_per_pixel" in capsys.readouterr().out


def test_a_failing_technique_is_a_failed_row(capsys):
    """The child's entry point reports an error as a failed result line (in this process: no child)."""
    import json

    bench._child(json.dumps({"key": "no_such_technique", "sizes": [16], "repeats": 1}))
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("@@shadelab-bench ")
    got = json.loads(line.split(" ", 1)[1])
    assert got["status"] == "failed" and "no_such_technique" in got["reason"] and got["rows"] == []


def test_the_gl_stand_in_frame_renders_the_same_geometry():
    """A scene the GLSL shader cannot shade (a Lambertian sphere in an environment) is drawn with the
    stand-in material and light: every foreground pixel of the G-buffer is lit in the GL frame."""
    import numpy as np

    import shadelab as sl

    scene = bench.bench_scene("lambert_sphere_studio")
    material, lights, note = bench.gl_stand_in(scene)
    assert note == "stand-in material and point light"
    with pytest.raises(ValueError):
        bench.gl_blinn_phong(scene, 32, 32)
    img = bench.gl_blinn_phong(scene, 32, 32, stand_in=material, lights=lights)
    mask = sl.rasterize(scene, 32, 32).mask[0].numpy()
    lit = img.max(axis=-1) > 0
    assert np.mean(lit[mask]) > 0.95 and not lit[~mask].any()


def test_the_glsl_blinn_phong_pass_shades_what_phong_per_pixel_does():
    """The GL comparison is only fair if it computes the same image: 8-bit display values agree."""
    import numpy as np

    import metrics
    import shadelab as sl
    from tests.conftest import ROOT

    scene = sl.load_scene(ROOT / "configs" / "bench" / "kernels_teapot.yaml")
    gb = sl.rasterize(scene, 96, 72)
    img = sl.technique("phong_per_pixel").shade(gb, scene, {})
    p99 = metrics.reference_p99(img, gb.mask)
    ours = np.round(metrics.tonemap(img, p99)[0].numpy() * 255)
    gl = bench.gl_blinn_phong(scene, 96, 72, exposure=1.0 / p99).astype(np.float64)
    diff = np.abs(gl - ours)[gb.mask[0].numpy()]
    assert diff.mean() < 0.5 and np.mean(diff <= 1) > 0.99


def test_a_child_past_its_memory_cap_stops_with_a_failed_row():
    """The shared machine's guard: a bench child whose resident set passes the cap exits with a failed
    result naming the cap (50 MiB: less than the imports alone)."""
    got = bench._run_isolated(key="phong_per_pixel", sizes=[16], repeats=1, rss_cap_mb=50)
    assert got["status"] == "failed" and "above 50 MiB" in got["reason"] and got["rows"] == []


def test_a_child_is_done_when_it_exits_whatever_it_left_running():
    """A fresh-process measurement ends with its child, not with whatever the child started: a process the
    child leaves behind holding its stdout (a compile worker, a daemon) must not keep the bench waiting."""
    import os
    import signal
    import sys

    code = ("import subprocess, sys; p = subprocess.Popen(['sleep', '60']); "
            "print('@@pid', p.pid, flush=True); print('done', file=sys.stderr)")
    status, out, err = bench.run_child([sys.executable, "-c", code], env=dict(os.environ), timeout=50)
    pid = int(next(line for line in out.splitlines() if line.startswith("@@pid")).split()[1])
    try:
        os.kill(pid, 0)                    # still alive: the bench did not wait for it
    finally:
        os.kill(pid, signal.SIGKILL)
    assert status == 0 and err.strip() == "done"
