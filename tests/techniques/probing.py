"""What the techniques' own test files share (the protocol suite's probes live in ``conftest.py``).

- :data:`SCENES`, :func:`scene_spec`: the scene files under ``configs/scenes``;
- :func:`rendered`: a scene rasterised and its reference rendered once per test session;
  :func:`rendered_fixture`: the same as a module's ``probe`` fixture;
- :func:`shade`: one technique through its protocol (``supports``, ``prepare``, ``shade``);
  :func:`reference_error`: and its relMSE against the reference;
- :func:`exact_direct`: the exact BRDF under the scene's delta lights, unshadowed (the oracle of the
  local-illumination techniques); :func:`assert_point_lights_added_exactly`: an environment
  technique adds it for the scene's point lights;
- :func:`ref_noise`: the reference's own noise in relMSE units; :func:`relmse_minus_noise`;
- :data:`SHARP_SKY`, :data:`GLOSSY_TEAPOT_SKY`: the view-dependent environment techniques' probe (a
  glossy Cook-Torrance teapot under a sky with a small bright sun);
- :func:`assert_precisions_agree`: float32 against float64 G-buffers at stress inputs;
- :func:`teapot_on_plane`, :func:`grazing_stress_scenes`: the local-illumination probe (a Blinn-Phong
  teapot on a plane under a point and a directional light) and its stress variants;
  :func:`height_field_stress_scenes`: the horizon family's;
- :func:`relit`: a scene under other lights, rasterised, with its two references (a technique's state
  computed at the first lights, checked at a moved one).
"""

from __future__ import annotations

import contextlib
import copy
import functools
from pathlib import Path

import torch

__all__ = ["GLOSSY_TEAPOT_SKY", "ROOT", "SCENES", "SHARP_SKY", "assert_point_lights_added_exactly", "assert_precisions_agree", "exact_direct",
           "assert_float_exact", "assert_tables_stay_finite", "grazing_bump_plane", "grazing_bump_shadows", "grazing_lights", "grazing_stress_scenes", "height_field_stress_scenes", "ref_noise", "reference_error", "relit", "relmse_minus_noise", "rendered", "rendered_fixture", "rendered_pair", "scene_spec", "shade", "shadow_stress_scenes", "sphere_on_plane",
           "teapot_on_plane"]

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "configs" / "scenes"

SHARP_SKY = {"type": "sky", "sun_elevation_deg": 40, "sun_azimuth_deg": 30, "sun_radius_deg": 3,
             "sun_radiance": [300, 285, 255], "resolution": [128, 64]}
GLOSSY_TEAPOT_SKY = {
    "objects": [{"geometry": {"type": "teapot", "subdivisions": 3},
                 "material": {"type": "cook_torrance", "kd": [0.12, 0.08, 0.05], "ks": [0.7, 0.7, 0.7],
                              "roughness": 0.3, "f0": [0.9, 0.9, 0.9]}}],
    "lights": [{"type": "environment", "map": SHARP_SKY}],
    "cameras": [{"position": [0, 1.2, 3.2], "fov_deg": 40}, {"position": [2.8, 0.8, 1.6], "fov_deg": 40}],
    "shadows": False}


