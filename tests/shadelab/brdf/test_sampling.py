"""The sampling warps of shadelab.geometry.sampling: each against its own pdf (chi-square), normalisation, frames."""

from __future__ import annotations


import pytest
import torch

from shadelab.geometry import sampling as S
from shadelab.brdf.chi2 import chi2_sphere, graded_theta_edges, sidak_alpha

F64 = torch.float64


def _axis():
    a = torch.tensor([[0.3, -0.5, 0.8]], dtype=F64)
    return a / a.norm()


def _lobe_frame(a):
    t, b = S.frame_from_axis(a)
    return torch.cat([t, b, a])


WARPS = {
    "uniform-sphere": (lambda u: S.square_to_uniform_sphere(u), S.uniform_sphere_pdf, {}),
    "uniform-hemisphere": (lambda u: S.square_to_uniform_hemisphere(u), S.uniform_hemisphere_pdf, {}),
    "cosine": (lambda u: S.square_to_cosine_hemisphere(u), S.cosine_hemisphere_pdf, {}),
    "power-cosine-0.5": (lambda u: S.square_to_power_cosine(u, 0.5), lambda w: S.power_cosine_pdf(w[:, 2], 0.5), {}),
    "power-cosine-500": (lambda u: S.square_to_power_cosine(u, 500.0), lambda w: S.power_cosine_pdf(w[:, 2], 500.0),
                         dict(theta_edges=graded_theta_edges(40, 2.0))),
    "lobe-about-axis-40": (lambda u: S.sample_power_cosine_lobe(u, _axis().expand(u.shape[0], 3), 40.0),
                           lambda w: S.power_cosine_lobe_pdf(w, _axis().expand(w.shape[0], 3), 40.0),
                           dict(frame=_lobe_frame(_axis()), theta_edges=graded_theta_edges(30, 1.5))),
    "beckmann-0.3": (lambda u: S.square_to_beckmann(u, 0.3), lambda w: S.beckmann_pdf(w, 0.3), {}),
    "beckmann-aniso": (lambda u: S.square_to_beckmann(u, 0.05, 0.4), lambda w: S.beckmann_pdf(w, 0.05, 0.4),
                       dict(theta_edges=graded_theta_edges(40, 2.0), n_phi=64)),
}
ALPHA = sidak_alpha(0.01, len(WARPS))


@pytest.mark.parametrize("name", list(WARPS))
def test_warp_matches_its_pdf(name):
    warp, pdf, kw = WARPS[name]

    def sample_fn(u):
        w = warp(u[:, 1:])
        return w, pdf(w)
    res = chi2_sphere(sample_fn, pdf, 100_000, quad=8, seed=3, **kw)
    assert abs(res.pdf_integral - 1.0) < 1e-4, res.summary()
    assert res.p_value > ALPHA, res.summary()
    w = warp(torch.rand(1000, 2, generator=torch.Generator().manual_seed(8), dtype=F64))
    torch.testing.assert_close(w.norm(dim=-1), torch.ones(1000, dtype=F64))


def test_power_cosine_keeps_its_width_in_float32():
    """For n = 1e4 the mean of 1 - cos(theta) is 1/(n+2); float32 must not round it away."""
    n = 1e4
    u = torch.rand(200_000, 2, generator=torch.Generator().manual_seed(0))
    w = S.square_to_power_cosine(u, n)
    assert w.dtype == torch.float32
    one_minus_c = (w[:, 0].double() ** 2 + w[:, 1].double() ** 2) / (1 + w[:, 2].double())
    assert one_minus_c.mean().item() == pytest.approx(1 / (n + 2), rel=0.02)
    p = S.power_cosine_pdf(w[:, 2], n)
    assert torch.isfinite(p).all() and (p > 0).all()


def test_truncated_normal():
    g = torch.Generator().manual_seed(1)
    n = 200_000
    sigma = torch.full((n,), 0.3, dtype=F64)
    lo, hi = torch.full((n,), -0.2, dtype=F64), torch.full((n,), 1.0, dtype=F64)
    x = S.sample_truncated_normal(torch.rand(n, generator=g, dtype=F64), sigma, lo, hi)
    assert (x >= -0.2).all() and (x <= 1.0).all()
    edges = torch.linspace(-0.2, 1.0, 25, dtype=F64)
    counts = torch.histc(x, bins=24, min=-0.2, max=1.0)
    xs = torch.linspace(-0.2, 1.0, 24 * 50 + 1, dtype=F64)
    p = S.truncated_normal_pdf(xs, sigma[:1].expand_as(xs), lo[:1].expand_as(xs), hi[:1].expand_as(xs))
    assert torch.trapezoid(p, xs).item() == pytest.approx(1.0, abs=1e-6)
    mass = torch.stack([torch.trapezoid(p[i * 50:(i + 1) * 50 + 1], xs[i * 50:(i + 1) * 50 + 1]) for i in range(24)])
    z = (counts - n * mass) / torch.sqrt(n * mass)
    assert z.abs().max() < 4.5
    assert edges.shape[0] == 25


def test_frames_and_coordinates():
    g = torch.Generator().manual_seed(2)
    a = torch.randn(500, 3, generator=g, dtype=F64)
    a = a / a.norm(dim=-1, keepdim=True)
    a[0] = torch.tensor([0.0, 0.0, -1.0])
    a[1] = torch.tensor([0.0, 0.0, 1.0])
    t, b = S.frame_from_axis(a)
    for x, y in ((t, b), (t, a), (b, a)):
        assert S.dot(x, y).abs().max() < 1e-12
    torch.testing.assert_close(torch.linalg.cross(t, b, dim=-1), a)
    w = torch.randn(500, 3, generator=g, dtype=F64)
    torch.testing.assert_close(S.from_local(S.to_local(w, t, b, a), t, b, a), w)
    theta, phi = S.spherical_coordinates(a)
    torch.testing.assert_close(S.spherical_direction(torch.cos(theta), phi), a)
    torch.testing.assert_close(S.reflect(w, torch.tensor([[0.0, 0.0, 1.0]], dtype=F64).expand(500, 3)), S.reflect_z(w))
    torch.testing.assert_close(S.pow_cos_between(a, a, 1e4), torch.ones(500, dtype=F64))
    assert (S.pow_cos_between(a, -a, 3.0) == 0).all()
