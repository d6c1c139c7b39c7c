"""Shared fixtures: probe scenes as dicts (small, so the default suite stays fast)."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def teapot_on_plane(cameras=None) -> dict:
    return {
        "objects": [
            {"name": "teapot", "geometry": {"type": "teapot", "subdivisions": 2},
             "material": {"type": "blinn_phong", "exponent": 40}},
            {"name": "ground", "geometry": {"type": "plane", "size": 5},
             "transform": {"translate": [0, -0.49, 0]}, "material": {"type": "lambert"}},
            {"name": "ball", "geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 2},
             "transform": {"translate": [0.3, 0.0, 1.1]}, "material": {"type": "lambert"}},
        ],
        "lights": [{"type": "point", "position": [2, 3, 2], "intensity": [10, 10, 10]}],
        "cameras": cameras or [{"position": [0, 1, 3]}, {"position": [2, 1, 2]}, {"position": [-3, 0.3, 0.2]}],
    }


@pytest.fixture
def teapot_scene_dict() -> dict:
    return copy.deepcopy(teapot_on_plane())


@pytest.fixture
def clean_registry():
    """The technique registry as it was before the test: plugins a test registers are forgotten after it,
    so later tests (the catalogue's, Figure 11's) see the repository's techniques only."""
    import techniques.registry as R
    before = dict(R.REGISTRY)
    yield
    for key in set(R.REGISTRY) - set(before):
        del R.REGISTRY[key]
    for name in [m for m in sys.modules if m.startswith(("shadelab_plugin_", "fake_dist_plugin"))]:
        del sys.modules[name]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session", autouse=True)
def _session_cache(tmp_path_factory):
    """Caches (references, precomputes) go to a per-session folder, shared by all tests of the run."""
    import os
    old = os.environ.get("SHADELAB_CACHE")
    os.environ["SHADELAB_CACHE"] = str(tmp_path_factory.mktemp("shadelab-cache"))
    yield
    if old is None:
        os.environ.pop("SHADELAB_CACHE", None)
    else:
        os.environ["SHADELAB_CACHE"] = old


def sidak_z(alpha: float, m: int, df: float | None = None) -> float:
    """Two-sided threshold for m tests at family-wise level alpha (Sidak): normal, or Student's t with
    ``df`` degrees of freedom when the variance is estimated (e.g. from R replicas: df = R - 1)."""
    from scipy.stats import norm, t
    per = 1.0 - (1.0 - alpha) ** (1.0 / max(m, 1))
    return float(norm.isf(per / 2.0) if df is None else t.isf(per / 2.0, df))
