"""techniques._chunk: the fixed-size blocks that bound a kernel's peak memory (issue 14, goal 6)."""

from __future__ import annotations

import doctest

import pytest
import torch

from techniques import _chunk
from techniques._chunk import DEFAULT_BLOCK, DEFAULT_ROWS, block_size, chunked, map_blocks


@pytest.mark.parametrize("n, block", [(0, 3), (1, 1), (10, 3), (12, 4), (5, 100), (2 ** 17 + 1, 2 ** 16)])
def test_chunked_covers_every_row_once_in_order(n, block):
    slices = list(chunked(n, block))
    rows = torch.cat([torch.arange(n)[s] for s in slices]) if slices else torch.zeros(0, dtype=torch.int64)
    assert torch.equal(rows, torch.arange(n))
    assert all(s.stop - s.start == block for s in slices[:-1])
    assert all(0 < s.stop - s.start <= block for s in slices)
    assert len(slices) == -(-n // block)


def test_chunked_refuses_an_empty_block():
    with pytest.raises(ValueError):
        list(chunked(4, 0))


def test_block_size():
    assert block_size() == DEFAULT_BLOCK
    assert block_size(per_pixel=64) == DEFAULT_ROWS // 64
    assert block_size(per_pixel=10 ** 9) == 1
    assert block_size(7, per_pixel=64) == 7 and block_size(0) == 1


def test_map_blocks_equals_the_whole_and_writes_into_out():
    g = torch.Generator().manual_seed(0)
    x, y = torch.randn(101, 3, generator=g), torch.randn(101, 1, generator=g)
    fn = lambda a, b: torch.cat([a * b, a.sum(1, keepdim=True)], 1)                 # [n, 4]
    whole = fn(x, y)
    for block in (1, 7, 100, 101, 1000):
        assert torch.equal(map_blocks(fn, x, y, block=block), whole)
    out = torch.empty(101, 4)
    assert map_blocks(fn, x, y, block=9, out=out) is out and torch.equal(out, whole)
    assert map_blocks(fn, x[:0], y[:0]).shape == (0, 4)
    with pytest.raises(ValueError):
        map_blocks(fn, x, y[:5])


def test_doctests():
    assert doctest.testmod(_chunk).failed == 0
