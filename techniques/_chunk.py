"""Fixed-size blocks over the compacted foreground, so a kernel's peak memory is bounded by the block.

Kernels work on the compacted pixels (``gb.pixels()``, ``[N, C]``; DESIGN.md, "kernels"). A kernel whose
per-pixel work makes ``[N, K]`` or ``[N, K, M]`` temporaries (SH coefficients, lobes, directions: the
survey's §7.4.4-7.5.1 per-pixel SH rotation and BRDF integration, Eq. 47-51, or §6.4.3's gather over D
scattering directions) holds them for the whole image at once unless it walks the pixels in blocks: this
module gives that walk (issue 14, goal 6: peak memory bounded by the block, not the image). Every pixel is
independent in those kernels, so a blocked kernel equals the unblocked one up to float rounding (the
tests check ~1e-6 relative with a tiny block that really splits).

>>> [(s.start, s.stop) for s in chunked(10, 4)]
[(0, 4), (4, 8), (8, 10)]
>>> list(chunked(0, 4))
[]
>>> import torch
>>> x = torch.arange(10.0)[:, None]                      # [N, 1]
>>> torch.equal(map_blocks(lambda a: 2 * a, x, block=3), 2 * x)
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import torch

__all__ = ["DEFAULT_BLOCK", "DEFAULT_ROWS", "chunked", "block_size", "map_blocks"]

#: Pixels per block: 2^16 keeps a ``[block, 25, 3]`` float32 temporary (5-band SH per colour) near 20 MB
#: and the 5-band SH rotation blocks with their recurrence's temporaries (about 1,400 floats a pixel)
#: near 400 MB; blocks of 2^16 pixels make tens of blocks at 1024^2, B = 4 (the loop costs nothing).
DEFAULT_BLOCK = 1 << 16
#: Rows per block when each pixel makes several (directions, lobes): a ``[rows, 3]`` float32
#: temporary of 2^20 rows is 12 MB.
DEFAULT_ROWS = 1 << 20


def chunked(n: int, block: int = DEFAULT_BLOCK) -> Iterator[slice]:
    """Consecutive slices ``[i, i + block)`` covering ``range(n)``; the last may be shorter.

    ``n`` is the number of compacted pixels (rows of an ``[N, C]`` tensor); ``block`` must be >= 1.
    """
    n, block = int(n), int(block)
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    for start in range(0, n, block):
        yield slice(start, min(start + block, n))


def block_size(block: int | None = None, per_pixel: int = 1) -> int:
    """A block in pixels: ``block`` when given (at least 1), else :data:`DEFAULT_BLOCK`, or fewer when
    each pixel makes ``per_pixel`` rows (directions, lobes): at most :data:`DEFAULT_ROWS` rows a block.

    >>> block_size(), block_size(per_pixel=64), block_size(5, per_pixel=64)
    (65536, 16384, 5)
    """
    if block is not None:
        return max(1, int(block))
    return max(1, min(DEFAULT_BLOCK, DEFAULT_ROWS // max(1, int(per_pixel))))


def map_blocks(fn: Callable[..., torch.Tensor], *tensors: torch.Tensor, block: int | None = None,
               out: torch.Tensor | None = None) -> torch.Tensor:
    """``fn(*[t[s] for t in tensors])`` per block ``s`` of their common first dimension ``N``, concatenated.

    Each ``tensors[i]`` is ``[N, ...]`` (any frame; this is row bookkeeping only); ``fn`` returns
    ``[n_s, ...]`` for a block of ``n_s`` rows. The result ``[N, ...]`` is written into ``out`` when
    given (else allocated from the first block's dtype and shape), so only one block of ``fn``'s
    temporaries is alive at a time.
    """
    if not tensors:
        raise ValueError("map_blocks needs at least one tensor")
    n = tensors[0].shape[0]
    if any(t.shape[0] != n for t in tensors):
        raise ValueError(f"first dimensions differ: {[tuple(t.shape) for t in tensors]}")
    for s in chunked(n, block_size(block)):
        y = fn(*(t[s] for t in tensors))
        if out is None:
            out = y.new_empty((n,) + tuple(y.shape[1:]))
        out[s] = y
    if out is None:                                     # n == 0: one call on the empty rows gives the shape
        y = fn(*(t[:0] for t in tensors))
        out = y.new_empty((0,) + tuple(y.shape[1:]))
    return out
