"""The fast texture unit (issue 14, goal 2): ``sample_1d`` / ``sample_2d`` gather their taps as rows of the
flattened image (a small image's texel quads in one row) and filter in place, with the arithmetic of
the module docstring's GL_LINEAR. Checked bit for bit against the per-tap advanced-indexing sampler they
replace (kept here as the oracle), over wraps, filters, layers, channels, stored precisions, dtypes,
both gathers (quads and four taps) and degenerate axes of one texel."""

import zlib

import pytest
import torch

from shadelab.brdf import texture as T

F64 = torch.float64


def _oracle_taps(x, count, wrap, filter):
    if filter == "nearest":
        i = torch.floor(torch.nan_to_num(x, nan=0.0) + 0.5)
        i = i.long() % count if wrap == "repeat" else i.clamp(0, count - 1).long()
        return i, i, torch.zeros_like(x)
    if wrap == "repeat":
        f = torch.floor(x)
        i = f.long()
        return i % count, (i + 1) % count, x - f
    s = torch.nan_to_num(x, nan=0.0).clamp(0.0, float(count - 1))
    i0 = torch.floor(s).clamp(max=max(count - 2, 0)).long()
    return i0, (i0 + 1).clamp(max=count - 1), s - i0.to(s.dtype)


def _w(w, like):
    return w.reshape(w.shape + (1,) * (like.dim() - w.dim()))


def _oracle_2d(image, x, y, wrap="clamp", filter="linear", scale=1.0, offset=0.0, layer=None, channel=None,
               dtype=None):
    """The sampler before issue 14: one advanced-indexing read per tap, out-of-place filter."""
    dtype = dtype or x.dtype
    axis = 0 if layer is None else 1
    x0, x1, wx = _oracle_taps(x, image.shape[axis + 1], wrap, filter)
    y0, y1, wy = _oracle_taps(y, image.shape[axis], wrap, filter)

    def texel(yy, xx):
        index = (yy, xx) if layer is None else (layer, yy, xx)
        if channel is not None:
            index = index + (channel,)
        return T.dequantize(image[index], dtype, scale, offset)

    if filter == "nearest":
        return texel(y0, x0)
    a, b, c, d = texel(y0, x0), texel(y0, x1), texel(y1, x0), texel(y1, x1)
    wx, wy = _w(wx.to(dtype), a), _w(wy.to(dtype), a)
    top = a + wx * (b - a)
    bottom = c + wx * (d - c)
    return top + wy * (bottom - top)


def _oracle_1d(table, x, wrap="clamp", filter="linear", scale=1.0, offset=0.0, dtype=None):
    dtype = dtype or x.dtype
    i0, i1, w = _oracle_taps(x, table.shape[0], wrap, filter)
    a = T.dequantize(table[i0], dtype, scale, offset)
    if filter == "nearest":
        return a
    b = T.dequantize(table[i1], dtype, scale, offset)
    return a + _w(w.to(dtype), a) * (b - a)


def _points(n, w, h, dtype, gen):
    x = (torch.rand(n, generator=gen, dtype=F64) * (w + 4) - 2).to(dtype)      # outside the grid too
    y = (torch.rand(n, generator=gen, dtype=F64) * (h + 4) - 2).to(dtype)
    x[:5] = torch.tensor([0.0, w - 1.0, float("nan"), -7.0, w + 9.0], dtype=F64).to(dtype)
    y[:5] = torch.tensor([h - 1.0, 0.0, 0.5, float("nan"), -0.25], dtype=F64).to(dtype)
    return x, y


