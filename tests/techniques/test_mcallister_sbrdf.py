"""mcallister_sbrdf (§6.3.2 [50]): per-texel Lafortune fits reproduce Lafortune materials, never get worse
with more lobes, score against the reference on a shift-variant anisotropic probe, stay finite."""

import copy
from pathlib import Path

import pytest
import torch

import shadelab as sl
from shadelab.brdf.texture import ImageTexture
from shadelab.reference.renderer import render_reference
from shadelab.scene import read_yaml
from techniques import _bump
from techniques.mcallister_sbrdf import sample_material
from techniques.registry import technique

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
PROBE = SCENES / "sbrdf_sphere.yaml"

LAFORTUNE = {"type": "lafortune", "kd": [0.15, 0.1, 0.08],
             "lobes": [{"rho": [0.3, 0.3, 0.25], "c": [-1.1, -0.8, 0.95], "n": 18.0},
                       {"rho": [0.05, 0.08, 0.1], "c": [0.7, 0.7, 0.7], "n": 3.0}]}


#: Per-texel losses of the fit before it was batched with an analytic Jacobian (forward-difference
#: Jacobians, one LM system per chunk of 64 texels), lobes 1 and 2, on the 16 distinct texels of
#: _distinct_material(4) in sample_material's (sorted) order; measured with that code.
OLD_LOSSES = (
    (0.120429, 0.121558, 0.101558, 0.133616, 0.114237, 0.0799139, 0.102556, 0.0712018, 0.0834891, 0.0708691,
     0.072978, 0.10285, 0.072338, 0.0773962, 0.0945062, 0.0855826),
    (0.072592, 0.0657229, 0.0506385, 0.0626153, 0.053969, 0.0397324, 0.0551491, 0.0442375, 0.0552394,
     0.0503138, 0.0537159, 0.0774267, 0.0546001, 0.0599823, 0.0737051, 0.0673063),
)


def probe_dict() -> dict:
    return copy.deepcopy(read_yaml(PROBE))


def load(spec: dict):
    return sl.load_scene(spec, base_dir=SCENES)


def relmse(img, ref, mask):
    """mean((x - y)^2 / (y^2 + 0.01)) over the foreground, minus the reference's own noise."""
    x, y = img[mask].double(), ref.radiance[mask].double()
    w = 1.0 / (y * y + 0.01)
    return float((((x - y) ** 2) * w).mean() - (ref.variance[mask].double() * w).mean())


@pytest.fixture(scope="module")
def probe():
    scene = load(probe_dict())
    gb = sl.rasterize(scene, 48, 36)
    ref = render_reference(scene, gb, spp=8)          # point and directional lights: deterministic
    states = {L: technique("mcallister_sbrdf", lobes=L).precompute(scene) for L in (1, 2, 3)}
    return scene, gb, ref, states


def test_a_lafortune_material_is_reproduced_bumps_included():
    """Analytic case: a two-lobe anisotropic Lafortune material (c_x != c_y) on a bump-mapped plane.
    Two or three fitted lobes reproduce it (the fit's loss ~1e-20); one lobe cannot. The bumped normal
    comes from the technique's own normal map (§6.3.2's filtering caveat): at 1024 float texels the
    image is the reference's up to the map's filtering (relMSE 1.9e-11); at the default 256 rgb8 the 8-bit normals show
    (measured relMSE 1.8e-5, 1.9e-6, 2.3e-6 at 16, 64, 256 rgb8; 1.1e-9 at 256 float)."""
    spec = read_yaml(SCENES / "bump_plane.yaml")
    spec["objects"][0]["material"] = {**copy.deepcopy(LAFORTUNE),
                                      "height_map": spec["objects"][0]["material"]["height_map"]}
    spec["shadows"] = False           # bump shading alone: the reference's height-field shadows are not claimed
    scene = load(spec)
    gb = sl.rasterize(scene, 48, 36)
    ref = render_reference(scene, gb, spp=8)
    for lobes in (2, 3):
        tech = technique("mcallister_sbrdf", lobes=lobes, normal_resolution=1024, normal_encoding="float")
        assert tech.supports(scene) is None
        state = tech.precompute(scene)
        err = state["fit_error"]["bumped"]
        assert err[0] > 1e-4 and max(err[1:]) < 1e-14, err
        img = tech.shade(gb, scene, state)
        assert relmse(img, ref, gb.mask) < 2e-10                    # measured 1.9e-11: the map's bilinear filtering
        assert (img[~gb.mask] == 0).all()
    coarse = technique("mcallister_sbrdf", lobes=2, normal_resolution=16)
    err16 = relmse(coarse.shade(gb, scene, coarse.precompute(scene)), ref, gb.mask)
    assert 3e-6 < err16 < 1e-4, err16                                                # 8-bit normals, 16 texels


