"""bump_blinn_phong (Kilgard's bump mapping, §6.3.1 [41]): exact limits, convergence along the normal map's
resolution, the cost of Kilgard's clamp, stress inputs."""

import copy

import numpy as np
import pytest
import torch

import shadelab as sl
from shadelab import imageio
from shadelab.reference.renderer import render_reference
from shadelab.scene import read_yaml
from techniques.registry import technique
from tests.techniques.probing import relmse_minus_noise as relmse
from tests.techniques import probing
from tests.techniques.probing import SCENES

PROBE = SCENES / "bump_plane.yaml"


def probe_dict() -> dict:
    return copy.deepcopy(read_yaml(PROBE))


def load(spec: dict):
    return sl.load_scene(spec, base_dir=SCENES)


def shade(scene, gb, **params):
    return probing.shade("bump_blinn_phong", scene, gb, **params)


@pytest.fixture(scope="module")
def probe():
    """The bump-shading probe: the scene without its shadows, whose reference is bump shading alone
    (point and directional lights: deterministic); test_the_height_fields_own_shadows takes the shadowed one."""
    return probing.rendered(PROBE, 64, 48, shadows=False)


def test_flat_height_map_is_exact_blinn_phong(tmp_path):
    """Analytic case: a constant height map perturbs nothing; with float texels the technique is the
    per-pixel Blinn-Phong of phong_per_pixel to float32 rounding, and RGB8 tilts the flat normal by its
    quantisation alone ((128, 128, 255): 0.22 degrees per axis)."""
    imageio.write_exr(tmp_path / "flat.exr", np.full((16, 16, 1), 0.3, np.float32))
    spec = probe_dict()
    spec["objects"][0]["material"]["height_map"]["texture"]["path"] = str(tmp_path / "flat.exr")
    scene = load(spec)
    gb = sl.rasterize(scene, 48, 36)
    exact = technique("phong_per_pixel").shade(gb, scene, {})
    img = shade(scene, gb, resolution=16, encoding="float", self_shadow="step")
    fg = gb.mask
    assert (img[fg] - exact[fg]).abs().max() <= 1e-5 * exact[fg].abs().max()
    assert (img[~fg] == 0).all()
    q = shade(scene, gb, resolution=16, encoding="rgb8", self_shadow="step")
    rel = float(((q[fg] - exact[fg]) ** 2 / (exact[fg] ** 2 + 0.01)).mean())
    assert 1e-6 < rel < 2e-4       # measured 1.0e-4: a 0.3-degree tilt of the N = 40 highlight, margin 2x


def test_the_height_fields_own_shadows(probe):
    """With shadows on, the reference's rays see the displaced height field (shadelab.reference.heightfield):
    under the 5.4-degree light the bumps shadow each other, which bump mapping does not model (the
    step clamp leaves them lit); Kilgard's clamp darkens every pixel instead. Measured relMSE against the
    shadowed reference: step 4.5e-6 (the shadows it misses), Kilgard 5.4e-4 (its clamp, as unshadowed)."""
    scene, gb, flat_ref = probe
    _, _, ref = probing.rendered(PROBE, 64, 48)
    shadowed = (ref.radiance < flat_ref.radiance - 1e-6).any(-1) & gb.mask
    assert 0 < int(shadowed.sum()) < 0.2 * int(gb.mask.sum())
    step = shade(scene, gb, resolution=128, encoding="float", self_shadow="step")
    assert 1e-7 < relmse(step, ref, gb.mask) < 1e-4


def test_error_against_the_reference_and_the_cost_of_kilgards_clamp(probe):
    scene, gb, ref = probe
    step = shade(scene, gb, resolution=128, encoding="float", self_shadow="step")
    kil = shade(scene, gb, resolution=128, encoding="float", self_shadow="kilgard")
    rgb8 = shade(scene, gb, resolution=128, encoding="rgb8", self_shadow="kilgard")
    # at the height map's own resolution (128) the float normal map holds the exact normals at its
    # texel centres and interpolating unit normals instead of gradients is second order: measured 1.9e-12
    assert relmse(step, ref, gb.mask) < 1e-9
    # Kilgard's clamp darkens the directional light 5.4 degrees above the horizon by s = 0.75 on
    # every pixel: measured 5.4e-4; bound 1e-3 (2x), and it must cost something
    cost = relmse(kil, ref, gb.mask)
    assert 1e-4 < cost < 1e-3
    # the default (RGB8 + clamp): measured 5.6e-4, the 8-bit quantisation (1.7e-5 alone) adds little
    assert relmse(rgb8, ref, gb.mask) < 1e-3
    # the clamp is exactly min(1, 8 n.l) per light: with the point light alone (n.l >= 0.4 everywhere
    # on the plane) it changes nothing
    point = probe_dict()
    point["lights"] = point["lights"][:1]
    s1 = load(point)
    g1 = sl.rasterize(s1, 64, 48)
    a = shade(s1, g1, resolution=32, encoding="float", self_shadow="step")
    b = shade(s1, g1, resolution=32, encoding="float", self_shadow="kilgard")
    assert torch.equal(a, b)


