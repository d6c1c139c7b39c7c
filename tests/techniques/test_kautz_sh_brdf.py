"""kautz_sh_brdf (§7.4.4 [38], Eq. 44-48): BRDF SH per local view, lighting rotated per pixel, dot product.

The protocol suite (test_protocol.py) covers B = 1 against B > 1, refusals, extremes, invalid
parameters and the cache keys; here: what is this technique's own. Probes from conftest.py (40x32).
"""

from __future__ import annotations

import itertools
import math

import pytest
import torch

import shadelab as sl
from shadelab import brdf as brdf_module
from shadelab.brdf.shading import front_facing
from shadelab.lighting.sh import sh_reconstruct, sh_rotation
from shadelab.reference.renderer import render_reference
from shadelab.scene import content_hash
from techniques import _shbrdf as SB
from techniques.common import pixel_frame
from techniques._shbrdf import LINEAR
from techniques.registry import technique
from tests.techniques.conftest import PROBES, SCENES, STUDIO

F64 = torch.float64


def _scene(name, lights=None):
    spec = PROBES[name]()
    if lights is not None:
        spec["lights"] = lights
    return sl.load_scene(spec, base_dir=SCENES)


def _relmse(img, ref, mask):
    x, y = img[mask].double(), ref.radiance[mask].double()
    w = 1.0 / (y * y + 0.01)
    return float(((x - y) ** 2 * w).mean()), float((ref.variance[mask].double() * w).mean())


def _pixel_params(scene, px, sel_obj=0):
    """The material parameters of object ``sel_obj`` at its pixels ``{name: [n, C]}`` (float64)."""
    mat = scene.objects[sel_obj].material
    sel = px.instance == sel_obj
    uv = px.material_uv()[sel].to(F64) if mat.is_textured else None
    return sel, brdf_module.get(mat.model), mat.params_at(uv, int(sel.sum()), F64)


def _albedo_at_pixels(scene, gb, idx):
    """Directional albedo of pixels ``idx``' own material (object 0) at their local view ``[n, 3]``
    (an independent quadrature)."""
    px = gb.pixels()
    wo = pixel_frame(px).to_local(px.view.double())[idx]
    sel, model, P = _pixel_params(scene, px, 0)
    assert bool(sel.all())
    return brdf_module.directional_albedo(model, {k: v[idx] for k, v in P.items()}, wo)


@pytest.mark.parametrize("name", [pytest.param("glossy_teapot_sky", marks=pytest.mark.slow),
                                  "kautz_sh_brdf_textured_ward_torus_studio"])
def test_constant_environment_gives_L_times_the_albedo(name):
    """Constant map L: only L_00 is non-zero, so the result is L sqrt(4 pi) c_00(v) = L times the
    tabulated albedo, exactly (rotation-invariant; checked to 1e-5 relative at every pixel against the
    table read directly), and the model's directional albedo at the pixel's own view and parameters
    (shadelab.brdf.directional_albedo, an independent quadrature, every 8th front-facing pixel of
    camera 0) up to the table's bilinear interpolation at R = 8: relative deviation measured RMS 0.0055,
    max 0.020 (isotropic Cook-Torrance teapot; bounds 0.01, 0.05) and RMS 0.027, max 0.20 (textured
    anisotropic Ward torus, the max at a grazing view where Ward's 1/sqrt(n.v) makes the albedo vary
    fastest; bounds 0.05, 0.3). Against a 16-spp reference relMSE - noise measured -3.8e-3 and 2e-5
    (noise 1.5e-2 and 1.3e-2); bound 5e-3, a third of the noise."""
    L = torch.tensor([0.5, 1.0, 2.0])
    scene = _scene(name, [{"type": "environment", "map": {"type": "constant", "radiance": L.tolist(),
                                                          "resolution": [16, 8]}}])
    gb = sl.rasterize(scene, 40, 32).select([0])
    tech = technique("kautz_sh_brdf", bands=3, resolution=8)
    state = tech.prepare(scene)
    img = tech.shade(gb, scene, state)
    fg = gb.mask
    px = gb.pixels()
    wo = pixel_frame(px).to_local(px.view)
    _, _, P = _pixel_params(scene, px, 0)
    c = SB.lookup_coefficients(state["base_0"], wo.double())
    for p in state["linear_0"]:
        c = c + P[p][:, None, :] * SB.lookup_coefficients(state[f"unit_0_{p}"], wo.double())
    table_albedo = c[:, 0, :] * math.sqrt(4 * math.pi)
    got = img[fg].double()
    front = front_facing(px.geometric_normal, px.view)          # the back of a surface reflects nothing
    assert (got[~front] == 0).all()
    got, table_albedo = got[front], table_albedo[front]
    assert ((got - L * table_albedo).abs() / (L * table_albedo).clamp_min(1e-6)).max() < 1e-5
    idx = torch.nonzero(front)[::8, 0]                          # every 8th front-facing pixel
    albedo = _albedo_at_pixels(scene, gb, idx)
    rel = (img[fg].double()[idx] / L - albedo).abs() / albedo.clamp_min(1e-3)
    dev, rms = float(rel.max()), float(rel.pow(2).mean().sqrt())
    print(name, "albedo deviation max", dev, "rms", rms)
    assert rms < {"glossy_teapot_sky": 0.01, "kautz_sh_brdf_textured_ward_torus_studio": 0.05}[name], rms
    assert dev < {"glossy_teapot_sky": 0.05, "kautz_sh_brdf_textured_ward_torus_studio": 0.3}[name], dev
    ref = render_reference(scene, gb, spp=16)
    err, noise = _relmse(img, ref, fg)
    print(name, "relmse", err, "noise", noise)
    assert err - noise < 5e-3, (err, noise)


