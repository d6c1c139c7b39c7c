"""The benchmarks run end to end and report every stage (they report times; nothing asserts one)."""

import pytest

from shadelab import bench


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
