"""vertex_analytic: exact where shading is affine, converges to per-pixel evaluation of the same
isotropic model with tessellation, bounded against the reference, every isotropic model served."""

import copy
from pathlib import Path

import pytest
import torch

import shadelab as sl
from metrics import relmse
from techniques.common import direct_delta
from techniques.registry import technique
from tests.techniques import probing

ROOT = Path(__file__).resolve().parents[2]
PROBE = ROOT / "configs" / "scenes" / "minnaert_torus.yaml"


def probe_spec(subdivisions=None) -> dict:
    spec = copy.deepcopy(sl.load_scene(PROBE).spec)
    if subdivisions is not None:
        for o in spec["objects"][:2]:
            o["geometry"]["subdivisions"] = subdivisions
    return spec




def exact(gb, scene):
    """The same model per pixel, unshadowed (what the reference gives for delta lights, noiselessly)."""
    return gb.pixels().scatter(direct_delta(gb, scene))


def test_lambertian_minnaert_plane_under_a_directional_light_is_exact():
    """Analytic case: Minnaert with k = 1 is Lambert (kd/pi), constant over a plane lit by a
    directional light, so interpolation is exact (to float rounding)."""
    spec = {"objects": [{"geometry": {"type": "plane", "size": 2, "subdivisions": 0},
                         "material": {"type": "minnaert", "kd": [0.6, 0.4, 0.2], "k": 1.0}}],
            "lights": [{"type": "directional", "direction": [0.4, -1, 0.3], "irradiance": [2, 2, 2]}],
            "cameras": [{"position": [0.3, 1.5, 1.8], "look_at": [0, 0, 0]}], "shadows": False}
    scene = sl.load_scene(spec)
    tech = technique("vertex_analytic")
    d = torch.tensor([0.4, -1, 0.3], dtype=torch.float64)
    want = torch.tensor([0.6, 0.4, 0.2], dtype=torch.float64) / torch.pi * 2 * float(-d[1] / d.norm())
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 2e-6)):
        gb = sl.rasterize(scene, 32, 24, dtype=dtype)
        img = tech.shade(gb, scene, {})
        assert img.dtype == dtype and gb.mask.sum() > 300
        assert ((img[gb.mask].double() - want).abs() / want).max() < tol
        assert (img[~gb.mask] == 0).all()


def test_converges_to_the_per_pixel_model_with_tessellation():
    """Minnaert torus and isotropic Ward sphere, subdivisions 1..4 (nested): the error against the
    same models per pixel (noiseless) falls at every level, by > 100x between the ends
    (measured at 48x36 about 8e-3, 1e-3, 8e-5, 5e-6)."""
    errs = []
    for s in range(1, 5):
        scene = sl.load_scene(probe_spec(s))
        gb = sl.rasterize(scene, 48, 36)
        errs.append(relmse(technique("vertex_analytic").shade(gb, scene, {}), exact(gb, scene), gb.mask))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < errs[0] / 100, errs


def test_error_against_the_reference_is_bounded():
    """The probe scene (subdivisions 2), unshadowed delta lights: the reference is deterministic, so
    the error is interpolation alone. Measured relMSE 1.0e-3 at 64x48; bound 2e-3 (2x margin)."""
    err = probing.reference_error("vertex_analytic", sl.load_scene(PROBE), 64, 48)
    assert 1e-5 < err < 2e-3, err


@pytest.mark.parametrize("material", [
    {"type": "lambert", "kd": 0.5},
    {"type": "phong", "kd": 0.3, "ks": 0.4, "exponent": 20},
    {"type": "modified_phong", "kd": 0.3, "ks": 0.4, "exponent": 20},
    {"type": "blinn_phong", "kd": 0.3, "ks": 0.4, "exponent": 40},
    {"type": "cook_torrance", "kd": 0.2, "ks": 0.6, "roughness": 0.3, "f0": 0.9},
    {"type": "lafortune", "kd": 0.2, "lobes": [{"rho": 0.5, "c": [-0.8, -0.8, 0.9], "n": 12}]},
    {"type": "ashikhmin_shirley", "rd": 0.3, "rs": 0.3, "nu": 50, "nv": 50},
])
def test_every_isotropic_model_is_served_and_converges(material):
    """Each isotropic model on the sphere: supported, and finer meshes approach the per-pixel model."""
    errs = []
    for s in (2, 4):
        spec = probe_spec(s)
        spec["objects"][1]["material"] = material
        scene = sl.load_scene(spec)
        tech = technique("vertex_analytic")
        assert tech.supports(scene) is None
        gb = sl.rasterize(scene, 32, 24)
        img = tech.shade(gb, scene, {})
        assert torch.isfinite(img).all()
        errs.append(relmse(img, exact(gb, scene), gb.mask))
    assert errs[1] < errs[0], errs


def test_stress_inputs_stay_finite_and_float32_agrees_with_float64():
    """Grazing light and view over the ground, n.l and n.v at and below 0 at vertices, Minnaert
    k = 0.5 (f grows without bound at grazing), Ward and Cook-Torrance roughness 1e-3 and 1, Phong
    exponents 1 and 1e4, intensities 1e-6 to 1e6."""
    materials = [{"type": "minnaert", "kd": 0.5, "k": 0.5},
                 {"type": "ward", "kd": 0.1, "ks": 0.5, "alpha_x": 1e-3, "alpha_y": 1e-3},
                 {"type": "cook_torrance", "kd": 0.1, "ks": 0.5, "roughness": 1.0, "f0": 1.0},
                 {"type": "cook_torrance", "kd": 0.1, "ks": 0.5, "roughness": 1e-3, "f0": 1.0},
                 {"type": "phong", "kd": 0.1, "ks": 0.5, "exponent": 1e4},
                 {"type": "blinn_phong", "kd": 0.1, "ks": 0.5, "exponent": 1.0}]
    for i, material in enumerate(materials):
        intensity = [1e-6, 1e6, 1.0][i % 3]
        spec = probe_spec()
        spec["objects"][1]["material"] = material
        spec["objects"][2]["material"] = material
        spec["lights"] = [{"type": "point", "position": [0, -0.499, 3], "intensity": [intensity] * 3},
                          {"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3}]
        spec["cameras"] = [{"position": [0, -0.49, 3]}]
        scene = sl.load_scene(spec)
        tech = technique("vertex_analytic")
        img = tech.shade(sl.rasterize(scene, 32, 24), scene, {})
        img64 = tech.shade(sl.rasterize(scene, 32, 24, dtype=torch.float64), scene, {})
        assert torch.isfinite(img).all() and (img >= 0).all(), material
        scale = img64.abs().max().clamp_min(1e-300)
        assert ((img.double() - img64).abs() / scale).max() < 1e-3, material


@pytest.mark.slow
def test_full_tessellation_range_for_minnaert_k():
    """Minnaert k from 0.5 (limb brightening) to 3 (darkening), subdivisions 1..5: never rises."""
    for k in (0.5, 1.6, 3.0):
        errs = []
        for s in range(1, 6):
            spec = probe_spec(s)
            spec["objects"][0]["material"]["k"] = k
            scene = sl.load_scene(spec)
            gb = sl.rasterize(scene, 96, 72)
            errs.append(relmse(technique("vertex_analytic").shade(gb, scene, {}), exact(gb, scene), gb.mask))
        assert all(b <= a * 1.05 for a, b in zip(errs, errs[1:])), (k, errs)
        assert errs[-1] < errs[0] / 100, (k, errs)
