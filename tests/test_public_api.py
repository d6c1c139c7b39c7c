"""DESIGN.md's data path, as outside code calls it."""

import torch

import shadelab as sl


def test_the_data_path_of_the_design():
    scene = sl.load_scene({"objects": [{"geometry": {"type": "sphere"}, "material": {"type": "blinn_phong"}}],
                           "lights": [{"type": "point", "position": [1, 2, 3]}], "cameras": [{"position": [0, 0, 3]}],
                           "shadows": False})
    gb = sl.rasterize(scene, width=32, height=24)
    ref = sl.render_reference(scene, gb, spp=8, seed=0, cache=False)
    assert isinstance(ref, sl.Reference) and ref.radiance.shape == (1, 24, 32, 3)
    tech = sl.technique("phong_per_pixel")
    img = tech.shade(gb, scene, tech.precompute(scene))
    scores = sl.compare(img, ref.radiance, gb.mask, ref.variance)
    assert scores["relmse"] < 1e-9 and {"rmse", "flip", "ssim", "psnr", "ref_noise"} <= set(scores)
    listed = sl.list_techniques()
    assert "phong_per_pixel" in listed and "dynamic_lighting" in listed["phong_per_pixel"]["capabilities"]
    assert torch.isfinite(img).all()
