"""Property-based stress of every BRDF in float32 (DESIGN.md, "Reliability"; the stress suite of issue 15).

Each hypothesis example draws one parameter set of a model (exponents 1 to 1e4, roughness and alpha
1e-3 to 1, reflectances and radiance-sized colours 1e-6 to 1e6, Fresnel f0 or a conductor's eta and k,
one to three Lafortune lobes with signed weights) and evaluates it on a batch of :data:`BATCH` direction
pairs in the local frame (z = n, x = t), built in float64 from the example's seed and rounded to
float32, eight families of them: uniform on the sphere (half below the horizon); both grazing
(|z| from 1e-40, subnormal in float32, to 0.3, either sign); exactly on the horizon (z = +-0); l = -v
(the half vector degenerate); l the exact mirror of v at grazing v; l within 1e-7 to 0.3 rad of
the mirror (where the sharp lobes live); l = v, l = n, v = n; l and v along +-t (Banks' sqrt(1 - (l.t)^2)
-> 0). A second property builds the local frame itself in float32 from a tangent parallel (or nearly)
to the normal, through :func:`shadelab.brdf.shading.shading_frame`.

Checked on every row: eval, f, pdf, eval_terms and sample (u random, 0 and just below 1) finite, eval
>= 0 and exactly 0 below the horizon, f never NaN; and float32 within tolerance of float64.

**The tolerance, derived.** The float64 value is the model on the exact (float64, unit) directions;
the float32 value is the model on those directions rounded to float32, in float32 arithmetic.
Rounding changes each component x_j by at most U |x_j| (U = 2^-24 = 5.96e-8, round to nearest), so to
first order the inputs alone move ln f by at most U kappa, kappa the componentwise relative condition
number of the model as it is evaluated on its float32 inputs (3-vectors whose length is 1 +- U):

    kappa(wi, wo) = sum over the 6 components x_j of |d ln f / d ln x_j|

measured per row and term by :func:`condition` (one-sided differences of float64 evaluations at
relative steps of U, the size of the rounding itself). For the power lobes it is the issue's
estimate: ln cos^N theta has derivative -N tan theta, so kappa ~ N |tan theta| times the angle's
sensitivity to the components; that sensitivity is 1/|l + v| for a half vector, which makes
Blinn-Phong and the microfacet models ill-conditioned near the mirror at grazing (l + v -> 0, and a
length mismatch of U between the rounded l and v tilts h by U/|l + v|); for Beckmann D it is
~ 2 tan(theta_h) / m^2. Float32 arithmetic rounds intermediate values at the same relative level as
the inputs, and a well-formed evaluation amplifies them by the same condition number, so wherever the
float64 term is above the floor:

    |f32 - f64| / f64 <= expm1((A kappa + B + D |ln f64|) U) + C U max / f64      (:data:`TOLERANCE`)

- A = 2: the inputs' rounding and the arithmetic's, each within kappa U (A x :data:`FRAME_A` where
  float32 also builds the frame and rotates world vectors into it);
- B: the unamplified roundings of the evaluation (16 to 256 of them: sums, Fresnel, G1);
- D = 2: a power computed as exp(x) carries the rounding of x, ~2 |x| U, and |x| <= |ln f|;
- C = 4: the lobes' cosines are 1 - |a - w|^2/2 (exact near the peak, the reason exponents 1e4 keep
  their precision there) whose absolute rounding U is, far from the peak, U times the peak value;
- and for the conductor Fresnel (eta, k) 4 U / F: its cancellations leave a few U absolute in F.

The floor: the float64 term above :data:`FLOOR` x that term's largest value in the batch (per
channel) and above 1e-30, the float32 directions normal floats above the horizon (a subnormal z has
lost its relative precision before the model sees it). Every term of ``eval_terms`` (diffuse, each
lobe) is compared on its own, so that a large diffuse term does not hide its lobe. Where a U-sized
step reaches a zero of the term (kappa = inf: the exact mirror at n.v < 1e-12 with m = 1e-3, whose h
any rounding moves off the lobe) nothing is claimed; those rows are counted (``unbounded``).

**lafortune and banks at exponent 1e4** (1.2e-3 and 3.2e-3 near the mirror at grazing, the issue
says; 6e-4 and 9.6e-4 relative measured here before the fixes): both defects, fixed in
:mod:`shadelab.brdf`, each with a test here that failed before.

- lafortune: the lobe s^N (a.l)^N, with |c_j| = 1 at the exact mirror, is 1 for every unit v, and
  flat there (kappa ~ 0 on the sphere); its float32 error came from s = |c o v| read off the rounded
  v, whose length 1 +- U the power multiplied by N: N U = 6e-4 (2 N U = 1.2e-3 counting l's rounding:
  the issue's figure is exactly the length sensitivity of that formula). The same lobe through
  Phong's chordal form errs by 1.7e-5: avoidable, so a defect. Now log s = log1p(sum_j (c_j - 1)
  (c_j + 1) v_j^2 / |v|^2)/2 (log(|c o v|/|v|) where s^2 < |v|^2/2), a function of v's direction.
- banks: at the cone's centre kappa ~ 0 too; its error came from c_N = exp(lgamma(N/2 + 3/2) -
  lgamma(N/2 + 1)) in float32 (two lgammas of 3.8e4: 2e-3 absolute in the exponent, 9e-4 relative
  at N = 1e4, 7e-6 at N = 100; now in float64), and from the cone angle x = alpha_l + alpha_v - pi
  (two atan2 and float32 pi: ~4 U absolute in x, times N tan x in the lobe; now cos x = 1 - d^2/2 with
  d the chord from (l_x, s_l) to (-v_x, s_v), exact near the centre).

The other defects hypothesis found (:data:`FOUND`): Eq. 23's 1 - F and Ashikhmin-Shirley's
1 - (1 - n.l/2)^5 lost the cosine's precision at grazing (now -expm1(5 log1p(-x))); Ashikhmin-Shirley's
1/(h.v) took h.v from a cancelling dot product (1e18 for 447 at grazing; now h.v = |l + v|/2); the
conductor Fresnel's t0 = eta^2 - k^2 - (1 - c^2) gave F = 1 for eta = 1, k = 0 at grazing; Lafortune's
new log s lost precision for s << 1 (hence its second branch); and shading_frame, in float32 with a
tangent equal to the normal, returned t = n and |b| ~ 0 (now Gram-Schmidt twice, Duff's basis below
a relative 1e-3).

Counts: the default run checks ``EXAMPLES * BATCH`` direction pairs per model (and asserts it), the
slow run ``SLOW_EXAMPLES * SLOW_BATCH`` >= 1,000,000 per model; the tangent-frame property adds its own.
Hypothesis runs derandomized with no example database (nothing is written in the tree); every
failing case it found is kept below as an explicit test.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from shadelab import brdf
from shadelab.brdf.shading import shading_frame
from shadelab.geometry.frames import orthonormal_tangent
from tests.shadelab.brdf.cases import TYPICAL, batch, lafortune

#: Hypothesis keeps files of its own (a cache of constants from the source, even without an example
#: database): under the cache folder that .gitignore ignores, not in a .hypothesis/ folder in the tree.
set_hypothesis_home_dir(Path(__file__).resolve().parents[3] / ".shadelab-cache" / "hypothesis")

__all__ = ["TOLERANCE", "FLOOR", "U", "condition", "directions", "check_batch"]

F32, F64 = torch.float32, torch.float64
U = 2.0 ** -24                     # float32 unit roundoff
TINY32 = torch.finfo(F32).tiny     # smallest normal float32
FLOOR = 1e-6                       # compared where the float64 term exceeds FLOOR x its batch maximum
ABS_FLOOR = 1e-30

BATCH, EXAMPLES = 4096, 12                    # default: 49,152 direction pairs per model
SLOW_BATCH, SLOW_EXAMPLES = 16384, 64         # slow: 1,048,576 per model
FRAME_BATCH, FRAME_EXAMPLES = 2048, 3         # the tangent-frame property: 4 x 2048 per model
#: The frame property's A is FRAME_A times the model's: float32 also builds the frame (two Gram-Schmidt
#: passes) and rotates wi, wo into it (three-term dot products), roundings of the inputs' own size.
FRAME_A = 2.0

#: Powers are evaluated as exp(x) (cos^N = exp(N log cos), Minnaert's exp(k log(n.l) + ...), Beckmann's
#: exp(-tan^2/m^2), Lafortune's s^n up to e^40): the float32 rounding of x is ~2 |x| U, and |x| <=
#: |ln f| + |ln of the parameters' scale|, bounded here by D |ln f64| (a bound, not an estimate).
D = 2.0
#: model -> (A, B, C): |f32 - f64| / f64 <= expm1((A kappa + B + D |ln f64|) U) + C U max / f64
#: (see the module docstring).
#: The (A, B, C) that most models share; lambert, cook_torrance, ashikhmin_shirley and mirror have their own.
_TYPICAL = (2.0, 64.0, 4.0)
TOLERANCE: dict[str, tuple[float, float, float]] = {
    "lambert": (2.0, 16.0, 4.0),
    **dict.fromkeys(("phong", "phong_fresnel", "modified_phong", "blinn_phong"), _TYPICAL),
    "cook_torrance": (2.0, 256.0, 4.0),
    **dict.fromkeys(("ggx", "ward", "lafortune", "banks"), _TYPICAL),
    "ashikhmin_shirley": (2.0, 128.0, 4.0),
    "minnaert": _TYPICAL,
    "mirror": (0.0, 4.0, 4.0),
}

MODELS = brdf.MODELS_IMPLEMENTED
#: No example database (nothing written in the tree), derandomized (the same examples every run), no
#: shrinking (an example is a whole batch; the failure names its worst row and the example's values).
_SETTINGS = dict(database=None, deadline=None, derandomize=True, print_blob=True,
                 phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))


@pytest.fixture(autouse=True)
def _one_thread():
    """Batches of a few thousand rows: one intra-op thread (two threads on a shared two-core machine
    spend more time waiting on each other than computing)."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


