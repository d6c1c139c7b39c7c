"""The README's examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _blocks(section: str) -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    body = text[text.index(f"## {section}"):]
    body = body[:body.index("\n## ", 3)]
    return {lang: code for lang, code in re.findall(r"```(\w+)\n(.*?)```", body, re.S)}


def test_the_plugin_example_runs_out_of_the_repository(tmp_path, clean_registry):
    from shadelab.lab.runner import run_experiment

    blocks = _blocks("Techniques outside the repository")
    (tmp_path / "my_flat.py").write_text(blocks["python"])
    (tmp_path / "flat.yaml").write_text(blocks["yaml"])
    result = run_experiment(tmp_path / "flat.yaml", out_dir=tmp_path / "out", workers=1, progress=False)
    rows = [r for r in result.rows if r["technique"] == "my_flat"]
    assert [r["status"] for r in rows] == ["ok", "ok"], rows
    # a white-furnace Lambertian sphere: kd x radiance is exact, so the right radiance scores ~0
    by_radiance = {r["knob_value"] if r["knob_value"] != "" else r["params"]: float(r["relmse"]) for r in rows}
    assert min(by_radiance.values()) < 1e-3 < max(by_radiance.values())
