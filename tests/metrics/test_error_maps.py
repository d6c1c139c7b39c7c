"""False-colour error maps and the image files of a run."""

import matplotlib
import numpy as np
import pytest
import torch
from PIL import Image

import metrics
from shadelab.imageio import read_exr

MAGMA = matplotlib.colormaps["magma"]


def _scene():
    ref = torch.zeros(2, 24, 24, 3, dtype=torch.float64)
    mask = torch.zeros(2, 24, 24, dtype=torch.bool)
    mask[:, 4:20, 4:20] = True
    ref[mask] = 1.0
    return ref, mask


def test_relmse_map_scale_is_the_documented_log_scale():
    ref, mask = _scene()
    img = ref.clone()
    # relMSE per pixel (y = 1): d^2 / 1.01; pick d for e = 1e-5 (bottom), 10^-3.5 (0.3 of the 5 decades), 1 (top)
    for col, e in ((5, 1e-5), (10, 10 ** -3.5), (15, 1.0)):
        img[:, 4:20, col] += np.sqrt(e * 1.01)
    out = metrics.error_map(img, ref, mask, "relmse")
    assert out.shape == (2, 24, 24, 3) and out.dtype == np.float32
    assert out.min() >= 0.0 and out.max() <= 1.0
    np.testing.assert_allclose(out[0, 8, 5], MAGMA(0.0)[:3], atol=1e-6)
    np.testing.assert_allclose(out[0, 8, 10], MAGMA(0.3)[:3], atol=1e-6)
    np.testing.assert_allclose(out[0, 8, 15], MAGMA(1.0)[:3], atol=1e-6)
    np.testing.assert_allclose(out[0, 8, 6], MAGMA(0.0)[:3], atol=1e-6)           # no error: magma(0)
    np.testing.assert_allclose(out[0, 0, 0], metrics.error_maps.ERROR_MAP_BACKGROUND)  # background grey


def test_abs_and_flip_maps_brighten_with_error():
    ref, mask = _scene()
    small, large = ref * 1.01, ref * 1.3
    for kind in ("abs", "flip"):
        a = metrics.error_map(small, ref, mask, kind)
        b = metrics.error_map(large, ref, mask, kind)
        lum = lambda im: float(im[mask.numpy()].mean())
        assert lum(b) > lum(a), kind
    # abs: |x - y| / p99 on log10 [1e-3, 1]; here p99 = 1, |d| = 0.1 -> two thirds of the way
    out = metrics.error_map(ref * 1.1, ref, mask, "abs")
    np.testing.assert_allclose(out[0, 10, 10], MAGMA(2 / 3)[:3], atol=2e-3)       # magma has 256 entries
    with pytest.raises(ValueError, match="known: relmse, abs, flip"):
        metrics.error_map(ref, ref, mask, "psnr")


def test_write_images_and_error_maps(tmp_path):
    ref, mask = _scene()
    img = ref * 1.2
    p99 = metrics.reference_p99(ref, mask)
    written = metrics.write_images(tmp_path, "tech", img, p99)
    assert sorted(p.name for p in written) == ["tech_cam0.exr", "tech_cam0.png", "tech_cam1.exr", "tech_cam1.png"]
    np.testing.assert_array_equal(read_exr(tmp_path / "tech_cam1.exr"), img[1].float().numpy())
    with Image.open(tmp_path / "tech_cam0.png") as im:
        px = np.asarray(im)
    assert px.shape == (24, 24, 3) and px[10, 10, 0] == 255 and px[0, 0, 0] == 0      # saturated at p99
    maps = metrics.write_error_maps(tmp_path / "err", "tech", img, ref, mask, kinds=("relmse", "abs"))
    assert sorted(p.name for p in maps) == ["tech_err-abs_cam0.png", "tech_err-abs_cam1.png",
                                            "tech_err-relmse_cam0.png", "tech_err-relmse_cam1.png"]
    for p in maps:
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size == (24, 24)