def test_fit_error_never_grows_with_lobes_and_the_image_follows(probe):
    """Nested in the fit (each lobe count starts from the previous): the fit error never increases
    (measured 0.086, 0.051, 0.046). The image error is not nested (the fit weighs its direction set,
    the image its pixels): expected shape, tested: 2 and 3 lobes beat 1 by 20 % or more, and 3 stays
    within 10 % of 2 (measured 3.2e-2, 2.3e-2, 2.3e-2 at 64x48)."""
    scene, gb, ref, states = probe
    fit = [states[L]["fit_error"]["ball"][-1] for L in (1, 2, 3)]
    assert fit[0] >= fit[1] >= fit[2] and fit[2] < 0.8 * fit[0], fit
    tech = {L: technique("mcallister_sbrdf", lobes=L) for L in (1, 2, 3)}
    err = [relmse(tech[L].shade(gb, scene, states[L]), ref, gb.mask) for L in (1, 2, 3)]
    assert err[1] < 0.8 * err[0] and err[2] < 0.8 * err[0] and err[2] < 1.1 * err[1], err


def test_error_against_the_reference_on_the_shift_variant_anisotropic_probe(probe):
    """Ward (alpha_x 0.15 or 0.45 against alpha_y 0.15, checkered with the colour) fitted by 2 Lafortune
    lobes: measured relMSE 2.3e-2 (48x36), of which the checker edges, where bilinear filtering blends
    the two squares' lobe parameters, are a part. Bound 3.5e-2 (1.5x)."""
    scene, gb, ref, states = probe
    img = technique("mcallister_sbrdf", lobes=2).shade(gb, scene, states[2])
    assert relmse(img, ref, gb.mask) < 3.5e-2
    # shift-variant: the SBRDF texture holds both checker colours (k_d per texel)
    kd = states[2]["objects"]["0"]["kd"].reshape(-1, 3)
    assert kd[:, 0].max() > 0.3 and kd[:, 2].max() > 0.3 and (kd[:, 0] - kd[:, 2]).abs().min() > 0.2


def test_anisotropy_is_fitted_on_the_tangent_axes():
    """certain_anisotropic: on an anisotropic Ward, the fitted lobe has |c_x| != |c_y|, and swapping
    alpha_x and alpha_y swaps them (to 3e-3: the Fibonacci light directions of the fit are not exactly
    symmetric under x <-> y). A 2 % difference in c is a factor (1.02)^n ~ 1.8 at the fitted n ~ 30.
    """
    def fit(ax, ay):
        spec = probe_dict()
        spec["objects"][0]["material"] = {"type": "ward", "kd": 0.1, "ks": 0.4, "alpha_x": ax, "alpha_y": ay}
        st = technique("mcallister_sbrdf", lobes=1).precompute(load(spec))
        return st["objects"]["0"]["c"].reshape(-1)
    a, b = fit(0.1, 0.4), fit(0.4, 0.1)
    assert abs(abs(float(a[0])) - abs(float(a[1]))) > 0.01 * abs(float(a[0]))   # measured 2.0 %
    assert torch.allclose(a[[1, 0, 2]].abs(), b.abs(), rtol=3e-3)


