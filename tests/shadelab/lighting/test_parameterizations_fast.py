"""The kernels' path through the cube, sphere-map and paraboloid lookups (issue 14, goal 2):
``image_coords`` computes the face or side and the image position in the directions' own dtype, with the
bits of ``cube_coords`` / ``sphere_map_coords`` / ``paraboloid_coords`` for float64 directions; a lookup
filters in float64 (its bits unchanged) unless asked for float32 with a float32 map at float32 directions
(then the same values up to float32 rounding)."""

import pytest
import torch

from shadelab.lighting import parameterizations as P

F64 = torch.float64
KINDS = {"cube": (P.cube_coords, P.cube_lookup, (6,)), "sphere": (P.sphere_map_coords, P.sphere_map_lookup, ()),
         "paraboloid": (P.paraboloid_coords, P.paraboloid_lookup, (2,))}


def _dirs(n=4000, seed=0):
    gen = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=gen, dtype=F64) * torch.rand(n, 1, generator=gen, dtype=F64) * 3
    axes = torch.tensor([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 0], [1, -1, 1],
                         [-1, -1, -1], [0, 1, 1], [1, 0, -1], [0.5, 0.5, -0.5]], dtype=F64)
    return torch.cat([axes, d])                                   # ties between major axes, and not unit


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_image_coords_are_the_float64_coordinates_bit_for_bit(kind):
    coords = KINDS[kind][0]
    d = _dirs()
    layer, s, t = P.image_coords(kind, d)
    if kind == "sphere":
        st = coords(d)
        assert torch.equal(layer, torch.zeros_like(layer))
    else:
        ref_layer, st = coords(d)
        assert torch.equal(layer, ref_layer)
    assert torch.equal(torch.stack([s, t], -1), st)
    l32, s32, t32 = P.image_coords(kind, d.float())
    assert s32.dtype == torch.float32
    agree = l32 == layer                                          # faces may differ only at ties
    assert float(agree.float().mean()) > 0.99
    assert float((s32.double() - s).abs()[agree].max()) < 1e-6 and float((t32.double() - t).abs()[agree].max()) < 1e-6


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("resolution", [1, 2, 16])
def test_lookups_filter_in_float64_unless_map_and_directions_are_float32(kind, resolution):
    lookup, layers = KINDS[kind][1], KINDS[kind][2]
    gen = torch.Generator().manual_seed(resolution)
    image = torch.rand(*layers, resolution, resolution, 3, generator=gen, dtype=F64) * 10
    d = _dirs(3000, resolution)
    want = lookup(image, d)
    assert want.dtype == F64
    # by default the float64 filter, cast (the bits of before), whatever the dtypes
    assert torch.equal(lookup(image.float(), d), lookup(image.float().double(), d).float())
    assert torch.equal(lookup(image.float(), d.float()), lookup(image.float().double(), d.float().double()).float())
    assert torch.equal(lookup(image, d.float(), torch.float32), want * 0 + lookup(image, d.float().double()))
    got = lookup(image.float(), d.float(), torch.float32)          # the kernels' case: float32 throughout
    assert got.dtype == torch.float32
    ref = lookup(image.float().double(), d.float().double())
    err = (got.double() - ref).abs()
    # within a few float32 roundings of the value; positions rounded to float32 move a read by at most
    # R x 1e-7 texels (the map's steps are at most 10)
    assert float(err.max()) <= 1e-6 * 10 + 10 * resolution * 3e-7 * 10
    assert float(err.mean()) <= 2e-6