# ------------------------------------------------------------------------------ parameters

def _f32(x: float) -> float:
    """``x`` rounded to the nearest float32 (so both precisions see the same parameter)."""
    return struct.unpack("f", struct.pack("f", x))[0]


def _log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: _f32(10.0 ** e))


RADIANCE = _log_uniform(1e-6, 1e6)
EXPONENT = _log_uniform(1.0, 1e4)
ROUGHNESS = _log_uniform(1e-3, 1.0)
UNIT = st.floats(0.0, 1.0).map(_f32)


def _colour(values=RADIANCE):
    """A grey value or an RGB triple; 0 now and then for a reflectance scaled by radiance."""
    return st.one_of(st.just(0.0), values, st.lists(values, min_size=3, max_size=3))


def _lobe():
    c = st.one_of(st.sampled_from([-1.0, 1.0]), st.floats(-1.5, 1.5).map(_f32))
    return st.tuples(_colour(RADIANCE), st.tuples(c, c, c), EXPONENT)


def params(model: str):
    """A strategy of parameter dicts for ``model`` (as :func:`tests.shadelab.brdf.cases.batch` takes them)."""
    phong = dict(kd=_colour(), ks=_colour(), exponent=EXPONENT)
    table = {
        "lambert": st.fixed_dictionaries(dict(kd=_colour())),
        "phong": st.fixed_dictionaries(phong),
        "phong_fresnel": st.fixed_dictionaries(dict(phong, f0=_colour(UNIT))),
        "modified_phong": st.fixed_dictionaries(phong),
        "blinn_phong": st.fixed_dictionaries(phong),
        "banks": st.fixed_dictionaries(phong),
        "cook_torrance": st.one_of(
            st.fixed_dictionaries(dict(kd=_colour(), ks=_colour(), roughness=ROUGHNESS, f0=_colour(UNIT))),
            st.fixed_dictionaries(dict(kd=_colour(), ks=_colour(), roughness=ROUGHNESS,
                                       eta=st.lists(_log_uniform(0.05, 5.0), min_size=3, max_size=3),
                                       k=st.lists(st.floats(0.0, 8.0).map(_f32), min_size=3, max_size=3)))),
        "ggx": st.fixed_dictionaries(dict(kd=_colour(), ks=_colour(), alpha=ROUGHNESS, f0=_colour(UNIT))),
        "ward": st.fixed_dictionaries(dict(kd=_colour(), ks=_colour(), alpha_x=ROUGHNESS, alpha_y=ROUGHNESS)),
        "lafortune": st.builds(lafortune, _colour(), st.lists(_lobe(), min_size=1, max_size=3)),
        "ashikhmin_shirley": st.fixed_dictionaries(dict(rd=_colour(), rs=_colour(UNIT), nu=EXPONENT, nv=EXPONENT)),
        "minnaert": st.fixed_dictionaries(dict(kd=_colour(), k=_log_uniform(1e-3, 100.0))),
        "mirror": st.fixed_dictionaries(dict(ks=_colour())),
    }
    return table[model]


