"""Textures are looked up bilinearly by UV; height and normal maps perturb the shading normal."""

import math

import numpy as np
import torch

import shadelab as sl
from shadelab import imageio
from shadelab.brdf.texture import ImageTexture


def test_bilinear_lookup_at_texel_centres_and_between():
    img = torch.arange(12, dtype=torch.float64).reshape(3, 4, 1)        # row 0 is the top (v = 1)
    tex = ImageTexture(img)
    centre = torch.tensor([[(1 + 0.5) / 4, 1 - (2 + 0.5) / 3]], dtype=torch.float64)   # column 1, row 2
    assert tex.sample(centre).item() == img[2, 1, 0].item()
    between = torch.tensor([[(1 + 1.0) / 4, 1 - (2 + 0.5) / 3]], dtype=torch.float64)
    assert abs(tex.sample(between).item() - 0.5 * (img[2, 1, 0] + img[2, 2, 0]).item()) < 1e-12
    wrapped = centre + torch.tensor([[1.0, -2.0]], dtype=torch.float64)
    assert tex.sample(wrapped).item() == img[2, 1, 0].item()


def _plane_scene(material):
    return {"objects": [{"geometry": {"type": "plane", "size": 2.0}, "material": material}],
            "cameras": [{"position": [0, 2.5, 0.01], "look_at": [0, 0, 0], "fov_deg": 30}]}


def test_height_map_tilts_the_normal_by_blinn(tmp_path):
    """h(u, v) = u (a ramp): the plane P = (2u - 1, 0, 1 - 2v) displaced by A h tilts its normal to
    (-A dh/dx, 1, 0) normalised, dh/dx = 1/2."""
    w = 64
    ramp = np.tile(((np.arange(w) + 0.5) / w)[None, :, None], (w, 1, 1)).astype(np.float32)
    imageio.write_exr(tmp_path / "ramp.exr", ramp)
    amplitude = 0.4
    mat = {"type": "lambert", "height_map": {"texture": {"type": "texture", "path": str(tmp_path / "ramp.exr")},
                                             "amplitude": amplitude}}
    gb = sl.rasterize(sl.load_scene(_plane_scene(mat)), 32, 32, dtype=torch.float64)
    px = gb.pixels()
    uv = px.uv
    interior = (uv[:, 0] > 2 / w) & (uv[:, 0] < 1 - 2 / w)            # away from the ramp's wrap
    expected = torch.nn.functional.normalize(torch.tensor([-amplitude * 0.5, 1.0, 0.0], dtype=torch.float64), dim=0)
    assert interior.sum() > 100
    assert (px.shading_normal[interior] - expected).norm(dim=-1).max() < 1e-9
    assert torch.allclose(px.normal, torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64).expand_as(px.normal))


def test_normal_map_is_read_in_tangent_space(tmp_path):
    tilt = np.array([0.5 + 0.5 * math.sin(0.3), 0.5, 0.5 + 0.5 * math.cos(0.3)], dtype=np.float32)
    imageio.write_exr(tmp_path / "n.exr", np.tile(tilt, (4, 4, 1)))
    mat = {"type": "lambert", "normal_map": {"type": "texture", "path": str(tmp_path / "n.exr")}}
    gb = sl.rasterize(sl.load_scene(_plane_scene(mat)), 16, 16, dtype=torch.float64)
    px = gb.pixels()
    # the plane's tangent is +x and its normal +y: the map's (sin .3, 0, cos .3) is (sin .3, cos .3, 0)
    expected = torch.tensor([math.sin(0.3), math.cos(0.3), 0.0], dtype=torch.float64)
    assert (px.shading_normal - expected).norm(dim=-1).max() < 1e-6
    assert (px.tangent * px.shading_normal).sum(-1).abs().max() < 1e-12
