"""The texture unit of shadelab.brdf.texture: one sampler (wrap, filter) and one quantiser (precision) for
every texel grid (material textures, lookup tables, horizon, parabolic and environment maps)."""

import math

import pytest
import torch

from shadelab.brdf import texture as T
from shadelab.lighting.parameterizations import (paraboloid_coords, paraboloid_direction, paraboloid_project,
                                                 paraboloid_unproject)

F64 = torch.float64


def test_texel_coordinates_put_texel_centres_on_integers():
    c = T.texel_centres(4, -1.0, 1.0)
    assert torch.equal(c, torch.tensor([-0.75, -0.25, 0.25, 0.75], dtype=F64))
    assert torch.equal(T.texel_coordinate(c, 4, -1.0, 1.0), torch.arange(4, dtype=F64))


def test_linear_lookup_clamps_to_edge_and_reads_nan_as_texel_zero():
    table = torch.tensor([[1.0], [3.0], [7.0]], dtype=F64)
    x = torch.tensor([0.0, 0.5, 1.0, 1.25, 2.0, -3.0, 9.0, math.nan], dtype=F64)
    out = T.sample_1d(table, x)[:, 0]
    assert torch.equal(out, torch.tensor([1.0, 2.0, 3.0, 4.0, 7.0, 1.0, 7.0, 1.0], dtype=F64))


def test_repeat_wraps_and_nearest_takes_the_texel_whose_cell_holds_the_point():
    table = torch.tensor([10.0, 20.0, 30.0, 40.0], dtype=F64)
    x = torch.tensor([3.5, -0.5, 4.0], dtype=F64)
    assert torch.equal(T.sample_1d(table, x, wrap="repeat"), torch.tensor([25.0, 25.0, 10.0], dtype=F64))
    y = torch.tensor([0.49, 0.51, 3.6, -2.0], dtype=F64)
    assert torch.equal(T.sample_1d(table, y, filter="nearest"), torch.tensor([10.0, 20.0, 40.0, 10.0], dtype=F64))
    assert torch.equal(T.sample_1d(table, y, wrap="repeat", filter="nearest"),
                       torch.tensor([10.0, 20.0, 10.0, 30.0], dtype=F64))
    with pytest.raises(ValueError, match="wrap"):
        T.sample_1d(table, y, wrap="mirror")
    with pytest.raises(ValueError, match="filter"):
        T.sample_1d(table, y, filter="cubic")


def test_bilinear_is_exact_for_bilinear_functions_and_its_taps_are_the_same_operator():
    h, w = 5, 7
    yy, xx = torch.meshgrid(torch.arange(h, dtype=F64), torch.arange(w, dtype=F64), indexing="ij")
    image = torch.stack([1 + 2 * xx - 3 * yy + 0.5 * xx * yy, xx], -1)                 # [H, W, 2]
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(300, generator=gen, dtype=F64) * (w - 1)
    y = torch.rand(300, generator=gen, dtype=F64) * (h - 1)
    out = T.sample_2d(image, x, y)
    assert torch.allclose(out[:, 0], 1 + 2 * x - 3 * y + 0.5 * x * y, atol=1e-12)
    idx, wts = T.bilinear_taps(x - 3.0, y + 2.0, w, h)                                  # clamped too
    assert torch.allclose(wts.sum(-1), torch.ones(300, dtype=F64))
    flat = image.reshape(h * w, 2)
    assert torch.allclose((flat[idx] * wts[..., None]).sum(1), T.sample_2d(image, x - 3.0, y + 2.0), atol=1e-12)


def test_layers_and_channels_select_per_point():
    images = torch.arange(2 * 2 * 3 * 4, dtype=F64).reshape(2, 2, 3, 4)                 # [L, H, W, C]
    layer = torch.tensor([1, 0])
    x, y = torch.tensor([2.0, 0.0], dtype=F64), torch.tensor([1.0, 0.0], dtype=F64)
    assert torch.equal(T.sample_2d(images, x, y, layer=layer), torch.stack([images[1, 1, 2], images[0, 0, 0]]))
    channel = torch.tensor([3, 1])
    assert torch.equal(T.sample_2d(images[0], x, y, channel=channel),
                       torch.stack([images[0, 1, 2, 3], images[0, 0, 0, 1]]))
    f32 = T.sample_2d(images[0], x, y, dtype=torch.float32)
    assert f32.dtype == torch.float32


@pytest.mark.parametrize("precision,dtype,step", [("8bit", torch.uint8, 1 / 255), ("fp16", torch.float16, 2 ** -11),
                                                  ("fp32", torch.float32, 2 ** -24)])
def test_quantise_with_range_scaling_round_trips_to_its_precision(precision, dtype, step):
    v = torch.linspace(-3.0, 5.0, 801, dtype=F64)
    scale, offset = 8.0, -3.0
    texels = T.quantize(v, precision, scale, offset)
    assert texels.dtype == dtype
    back = T.dequantize(texels, F64, scale, offset)
    assert float((back - v).abs().max()) <= 0.5 * step * 8.0 * (1 + 1e-9) + 1e-12
    # a 2x1 table of stored texels is filtered on the values they stand for
    table = T.quantize(torch.tensor([-3.0, 5.0], dtype=F64), precision, scale, offset)
    mid = T.sample_1d(table, torch.tensor([0.5], dtype=F64), scale=scale, offset=offset)
    assert float(mid) == pytest.approx(1.0, abs=1e-6)


def test_8bit_clamps_to_its_range_and_an_unknown_precision_is_named():
    codes = T.quantize(torch.tensor([-1.0, 0.5, 2.0], dtype=F64), "8bit")
    assert codes.tolist() == [0, 128, 255]
    with pytest.raises(ValueError, match="precision"):
        T.quantize(torch.ones(2), "fp8")
    assert T.PRECISIONS == ("8bit", "fp16", "fp32")


def test_value_range_of_constants_and_textures():
    assert T.value_range(torch.tensor([2.0, -1.0])) == (-1.0, 2.0)
    assert T.value_range(T.CheckerTexture(torch.tensor([1.0]), torch.tensor([4.0]))) == (1.0, 4.0)
    assert T.value_range(T.ImageTexture(torch.tensor([[[0.5], [3.0]]], dtype=F64))) == (0.5, 3.0)


def test_the_parabolic_map_and_its_inverse():
    gen = torch.Generator().manual_seed(3)
    d = torch.nn.functional.normalize(torch.randn(500, 3, generator=gen, dtype=F64), dim=-1)
    xy = paraboloid_project(d)
    assert float(xy.norm(dim=-1).max()) <= 1.0 + 1e-12
    sign = torch.where(d[:, 2] < 0, -1.0, 1.0).to(F64)
    assert torch.allclose(paraboloid_unproject(xy[:, 0], xy[:, 1], sign), d, atol=1e-12)
    side, st = paraboloid_coords(d)
    back, inside = paraboloid_direction(side, st)
    assert inside.all() and torch.allclose(back, d, atol=1e-12)
    # outside the unit disc the inverse continues onto the other hemisphere (techniques._factor's tables)
    assert float(paraboloid_unproject(torch.tensor([1.5], dtype=F64), torch.tensor([0.0], dtype=F64))[0, 2]) < 0
