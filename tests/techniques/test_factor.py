"""techniques._factor (survey §6.2.3, the parabolic maps of [36] and [51]): the batched lookups and the
component-wise half/difference frame of issue 14's faster kernels, against the forms they replace.

- :func:`techniques._factor.lookup_rows` (K maps, one gather a tap) gives the same bits as
  :func:`shadelab.brdf.texture.sample_2d` of each map alone at its directions (GL_LINEAR, clamp to edge),
  in float32 and float64, on maps of 2, 3 and 16 texels a side, with directions on the rim, below the
  horizon and exactly on it (the rim's lookups).
- :func:`techniques._factor.half_difference` written on components is the Gram-Schmidt frame of
  :func:`techniques._factor._gram_schmidt` (float64, 1e-14), and :func:`from_half_difference` inverts it.
"""

from __future__ import annotations

import pytest
import torch

from shadelab.brdf import texture
from techniques import _factor as fx

F64 = torch.float64


def _directions(n: int, dtype, seed: int = 0) -> torch.Tensor:
    """Unit directions ``[n, 3]``: most above the horizon, a tenth below it, a tenth exactly on it."""
    g = torch.Generator().manual_seed(seed)
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=F64), dim=-1)
    d[:, 2] = d[:, 2].abs()
    d[: n // 10, 2] *= -1.0
    d[n // 10: n // 5, 2] = 0.0
    return torch.nn.functional.normalize(d, dim=-1).to(dtype)


@pytest.mark.parametrize("dtype", [torch.float32, F64])
@pytest.mark.parametrize("res", [2, 3, 16])
def test_batched_lookups_are_sample_2d_bit_for_bit(dtype, res):
    g = torch.Generator().manual_seed(res)
    tables = [torch.randn(res, res, 6, generator=g).to(torch.float32) for _ in range(3)]
    dirs = [_directions(997, dtype, seed) for seed in range(3)]
    got = fx.lookup_rows(tables, dirs)                                       # [C, K, M]
    assert got.shape == (6, 3, 997) and got.dtype == dtype
    for k, (table, d) in enumerate(zip(tables, dirs)):
        st = fx.to_parabolic(d)
        want = texture.sample_2d(table, texture.texel_coordinate(st[:, 0], res, -1.0, 1.0),
                                 texture.texel_coordinate(st[:, 1], res, -1.0, 1.0))
        assert torch.equal(got[:, k].T, want), k
        assert torch.equal(fx.lookup(table, d), want), k


def test_half_difference_is_the_gram_schmidt_frame():
    wi, wo = _directions(4000, F64, 1), _directions(4000, F64, 2)
    wi[:, 2], wo[:, 2] = wi[:, 2].abs() + 1e-3, wo[:, 2].abs() + 1e-3      # upper hemisphere: h_z > 0
    wi, wo = (torch.nn.functional.normalize(w, dim=-1) for w in (wi, wo))
    h, d = fx.half_difference(wi, wo)
    h_want = torch.nn.functional.normalize(wi + wo, dim=-1)
    tp, bp = fx._gram_schmidt(h_want)
    d_want = torch.stack([(wi * tp).sum(-1), (wi * bp).sum(-1), (wi * h_want).sum(-1)], dim=-1)
    torch.testing.assert_close(h, h_want, rtol=0, atol=1e-14)
    torch.testing.assert_close(d, d_want, rtol=0, atol=1e-13)
    back_i, back_o = fx.from_half_difference(h, d)
    torch.testing.assert_close(back_i, wi, rtol=0, atol=1e-12)
    torch.testing.assert_close(back_o, wo, rtol=0, atol=1e-12)
    h32, d32 = fx.half_difference(wi.float(), wo.float())
    conditioned = (wi + wo).norm(dim=-1) > 0.1                             # h well defined
    assert torch.isfinite(d32).all() and (h32.double() - h)[conditioned].abs().max() < 1e-6