# ------------------------------------------------------------------------------ directions

FAMILIES = ("sphere", "grazing", "horizon", "antipodal", "mirror", "near_mirror", "special", "tangent")


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True)


def _azimuthal(z: torch.Tensor, g: torch.Generator) -> torch.Tensor:
    phi = 2.0 * math.pi * torch.rand(z.shape[0], generator=g, dtype=F64)
    r = torch.sqrt((1.0 - z * z).clamp_min(0.0))
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], dim=-1)


def _log_z(m: int, lo: float, hi: float, g: torch.Generator) -> torch.Tensor:
    return 10.0 ** (lo + (hi - lo) * torch.rand(m, generator=g, dtype=F64))


def _signs(m: int, g: torch.Generator) -> torch.Tensor:
    return torch.where(torch.rand(m, generator=g) < 0.5, -1.0, 1.0).to(F64)


def directions(seed: int, n: int, z_lo: float = -40.0, spread_lo: float = -7.0):
    """``(wi, wo, family)``: ``n`` float64 unit direction pairs ``[n, 3]`` (local frame) in the eight
    families of the module docstring, ``n / 8`` each, and the family index ``[n]`` (into :data:`FAMILIES`).
    ``z_lo``: log10 of the smallest grazing |z|; ``spread_lo``: log10 of the smallest angle to the mirror."""
    g = torch.Generator().manual_seed(seed)
    m = n // len(FAMILIES)
    wi, wo = [], []

    def sphere(k=m):
        return _unit(torch.randn(k, 3, generator=g, dtype=F64))

    def grazing(k=m, signed=True):
        z = _log_z(k, z_lo, -0.5, g)
        return _azimuthal(z * _signs(k, g) if signed else z, g)

    def upper(k=m):                               # half grazing, half anywhere above
        a = grazing(k, signed=False)
        b = sphere(k)
        b[:, 2] = b[:, 2].abs()
        return torch.where((torch.rand(k, generator=g) < 0.5)[:, None], a, b)

    # sphere x sphere
    wi.append(sphere()), wo.append(sphere())
    # both grazing, either side
    wi.append(grazing()), wo.append(grazing())
    # on the horizon (+0 and -0), against anything
    h = sphere()
    h[:, 2] = torch.where(torch.rand(m, generator=g) < 0.5, 0.0, -0.0)
    h = _unit(h)
    other = upper()
    swap = (torch.rand(m, generator=g) < 0.5)[:, None]
    wi.append(torch.where(swap, h, other)), wo.append(torch.where(swap, other, h))
    # l = -v: the half vector is 0
    v = upper()
    wi.append(-v), wo.append(v)
    # the exact mirror
    v = upper()
    wi.append(torch.stack([-v[:, 0], -v[:, 1], v[:, 2]], -1)), wo.append(v)
    # near the mirror
    v = upper()
    r = torch.stack([-v[:, 0], -v[:, 1], v[:, 2]], -1)
    ang = _log_z(m, spread_lo, -0.5, g)
    wi.append(_unit(r + ang[:, None] * torch.randn(m, 3, generator=g, dtype=F64))), wo.append(v)
    # l = v, l = n, v = n
    v = upper()
    z = torch.zeros(m, 3, dtype=F64)
    z[:, 2] = 1.0
    pick = torch.randint(0, 3, (m,), generator=g)
    wi.append(torch.where((pick == 1)[:, None], z, v)), wo.append(torch.where((pick == 2)[:, None], z, v))
    # along +-t (x), a hair above the horizon, against anything
    t = torch.zeros(m, 3, dtype=F64)
    t[:, 0] = _signs(m, g)
    t[:, 1] = _signs(m, g) * _log_z(m, -20.0, -1.0, g)
    t[:, 2] = _log_z(m, -20.0, -1.0, g)
    t = _unit(t)
    other = torch.where((torch.rand(m, generator=g) < 0.5)[:, None], -t, upper())
    wi.append(t), wo.append(other)

    wi, wo = torch.cat(wi), torch.cat(wo)
    family = torch.arange(len(FAMILIES)).repeat_interleave(m)
    return wi, wo, family