@pytest.mark.parametrize("wrap", ["clamp", "repeat"])
@pytest.mark.parametrize("filter", ["linear", "nearest"])
@pytest.mark.parametrize("shape", [(5, 7), (1, 6), (4, 1), (1, 1)])
@pytest.mark.parametrize("n", [40, 2000])                    # 2000: texel quads; 40: the four-tap gather
def test_sample_2d_is_the_per_tap_sampler_bit_for_bit(wrap, filter, shape, n):
    gen = torch.Generator().manual_seed(zlib.crc32(repr((wrap, filter, shape, n)).encode()))
    h, w = shape
    layers, k, c = 3, 4, 3
    images = torch.rand(layers, h, w, k, c, generator=gen, dtype=F64) * 10 - 2
    for dtype in (F64, torch.float32):
        x, y = _points(n, w, h, dtype, gen)
        if wrap == "repeat":                                 # the old sampler's long() of NaN is undefined
            x, y = torch.nan_to_num(x), torch.nan_to_num(y)
        layer = torch.randint(0, layers, (n,), generator=gen)
        channel = torch.randint(0, k, (n,), generator=gen)
        img = images.to(dtype)
        cases = [dict(image=img[0, :, :, 0]), dict(image=img[0].reshape(h, w, k * c)),
                 dict(image=img.reshape(layers, h, w, k * c), layer=layer), dict(image=img, layer=layer, channel=channel),
                 dict(image=img[1], channel=channel), dict(image=img[2, :, :, :, 1], channel=channel),
                 dict(image=img[0, :, :, 0], dtype=F64 if dtype == torch.float32 else torch.float32)]
        for case in cases:
            got = T.sample_2d(x=x, y=y, wrap=wrap, filter=filter, **case)
            want = _oracle_2d(x=x, y=y, wrap=wrap, filter=filter, **case)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert torch.equal(got, want), (case.keys(), float((got - want).abs().max()))


@pytest.mark.parametrize("precision", ["8bit", "fp16", "fp32"])
def test_stored_precisions_and_range_scaling_filter_the_same_values(precision):
    gen = torch.Generator().manual_seed(5)
    values = torch.rand(6, 9, 3, generator=gen, dtype=F64) * 8 - 3
    texels = T.quantize(values, precision, 8.0, -3.0)
    for n in (30, 500):
        x, y = _points(n, 9, 6, F64, gen)
        for dtype in (F64, torch.float32):
            got = T.sample_2d(texels, x, y, scale=8.0, offset=-3.0, dtype=dtype)
            want = _oracle_2d(texels, x, y, scale=8.0, offset=-3.0, dtype=dtype)
            assert torch.equal(got, want)


def test_coordinates_of_any_broadcast_shape_and_a_non_contiguous_image():
    gen = torch.Generator().manual_seed(9)
    faces = torch.rand(6, 8, 8, 6, generator=gen)[..., ::2]                # a strided [6, 8, 8, 3] view
    x = torch.rand(7, 50, generator=gen) * 7
    y = torch.rand(7, 50, generator=gen) * 7
    layer = torch.randint(0, 6, (7, 50), generator=gen)
    got = T.sample_2d(faces, x, y, layer=layer)
    assert got.shape == (7, 50, 3) and torch.equal(got, _oracle_2d(faces, x, y, layer=layer))
    row = T.sample_2d(faces[0], x[:1], y)                                  # x [1, 50] against y [7, 50]
    assert torch.equal(row, _oracle_2d(faces[0], x[:1], y))


@pytest.mark.parametrize("wrap", ["clamp", "repeat"])
@pytest.mark.parametrize("filter", ["linear", "nearest"])
@pytest.mark.parametrize("count", [1, 2, 9])
def test_sample_1d_is_the_per_tap_sampler_bit_for_bit(wrap, filter, count):
    gen = torch.Generator().manual_seed(count)
    table = torch.rand(count, 2, 3, generator=gen, dtype=F64)
    for dtype in (F64, torch.float32):
        x = (torch.rand(4, 100, generator=gen, dtype=F64) * (count + 4) - 2).to(dtype)
        if wrap == "clamp":
            x[0, :3] = torch.tensor([float("nan"), float("inf"), -float("inf")])
        for tab in (table.to(dtype), table[:, 0, 0]):
            assert torch.equal(T.sample_1d(tab, x, wrap, filter), _oracle_1d(tab, x, wrap, filter))


def test_taps_pair_each_first_texel_with_its_neighbour():
    x = torch.tensor([-3.0, 0.0, 0.3, 3.99, 4.0, 11.5], dtype=F64)
    for wrap in ("clamp", "repeat"):
        i0, i1, w = T.taps_1d(x, 5, wrap)
        o0, o1, ow = _oracle_taps(x, 5, wrap, "linear")
        assert torch.equal(i0, o0) and torch.equal(i1, o1) and torch.equal(w, ow)
        assert torch.equal(i1, (i0 + 1) % 5) if wrap == "repeat" else torch.equal(i1, i0 + 1)
