"""``mirror``: f_r = k_s delta(r_v - l) / (n.l) (survey Eq. 11), sampled only.

``f`` and ``eval`` are 0 for every direction (a finite-pdf query never hits the delta); ``pdf`` is 0
(a delta is never reached by another strategy, so MIS gives it full weight); ``sample`` returns the
exact reflection r_v = (-v_x, -v_y, v_z) with weight k_s (the delta and the 1/(n.l) cancel against the
cosine) and ``pdf`` = 1, the discrete probability of the delta lobe (``is_delta`` says it is not a
solid-angle density). Where v_z <= 0 the weight and pdf are 0. Its directional albedo is k_s.
Reciprocal; energy-conserving where k_s <= 1.
"""

from __future__ import annotations

import torch

from shadelab.geometry import sampling as S
from .base import BRDF, _sanitize_wo, all_channels, register

__all__ = ["Mirror"]


@register
class Mirror(BRDF):
    """The perfect specular reflector; see the module docstring."""

    key = "mirror"
    is_delta = True

    def _terms(self, wi, wo, P):
        return [torch.zeros_like(P["ks"])]

    def _sample_lobes(self, u2, wo, P):
        return S.reflect_z(wo)[:, None], torch.ones(wo.shape[0], 1, dtype=torch.bool, device=wo.device)

    def _pdf_lobes(self, wi, wo, P):
        return torch.zeros(wi.shape[0], 1, dtype=wo.dtype, device=wo.device)

    def _hints(self, wo, P):
        return []

    def sample(self, u, wo, params):
        P = self.prepare(params, wo)
        valid, wo_s = _sanitize_wo(wo)
        wi = S.reflect_z(wo_s)
        weight = torch.where(valid[:, None], P["ks"], torch.zeros_like(P["ks"]))
        pdf = valid.to(wo.dtype)
        return wi, weight, pdf

    def _flags(self, P):
        ks = P["ks"]
        one = torch.ones(ks.shape[0], dtype=torch.bool, device=ks.device)
        return {"reciprocal": one, "energy_conserving": all_channels(ks <= 1.0), "isotropic": one}