# ------------------------------------------------------------------------------ conditioning

def condition(fn, xs: list[torch.Tensor], ref: list[torch.Tensor]) -> list[torch.Tensor]:
    """kappa per row and term: ``sum_j max_(+-) |ln fn(x_j (1 +- U)) - ln fn(x)| / U`` over the three
    components of each float64 vector in ``xs`` (one at a time, the others fixed: the vector's length
    moves too, as rounding moves it). ``fn(*xs)`` returns a list of ``[N, C]`` terms; ``ref`` is that
    list at ``xs``. Rows where a step reaches a zero of the term get kappa = inf (no bound claimed)."""
    with torch.no_grad():
        logref = [torch.log(r) for r in ref]
        kappa = [torch.zeros_like(r) for r in ref]
        for i, x in enumerate(xs):
            for j in range(3):
                worst = [torch.zeros_like(r) for r in ref]
                for s in (1.0, -1.0):
                    y = x.clone()
                    y[:, j] = y[:, j] * (1.0 + s * U)
                    args = list(xs)
                    args[i] = y
                    for k, out in enumerate(fn(*args)):
                        d = (torch.log(out) - logref[k]).abs() / U
                        d = torch.where(torch.isnan(d), torch.full_like(d, math.inf), d)
                        worst[k] = torch.maximum(worst[k], d)
                kappa = [a + w for a, w in zip(kappa, worst)]
        return kappa


def _normal_rows(*ws: torch.Tensor) -> torch.Tensor:
    """Rows whose every component is 0 or a normal float32 (full relative precision)."""
    ok = torch.ones(ws[0].shape[0], dtype=torch.bool)
    for w in ws:
        ok &= ((w == 0) | (w.abs() >= TINY32)).all(-1)
    return ok


def fresnel_allowance(model: str, wi: torch.Tensor, wo: torch.Tensor, P64: dict) -> list:
    """Extra relative tolerance per term (``[N, 3]`` or 0): the conductor Fresnel's absolute rounding.

    pbrt's FrConductor cancels (t1 - t2, t3 - t4) to an absolute error of a few U in F in [0, 1],
    so where F is small (eta near 1, k near 0: a dielectric against vacuum) its relative error is
    ~4 U / F; Schlick's f0 + (1 - f0)(1 - c)^5 keeps its relative precision and needs nothing."""
    if model != "cook_torrance" or "eta" not in P64:
        return None
    vh = 0.5 * (wi + wo).norm(dim=-1)
    F = brdf.CookTorrance.fresnel(P64, vh)
    return [0.0, 4.0 * U / F.clamp_min(1e-300)]


def compare(model: str, t32: list[torch.Tensor], t64: list[torch.Tensor], kappa: list[torch.Tensor],
            rows: torch.Tensor, where: str, wi: torch.Tensor, wo: torch.Tensor, extra=None,
            a_factor: float = 1.0) -> dict:
    """Assert every term within :data:`TOLERANCE` on ``rows`` above the floor (``extra``: a relative
    allowance per term, :func:`fresnel_allowance`; ``a_factor`` scales A); returns statistics."""
    a, b, c = TOLERANCE[model]
    a = a * a_factor
    stats = {"compared": 0, "worst_rel": 0.0, "worst_ratio": 0.0, "unbounded": 0}
    extra = extra or [0.0] * len(t32)
    for k, (x, y, kap) in enumerate(zip(t32, t64, kappa)):
        x = x.double()
        top = y.amax(dim=0, keepdim=True)
        big = (y > FLOOR * top) & (y > ABS_FLOOR) & rows[:, None]
        if not big.any():
            continue
        rel = (x - y).abs() / y.clamp_min(1e-300)
        logs = torch.log(y.clamp_min(1e-300)).abs()
        tol = torch.expm1((a * kap + b + D * logs) * U) + c * U * top / y.clamp_min(1e-300) + extra[k]
        bad = big & ~(rel <= tol)
        stats["compared"] += int(big.any(-1).sum())
        stats["unbounded"] += int((big & torch.isinf(kap)).any(-1).sum())
        stats["worst_rel"] = max(stats["worst_rel"], float(rel[big].max()))
        fin = big & torch.isfinite(kap)
        if fin.any():
            stats["worst_ratio"] = max(stats["worst_ratio"], float((rel / tol)[fin].max()))
        if bad.any():
            r, c = [int(i) for i in torch.nonzero(bad)[torch.argmax((rel / tol)[bad])]]
            raise AssertionError(
                f"{model} ({where}) term {k}: float32 {float(x[r, c]):.9g} against float64 {float(y[r, c]):.9g}, "
                f"relative {float(rel[r, c]):.3g} > tolerance {float(tol[r, c]):.3g} (kappa {float(kap[r, c]):.4g}) "
                f"at wi={wi[r].tolist()}, wo={wo[r].tolist()} ({int(bad.sum())} values)")
    return stats