def test_stress_inputs_stay_finite_and_float32_agrees_with_float64():
    """Exponents 1 to 1e4, roughness 1e-3 to 1, intensities 1e-6 to 1e6, grazing light and view, a
    sphere whose tangent turns parallel to the normal at its poles."""
    mats = [{"type": "blinn_phong", "exponent": 1e4}, {"type": "blinn_phong", "exponent": 1.0},
            {"type": "cook_torrance", "roughness": 1e-3}, {"type": "cook_torrance", "roughness": 1.0},
            {"type": "ashikhmin_shirley", "nu": 1.0, "nv": 1e4}]
    spec = {"objects": [{"name": f"m{i}", "geometry": {"type": "sphere", "radius": 0.4, "subdivisions": 2},
                         "transform": {"translate": [1.0 * i - 2.0, 0, 0]}, "material": m}
                        for i, m in enumerate(mats)],
            "cameras": [{"position": [0, 0.5, 5]}, {"position": [0, 5, 0.01], "up": [0, 0, -1]}]}
    for intensity in (1e-6, 1e6):
        spec["lights"] = [{"type": "point", "position": [0, 0.0, 0.41], "intensity": [intensity] * 3},
                          {"type": "directional", "direction": [0, -1e-4, -1], "irradiance": [intensity] * 3}]
        scene = load(spec)
        tech = technique("mcallister_sbrdf", lobes=1)
        state = tech.precompute(scene)
        for errs in state["fit_error"].values():
            assert all(0 <= e < float("inf") for e in errs)
        img32 = tech.shade(sl.rasterize(scene, 40, 20), scene, state)
        img64 = tech.shade(sl.rasterize(scene, 40, 20, dtype=torch.float64), scene, state)
        assert img32.dtype == torch.float32 and img64.dtype == torch.float64
        assert torch.isfinite(img32).all() and (img32 >= 0).all() and torch.isfinite(img64).all()
        scale = img64.abs().max()
        assert scale > 0
        assert ((img32.double() - img64).abs() <= 2e-3 * scale + 1e-3 * img64.abs()).all()


@pytest.mark.slow
def test_resolution_and_lobes_on_several_models():
    """Resolution: the SBRDF texture's blending at checker edges shrinks as it grows (expected shape:
    non-increasing from 16 to 128 texels per side, within 2 %). Lobes on Ward, Cook-Torrance, Blinn-Phong
    and Ashikhmin-Shirley: fit errors never grow."""
    scene = load(probe_dict())
    gb = sl.rasterize(scene, 64, 48)
    ref = render_reference(scene, gb, spp=8)
    errs = []
    for r in (16, 32, 64, 128):
        tech = technique("mcallister_sbrdf", lobes=2, resolution=r)
        errs.append(relmse(tech.shade(gb, scene, tech.precompute(scene)), ref, gb.mask))
    assert all(b <= 1.02 * a for a, b in zip(errs, errs[1:])), errs
    for mat in ({"type": "cook_torrance", "roughness": 0.3, "f0": [0.9, 0.6, 0.3]},
                {"type": "blinn_phong", "exponent": 80}, {"type": "ashikhmin_shirley", "nu": 20, "nv": 400}):
        spec = probe_dict()
        spec["objects"][0]["material"] = mat
        st = technique("mcallister_sbrdf", lobes=3).precompute(load(spec))
        e = st["fit_error"]["ball"]
        assert e[0] >= e[1] >= e[2], (mat, e)


def _distinct_material(res: int):
    """The probe's Ward with k_d ``[R, R, 3]`` and alpha_x ``[R, R, 1]`` smooth image textures: every texel
    distinct (scripts/bench_precompute_outliers.py's texture at R = 32)."""
    mat = load(probe_dict()).objects[0].material
    t = (torch.arange(res, dtype=torch.float64) + 0.5) / res
    v, u = torch.meshgrid(t, t, indexing="ij")
    mat.params["kd"] = ImageTexture(torch.stack([0.1 + 0.35 * u, 0.1 + 0.15 * (v + u) / 2, 0.45 - 0.35 * v], -1))
    ax = (0.1 + 0.35 * (0.5 + 0.5 * torch.sin(2 * torch.pi * (u + 0.3 * v))))[..., None] + 1e-3 * v[..., None]
    mat.params["alpha_x"] = ImageTexture(ax)
    return mat


