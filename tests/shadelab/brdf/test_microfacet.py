"""Cook-Torrance's parts by quadrature: Beckmann D's normalisation, Heitz's weak white furnace, G1, Fresnel."""

from __future__ import annotations

import math

import pytest
import torch

from shadelab.brdf import beckmann_d, fresnel_conductor, hemisphere_quadrature, smith_g1, smith_g1_exact
from shadelab.geometry import sampling as S
from shadelab.brdf.base import LobeHint
from tests.shadelab.brdf import reference as R
from tests.shadelab.brdf.cases import dirs

F64 = torch.float64
ROUGH = [0.01, 0.05, 0.2, 0.5, 1.0, 1.5]
THETA_O = [0, 30, 60, 75, 85, 89]


def _h_nodes(m: float, n_rows: int = 1):
    """Quadrature over the half-vector hemisphere, graded about n with the lobe's width."""
    hint = LobeHint("hemi", torch.full((n_rows,), 0.7 * m, dtype=F64), axis=dirs([(0, 0)] * n_rows))
    d, w = hemisphere_quadrature(hint, (256, 64))
    return d[0], w[0]


@pytest.mark.parametrize("m", ROUGH)
def test_beckmann_normalised(m):
    """The integral of D(h) (n.h) over the hemisphere is 1."""
    h, w = _h_nodes(m)
    D = beckmann_d(h, torch.full((h.shape[0],), m, dtype=F64))
    assert float((D * h[:, 2] * w).sum()) == pytest.approx(1.0, abs=1e-8)


def _weak_furnace(m: float, theta_o: float, g1) -> float:
    """The furnace integral over the hemisphere about v (v.h > 0 exactly, so max(0, v.h) has no kink inside),
    graded towards n, where D concentrates."""
    v1 = dirs([(theta_o, 0)])
    t, b = S.frame_from_axis(v1)
    n_local = S.to_local(dirs([(0, 0)]), t, b, v1)
    hint = LobeHint("hemi", torch.full((1,), 0.7 * m, dtype=F64), axis=n_local)
    d, w = hemisphere_quadrature(hint, (256, 128))
    h, w = S.from_local(d[0], t, b, v1), w[0]
    K = h.shape[0]
    v = v1.expand(K, 3)
    mm = torch.full((K,), m, dtype=F64)
    D = beckmann_d(h, mm)
    vh = (v * h).sum(-1).clamp_min(0.0)
    g = g1(v, mm)
    return float((D * g * vh * w).sum())


@pytest.mark.parametrize("m", [0.05, 0.2, 0.5, 1.0])
def test_weak_white_furnace(m):
    """Heitz 2014: the integral of D(h) G1(v) max(0, v.h) over h equals cos(theta_o).

    Exact for the exact Smith G1 (1e-7 here, which validates the quadrature); Walter's rational G1, the
    one the model uses, is within 0.32 % (its own error, at most 0.313 % at a = 1.336; DESIGN says 0.3 %).
    """
    for th in THETA_O:
        c = math.cos(math.radians(th))
        exact = _weak_furnace(m, th, smith_g1_exact)
        assert exact == pytest.approx(c, rel=1e-6, abs=1e-9), (m, th)
        walter = _weak_furnace(m, th, smith_g1)
        assert walter == pytest.approx(c, rel=3.2e-3), (m, th)


def test_walter_g1_error():
    """Walter's rational G1 against the exact erf form: 0.313 % at most, at a = 1.336."""
    a = torch.logspace(-4, 3, 200_001, dtype=F64)
    theta = torch.atan(1.0 / a)                         # a = 1/tan(theta) for m = 1
    w = torch.stack([torch.sin(theta), torch.zeros_like(theta), torch.cos(theta)], -1)
    m = torch.ones_like(a)
    rel = smith_g1(w, m) / smith_g1_exact(w, m) - 1.0
    i = int(rel.abs().argmax())
    assert 0.0030 < rel.abs().max().item() < 0.00315
    assert a[i].item() == pytest.approx(1.336, abs=0.01)
    # exactly 1 from a = 1.6 on, and continuous there
    assert (smith_g1(w, m)[a >= 1.6] == 1).all()
    assert float(smith_g1(w, m)[(a > 1.5999) & (a < 1.6)].min()) == pytest.approx(1.0, abs=1e-3)


def test_conductor_fresnel_against_complex_amplitudes():
    cos = torch.linspace(0.0, 1.0, 101, dtype=F64)
    for eta, k in ((0.2, 3.9), (1.1, 2.4), (1.5, 0.0), (0.05, 0.5), (2.5, 7.0)):
        got = fresnel_conductor(cos, torch.full((101, 3), eta, dtype=F64), torch.full((101, 3), k, dtype=F64))
        want = torch.tensor([R.fresnel_conductor_complex(max(c, 1e-300), eta, k) for c in cos.tolist()], dtype=F64)
        torch.testing.assert_close(got[:, 0], want, rtol=1e-10, atol=1e-12)
    # normal incidence closed form, and F -> 1 at grazing
    got = fresnel_conductor(torch.ones(1, dtype=F64), torch.full((1, 3), 0.2, dtype=F64), torch.full((1, 3), 3.9, dtype=F64))
    assert got[0, 0].item() == pytest.approx((0.8 ** 2 + 3.9 ** 2) / (1.2 ** 2 + 3.9 ** 2), rel=1e-12)