def test_converges_along_the_normal_map_resolution(probe):
    """Nested doublings 8 -> 128 (the height map's own resolution) never get worse and the ends differ
    by orders of magnitude (measured 1.5e-3, 8.5e-5, 6.9e-6, 5.0e-7, 1.9e-12)."""
    scene, gb, ref = probe
    errs = [relmse(shade(scene, gb, resolution=r, encoding="float", self_shadow="step"), ref, gb.mask)
            for r in (8, 16, 32, 64, 128)]
    noise = 1e-12                              # the reference is deterministic; float32 rounding
    assert all(b <= a + noise for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-3 * errs[0]


def test_converges_on_a_stretched_parameterisation():
    """On a sphere, |dP/du| shrinks towards the poles: the map baked against each texel's own triangle
    still converges (measured 2.1e-5, 1.5e-6, 6.6e-7, 2.7e-7, 2.2e-7 for 16 .. 256 texels at 64x64;
    one constant bump scale, Kilgard's, plateaued at 8.8e-5). The rest is the face-constant tangent frame
    of the bake against the interpolated normal of the reference."""
    spec = probe_dict()
    mat = spec["objects"][0]["material"]
    mat["height_map"]["amplitude"] = 0.01
    spec["objects"] = [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.6, "subdivisions": 4},
                        "material": mat}]
    spec["cameras"] = [{"position": [0, 0.5, 2.2]}]
    scene = load(spec)
    gb = sl.rasterize(scene, 48, 48)
    ref = render_reference(scene, gb, spp=8)
    errs = [relmse(shade(scene, gb, resolution=r, encoding="float", self_shadow="step"), ref, gb.mask)
            for r in (16, 64, 256)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-6, errs


@pytest.mark.parametrize("exponent,intensity", [(1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)])
def test_stress_inputs_stay_finite_and_float32_agrees_with_float64(exponent, intensity):
    """Grazing light and view over the bumps (n.l and n.v at and below 0 after the perturbation),
    exponents 1 to 1e4, intensities 1e-6 to 1e6, plus a sphere whose tangent turns parallel to the
    normal at its poles."""
    spec = probe_dict()
    spec["objects"][0]["material"]["exponent"] = exponent
    spec["objects"][0]["material"]["height_map"]["amplitude"] = 0.2        # steep: bumped normals face away
    spec["objects"].append({"name": "ball", "geometry": {"type": "sphere", "radius": 0.3, "subdivisions": 2},
                            "transform": {"translate": [0, 0.31, 0]},
                            "material": copy.deepcopy(spec["objects"][0]["material"])})
    spec["lights"] = [{"type": "point", "position": [0, 0.001, 3], "intensity": [intensity] * 3},
                      {"type": "directional", "direction": [1, -1e-4, 0], "irradiance": [intensity] * 3},
                      {"type": "directional", "direction": [0, 1, 0], "irradiance": [intensity] * 3}]
    spec["cameras"] = [{"position": [0, 0.02, 2.5]}, {"position": [0, 2.5, 0.001], "up": [0, 0, -1]}]
    scene = load(spec)
    for enc in ("rgb8", "float"):
        img32 = shade(scene, sl.rasterize(scene, 32, 24), resolution=64, encoding=enc)
        img64 = shade(scene, sl.rasterize(scene, 32, 24, dtype=torch.float64), resolution=64, encoding=enc)
        assert img32.dtype == torch.float32 and img64.dtype == torch.float64
        assert torch.isfinite(img32).all() and (img32 >= 0).all() and torch.isfinite(img64).all()
        scale = img64.abs().max().clamp_min(1e-300)
        # texel values are float32 in both; the kernel's rounding and the lobe's sensitivity at N = 1e4
        assert ((img32.double() - img64).abs() <= 2e-3 * scale + 1e-4 * img64.abs()).all()


@pytest.mark.slow
def test_full_resolution_range_and_encodings(probe):
    """Float texels 4 -> 512: never worse up to the height map's 128, then flat within 1e-8 (above the
    source's resolution the map resamples a piecewise-bilinear gradient field: measured 7.9e-9 at 256,
    9.9e-10 at 512). RGB8 floors at its quantisation, 1.6e-5 to 2.5e-5 from 32 texels on."""
    scene, gb, ref = probe
    res = (4, 8, 16, 32, 64, 128, 256, 512)
    fl = [relmse(shade(scene, gb, resolution=r, encoding="float", self_shadow="step"), ref, gb.mask) for r in res]
    q = [relmse(shade(scene, gb, resolution=r, encoding="rgb8", self_shadow="step"), ref, gb.mask) for r in res]
    assert all(b <= a + 1e-12 for a, b in zip(fl[:6], fl[1:6])), fl
    assert max(fl[6:]) < 1e-8
    assert all(1e-6 < e < 5e-5 for e in q[3:]), q
    assert q[0] > 10 * q[3]


@pytest.mark.parametrize("self_shadow", ["kilgard", "step"])
def test_fused_shade_equals_the_generic_light_loop(probe, self_shadow):
    """shade (the fused Blinn-Phong sum on the bumped normal, Kilgard's clamp in the kernel: issue 14)
    against shade_loop (blinn_phong's eval in the bumped normal's frame through the generic light loop,
    the clamp as a visibility): float64 to 1e-12, float32 to 2e-5, relative to each pixel's value (above
    1e-3 of the brightest), on the probe's two cameras."""
    scene, gb, _ = probe
    tech = technique("bump_blinn_phong", resolution=64, self_shadow=self_shadow)
    state = tech.prepare(scene)
    for g, rel in ((sl.rasterize(scene, 64, 48, dtype=torch.float64), 1e-12), (gb, 2e-5)):
        fused, loop = tech.shade(g, scene, state), tech.shade_loop(g, scene, state)
        assert fused.dtype == g.dtype and torch.isfinite(fused).all()
        scale = float(loop.abs().max())
        assert scale > 0 and (loop > 0).any(-1).float().mean() > 0.3
        err = (fused - loop).abs() / loop.abs().clamp_min(1e-3 * scale)
        assert float(err.max()) < rel, float(err.max())