# ------------------------------------------------------------------------------ one batch

def _finite(x: torch.Tensor, what: str) -> None:
    bad = ~torch.isfinite(x)
    assert not bad.any(), f"{what}: {int(bad.sum())} NaN or Inf values"


def check_batch(model: str, p: dict, wi64: torch.Tensor, wo64: torch.Tensor, seed: int) -> dict:
    """Every check of the module docstring on one batch; returns statistics (``rows``: the pairs checked)."""
    b = brdf.get(model)
    wi, wo = wi64.to(F32), wo64.to(F32)
    n = wi.shape[0]
    P32, P64 = batch(model, p, n, dtype=F32), batch(model, p, n, dtype=F64)
    ev = b.eval(wi, wo, P32)
    assert ev.dtype == F32
    _finite(ev, "eval")
    assert (ev >= 0).all(), "eval < 0"
    below = (wi[:, 2] <= 0) | (wo[:, 2] <= 0)
    assert (ev[below] == 0).all(), "eval != 0 below the horizon"
    f = b.f(wi, wo, P32)
    assert not torch.isnan(f).any(), "f is NaN"
    safe = (wi[:, 2] >= 1e-3) & (wo[:, 2] >= 1e-3)
    _finite(f[safe], "f where both cosines >= 1e-3")
    pdf = b.pdf(wi, wo, P32)
    _finite(pdf, "pdf")
    assert (pdf >= 0).all(), "pdf < 0"
    terms = b.eval_terms(wi, wo, P32)
    for t in terms:
        _finite(t, "eval_terms")
    g = torch.Generator().manual_seed(seed + 1)
    u = torch.rand(n, 3, generator=g)
    u[: n // 16] = 0.0
    u[n // 16: n // 8] = 1.0 - U
    s_wi, s_w, s_p = b.sample(u, wo, P32)
    for x, what in ((s_wi, "sampled wi"), (s_w, "sample weight"), (s_p, "sample pdf")):
        _finite(x, what)
    assert (s_w >= 0).all() and (s_p >= 0).all(), "negative sample weight or pdf"
    ok = s_p > 0
    assert (s_wi[ok].norm(dim=-1) - 1).abs().max() < 1e-5 if ok.any() else True, "sampled wi not unit"
    assert (s_w[wo[:, 2] <= 0] == 0).all(), "weight below the horizon"

    rows = _normal_rows(wi, wo) & (wi[:, 2] > 0) & (wo[:, 2] > 0)
    if b.is_delta:                                           # the mirror: its sample, both precisions
        s64 = b.sample(u.double(), wo64, P64)
        exact = (wo64[:, 2] > 0) & rows
        assert torch.equal(s_wi[exact].double(), torch.stack([-wo[:, 0], -wo[:, 1], wo[:, 2]], -1)[exact].double())
        zero = [torch.zeros_like(s64[1])]
        return {"rows": n, **compare(model, [s_w], [s64[1]], zero, exact, "sample weight", wi64, wo64)}
    t64 = b.eval_terms(wi64, wo64, P64)
    kappa = condition(lambda a, c: b.eval_terms(a, c, P64), [wi64, wo64], t64)
    extra = fresnel_allowance(model, wi64, wo64, P64)
    return {"rows": n, **compare(model, terms, t64, kappa, rows, "eval_terms", wi64, wo64, extra)}


# ------------------------------------------------------------------------------ the properties

def _run(model: str, examples: int, size: int) -> dict:
    totals = {"rows": 0, "examples": 0, "compared": 0, "unbounded": 0, "worst_rel": 0.0, "worst_ratio": 0.0}

    @settings(max_examples=examples, **_SETTINGS)
    @given(p=params(model), seed=st.integers(0, 2 ** 31 - 1), z_lo=st.floats(-40.0, -2.0),
           spread_lo=st.floats(-7.0, -1.0))
    def prop(p, seed, z_lo, spread_lo):
        wi, wo, _ = directions(seed, size, z_lo, spread_lo)
        s = check_batch(model, p, wi, wo, seed)
        totals["examples"] += 1
        for k in ("rows", "compared", "unbounded"):
            totals[k] += s[k]
        for k in ("worst_rel", "worst_ratio"):
            totals[k] = max(totals[k], s[k])

    prop()
    return totals


@pytest.mark.parametrize("model", MODELS)
def test_float32_stress_default(model, record_property):
    """``EXAMPLES`` parameter sets x ``BATCH`` direction pairs: no NaN/Inf, float32 within tolerance."""
    t = _run(model, EXAMPLES, BATCH)
    record_property("inputs", t["rows"])
    print(f"{model}: {t}")
    assert t["rows"] >= EXAMPLES * BATCH, t


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_float32_stress_million(model, record_property):
    """The full size: at least 1,000,000 direction pairs per model."""
    t = _run(model, SLOW_EXAMPLES, SLOW_BATCH)
    record_property("inputs", t["rows"])
    print(f"{model}: {t}")
    assert t["rows"] >= 1_000_000, t


def test_the_families_are_what_they_say():
    """The direction families hold their defining relations exactly, in float64 and after rounding."""
    wi, wo, fam = directions(3, 4096)
    assert torch.allclose(wi.norm(dim=-1), torch.ones(4096, dtype=F64)) and torch.allclose(
        wo.norm(dim=-1), torch.ones(4096, dtype=F64))
    i = {name: fam == k for k, name in enumerate(FAMILIES)}
    assert torch.equal(wi[i["antipodal"]].float(), -wo[i["antipodal"]].float())
    m = wo[i["mirror"]].float()
    assert torch.equal(wi[i["mirror"]].float(), torch.stack([-m[:, 0], -m[:, 1], m[:, 2]], -1))
    assert ((wi[i["horizon"]][:, 2] == 0) | (wo[i["horizon"]][:, 2] == 0)).all()
    z = wo[i["grazing"]][:, 2].abs()
    assert (z.float() < TINY32).any() and (z > 0.01).any()                 # subnormal in float32 ... ordinary
    assert (wi[i["tangent"]][:, 0].abs() > 1 - 1e-2).all()


def test_the_condition_number_is_the_power_lobes():
    """kappa reproduces a closed form: Phong's lobe at N = 1e4 computed as (1 - d^2/2)^N, d = |r_v - l|,
    with v = n and l at theta = 0.01 from it. d ln f / d ln x_j = -N x_j (x_j - a_j) / cos for l's
    components (a = r_v = n) and -N a_z (a_z - l_z) / cos for v's z, so kappa = N sin^2/cos +
    N (1 - cos) + N (1 - cos)/cos (= 2.0 here; N |tan theta| x the angle's sensitivity 2 sin theta)."""
    b = brdf.get("phong")
    n = 1e4
    th = 0.01
    wo = torch.tensor([[0.0, 0.0, 1.0]], dtype=F64)
    wi = torch.tensor([[math.sin(th), 0.0, math.cos(th)]], dtype=F64)
    P = batch("phong", {"kd": 0.0, "ks": 1.0, "exponent": n}, 1)
    t = b.eval_terms(wi, wo, P)
    kap = condition(lambda a, c: b.eval_terms(a, c, P), [wi, wo], t)[1][0, 0].item()
    s, c = math.sin(th), math.cos(th)
    expect = n * s * s / c + n * (1.0 - c) + n * (1.0 - c) / c
    assert kap == pytest.approx(expect, rel=1e-3)


# ------------------------------------------------------------------ tangent parallel to the normal

def _frame_case(seed: int, n: int, eps: float | None, sign: float):
    """World ``(n, tangent, wi, wo)`` float64 ``[n, 3]``: a random normal, a tangent ``sign * n`` (exactly
    when ``eps`` is None, else moved by ``eps``, not unit), and direction pairs of the families, taken
    to world through an exact float64 frame; and those local directions ``(wi_l, wo_l)``."""
    g = torch.Generator().manual_seed(seed)
    nrm = _unit(torch.randn(n, 3, generator=g, dtype=F64))
    tan = sign * nrm * (0.5 + torch.rand(n, 1, generator=g, dtype=F64))
    if eps is not None:
        tan = tan + eps * torch.randn(n, 3, generator=g, dtype=F64)
    wi_l, wo_l, _ = directions(seed + 7, n, -6.0, -5.0)
    t0 = orthonormal_tangent(nrm)
    b0 = torch.linalg.cross(nrm, t0)

    def world(v):
        return v[:, 0:1] * t0 + v[:, 1:2] * b0 + v[:, 2:3] * nrm

    return nrm, tan, world(wi_l), world(wo_l), wi_l, wo_l


def _local64(nrm, wi_w, wo_w):
    t0 = orthonormal_tangent(nrm)
    b0 = torch.linalg.cross(nrm, t0)

    def loc(w):
        return torch.stack([(w * t0).sum(-1), (w * b0).sum(-1), (w * nrm).sum(-1)], -1)

    return loc(wi_w), loc(wo_w)


def check_frame(model: str, p: dict, seed: int, n: int, eps: float | None, sign: float) -> dict:
    """The local frame built in float32 by ``shading_frame`` from a tangent (nearly) parallel to the
    normal: orthonormal, so local directions are unit; eval finite; and for isotropic parameters
    equal to float64's on the exact frame within the tolerance (kappa over the world components of
    wi, wo and n: a grazing local z is now an absolute error of the world dot products)."""
    b = brdf.get(model)
    nrm, tan, wi_w, wo_w, _, _ = _frame_case(seed, n, eps, sign)
    n32, wo32, wi32 = nrm.to(F32), wo_w.to(F32), wi_w.to(F32)
    fr = shading_frame(n32, n32, tan.to(F32), wo32)
    for name, v in (("t", fr.t), ("b", fr.b), ("n", fr.n)):
        _finite(v, f"frame {name}")
        assert (v.norm(dim=-1) - 1).abs().max() < 1e-5, f"frame {name} not unit"
    worst = max(float((fr.t * fr.n).sum(-1).abs().max()), float((fr.b * fr.n).sum(-1).abs().max()),
                float((fr.t * fr.b).sum(-1).abs().max()))
    assert worst < 1e-5, f"frame not orthogonal: |dot| up to {worst:.3g} (tangent {sign:+g} n, eps {eps})"
    wi, wo = fr.to_local(wi32), fr.to_local(wo32)
    assert (wi.norm(dim=-1) - 1).abs().max() < 1e-5 and (wo.norm(dim=-1) - 1).abs().max() < 1e-5
    P32, P64 = batch(model, p, n, dtype=F32), batch(model, p, n, dtype=F64)
    terms = b.eval_terms(wi, wo, P32)
    for t in terms:
        _finite(t, "eval_terms")
    assert (b.eval(wi, wo, P32) >= 0).all()
    stats = {"rows": n, "compared": 0}
    if b.is_delta or not bool(b.flags(P64)["isotropic"].all()):
        return stats
    wi_l, wo_l = _local64(nrm, wi_w, wo_w)
    t64 = b.eval_terms(wi_l, wo_l, P64)

    def fn(a, c, m):
        x, y = _local64(m, a, c)
        return b.eval_terms(x, y, P64)

    kappa = condition(fn, [wi_w, wo_w, nrm], t64)
    rows = (wi[:, 2] > 0) & (wo[:, 2] > 0) & (wi_l[:, 2] > 0) & (wo_l[:, 2] > 0)
    s = compare(model, terms, t64, kappa, rows, f"frame from tangent {sign:+g} n, eps {eps}", wi_l, wo_l,
                fresnel_allowance(model, wi_l, wo_l, P64), a_factor=FRAME_A)
    stats["compared"] = s["compared"]
    return stats


def _run_frames(model: str, examples: int, size: int) -> int:
    rows = [0]

    @settings(max_examples=examples, **_SETTINGS)
    @given(p=params(model), seed=st.integers(0, 2 ** 31 - 1),
           eps=st.one_of(st.none(), st.floats(-12.0, -1.0).map(lambda e: 10.0 ** e)),
           sign=st.sampled_from([1.0, -1.0]))
    @example(p=params_example(model), seed=0, eps=None, sign=1.0)
    def prop(p, seed, eps, sign):
        rows[0] += check_frame(model, p, seed, size, eps, sign)["rows"]

    prop()
    return rows[0]


def params_example(model: str) -> dict:
    """One ordinary parameter set per model (the explicit example every frame property starts with)."""
    return TYPICAL[model]


@pytest.mark.parametrize("model", MODELS)
def test_tangent_parallel_to_the_normal(model, record_property):
    """:func:`check_frame` on ``FRAME_EXAMPLES`` draws plus the typical parameters with a tangent equal
    to the normal (the case that failed: t = n, |b| ~ 0 in float32)."""
    rows = _run_frames(model, FRAME_EXAMPLES, FRAME_BATCH)
    record_property("inputs", rows)
    assert rows >= (FRAME_EXAMPLES + 1) * FRAME_BATCH


# ------------------------------------------------------------ the failing cases found, kept as tests

#: (model, parameters, seed, z_lo, spread_lo): the examples hypothesis found (shrunk where it could), their
#: batches of :data:`BATCH` pairs. Each failed before its fix in shadelab/brdf under the tolerance of
#: the time; under the final one (the log form expm1(...)) the ashikhmin_shirley and cook_torrance rows
#: sit where kappa U > 1 and fail before only through their dedicated tests below; the lafortune one
#: failed against the first version of the Lafortune fix (log1p(e) alone).
FOUND = [
    # 1 - (1 - n.v)^5 lost n.v's relative precision at grazing view: Eq. 23's diffuse weight 1 - F
    ("phong_fresnel", {"kd": 1.0, "ks": 0.0, "exponent": 1.0, "f0": 0.875}, 0, -3.0, -1.0),
    # c_N from two float32 lgammas: 1e-5 relative at N = 100, 1e-3 at N = 1e4
    ("banks", {"kd": 0.0, "ks": 1.0, "exponent": 100.0}, 0, -2.0, -1.0),
    # 1/(h.v) with h.v a cancelling dot product near the mirror at grazing: 7e18 for 447
    ("ashikhmin_shirley", {"rd": 0.0, "rs": 0.0, "nu": 1.0, "nv": 1.0}, 0, -5.0, -4.0),
    # the conductor Fresnel cancelled 1 - (1 - c^2) at grazing: F = 1 for eta = 1, k = 0 (truly 0)
    ("cook_torrance", {"ks": [0.001077975262887776, 707.94580078125, 0.012787002138793468],
                       "k": [0.0, 2.4937500953674316, 0.042856987565755844],
                       "eta": [1.0, 0.06483416259288788, 1.0], "kd": [1.0, 74247.9921875, 4389.52294921875],
                       "roughness": 0.5684232711791992}, 0, -23.2042331618359, -4.637056713971201),
    # Banks' cone angle from two atan2 and float32 pi: ~4 eps absolute, times N tan x in the lobe
    ("banks", {"ks": [87511.015625, 392605.25, 392605.25], "kd": [87511.015625, 1492.8314208984375, 392605.25],
               "exponent": 1492.8314208984375}, 132866, -3.8187834856985674, -3.8187834856985674),
    # Lafortune's log s from 1 + e lost s's precision where s << 1 (c = (-0.375, 0, 1), grazing v)
    ("lafortune", lafortune([100000.0, 393.6810302734375, 2833.563720703125],
                            [(0.0, (1.079645037651062, 1.5, 1.1657804250717163), 1022.0966186523438),
                             (0.0, (-1.0, -1.0, 0.8511368632316589), 272.9886474609375),
                             ([156.36422729492188, 6.384907464962453e-05, 1.0], (-0.3751685619354248, 0.0, 1.0),
                              1.0)]), 8546, -2.00001, -2.514552039779894),
]


@pytest.mark.parametrize("model, p, seed, z_lo, spread_lo", FOUND, ids=[f[0] for f in FOUND])
def test_found_by_hypothesis(model, p, seed, z_lo, spread_lo):
    wi, wo, _ = directions(seed, BATCH, z_lo, spread_lo)
    check_batch(model, p, wi, wo, seed)


def _grazing_mirror_pairs(n: int = 2000, seed: int = 5):
    """float64 ``(wi, wo)``: wo at n.v from 1e-4 to 0.3, wi its exact mirror (then rounded alike)."""
    g = torch.Generator().manual_seed(seed)
    wo = _azimuthal(_log_z(n, -4.0, -0.5, g), g)
    return torch.stack([-wo[:, 0], -wo[:, 1], wo[:, 2]], -1), wo


def _rel32(model: str, p: dict, wi: torch.Tensor, wo: torch.Tensor, term: int) -> torch.Tensor:
    b = brdf.get(model)
    n = wi.shape[0]
    a = b.eval_terms(wi.to(F32), wo.to(F32), batch(model, p, n, dtype=F32))[term].double()
    e = b.eval_terms(wi, wo, batch(model, p, n, dtype=F64))[term]
    return (a - e).abs() / e


def test_lafortune_mirror_lobe_at_exponent_1e4():
    """The issue's case: lafortune, c = (-1, -1, 1), N = 1e4, l the mirror of a grazing v. The lobe is
    (v_x^2 + v_y^2 + v_z^2)^N = 1 exactly for unit v (kappa = 0 at the peak); it erred by 1.2e-3 when
    s^N read the float32 length of c o v (1 +- U, to the power 1e4)."""
    wi, wo = _grazing_mirror_pairs()
    rel = _rel32("lafortune", lafortune(0.0, [(1.0, (-1.0, -1.0, 1.0), 1e4)]), wi, wo, 1)
    assert float(rel.max()) < 64 * U, float(rel.max())


def test_banks_mirror_lobe_at_exponent_1e4():
    """The issue's case: banks, N = 1e4, near the mirror at grazing (3.2e-3 before): c_N is now exact
    to float32 rounding, and the lobe at the cone's centre is flat (kappa ~ 0)."""
    wi, wo = _grazing_mirror_pairs()
    rel = _rel32("banks", {"kd": 0.0, "ks": 1.0, "exponent": 1e4}, wi, wo, 1)
    assert float(rel.max()) < 64 * U, float(rel.max())


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0, 1e3, 1e4])
def test_banks_normalization_is_float32_exact(n):
    c32 = brdf.banks_normalization(torch.tensor([n], dtype=F32))
    c64 = brdf.banks_normalization(torch.tensor([n], dtype=F64))
    assert c32.dtype == F32
    assert abs(float(c32) / float(c64) - 1.0) < 2 * U