def _targets(res: int):
    wi, wo = _bump.fit_directions()
    uv = _bump.texel_centres(res, res)
    g, _ = sample_material(_distinct_material(res), uv, uv.shape[0], wi, wo)
    return g, wi, wo


def test_batched_fit_is_no_worse_than_the_forward_difference_fit():
    """The batched fit (analytic Jacobian, converged texels leaving the batch) against the losses the
    forward-difference fit it replaced reached on the same 16 texels: per texel no worse than 1.01x
    (measured new / old in [0.9996, 1.0000] for lobes 1-3 on these texels)."""
    g, wi, wo = _targets(4)
    assert g.shape[0] == 16
    fits = _bump.fit_lafortune(g, wi, wo, 2)
    for fit, old in zip(fits, OLD_LOSSES):
        old = torch.tensor(old, dtype=torch.float64)
        assert (fit["loss"] <= 1.01 * old + 1e-12).all(), (fit["loss"] / old)
        assert (fit["loss"] >= 0.9 * old).all(), (fit["loss"] / old)           # the same minima, not others


def test_analytic_gauss_newton_system_matches_central_differences():
    """_gauss_newton's J^T r and J^T J (the derivative of the re-solved non-negative colours included)
    against central differences of the weighted residual, float64, two lobes."""
    import math
    g, wi, wo = _targets(2)
    gt = g.to(torch.float64)
    L, T = 2, gt.shape[0]
    w2 = 1.0 / (_bump._luminance(gt) ** 2 + _bump._WEIGHT_EPS)
    sw = w2.sqrt()
    nrm2 = (w2[..., None] * gt * gt).sum((1, 2))
    x, cos_i = wo * wi, wi[:, 2]
    diffuse = (cos_i / math.pi)[None, None, :]
    theta = torch.tensor([-1.1, -0.9, 1.0, -0.5, -0.7, 1.2, math.log(40.0), math.log(4.0)],
                         dtype=torch.float64).repeat(T, 1)
    theta[:, :6] += 0.05 * torch.arange(T, dtype=torch.float64)[:, None]

    def residual(th):
        c, logn = _bump._split(th, L)
        A = torch.cat([diffuse.expand(T, 1, -1), _bump._basis(c, logn, x, cos_i)[0]], 1)
        xs, _ = _bump._solve_colours(A, gt, w2)
        return ((torch.bmm(A.transpose(1, 2), xs) - gt) * (sw / nrm2.sqrt()[:, None])[..., None]).reshape(T, -1)

    cols = _bump._columns(theta, L, x, cos_i[None] * sw)
    gs = gt * sw[..., None]
    xs, loss, system, As = _bump._colours(cols, diffuse * sw[:, None, :], gs, nrm2)
    JtJ, Jtr = _bump._gauss_newton(theta, L, x, cols, xs, system, As, gs, nrm2)
    r = residual(theta)
    assert torch.allclose((r * r).sum(1), loss, rtol=1e-12)          # the normal equations' loss, explicit
    jac = []
    for p in range(theta.shape[1]):
        h = 1e-6 * max(1.0, float(theta[:, p].abs().max()))
        tp, tm = theta.clone(), theta.clone()
        tp[:, p] += h
        tm[:, p] -= h
        jac.append((residual(tp) - residual(tm)) / (2 * h))
    J = torch.stack(jac, -1)
    fd_jtj, fd_jtr = J.transpose(1, 2) @ J, (J.transpose(1, 2) @ r[..., None])[..., 0]
    assert ((JtJ - fd_jtj).norm(dim=(1, 2)) <= 1e-5 * fd_jtj.norm(dim=(1, 2))).all()
    assert ((Jtr - fd_jtr).norm(dim=1) <= 1e-5 * fd_jtr.norm(dim=1) + 1e-12).all()


