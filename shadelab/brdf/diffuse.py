"""Diffuse models: ``lambert`` and ``minnaert`` (DESIGN.md, "Materials").

Both are functions of the cosines only, so their importance sampling is exact up to a per-pixel
constant: Lambert's by the cosine hemisphere (weight = k_d), Minnaert's by a power-cosine lobe about
the normal with its own exponent k (weight = k_d (n.v)^(k-1)).
"""

from __future__ import annotations

import math

import torch

from shadelab.geometry import sampling as S
from .base import BRDF, COS_EPS, INV_PI, LobeHint, all_channels, diffuse_hint, register, scalar

__all__ = ["Lambert", "Minnaert"]


@register
class Lambert(BRDF):
    """f_r = k_d / pi. Reciprocal; albedo k_d at every angle, so energy-conserving iff k_d <= 1.

    Sampling: cosine-weighted hemisphere, pdf cos(theta_i)/pi, weight k_d.
    """

    key = "lambert"

    def _terms(self, wi, wo, P):
        return [P["kd"] * (INV_PI * wi[:, 2:3])]

    def _sample_lobes(self, u2, wo, P):
        wi = S.square_to_cosine_hemisphere(u2)
        return wi[:, None], torch.ones(wi.shape[0], 1, dtype=torch.bool, device=wi.device)

    def _pdf_lobes(self, wi, wo, P):
        return S.cosine_hemisphere_pdf(wi)[:, None]

    def _hints(self, wo, P):
        return [diffuse_hint(wo)]

    def _flags(self, P):
        kd = P["kd"]
        one = torch.ones(kd.shape[0], dtype=torch.bool, device=kd.device)
        return {"reciprocal": one, "energy_conserving": all_channels(kd <= 1.0), "isotropic": one}


@register
class Minnaert(BRDF):
    """f_r = k_d (k+1)/(2 pi) ((n.l)(n.v))^(k-1) (Minnaert 1941, normalised at normal incidence).

    eval = k_d (k+1)/(2 pi) (n.l)^k (n.v)^(k-1); its directional albedo is exactly k_d (n.v)^(k-1):
    k_d at normal incidence, Lambert at k = 1, growing without bound at grazing view for k < 1.
    Reciprocal; energy-conserving iff k >= 1 and k_d <= 1. (n.v) is clamped at ``COS_EPS`` in the
    power when k < 1.

    Sampling: the power-cosine lobe (k+1)/(2 pi) cos^k(theta_i) about n; weight k_d (n.v)^(k-1).
    """

    key = "minnaert"

    def _terms(self, wi, wo, P):
        k = scalar(P, "k")
        nl = wi[:, 2].clamp_min(torch.finfo(wi.dtype).tiny)
        nv = wo[:, 2].clamp_min(COS_EPS)
        val = (k + 1.0) / (2.0 * math.pi) * torch.exp(k * torch.log(nl) + (k - 1.0) * torch.log(nv))
        return [P["kd"] * val[:, None]]

    def _sample_lobes(self, u2, wo, P):
        wi = S.square_to_power_cosine(u2, scalar(P, "k"))
        return wi[:, None], torch.ones(wi.shape[0], 1, dtype=torch.bool, device=wi.device)

    def _pdf_lobes(self, wi, wo, P):
        return S.power_cosine_pdf(wi[:, 2], scalar(P, "k"))[:, None]

    def _hints(self, wo, P):
        return [LobeHint("hemi", (scalar(P, "k") + 1.0).rsqrt(), axis=diffuse_hint(wo).axis)]

    def _flags(self, P):
        kd, k = P["kd"], scalar(P, "k")
        one = torch.ones(kd.shape[0], dtype=torch.bool, device=kd.device)
        return {"reciprocal": one, "energy_conserving": all_channels(kd <= 1.0) & (k >= 1.0),
                "isotropic": one}
