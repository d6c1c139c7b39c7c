"""Cache keys hash the code each entry depends on, not the whole project (issue: editing one technique
must recompute that technique alone)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from shadelab.cache import Cache, code_files, code_hash

ROOT = Path(__file__).resolve().parents[2]


def _rel(files) -> set[str]:
    return {str(p.relative_to(ROOT)) for p in files if ROOT in p.parents}


def test_a_technique_depends_on_its_file_and_helpers_only():
    mine = _rel(code_files("techniques.shadow_map"))
    assert {"techniques/shadow_map.py", "techniques/_shadow.py", "techniques/common.py",
            "techniques/registry.py", "shadelab/brdf/base.py", "shadelab/lighting/lights.py"} <= mine
    others = {f"techniques/{k}.py" for k in ("shadow_volume", "phong_per_pixel", "horizon_map")}
    assert not mine & others
    assert not any(f.startswith(("shadelab/lab/", "metrics/")) for f in mine)


def test_the_reference_depends_on_no_technique():
    files = _rel(code_files("shadelab.reference.renderer"))
    assert "shadelab/reference/renderer.py" in files and "shadelab/brdf/microfacet.py" in files
    assert not any(f.startswith(("techniques/", "metrics/", "shadelab/lab/")) for f in files)


@pytest.fixture
def fake_lab(tmp_path, monkeypatch):
    """A package of two techniques and a helper that only the first imports."""
    pkg = tmp_path / "fakelab_codehash"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_helper.py").write_text("SCALE = 2.0\n")
    (pkg / "tech_a.py").write_text("from ._helper import SCALE\n\ndef precompute():\n    return SCALE\n")
    (pkg / "tech_b.py").write_text("def precompute():\n    return 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield pkg
    for name in [m for m in sys.modules if m.startswith("fakelab_codehash")]:
        del sys.modules[name]
    code_files.cache_clear()
    code_hash.cache_clear()


def _keys(cache: Cache) -> tuple[str, str]:
    code_files.cache_clear()
    code_hash.cache_clear()
    inputs = {"scene": {"geometry": "same"}}
    return (cache.key("precompute", inputs, code_hash("fakelab_codehash.tech_a")),
            cache.key("precompute", inputs, code_hash("fakelab_codehash.tech_b")))


def test_editing_one_technique_changes_its_key_alone(fake_lab, tmp_path):
    cache = Cache(tmp_path / "cache")
    a0, b0 = _keys(cache)
    assert a0 != b0
    (fake_lab / "tech_a.py").write_text((fake_lab / "tech_a.py").read_text() + "# edited\n")
    a1, b1 = _keys(cache)
    assert a1 != a0 and b1 == b0
    (fake_lab / "_helper.py").write_text("SCALE = 3.0\n")           # a helper only tech_a imports
    a2, b2 = _keys(cache)
    assert a2 != a1 and b2 == b0
    (fake_lab / "tech_b.py").write_text("def precompute():\n    return 2.0\n")
    a3, b3 = _keys(cache)
    assert a3 == a2 and b3 != b0


def test_entries_written_under_one_code_hash_are_not_read_under_another(tmp_path):
    cache = Cache(tmp_path / "cache")
    cache.put("precompute", {"x": 1}, {"v": 1}, code="aaa")
    assert cache.get("precompute", {"x": 1}, code="aaa") == {"v": 1}
    assert cache.get("precompute", {"x": 1}, code="bbb") is None
    assert cache.get("precompute", {"x": 1}) is None                 # no code named: the whole project