def test_rotation_and_dot_equal_a_quadrature_of_the_truncated_lighting():
    """At single pixels of the anisotropic Ward sphere under the sky, with c(v) projected at the
    pixel's own view (no table): Eq. 47-48 (rotate_lighting, dot) equal the integral of f*(l, v)
    times the n-band lighting L_n evaluated in the world frame at F l (F the pixel's frame), by the
    same lobe-graded quadrature but without any SH rotation: agreement to 1e-11 relative (measured
    4.1e-15): the rotation, the tangent-frame SH convention and the frame matrix are right."""
    scene = _scene("ward_sphere_sky")
    gb = sl.rasterize(scene, 40, 32, dtype=F64).select([0])          # orthonormal frames to float64
    tech = technique("kautz_sh_brdf", bands=4, resolution=2)
    light = tech.react(scene, {"bands": 4})["light"]
    px = gb.pixels()
    idx = torch.linspace(0, px.count - 1, 6).long()
    frame = pixel_frame(px).subset(idx)
    frame = type(frame)(frame.t.double(), frame.b.double(), frame.n.double())
    wo = frame.to_local(px.view[idx].double())
    model = brdf_module.get("ward")
    params = scene.objects[0].material.params_at(None, 1, F64)
    quad = (64, 96)
    c = SB.project_brdf(model, params, wo, 4, quad)
    got = SB.dot(SB.rotate_lighting(SB.frame_rotation(frame), light), c)
    # the same integral with the lighting evaluated in the world frame at each node
    P = model.prepare(params, wo)
    expected = torch.zeros(len(idx), 3, dtype=F64)
    from shadelab.brdf.albedo import hemisphere_quadrature
    K = quad[0] * quad[1]
    for j, hint in enumerate(model._hints(wo, P)):
        dirs, wts = hemisphere_quadrature(hint, quad)
        wi = dirs.reshape(-1, 3)
        ok = wi[:, 2] > 0
        wi = torch.where(ok[:, None], wi, torch.tensor([0.0, 0.0, 1.0], dtype=F64))
        term = model.eval_terms(wi, wo.repeat_interleave(K, 0), {k: v.repeat_interleave(K, 0) for k, v in P.items()})[j]
        world = (wi.reshape(len(idx), K, 3)[..., :1] * frame.t[:, None] + wi.reshape(len(idx), K, 3)[..., 1:2]
                 * frame.b[:, None] + wi.reshape(len(idx), K, 3)[..., 2:] * frame.n[:, None])
        Ln = sh_reconstruct(light, world.reshape(-1, 3))
        expected += ((term * ok[:, None]) * Ln * wts.reshape(-1, 1)).reshape(len(idx), K, 3).sum(1)
    rel = float(((got - expected).abs() / expected.abs().clamp_min(1e-6)).max())
    print("rotation+dot against the world-frame quadrature", rel)
    assert rel < 1e-11, rel