def grazing_lights(intensity: float) -> list[dict]:
    """A point light just above the ground plane y = 0, in front of it (0, 0.01, 3), and a directional
    light along it (+x), both of ``intensity``: the grazing stress lights of the table probes."""
    return [{"type": "point", "position": [0, 0.01, 3], "intensity": [intensity] * 3},
            {"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3}]


def assert_tables_stay_finite(key: str, scene, tol: float) -> None:
    """The table techniques at stress inputs (``scene``): finite and non-negative at every precision
    (16-texel tables), and float32 against float64 G-buffers within relMSE ``tol`` (64 texels), at 32x24."""
    import shadelab as sl
    from metrics import relmse

    gb = sl.rasterize(scene, 32, 24)
    for precision in ("fp32", "fp16", "8bit"):
        img = shade(key, scene, gb, resolution=16, precision=precision)
        assert torch.isfinite(img).all() and (img >= 0).all(), precision
    g64 = sl.rasterize(scene, 32, 24, dtype=torch.float64)
    a, b = shade(key, scene, gb, resolution=64), shade(key, scene, g64, resolution=64)
    assert b.dtype == torch.float64
    assert relmse(a, b, gb.mask) < tol


def shadow_stress_scenes(spec: dict, ground_y: float):
    """Scenes of ``spec`` under the shadow probes' stress lights: a point light of 1e6 just above the
    ground plane at height ``ground_y``, a directional light of 1e-6 grazing it, and a point and a
    directional light from above."""
    import copy

    import shadelab as sl

    for lights in ([{"type": "point", "position": [0, ground_y + 0.001, 2.5], "intensity": [1e6] * 3}],
                   [{"type": "directional", "direction": [1, 1e-4, 0], "irradiance": [1e-6] * 3}],
                   [{"type": "point", "position": [0.2, 2, 0.1], "intensity": [1, 1, 1]},
                    {"type": "directional", "direction": [0, -1, 0], "irradiance": [1, 1, 1]}]):
        s = copy.deepcopy(spec)
        s["lights"] = lights
        yield sl.load_scene(s)


def teapot_on_plane(plane_subdivisions: int | None = None) -> dict:
    """A Blinn-Phong teapot (subdivisions 2) on a plane, a point and a directional light, two
    cameras, unshadowed (the reference is deterministic: its noise is 0); a fresh dict."""
    plane = {"type": "plane", "size": 5}
    if plane_subdivisions is not None:
        plane["subdivisions"] = plane_subdivisions
    return {"objects": [{"geometry": {"type": "teapot", "subdivisions": 2},
                         "material": {"type": "blinn_phong", "kd": [0.4, 0.2, 0.1], "ks": [0.5, 0.5, 0.5],
                                      "exponent": 60}},
                        {"geometry": plane, "transform": {"translate": [0, -0.49, 0]},
                         "material": {"type": "blinn_phong", "kd": 0.5, "ks": 0.1, "exponent": 5}}],
            "lights": [{"type": "point", "position": [2, 3, 2], "intensity": [20, 20, 20]},
                       {"type": "directional", "direction": [0.3, -1, -0.2], "irradiance": [1, 0.8, 0.6]}],
            "cameras": [{"position": [0, 1.2, 3]}, {"position": [2.5, 0.8, 1.5]}],
            "shadows": False}


def grazing_stress_scenes(spec: dict):
    """Scenes of ``spec`` (a :func:`teapot_on_plane`) at stress inputs: the first object's exponent
    1, 1e4 and 300 with intensities 1e-6, 1e6 and 1, a point light grazing the plane, a directional
    light along it, the camera grazing over it."""
    import copy

    import shadelab as sl

    for exponent, intensity in ((1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)):
        s = copy.deepcopy(spec)
        s["objects"][0]["material"]["exponent"] = exponent
        s["lights"] = [{"type": "point", "position": [0, -0.489, 3], "intensity": [intensity] * 3},
                       {"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3}]
        s["cameras"] = [{"position": [0, -0.48, 3]}]
        yield sl.load_scene(s)


def height_field_stress_scenes(name: str):
    """Scenes of the height-field probe ``configs/scenes/<name>.yaml`` at stress inputs: its first
    material's exponent 1, 1e4 and 300 with intensities 1e-6, 1e6 and 1, directional lights along +x
    (grazing the base plane) and +y (below it), a point light 0.05 above the base, two cameras, one
    grazing and one looking straight down."""
    import shadelab as sl

    for exponent, intensity in ((1.0, 1e-6), (1e4, 1e6), (300.0, 1.0)):
        spec = scene_spec(name)
        spec["objects"][0]["material"]["exponent"] = exponent
        spec["lights"] = [{"type": "directional", "direction": [1, 0, 0], "irradiance": [intensity] * 3},
                          {"type": "directional", "direction": [0, 1, 0], "irradiance": [intensity] * 3},
                          {"type": "point", "position": [0, 0.05, 3], "intensity": [intensity] * 3}]
        spec["cameras"] = [{"position": [0, 0.12, 3]}, {"position": [0.1, 3, 0.0]}]
        yield sl.load_scene(spec)


def relit(scene, lights: list[dict], width: int, height: int, without: dict, spp: int = 8):
    """``(scene under lights, its gbuffer, reference at spp, reference with the settings in without)``
    at ``width`` x ``height`` (the second reference at ``spp=8``, exact for delta lights alone): the
    moved-light check of a state that does not read the lights."""
    import shadelab as sl
    from shadelab.reference.renderer import render_reference

    moved = scene.with_spec(lights=lights)
    gb = sl.rasterize(moved, width, height)
    return moved, gb, render_reference(moved, gb, spp=spp), render_reference(moved.with_spec(**without), gb, spp=8)


def scene_spec(name: str, **changes) -> dict:
    """The scene file ``configs/scenes/<name>.yaml`` as a dict, top-level keys replaced by ``changes``."""
    from shadelab.scene import read_yaml
    spec = read_yaml(SCENES / f"{name}.yaml")
    spec.update(changes)
    return spec


@contextlib.contextmanager
def one_thread():
    """One torch intra-op thread inside the block (probe-sized kernels on a shared two-core machine:
    two threads wait on each other), the old count restored after."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def height_map_shadow(tex, amplitude: float, uv: torch.Tensor, d_uvh: torch.Tensor, step: float = 0.5 / 128,
                      reach: float = 1.5) -> torch.Tensor:
    """The height-field techniques' brute-force oracle: from (uv, A h(uv)) march towards the light, whose
    uv-and-height rate is ``d_uvh`` ``[N, 3]`` (or ``[3]``), in uv steps of ``step`` out to ``reach``
    through the map's own bilinear heights; ``[N]`` True where a height rises above the ray (shadow)."""
    h0 = amplitude * tex.sample(uv)[:, 0]
    d_uvh = d_uvh.expand(uv.shape[0], 3)
    horiz = d_uvh[:, :2].norm(dim=-1, keepdim=True)
    a = d_uvh[:, :2] / horiz
    rise = d_uvh[:, 2] / horiz[:, 0]
    shadow = torch.zeros(uv.shape[0], dtype=torch.bool)
    for i in range(1, int(reach / step)):
        q = uv + i * step * a
        inside = ((q >= 0) & (q <= 1)).all(-1)
        shadow |= inside & (amplitude * tex.sample(q)[:, 0] > h0 + rise * i * step)
    return shadow


def probe_scene(name: str, **changes):
    """The probe ``name`` of :mod:`tests.techniques.conftest` loaded, top-level keys replaced by ``changes``."""
    import shadelab as sl
    from tests.techniques.conftest import PROBES

    spec = PROBES[name]()
    spec.update(copy.deepcopy(changes))
    return sl.load_scene(spec)


def pixel_normals(gb) -> torch.Tensor:
    """The hemisphere rule's normal per foreground pixel ``[N, 3]`` (world, float64)."""
    from techniques.common import pixel_frame

    return pixel_frame(gb.pixels()).n.double()


@functools.lru_cache(maxsize=None)
def rendered(source: str | Path, width: int, height: int, spp: int = 8, replicas: int | None = None,
             **settings):
    """``(scene, gbuffer, reference)`` of a scene file, with top-level ``settings`` replaced (e.g.
    ``shadows=False``, ``bounces=0``), at ``width`` x ``height``; cached for the session (do not
    modify what it returns). ``source``: a file name under ``configs/scenes`` (without ``.yaml``) or a
    path. Delta lights alone are deterministic: ``spp=8`` is exact there."""
    import shadelab as sl
    from shadelab.reference.renderer import render_reference

    path = Path(source)
    scene = sl.load_scene(path if path.suffix else SCENES / f"{source}.yaml")
    if settings:
        scene = scene.with_spec(**settings)
    gb = sl.rasterize(scene, width, height)
    kwargs = {} if replicas is None else {"replicas": replicas}
    return scene, gb, render_reference(scene, gb, spp=spp, **kwargs)


def rendered_fixture(source: str | Path, width: int, height: int, **kwargs):
    """A module-scoped pytest fixture ``probe`` giving :func:`rendered`'s ``(scene, gbuffer, reference)``
    (``kwargs``: its ``spp``, ``replicas`` and settings): ``probe = rendered_fixture(PROBE, W, H, spp=64)``."""
    import pytest

    @pytest.fixture(scope="module", name="probe")
    def probe():
        return rendered(source, width, height, **kwargs)
    return probe


def _grazing_bump_scene():
    """The height-mapped plane (bump_plane) under a 2.8-degree sun (the map's bumps are 0.04 high on a
    side of 2: a lower light casts no shadows)."""
    import shadelab as sl

    spec = scene_spec("bump_plane")
    spec["lights"] = [{"type": "directional", "direction": [-1.0, -0.05, 0.3], "irradiance": [2, 2, 2]}]
    return sl.load_scene(spec, base_dir=SCENES)


@functools.lru_cache(maxsize=None)
def grazing_bump_plane(width: int, height: int):
    """The height-mapped plane (bump_plane) under a 2.8-degree sun, the horizon family's bump-map probe:
    ``(scene, gbuffer, reference, the reference as it was before it traced height fields)``; on a lone
    flat plane the latter is the unshadowed image. Cached for the session (do not modify)."""
    import shadelab as sl
    from shadelab.reference.renderer import render_reference

    scene = _grazing_bump_scene()
    gb = sl.rasterize(scene, width, height)
    return scene, gb, render_reference(scene, gb, spp=8), render_reference(scene.with_spec(shadows=False), gb, spp=8)


def grazing_bump_shadows(width: int, height: int):
    """The bump-map shadow oracle on :func:`grazing_bump_plane`'s scene: ``(scene, gbuffer, wi, shadow)``
    with ``wi`` ``[N, 3]`` the unit direction to the sun (world, float64) at each foreground pixel and
    ``shadow`` ``[N]`` (bool) the brute-force march of the height map (:func:`height_map_shadow`,
    half-texel steps) from each pixel's uv towards it, in the height field's (u, v, h) frame."""
    import shadelab as sl
    from techniques._horizon import height_fields

    scene = _grazing_bump_scene()
    gb = sl.rasterize(scene, width, height)
    px = gb.pixels()
    hf = height_fields(scene)[0]
    wi = -torch.tensor(scene.lights[0]["direction"], dtype=torch.float64)
    wi = (wi / wi.norm()).expand(px.count, 3)
    d_local = torch.linalg.solve(hf.L, wi.T).T
    d_uvh = torch.stack([d_local[:, 0] / hf.size, -d_local[:, 2] / hf.size, d_local[:, 1]], -1)
    tex, amplitude = scene.objects[0].material.height_map
    return scene, gb, wi, height_map_shadow(tex, amplitude, px.uv.to(torch.float64), d_uvh)


def rendered_pair(source: str | Path, width: int, height: int, without: dict, spp: int = 8,
                  replicas: int | None = None):
    """``(scene, gbuffer, reference, reference of the scene with the settings in ``without``)``, e.g.
    ``without={"shadows": False}``: what a technique adds, isolated. The second reference is rendered
    at ``spp=8`` (exact for delta lights alone). See :func:`rendered`."""
    scene, gb, ref = rendered(source, width, height, spp, replicas)
    return scene, gb, ref, rendered(source, width, height, **without)[2]


def shade(key: str, scene, gb, **params) -> torch.Tensor:
    """``[B, H, W, 3]``: technique ``key`` with ``params`` on ``scene``, which it must support."""
    from techniques.registry import technique

    tech = technique(key, **params)
    reason = tech.supports(scene)
    assert reason is None, f"{key} refuses the scene: {reason}"
    return tech.shade(gb, scene, tech.prepare(scene))


def reference_error(key: str, scene, width: int, height: int, spp: int = 8, **params) -> float:
    """relMSE (the reference's noise subtracted, :func:`relmse_minus_noise`) of technique ``key`` with
    ``params`` on ``scene`` at ``width`` x ``height`` against the reference at ``spp``, after checking that
    the image is ``[B, H, W, 3]`` float32 and 0 on the background."""
    import shadelab as sl
    from shadelab.reference.renderer import render_reference

    gb = sl.rasterize(scene, width, height)
    img = shade(key, scene, gb, **params)
    assert img.shape == (*gb.mask.shape, 3) and img.dtype == torch.float32
    assert (img[~gb.mask] == 0).all()
    return relmse_minus_noise(img, render_reference(scene, gb, spp=spp), gb.mask)


def assert_point_lights_added_exactly(key: str, **params) -> None:
    """An environment technique's delta lights: on the probe ``lambert_sphere_studio_point`` it shades
    the studio alone (``lambert_sphere_studio``) plus :func:`exact_direct` (shadelab.brdf's lambert,
    unshadowed), ``[B, H, W, 3]`` at the probes' size, to float32 rounding."""
    import shadelab as sl
    from techniques.registry import technique
    from tests.techniques.conftest import PROBE_SIZE

    with_point, alone = probe_scene("lambert_sphere_studio_point"), probe_scene("lambert_sphere_studio")
    gb = sl.rasterize(with_point, *PROBE_SIZE)
    tech = technique(key, **params)
    both = tech.shade(gb, with_point, tech.prepare(with_point))
    env = tech.shade(gb, alone, tech.prepare(alone))
    torch.testing.assert_close(both, env + exact_direct(gb, with_point))


def exact_direct(gb, scene) -> torch.Tensor:
    """``[B, H, W, 3]``: the scene's exact BRDF under its point and directional lights, unshadowed."""
    from techniques.common import direct_delta

    return gb.pixels().scatter(direct_delta(gb, scene))


def ref_noise(ref, mask: torch.Tensor) -> float:
    """The reference's noise ``mean(variance / (y^2 + 0.01))`` over ``mask`` ``[B, H, W]``, float64."""
    y = ref.radiance[mask].double()
    return float((ref.variance[mask].double() / (y * y + 0.01)).mean())


def relmse_minus_noise(img: torch.Tensor, ref, mask: torch.Tensor) -> float:
    """relMSE of ``img`` against ``ref.radiance`` over ``mask``, the reference's noise subtracted
    (:func:`metrics.relmse` with the variance: signed, unbiased)."""
    import metrics

    return metrics.relmse(img, ref.radiance, mask, ref.variance)


def assert_float_exact(img: torch.Tensor, ref, mask: torch.Tensor, rel: float = 1e-4) -> None:
    """``img`` ``[B, H, W, 3]`` equals the (deterministic) reference to float32 rounding: per value
    ``|x - y| / max(|y|, 1e-3) < rel`` on ``mask``, and zero on the background."""
    fg = mask
    err = (img[fg] - ref.radiance[fg]).abs() / ref.radiance[fg].abs().clamp_min(1e-3)
    assert float(err.max()) < rel, float(err.max())
    assert (img[~fg] == 0).all()


def sphere_on_plane(material: dict, envmap: dict, scale: float) -> dict:
    """A sphere (radius 0.5) on a plane, both of ``material``, under ``envmap`` at ``scale``, seen
    grazing over the plane: the environment techniques' stress scene (a fresh dict)."""
    return {"objects": [{"geometry": {"type": "sphere", "subdivisions": 2, "radius": 0.5}, "material": material},
                        {"geometry": {"type": "plane", "size": 6}, "transform": {"translate": [0, -0.5, 0]},
                         "material": material}],
            "lights": [{"type": "environment", "map": envmap, "scale": scale}],
            "cameras": [{"position": [0, -0.48, 3]}], "shadows": False}


def assert_precisions_agree(tech, scene, size: tuple[int, int], rtol: float, atol: float = 0.0,
                            atol_of_max: float = 0.0, fraction: float = 1.0) -> torch.Tensor:
    """Shade ``scene`` (``size`` = width, height) on a float32 and a float64 G-buffer with one prepared
    state: each keeps its dtype, both are finite, float32 is non-negative, and they agree to ``rtol``
    and ``atol + atol_of_max * max |float64 image|`` on every pixel (``fraction`` < 1: on at least that
    share of the pixels, for depth ties that may flip in float32). Returns the float32 image
    ``[B, H, W, 3]``."""
    import shadelab as sl

    state = tech.prepare(scene)
    img32 = tech.shade(sl.rasterize(scene, *size), scene, state)
    img64 = tech.shade(sl.rasterize(scene, *size, dtype=torch.float64), scene, state)
    assert img32.dtype == torch.float32 and img64.dtype == torch.float64
    assert torch.isfinite(img32).all() and torch.isfinite(img64).all() and (img32 >= 0).all()
    tol = atol + atol_of_max * float(img64.abs().max()) + 1e-300
    if fraction >= 1.0:
        torch.testing.assert_close(img32.double(), img64, rtol=rtol, atol=tol)
    else:
        close = torch.isclose(img32.double(), img64, rtol=rtol, atol=tol).all(-1)
        assert float(close.double().mean()) > fraction, float(close.double().mean())
    return img32