def test_the_fit_does_not_depend_on_how_texels_are_batched():
    """Texels are fitted independently: in uneven chunks of 5 texels (batches that split and shrink as
    texels converge) the per-texel losses, colours, axes and exponents equal those of one batch of 16
    (losses to 1e-9 relative)."""
    g, wi, wo = _targets(4)
    whole = _bump.fit_lafortune(g, wi, wo, 2, chunk=16)
    split = _bump.fit_lafortune(g, wi, wo, 2, chunk=5)
    for o, n in zip(whole, split):
        assert torch.allclose(n["loss"], o["loss"], rtol=1e-9, atol=0.0), n["loss"] / o["loss"]
        for key in ("kd", "rho", "c", "n"):
            assert torch.allclose(n[key], o[key], rtol=1e-6, atol=1e-9), key


def test_grid_start_from_the_normal_equations_picks_the_explicit_ranking_candidate():
    """_best_new_lobe ranks the 48 grid candidates by the normal equations' loss and re-checks only the
    near-best with explicit residuals: the same (c, log n) as the explicit ranking of every candidate
    (``margin`` inf), bit for bit, on distinct texels with two old lobes, and on a target that the old
    lobes already fit exactly (every candidate ties: the first in grid order wins in both)."""
    import math
    g, wi, wo = _targets(4)
    gt = g.to(torch.float64)
    T = gt.shape[0]
    x, cos_i = wo * wi, wi[:, 2]
    diffuse = (cos_i / math.pi)[None, None, :]
    w2 = 1.0 / (_bump._luminance(gt) ** 2 + _bump._WEIGHT_EPS)
    c = torch.tensor([[-1.0, -1.0, 1.0], [-1.1, -0.9, 0.8]], dtype=torch.float64).expand(T, 2, 3)
    logn = torch.log(torch.tensor([30.0, 300.0], dtype=torch.float64)).expand(T, 2)
    old = _bump._basis(c, logn, x, cos_i)[0]
    exact = (0.2 * diffuse[0, 0] + 0.05 * old[:, 0])[..., None].expand(T, -1, 3).contiguous()
    for target in (gt, exact):
        a = _bump._best_new_lobe(old, x, cos_i, diffuse, target, w2, margin=math.inf)
        b = _bump._best_new_lobe(old, x, cos_i, diffuse, target, w2)
        assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])


def test_normal_equation_loss_equals_the_explicit_residual_and_stays_exact_near_zero():
    """_colours takes the loss from the normal equations (g.g - 2 x.b + x.Gx) and from the explicit
    residual below _EXPLICIT_LOSS: against the explicit residual of the same colours, to 1e-12 relative
    on distinct texels (loss ~0.1), and equal to the explicit one (~2e-20, the ridge of _nnls) on a target that the
    columns reproduce (where the normal equations alone would leave ~1e-16 of rounding)."""
    import math
    g, wi, wo = _targets(4)
    gt = g.to(torch.float64)
    T, L = gt.shape[0], 2
    x, cos_i = wo * wi, wi[:, 2]
    diffuse = (cos_i / math.pi)[None, None, :]
    theta = torch.tensor([-1.1, -0.9, 1.0, -0.5, -0.7, 1.2, math.log(40.0), math.log(4.0)],
                         dtype=torch.float64).repeat(T, 1)
    c, logn = _bump._split(theta, L)
    exact = (0.2 * diffuse[0, 0] + 0.05 * _bump._basis(c, logn, x, cos_i)[0][:, 0])[..., None].expand(T, -1, 3)
    for target, rel in ((gt, 1e-12), (exact.contiguous(), None)):
        w2 = 1.0 / (_bump._luminance(target) ** 2 + _bump._WEIGHT_EPS)
        sw = w2.sqrt()
        gs = target * sw[..., None]
        nrm2 = (gs * gs).sum((1, 2))
        cols = _bump._columns(theta, L, x, cos_i[None] * sw)
        xs, loss, _system, As = _bump._colours(cols, diffuse * sw[:, None, :], gs, nrm2)
        es = torch.bmm(As.transpose(1, 2), xs) - gs
        explicit = (es * es).sum((1, 2)) / nrm2
        if rel is not None:
            assert (loss > 1e-3).all() and torch.allclose(loss, explicit, rtol=rel, atol=0.0)
        else:
            assert torch.equal(loss, explicit) and (loss >= 0).all() and (loss < 1e-18).all(), loss


