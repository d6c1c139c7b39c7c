"""techniques._tables: texel centres, bilinear lookup with clamp to edge, quantisation with range scaling
(the texture unit of shadelab.brdf.texture, as the tables use it)."""

import math

import pytest
import torch

from shadelab.brdf.texture import PRECISIONS, dequantize
from techniques import _tables as T


def _values(tab, dtype=torch.float64):
    return dequantize(tab["data"], dtype, tab["scale"], tab["offset"])


def test_texel_centres_and_ends_domain():
    c = T.texel_centres(4, 0.0, 1.0)
    assert torch.allclose(c, torch.tensor([0.125, 0.375, 0.625, 0.875], dtype=torch.float64))
    lo, hi = T.ends_domain(5, 0.0, 1.0)
    assert torch.allclose(T.texel_centres(5, lo, hi), torch.linspace(0, 1, 5, dtype=torch.float64))


@pytest.mark.parametrize("ends", [False, True])
def test_lookup_hits_texels_at_their_centres_and_is_linear_between(ends):
    tab = T.build_1d(lambda x: torch.sin(3 * x), 16, 0.0, 2.0, ends=ends)
    lo, hi = tab["lo"][0], tab["hi"][0]
    centres = T.texel_centres(16, lo, hi)
    assert torch.allclose(T.lookup_1d(tab, centres), torch.sin(3 * centres), atol=1e-6)
    mid = 0.5 * (centres[3] + centres[4])                   # halfway: the mean of the two texels
    assert torch.allclose(T.lookup_1d(tab, mid[None].double()),
                          0.5 * torch.sin(3 * centres[3:5]).sum()[None], atol=1e-7)


def test_bilinear_is_exact_for_bilinear_functions_and_clamps_to_edge():
    f = lambda x, y: 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * y
    tab = T.build_2d(lambda x, y: torch.stack([f(x, y), -f(x, y)], -1), (8, 5), [0.0, -1.0], [1.0, 1.0])
    x = torch.rand(200, dtype=torch.float64) * 0.75 + 0.0625    # inside the outer texel centres
    y = torch.rand(200, dtype=torch.float64) * 1.6 - 0.8
    out = T.lookup_2d(tab, x, y)
    assert out.shape == (200, 2)
    assert torch.allclose(out[:, 0], f(x, y), atol=1e-5) and torch.allclose(out[:, 1], -f(x, y), atol=1e-5)
    # clamp to edge: far outside, and in the outer half texel, the edge texel's value
    far = T.lookup_2d(tab, torch.tensor([-5.0, 7.0], dtype=torch.float64), torch.tensor([-9.0, 9.0], dtype=torch.float64))
    c0, c1 = T.texel_centres(8, 0, 1), T.texel_centres(5, -1, 1)
    assert torch.allclose(far[:, 0], torch.tensor([f(c0[0], c1[0]), f(c0[-1], c1[-1])], dtype=torch.float64), atol=1e-5)
    nan = T.lookup_2d(tab, torch.tensor([math.nan], dtype=torch.float64), torch.tensor([0.0], dtype=torch.float64))
    assert torch.isfinite(nan).all()


def test_lookup_runs_in_the_coordinates_dtype():
    tab = T.build_1d(lambda x: x * x, 8, 0.0, 1.0, precision="8bit")
    for dt in (torch.float32, torch.float64):
        assert T.lookup_1d(tab, torch.rand(4, dtype=dt)).dtype == dt


def _table_of(v, precision):
    return T.build_1d(lambda x: v, v.shape[0], 0.0, 1.0, precision)


@pytest.mark.parametrize("precision,dtype,tol", [("fp32", torch.float32, 1e-7), ("fp16", torch.float16, 2 ** -11),
                                                  ("8bit", torch.uint8, 0.5 / 255)])
def test_quantisation_with_range_scaling(precision, dtype, tol):
    v = torch.linspace(0, 1, 1001, dtype=torch.float64) ** 3 * 3e5      # beyond fp16's 65504: range scaling
    tab = _table_of(v, precision)
    assert tab["data"].dtype == dtype and tab["offset"] == 0.0
    back = _values(tab)
    assert ((back - v).abs() <= tol * v.abs().max() + 1e-30 + (tol * v.abs() if precision != "8bit" else 0)).all()
    if precision != "fp32":
        assert tab["scale"] == pytest.approx(3e5)


def test_signed_8bit_tables():
    v = torch.linspace(-2, 1, 31, dtype=torch.float64)
    tab = _table_of(v, "8bit")
    assert tab["data"].dtype == torch.uint8 and tab["scale"] == 4.0 and tab["offset"] == -2.0    # [-2, 2]
    assert (_values(tab) - v).abs().max() <= 0.5 * 4.0 / 255 + 1e-12


def test_precision_ordering_of_a_table():
    x = torch.rand(5000, dtype=torch.float64)
    err = {}
    for p in PRECISIONS:
        tab = T.build_1d(lambda t: torch.exp(-8 * t), 256, 0.0, 1.0, precision=p, ends=True)
        err[p] = float((T.lookup_1d(tab, x) - torch.exp(-8 * x)).abs().max())
    assert err["fp32"] <= err["fp16"] < err["8bit"]


def test_bad_values_are_errors():
    with pytest.raises(ValueError, match="precision"):
        _table_of(torch.ones(3, dtype=torch.float64), "fp8")
    with pytest.raises(ValueError, match="not finite"):
        _table_of(torch.tensor([1.0, math.inf], dtype=torch.float64), "8bit")


def _oracle_bilinear(values, lo, hi, x, y):
    """A per-sample Python loop: the texture unit's bilinear filter with clamp to edge, written out."""
    r0, r1 = values.shape[0], values.shape[1]
    out = []
    for xs, ys in zip(x.tolist(), y.tolist()):
        s = min(max((xs - lo[0]) / (hi[0] - lo[0]) * r0 - 0.5, 0.0), r0 - 1.0)
        t = min(max((ys - lo[1]) / (hi[1] - lo[1]) * r1 - 0.5, 0.0), r1 - 1.0)
        i, j = min(int(math.floor(s)), r0 - 2), min(int(math.floor(t)), r1 - 2)
        a, b = s - i, t - j
        out.append((1 - a) * (1 - b) * values[i, j] + a * (1 - b) * values[i + 1, j]
                   + (1 - a) * b * values[i, j + 1] + a * b * values[i + 1, j + 1])
    return torch.stack(out)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_batched_lookup_matches_a_per_sample_loop(precision):
    tab = T.build_2d(lambda x, y: torch.stack([torch.exp(-3 * x * y), x - y, x * x], -1), (7, 11),
                     [0.0, -1.0], [2.0, 1.0], precision, ends=True)
    gen = torch.Generator().manual_seed(1)
    x = torch.rand(300, generator=gen, dtype=torch.float64) * 2.6 - 0.3     # inside and outside the domain
    y = torch.rand(300, generator=gen, dtype=torch.float64) * 2.6 - 1.3
    vals = _values(tab)
    assert torch.allclose(T.lookup_2d(tab, x, y), _oracle_bilinear(vals, tab["lo"], tab["hi"], x, y), atol=1e-12)