@pytest.mark.parametrize("model, p, term", [
    ("phong_fresnel", {"kd": 1.0, "ks": 0.0, "exponent": 1.0, "f0": 0.5}, 0),
    ("ashikhmin_shirley", {"rd": 1.0, "rs": 0.5, "nu": 10.0, "nv": 10.0}, 0),
])
def test_fresnel_like_weights_keep_grazing_precision(model, p, term):
    """1 - (1 - x)^5 at x = n.v (or n.l / 2) from 1e-30 to 1e-2: now -expm1(5 log1p(-x)), relative
    error a few U (it was U / x: 10 % at n.v = 1e-6)."""
    g = torch.Generator().manual_seed(2)
    wo = _azimuthal(_log_z(2000, -30.0, -2.0, g), g)
    wi = torch.zeros_like(wo)
    wi[:, 2] = 1.0
    for a, c in ((wi, wo), (wo, wi)):
        b = brdf.get(model)
        big = b.eval_terms(a, c, batch(model, p, a.shape[0]))[term] > ABS_FLOOR     # float32's range
        rel = _rel32(model, p, a, c, term)[big]
        assert big.sum() > 1000 and float(rel.max()) < 16 * U, float(rel.max())


def test_ashikhmin_shirley_half_vector_at_grazing_mirror():
    """h.v = |l + v| / 2 for unit l, v: the cancelling dot product wo.h near the mirror at grazing gave
    h.v ~ 0 and a specular term of 1e18 (the FOUND case); now within the condition number."""
    wi = torch.tensor([[-0.09268117863399448, -0.9956958031058113, 0.0002584656400132937]], dtype=F64)
    wo = torch.tensor([[0.09253485832333715, 0.9957094453690081, 1.9950493524226068e-05]], dtype=F64)
    p = {"rd": 0.0, "rs": 0.0, "nu": 1.0, "nv": 1.0}
    rel = _rel32("ashikhmin_shirley", p, _unit(wi), _unit(wo), 1)
    assert float(rel.max()) < 1e-2, float(rel.max())


@pytest.mark.parametrize("eta, k", [(1.0, 0.0), (1.5, 0.0), (0.2, 3.9)])
def test_conductor_fresnel_keeps_grazing_precision(eta, k):
    """t0 = (eta^2 - k^2 - 1) + c^2 instead of eta^2 - k^2 - (1 - c^2): in float32 the latter was 0 below
    c = 2.4e-4 for eta = 1, k = 0 (a matched interface, F = 0 exactly) and F came out 1. Float32
    against float64 at c from 1e-7 to 1e-2: within 8 U absolute (F in [0, 1])."""
    c = torch.logspace(-7, -2, 200, dtype=F64)
    e = torch.full((200, 3), eta, dtype=F64)
    kk = torch.full((200, 3), k, dtype=F64)
    f32 = brdf.fresnel_conductor(c.to(F32), e.to(F32), kk.to(F32)).double()
    f64 = brdf.fresnel_conductor(c, e, kk)
    assert float((f32 - f64).abs().max()) < 8 * U, float((f32 - f64).abs().max())
    if eta == 1.0 and k == 0.0:
        assert float(f64.abs().max()) < 1e-12