def test_batched_rotation_equals_per_pixel_sh_rotation():
    """rotate_lighting (Ivanic-Ruedenberg, batched) against sh_rotation's quadrature matrix per pixel,
    5 bands, every pixel of the Banks torus: 1e-12 in float64."""
    scene = _scene("banks_torus_studio")
    gb = sl.rasterize(scene, 40, 32, dtype=F64).select([0])
    light = technique("kautz_sh_brdf").react(scene, {"bands": 5})["light"]
    R = SB.frame_rotation(pixel_frame(gb.pixels()))
    got = SB.rotate_lighting(R, light)
    expected = sh_rotation(R, 5) @ light
    torch.testing.assert_close(got, expected, atol=1e-12 * float(light.abs().max()), rtol=0)


def test_isotropic_tables_equal_the_per_texel_projection():
    """The isotropic shortcut (one projection per texel radius, rotated about n) against the projection
    at every texel: to rounding for a lobe the quadrature integrates exactly (Phong N = 3: measured
    9e-16); for Cook-Torrance m = 0.3 within the quadrature's own error (measured 2.3e-5 at 32 x 48)."""
    phong = brdf_module.get("phong")
    p = {"kd": 0.1, "ks": 0.7, "exponent": 3.0}
    a = SB.view_table(phong, p, 3, 4, isotropic=False)
    b = SB.view_table(phong, p, 3, 4, isotropic=True)
    assert float((a - b).abs().max()) < 1e-12
    ct = brdf_module.get("cook_torrance")
    p = {"kd": 0.1, "ks": 0.7, "roughness": 0.3, "f0": 0.9}
    a = SB.view_table(ct, p, 3, 3, isotropic=False)
    b = SB.view_table(ct, p, 3, 3, isotropic=True)
    assert float((a - b).abs().max()) < 1e-4


@pytest.mark.parametrize("model", sorted(set(LINEAR) & set(brdf_module.MODELS_IMPLEMENTED)))
def test_linear_parameters_are_affine(model):
    """What the textured split relies on: f* is affine in each listed parameter, channel by channel
    (eval at random directions with the parameter at 0, 1 and 2.5: f(2.5) = f(0) + 2.5 (f(1) - f(0)))."""
    g = torch.Generator().manual_seed(3)
    wi = torch.randn(64, 3, generator=g, dtype=F64)
    wo = torch.randn(64, 3, generator=g, dtype=F64)
    wi[:, 2] = wi[:, 2].abs()
    wo[:, 2] = wo[:, 2].abs()
    wi, wo = wi / wi.norm(dim=1, keepdim=True), wo / wo.norm(dim=1, keepdim=True)
    m = brdf_module.get(model)
    base = {"lobes_rho": torch.tensor([[[0.5, 0.4, 0.3]]], dtype=F64),
            "lobes_c": torch.tensor([[[-0.8, -0.6, 0.9]]], dtype=F64),
            "lobes_n": torch.tensor([[[12.0]]], dtype=F64)} if model == "lafortune" else {}
    for p in LINEAR[model]:
        f = [m.eval(wi, wo, {**base, p: torch.tensor([a, 0.7 * a, 0.3 * a], dtype=F64)}) for a in (0.0, 1.0, 2.5)]
        torch.testing.assert_close(f[2], f[0] + 2.5 * (f[1] - f[0]), atol=1e-12, rtol=1e-10)


def _exact_c_image(scene, gb, bands, quad=SB.QUADRATURE):
    """The technique's result with c(v) projected at every pixel's own view and parameters (no table):
    ``[N, 3]`` float64, the limit of the ``resolution`` knob."""
    tech = technique("kautz_sh_brdf", bands=bands)
    light = tech.react(scene, {"bands": bands})["light"]
    px = gb.pixels()
    frame = pixel_frame(px)
    frame = type(frame)(frame.t.double(), frame.b.double(), frame.n.double())
    wo = frame.to_local(px.view.double())
    Ll = SB.rotate_lighting(SB.frame_rotation(frame), light)
    out = torch.zeros(px.count, 3, dtype=F64)
    for k in range(len(scene.objects)):
        sel, model, P = _pixel_params(scene, px, k)
        out[sel] = SB.dot(Ll[sel], SB.project_brdf(model, P, wo[sel], bands, quad))   # per-pixel parameters
    return out


@pytest.mark.parametrize("name", ["glossy_teapot_sky", pytest.param("kautz_sh_brdf_textured_ward_torus_studio",
                                                                     marks=pytest.mark.slow)])
