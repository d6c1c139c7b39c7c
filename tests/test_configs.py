"""Every shipped config validates: scene files load, experiment files expand (no stale key or path)."""

from pathlib import Path

import pytest

import shadelab as sl
from shadelab.lab.experiment import load_experiment

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "configs" / "scenes").glob("*.yaml")) + sorted((ROOT / "configs" / "bench").glob("*.yaml"))
EXPERIMENTS = sorted((ROOT / "configs").glob("*.yaml")) + sorted((ROOT / "configs" / "sweeps").glob("*.yaml"))


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_scene_file_loads(path):
    scene = sl.load_scene(path)
    assert scene.objects and scene.cameras


@pytest.mark.parametrize("path", EXPERIMENTS, ids=[p.stem for p in EXPERIMENTS])
def test_experiment_file_expands(path, tmp_path):
    exp = load_experiment(path, out_dir=tmp_path)
    assert exp.scene_points and exp.technique_points
    assert all(any(tp.applies_to(sp.name) for tp in exp.technique_points) for sp in exp.scene_points)
