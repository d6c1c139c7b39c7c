"""Pareto fronts and time-against-error plots."""

import json
import math

import numpy as np
import pytest
from PIL import Image

import metrics


def test_pareto_front_on_a_constructed_set():
    pts = [(1.0, 10.0),   # 0 front (fastest)
           (2.0, 5.0),    # 1 front
           (2.0, 6.0),    # 2 dominated by 1 (same time, worse error)
           (3.0, 5.0),    # 3 dominated by 1 (slower, same error)
           (4.0, 1.0),    # 4 front
           (5.0, 2.0),    # 5 dominated by 4
           (4.0, 1.0),    # 6 duplicate of 4: kept
           (0.5, math.nan),  # 7 NaN: never on the front
           (10.0, 0.5)]   # 8 front (most accurate)
    assert metrics.pareto_front(pts) == [0, 1, 4, 6, 8]
    assert metrics.pareto_front(np.array(pts)[[4, 5]]) == [0]
    assert metrics.pareto_front([]) == []


def test_knob_order_from_params_json_and_from_a_knob_field():
    rows = [{"params": json.dumps({"resolution": 256, "mode": "x"})},
            {"params": json.dumps({"resolution": 16, "mode": "x"})},
            {"params": json.dumps({"resolution": 64, "mode": "x"})}]
    order, labels = metrics.knob_order(rows)
    assert order == [1, 2, 0]
    assert labels == ["resolution=256", "resolution=16", "resolution=64"]
    named = [dict(r, knob="resolution") for r in rows]                    # the field names the knob
    assert metrics.knob_order(named, knob_key="knob")[0] == [1, 2, 0]
    valued = [{"params": "{}", "knob": k} for k in (3, 1, 2)]               # the field holds its value
    order, labels = metrics.knob_order(valued, knob_key="knob")
    assert order == [1, 2, 0] and labels == ["knob=3", "knob=1", "knob=2"]


def _rows():
    rows = []
    for tech, base in (("sh_irradiance", 1.0), ("env_phong", 3.0)):
        for k in (9, 1, 4):                                       # out of knob order on purpose
            rows.append({"scene": "teapot_sky", "scene_params": "{}", "technique": tech,
                         "params": json.dumps({"bands": k}), "shade_s": str(1e-3 * base * k),
                         "relmse": 0.1 / (k * base), "status": "ok"})
    rows.append({"scene": "teapot_sky", "scene_params": "{}", "technique": "broken", "params": "{}",
                 "shade_s": "", "relmse": "", "status": "failed"})
    rows.append({"scene": "other", "scene_params": "{}", "technique": "x", "params": "{}", "shade_s": 1.0,
                 "relmse": 1.0, "status": "ok"})
    return rows


def test_plot_is_written_as_a_valid_png(tmp_path):
    path = metrics.plot_time_vs_error(_rows(), tmp_path / "plots" / "pareto_teapot_sky.png", "teapot_sky",
                                      knob_key="knob")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (840, 600)
    assert [p.name for p in path.parent.iterdir()] == ["pareto_teapot_sky.png"]


def test_plot_refuses_mixed_scene_points_and_higher_is_better_metrics(tmp_path):
    rows = _rows()
    rows[0] = dict(rows[0], scene_params=json.dumps({"roughness": 0.2}))
    with pytest.raises(ValueError, match="2 scene points"):
        metrics.plot_time_vs_error(rows, tmp_path / "p.png", "teapot_sky")
    path = metrics.plot_time_vs_error(rows, tmp_path / "p.png", "teapot_sky", scene_params={})
    assert path.exists()
    # the caller's own selection of one scene point, titled with any label (as the runner does)
    one = [r for r in _rows() if r["scene"] == "teapot_sky" and r["status"] == "ok"]
    for r in one:
        r["knob_value"] = json.loads(r["params"])["bands"]
    assert metrics.scene_point_rows(one, "teapot_sky {}") == one
    path = metrics.plot_time_vs_error(one, tmp_path / "r.png", scene="teapot_sky {}", knob_key="knob_value")
    assert path.read_bytes()[:4] == b"\x89PNG"
    # from all rows, the scene's are picked by name
    assert {r["scene"] for r in metrics.scene_point_rows(_rows(), "teapot_sky")} == {"teapot_sky"}
    assert len(metrics.scene_point_rows(_rows(), "teapot_sky")) == 7
    with pytest.raises(ValueError, match="higher-is-better"):
        metrics.plot_time_vs_error(_rows(), tmp_path / "q.png", "teapot_sky", error_key="ssim")
    empty = metrics.plot_time_vs_error([], tmp_path / "empty.png", "nothing")
    assert empty.read_bytes()[:4] == b"\x89PNG"


def test_a_technique_swept_along_two_parameters_draws_one_curve_per_non_knob_value():
    """A knob sweep crossed with a precision sweep is several curves, not one zigzag through all rows."""
    rows = [{"technique": "tables", "knob": "resolution", "params": json.dumps({"resolution": r, "precision": p})}
            for p in ("8bit", "fp32") for r in (8, 64)]
    rows.append({"technique": "plain", "knob": "", "params": json.dumps({"resolution": 3})})
    names = metrics.curve_names(rows)
    assert names == ["tables (precision=8bit)"] * 2 + ["tables (precision=fp32)"] * 2 + ["plain"]
    fixed = [dict(r, params=json.dumps({"resolution": json.loads(r["params"])["resolution"], "precision": "fp16"}))
             for r in rows[:4]]
    assert metrics.curve_names(fixed) == ["tables"] * 4          # a parameter that never varies is not named


def test_entries_of_one_technique_are_told_apart_and_a_fixed_knob_entry_is_one_curve():
    """Two resolution sweeps that differ in a fixed filter are two curves; an entry that holds the knob
    fixed and sweeps the bias is one curve along the bias, not one point per bias."""
    rows = []
    for entry, filt in ((0, "nearest"), (1, "pcf2")):
        rows += [{"technique": "sm", "knob": "resolution", "entry": entry,
                  "params": json.dumps({"resolution": r, "filter": filt, "bias": 0.05})} for r in (64, 256)]
    rows += [{"technique": "sm", "knob": "resolution", "entry": 2,
              "params": json.dumps({"resolution": 512, "filter": "pcf2", "bias": b})} for b in (0.0, 0.1)]
    names = metrics.curve_names(rows)
    assert names == ["sm (bias=0.05, filter=nearest)"] * 2 + ["sm (bias=0.05, filter=pcf2)"] * 2 \
        + ["sm (bias swept, filter=pcf2)"] * 2