def test_converges_along_resolution_to_the_untabulated_result(name):
    """The table's bilinear interpolation is the resolution knob's error: against the result with c
    projected at each pixel's own view and parameters (bands 3, one camera), the relative RMS error
    for R = 2, 4, 8 measured 0.280, 0.103, 0.0266 (Cook-Torrance teapot, sky) and 0.264, 0.0757,
    0.0165 (textured Ward torus, studio; slow); doubling R never worse, R = 8 at least 5x better than
    R = 2 (measured 10.5x and 16x)."""
    scene = _scene(name)
    gb = sl.rasterize(scene, 40, 32, dtype=F64).select([0])
    exact = _exact_c_image(scene, gb, 3)
    errs = []
    for r in (2, 4, 8):
        tech = technique("kautz_sh_brdf", bands=3, resolution=r)
        img = tech.shade(gb, scene, tech.prepare(scene))[gb.mask]
        errs.append(float(((img - exact) ** 2).mean().sqrt() / exact.pow(2).mean().sqrt()))
    print(name, errs)
    assert all(b <= a for a, b in itertools.pairwise(errs)), errs
    assert errs[-1] < errs[0] / 5, errs


def test_converges_along_bands_against_the_reference():
    """Glossy Cook-Torrance teapot under the sky (R = 8, camera 0): relMSE against a 32-spp reference
    for bands 2, 3, 5, 7 measured 1.86, 1.44, 0.102, 0.0305 (noise 1.6e-2); never worse beyond the
    noise, bands 7 at least 10x better than bands 2 (measured 61x): the truncation of the sun is the
    technique's error, [38]'s low-frequency limit."""
    scene = _scene("glossy_teapot_sky")
    gb = sl.rasterize(scene, 40, 32).select([0])
    ref = render_reference(scene, gb, spp=32)
    out = []
    for b in (2, 3, 5, 7):
        tech = technique("kautz_sh_brdf", bands=b, resolution=8)
        out.append(_relmse(tech.shade(gb, scene, tech.prepare(scene)), ref, gb.mask))
    errs, noise = [e for e, _ in out], out[0][1]
    print(errs, noise)
    assert all(b <= a + noise for a, b in itertools.pairwise(errs)), errs
    assert errs[-1] < errs[0] / 10, errs


def test_new_environment_reruns_react_only():
    """Turning the environment 90 degrees and swapping the studio for the sky keep precompute_inputs
    (the tables are reused) and change react_inputs; the old tables reacting to the new scene shade
    exactly as a fresh prepare of it does, and the new image differs from the old one."""
    scene = _scene("banks_torus_studio")
    tech = technique("kautz_sh_brdf", bands=3, resolution=4)
    state = tech.precompute(scene)
    gb = sl.rasterize(scene, 40, 32)
    before = tech.shade(gb, scene, tech.react(scene, state))
    for lights in ([{"type": "environment", "map": dict(STUDIO), "rotate_deg": 90}],
                   [{"type": "environment", "map": PROBES["glossy_teapot_sky"]()["lights"][0]["map"]}]):
        new = _scene("banks_torus_studio", lights)
        assert content_hash(tech.precompute_inputs(new)) == content_hash(tech.precompute_inputs(scene))
        assert content_hash(tech.react_inputs(new)) != content_hash(tech.react_inputs(scene))
        reacted = tech.react(new, state)
        fresh = tech.prepare(new)
        assert torch.equal(reacted["base_0"], fresh["base_0"])
        img = tech.shade(gb, new, reacted)
        torch.testing.assert_close(img, tech.shade(gb, new, fresh), rtol=0, atol=0)
        assert not torch.allclose(img, before, rtol=1e-3)


def test_float32_and_float64_agree():
    scene = _scene("kautz_sh_brdf_textured_ward_torus_studio")
    tech = technique("kautz_sh_brdf", bands=5, resolution=4)
    state = tech.prepare(scene)
    a = tech.shade(sl.rasterize(scene, 40, 32), scene, state)
    b = tech.shade(sl.rasterize(scene, 40, 32, dtype=F64), scene, state)
    assert a.dtype == torch.float32 and b.dtype == F64
    torch.testing.assert_close(a.double(), b, rtol=1e-4, atol=1e-6 * float(b.abs().max()))


# ------------------------------------------------------------------------------ blocks (issue 14)
