"""The benchmarks run end to end and report every stage (they report times; nothing asserts one)."""

import pytest

from shadelab.lab import bench


def test_raster_benchmark_reports_every_stage(capsys):
    rows = bench.bench_raster(sizes=(32,), repeats=1)
    assert rows[0]["size"] == 32
    assert set(rows[0]["channels"]) == {"position", "geometric_normal", "normal", "shading_normal", "tangent",
                                        "bitangent", "uv", "view", "depth"}
    assert "Embree" in capsys.readouterr().out


def test_reference_benchmark_reports_both_renderers(capsys):
    pytest.importorskip("mitsuba")
    out = bench.bench_reference(size=16, spps=(8, 16), truth_spp=64)
    assert len(out["rows"]) == 2 and out["pixels"] > 0
    text = capsys.readouterr().out
    assert "Mitsuba" in text and "time to relMSE" in text


def test_kernel_benchmark_reports_every_supporting_technique(capsys):
    rows = bench.bench_kernels(sizes=(32,), repeats=1)
    assert {r["technique"] for r in rows} >= {"phong_per_pixel"}
    assert all(r["kernel_s"] > 0 and r["bandwidth_fraction"] > 0 for r in rows)
    assert "GLSL" in capsys.readouterr().out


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
