"""The command line: the main job writes its pictures; bad input is one line and status 2."""

import subprocess
import sys

from shadelab.lab.cli import main
from tests.conftest import ROOT


def test_gbuffers_writes_pictures_for_every_scene_and_camera(tmp_path):
    assert main(["gbuffers", str(ROOT / "configs" / "quickstart.yaml"), "--out", str(tmp_path), "--size", "48", "32"]) == 0
    sheets = sorted(p.name for p in tmp_path.glob("*_sheet.png"))
    assert sheets == ["spheres_occlusion_cam0_sheet.png", "teapot_point_cam0_sheet.png",
                      "teapot_point_cam1_sheet.png", "vase_file_cam0_sheet.png"]
    assert (tmp_path / "teapot_point_cam1_normal.png").stat().st_size > 0


def test_bad_scene_file_is_one_line_with_status_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [{geometry: {type: sphere, radius: -2}}]\ncameras: [{position: [0, 0, 3]}]\n")
    r = subprocess.run([sys.executable, "-m", "shadelab.lab.cli", "gbuffers", str(bad), "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "objects[0].geometry.radius" in r.stderr and str(bad) in r.stderr
