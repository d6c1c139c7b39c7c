"""Chi-square goodness of fit of a spherical sampler against its pdf (Mitsuba 3's and pbrt's ``chi2`` tests).

``chi2_sphere(sample_fn, pdf_fn, n_samples)`` draws ``n_samples`` directions, bins them on the sphere in
(theta', phi') about a chosen frame, integrates ``pdf_fn`` over every bin by Gauss-Legendre quadrature
(``quad`` x ``quad`` nodes per bin in (theta', phi'), with the sin(theta') Jacobian, so a density that
is singular like 1/sin(theta') towards the frame's pole stays smooth in the integrand), pools the bins
whose expected count is below ``min_expected`` into one, and returns Pearson's statistic with its
p-value from scipy.stats.chi2 (dof = cells - 1). A draw whose returned pdf is 0 is a failed draw: it is
not binned, and the expected counts are n_samples times the integral of the pdf, so that a sampler that
fails with probability q and a pdf that integrates to 1 - q agree. Samples that land in a bin of
expected count 0 fail the test outright (p = 0).

Generic over what is sampled: BRDFs here, environment maps elsewhere. Everything runs in float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

__all__ = ["Chi2Result", "chi2_sphere", "sidak_alpha", "graded_theta_edges"]


@dataclass
class Chi2Result:
    """Outcome of :func:`chi2_sphere`; ``observed`` and ``expected`` are ``[n_theta, n_phi]`` counts."""

    statistic: float
    dof: int
    p_value: float
    n_samples: int
    n_valid: int
    pdf_integral: float
    observed: np.ndarray
    expected: np.ndarray
    message: str = ""

    def summary(self) -> str:
        return (f"chi2 = {self.statistic:.1f} (dof {self.dof}), p = {self.p_value:.3g}; "
                f"{self.n_valid}/{self.n_samples} valid draws, integral of the pdf "
                f"{self.pdf_integral:.5f}{'; ' + self.message if self.message else ''}")


def sidak_alpha(alpha: float, n_tests: int) -> float:
    """Per-test significance 1 - (1 - alpha)^(1/n) that keeps the family-wise error at ``alpha``."""
    return 1.0 - (1.0 - alpha) ** (1.0 / n_tests)


def graded_theta_edges(n: int, power: float = 2.0) -> torch.Tensor:
    """``n + 1`` polar bin edges on [0, pi], theta_k = pi (k/n)^power: fine near the pole (a sharp lobe there)."""
    k = torch.arange(n + 1, dtype=torch.float64) / n
    return math.pi * k ** power


def _equal_area_edges(n: int) -> torch.Tensor:
    return torch.arccos(torch.linspace(1.0, -1.0, n + 1, dtype=torch.float64))


def chi2_sphere(sample_fn: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]],
                pdf_fn: Callable[[torch.Tensor], torch.Tensor], n_samples: int, *,
                frame: torch.Tensor | None = None, theta_edges: torch.Tensor | None = None,
                n_theta: int = 20, n_phi: int = 40, quad: int = 6, min_expected: float = 5.0,
                seed: int = 0) -> Chi2Result:
    """Pearson's chi-square test of ``sample_fn`` against ``pdf_fn`` on the sphere.

    ``sample_fn(u [n, 3]) -> (w [n, 3], pdf [n])`` maps uniforms (drawn here from ``seed``) to unit
    directions with the pdf it reports (0 for a failed draw); ``pdf_fn(w [K, 3]) -> [K]`` is the
    solid-angle density. ``frame`` ``[3, 3]``: rows (e1, e2, a), the bins' polar axis a (default the
    identity: polar axis z); ``theta_edges`` the polar bin edges in [0, pi] about a (default
    ``n_theta`` equal-area bins); ``n_phi`` equal azimuthal bins.
    """
    f64 = torch.float64
    gen = torch.Generator().manual_seed(seed)
    u = torch.rand(n_samples, 3, generator=gen, dtype=f64)
    w, pdf = sample_fn(u)
    w, pdf = w.to(f64), pdf.to(f64)
    frame = torch.eye(3, dtype=f64) if frame is None else frame.to(f64)
    edges = _equal_area_edges(n_theta) if theta_edges is None else theta_edges.to(f64)
    n_theta = edges.shape[0] - 1

    valid = pdf > 0
    loc = w[valid] @ frame.T
    th = torch.atan2(torch.sqrt(loc[:, 0] ** 2 + loc[:, 1] ** 2), loc[:, 2])
    ph = torch.remainder(torch.atan2(loc[:, 1], loc[:, 0]), 2.0 * math.pi)
    it = (torch.searchsorted(edges, th.contiguous(), right=True) - 1).clamp(0, n_theta - 1)
    ip = (ph / (2.0 * math.pi) * n_phi).long().clamp(0, n_phi - 1)
    obs = torch.bincount(it * n_phi + ip, minlength=n_theta * n_phi).to(f64).reshape(n_theta, n_phi)

    # expected counts: Gauss-Legendre per bin in (theta', phi'), d omega = sin theta' dtheta' dphi'
    x, wx = np.polynomial.legendre.leggauss(quad)
    x, wx = torch.as_tensor(x, dtype=f64), torch.as_tensor(wx, dtype=f64)
    t0, t1 = edges[:-1, None], edges[1:, None]
    tn = 0.5 * (t1 - t0) * x + 0.5 * (t1 + t0)                       # [n_theta, q]
    tw = 0.5 * (t1 - t0) * wx * torch.sin(tn)
    dphi = 2.0 * math.pi / n_phi
    p0 = torch.arange(n_phi, dtype=f64)[:, None] * dphi
    pn = p0 + 0.5 * dphi * (x + 1.0)                                    # [n_phi, q]
    pw = (0.5 * dphi * wx).expand(n_phi, quad)
    st, ct = torch.sin(tn), torch.cos(tn)
    loc_n = torch.stack([st[:, :, None, None] * torch.cos(pn)[None, None],
                         st[:, :, None, None] * torch.sin(pn)[None, None],
                         ct[:, :, None, None].expand(-1, -1, n_phi, quad)], dim=-1)   # [nt, q, np, q, 3]
    dirs = loc_n.reshape(-1, 3) @ frame                                  # back to the parent frame
    dens = pdf_fn(dirs).to(f64).reshape(n_theta, quad, n_phi, quad)
    wgt = tw[:, :, None, None] * pw[None, None]
    mass = (dens * wgt).sum(dim=(1, 3))                                 # [n_theta, n_phi]
    exp = mass * n_samples

    o, e = obs.flatten().numpy(), exp.flatten().numpy()
    n_valid = int(valid.sum())
    message = ""
    zero = (e <= 1e-12 * n_samples) & (o > 0)
    if zero.any():
        return Chi2Result(math.inf, 0, 0.0, n_samples, n_valid, float(mass.sum()), obs.numpy(), exp.numpy(),
                          f"{int(o[zero].sum())} samples in {int(zero.sum())} bins of expected count 0")
    big = e >= min_expected
    stat = float((((o[big] - e[big]) ** 2) / e[big]).sum())
    cells = int(big.sum())
    po, pe = float(o[~big].sum()), float(e[~big].sum())
    if pe > 0 and (pe >= min_expected or po >= min_expected):
        stat += (po - pe) ** 2 / pe
        cells += 1
        message = f"{int((~big).sum())} bins pooled (expected {pe:.1f}, observed {po:.0f})"
    from scipy.stats import chi2 as _chi2
    dof = max(cells - 1, 1)
    p = float(_chi2.sf(stat, dof))
    return Chi2Result(stat, dof, p, n_samples, n_valid, float(mass.sum()), obs.numpy(), exp.numpy(), message)
