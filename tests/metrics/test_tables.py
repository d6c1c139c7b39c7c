"""results.csv and results.md: column order, round-tripping floats, escaping, atomic writes."""

import csv
import json
import math

import numpy as np
import pytest
import torch

import metrics


def _rows():
    return [
        {"scene": "teapot_sky", "technique": "sh_irradiance", "params": json.dumps({"bands": 3}),
         "relmse": 1 / 3, "psnr": math.inf, "flip": 1e-300, "status": "ok", "noise_dominated": False},
        {"technique": "phong, \"per\" pixel", "scene": "teapot_sky", "relmse": float("nan"),
         "psnr": np.float32(0.1), "flip": torch.tensor(0.25, dtype=torch.float64), "status": "failed",
         "reason": "line one\nline two", "noise_dominated": True, "params": {"z": 1, "a": [1, 2]}},
    ]


def test_csv_round_trips_every_float_and_keeps_the_column_order(tmp_path):
    cols = ["scene", "technique", "params", "relmse", "psnr", "flip", "status", "reason", "noise_dominated"]
    path = metrics.write_csv(_rows(), tmp_path / "out" / "results.csv", cols)
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == ",".join(cols) and "\r" not in text
    with open(path, newline="", encoding="utf-8") as f:
        back = list(csv.DictReader(f))
    assert list(back[0]) == cols
    assert float(back[0]["relmse"]) == 1 / 3                     # exact round trip
    assert float(back[0]["flip"]) == 1e-300
    assert back[0]["psnr"] == "inf" and math.isnan(float(back[1]["relmse"]))
    assert float(back[1]["psnr"]) == float(np.float32(0.1))      # numpy scalar: its exact value
    assert back[1]["flip"] == "0.25"                              # 0-d torch tensor
    assert back[0]["reason"] == ""                                # missing -> empty
    assert back[1]["technique"] == 'phong, "per" pixel'           # quoted as needed
    assert back[1]["reason"] == "line one\nline two"
    assert back[0]["noise_dominated"] == "false" and back[1]["noise_dominated"] == "true"
    assert json.loads(back[1]["params"]) == {"a": [1, 2], "z": 1} and back[1]["params"].index('"a"') < \
        back[1]["params"].index('"z"')                            # dicts as sorted JSON
    assert [p.name for p in path.parent.iterdir()] == ["results.csv"]   # no temporary left behind


def test_csv_default_columns_extras_and_overwrite(tmp_path):
    path = tmp_path / "r.csv"
    metrics.write_csv([{"b": 1, "a": 2}, {"c": 3, "a": 4}], path)
    assert path.read_text().splitlines() == ["b,a,c", "1,2,", ",4,3"]
    with pytest.raises(ValueError, match="not among the columns: c"):
        metrics.write_csv([{"a": 1, "c": 2}], path, ["a"], extras="raise")
    assert path.read_text().splitlines()[0] == "b,a,c"           # a failed write leaves the old file
    metrics.write_csv([{"a": 1, "c": 2, "order": [0, 1]}], path, ["a"])   # columns select by default
    assert path.read_text() == "a\n1\n"
    assert len(metrics.RESULT_COLUMNS) == 19 and metrics.RESULT_COLUMNS[:4] == ("scene", "scene_params",
                                                                                "technique", "params")


def test_markdown_table_formatting():
    rows = [{"technique": "a|b", "relmse": 0.000123456, "n": 3, "ok": True},
            {"technique": "c", "relmse": float("inf"), "n": None, "ok": False}]
    md = metrics.markdown_table(rows, ["technique", "relmse", "n", "ok"], ".3g")
    assert md == ("| technique | relmse | n | ok |\n"
                  "|---|---:|---:|---|\n"
                  "| a\\|b | 0.000123 | 3 | true |\n"
                  "| c | inf |  | false |\n")
    md2 = metrics.markdown_table(rows[:1], ["relmse", "n"], {"relmse": ".2e"})
    assert md2.splitlines()[2] == "| 1.23e-04 | 3 |"


def test_format_cell():
    assert metrics.format_cell(0.1) == "0.1"
    assert metrics.format_cell(np.float64(2.5e-17)) == "2.5e-17"
    assert metrics.format_cell(np.int64(7)) == "7"
    assert metrics.format_cell(-math.inf) == "-inf"
    assert metrics.format_cell(None) == ""