def _fused_against_the_brdf_module(scene, tech, state, size: int = 40):
    """The fused kernel (:class:`techniques.mcallister_sbrdf._Lobes`) against the same pixels shaded by
    ``Lafortune.eval`` on :meth:`McAllisterSBRDF.lobe_params` (the kernel before it was fused), float32
    and float64: max |difference| over the image's maximum."""
    from shadelab.brdf import get
    from techniques.common import shade_delta
    from techniques._bump import mapped_frame
    out = {}
    for dtype in (torch.float32, torch.float64):
        gb = sl.rasterize(scene, size, size, dtype=dtype)
        px = gb.pixels()
        model = get("lafortune")
        groups = [(sel, tech.lobe_params(state["objects"][str(k)], px.uv[sel], dtype)) for k, sel in px.objects()]

        def term(wi_l, wo_l, lit):
            f = torch.zeros(px.count, 3, dtype=dtype)
            for sel, params in groups:
                f[sel] = model.eval(wi_l[sel], wo_l[sel], params)
            return f

        old = px.scatter(shade_delta(gb, scene, term, frame=mapped_frame(gb, scene, state["maps"])))
        new = tech.shade(gb, scene, state)
        assert new.dtype == dtype and (new[~gb.mask] == 0).all()
        out[dtype] = float((new - old).abs().max() / old.abs().max())
    return out


def test_fused_kernel_equals_the_brdf_modules_lafortune(probe):
    """The fused per-pixel lobes (one bilinear lookup of every parameter, the per-view axes once, the
    per-light part in pixel blocks) against ``Lafortune.eval`` on per-texture lookups: the probe's
    64-texel checker SBRDF with 3 lobes (bilinear blends between texels, two lights), and one-texel
    SBRDFs with 1 lobe on two objects, one of them bump-mapped through its normal map: float32 within
    1e-6 of the image's maximum (measured ~2e-7), float64 within 1e-13 (measured ~5e-16)."""
    scene, _gb, _ref, states = probe
    tech = technique("mcallister_sbrdf", lobes=3)
    err = _fused_against_the_brdf_module(scene, tech, states[3])
    assert err[torch.float32] < 1e-6 and err[torch.float64] < 1e-13, err
    spec = read_yaml(SCENES / "bump_plane.yaml")
    spec["objects"].append({"name": "ball", "geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 2},
                            "transform": {"translate": [0.2, 0.35, 0.1]},
                            "material": {"type": "ward", "kd": 0.2, "ks": 0.4, "alpha_x": 0.1, "alpha_y": 0.3}})
    spec["cameras"] = spec["cameras"][:1]
    scene = load(spec)
    tech = technique("mcallister_sbrdf", lobes=1, normal_resolution=32)
    err = _fused_against_the_brdf_module(scene, tech, tech.precompute(scene), size=24)
    assert err[torch.float32] < 1e-6 and err[torch.float64] < 1e-13, err


def test_texel_stack_holds_every_texture_in_order(probe):
    """texel_stack: k_d, then rho, c and n per lobe, along the channels of one [R, R, 3 + 7L] image, and
    pixel_parameters' bilinear lookup of it equals each texture's own lookup, channel for channel."""
    from techniques.mcallister_sbrdf import pixel_parameters, texel_stack
    st = probe[3][2]["objects"]["0"]
    R = st["kd"].shape[0]
    stack = texel_stack(st)
    assert R > 1 and stack.shape == (R, R, 3 + 7 * 2)
    assert torch.equal(stack[..., :3], st["kd"]) and torch.equal(stack[..., 3:6], st["rho"][0])
    assert torch.equal(stack[..., 9:12], st["c"][0]) and torch.equal(stack[..., 16:17], st["n"][1])
    uv = torch.rand(50, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(3)) * 3 - 1
    P = pixel_parameters(st, uv, torch.float64)
    assert torch.equal(P[3 + 6 * 2 + 1], ImageTexture(st["n"][1].double()).sample(uv)[:, 0])
    assert torch.equal(P[:3].t(), ImageTexture(st["kd"].double()).sample(uv))
