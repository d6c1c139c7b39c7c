"""Probe scenes of the technique protocol (``test_protocol.py``), as scene-file dicts (DESIGN.md's schema).

Each technique names, in its class, the probes it serves (``probes``) and the ones it must refuse
(``unsupported``); the protocol suite shades every served probe through ``gb.restricted(needs)``. A
probe is small: 40x32 pixels (:data:`PROBE_SIZE`), two cameras, coarse meshes, environment maps of
64x32 texels, so that rasterising it and shading it at a technique's ``extremes`` takes a second or
two at most. Probes reuse the scene files under ``configs/scenes`` where one fits, coarsened.

Fixtures: ``probes`` (session): a :class:`Probes` that builds and caches each probe's scene and
G-buffer, and the scenes with one part changed (a light moved, the objects moved, the materials
changed) that the dynamic-scene checks need.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Callable
from pathlib import Path

import pytest

SCENES = Path(__file__).resolve().parents[2] / "configs" / "scenes"
PROBE_SIZE = (40, 32)                       # [width, height] of every probe G-buffer

# ------------------------------------------------------------------------------------- pieces

STUDIO = {"type": "studio", "resolution": [64, 32], "background": [0.05, 0.05, 0.06],
          "lights": [{"direction": [0.6, 0.7, 0.4], "size_deg": [30, 20], "radiance": [8, 7.6, 7.2]},
                     {"direction": [-0.8, 0.2, 0.5], "size_deg": [15, 40], "radiance": [3, 3.5, 4.5]},
                     {"direction": [0.0, -0.3, -1.0], "size_deg": [40, 10], "radiance": [2, 2, 2]}]}
SKY = {"type": "sky", "sun_elevation_deg": 35, "sun_azimuth_deg": 40, "sun_radius_deg": 6,
       "sun_radiance": [60, 57, 52], "turbidity": 3, "resolution": [64, 32]}
POINT = {"type": "point", "position": [1.5, 2.5, 2.0], "intensity": [12, 12, 12]}
SUN = {"type": "directional", "direction": [0.4, -1, -0.3], "irradiance": [1.0, 0.9, 0.8]}
TWO_CAMERAS = [{"position": [0, 0.8, 3.0], "look_at": [0, 0, 0], "fov_deg": 40},
               {"position": [-2.4, 0.5, 1.4], "look_at": [0, 0, 0], "fov_deg": 40}]
BLINN_PHONG = {"type": "blinn_phong", "kd": [0.4, 0.2, 0.1], "ks": [0.5, 0.5, 0.5], "exponent": 60}
COOK_TORRANCE = {"type": "cook_torrance", "kd": [0.12, 0.08, 0.05], "ks": [0.7, 0.7, 0.7], "roughness": 0.3,
                 "f0": [0.9, 0.8, 0.6]}


def _file(name: str, **changes) -> dict:
    """The scene file ``configs/scenes/<name>.yaml`` as a dict, top-level keys replaced by ``changes``."""
    from shadelab.scene import read_yaml
    spec = read_yaml(SCENES / f"{name}.yaml")
    spec.update(copy.deepcopy(changes))
    return spec


def _coarsen(spec: dict, subdivisions: int) -> dict:
    """Every mesh that has a ``subdivisions`` level at most ``subdivisions`` (speed, not accuracy)."""
    for o in spec["objects"]:
        g = o["geometry"]
        if "subdivisions" in g:
            g["subdivisions"] = min(int(g["subdivisions"]), subdivisions)
    return spec


def _sphere(material: dict, lights: list, **rest) -> dict:
    return {"objects": [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.8, "subdivisions": 3},
                         "material": material}],
            "lights": lights, "cameras": copy.deepcopy(TWO_CAMERAS), "shadows": False, **rest}


# ------------------------------------------------------------------------------------- probes

#: Probe name -> a builder of its scene dict (a fresh copy each call).
PROBES: dict[str, Callable[[], dict]] = {}


def probe(name: str):
    def wrap(fn):
        PROBES[name] = fn
        return fn
    return wrap


#: The probes that are a scene file of configs/scenes, coarsened: probe name -> (the file, the level
#: :func:`_coarsen` caps its meshes at (None: the file's own), what the scene holds).
FILE_PROBES: dict[str, tuple[str, int | None, str]] = {
    "shadow_point": ("shadow_probe_point", 2, "casters over a ground plane, one point light, shadows on"),
    "shadow_sun": ("shadow_probe_sun", 2, "the same under a directional light"),
    "cook_torrance_spheres": ("tables_ct_spheres", 3, "homogeneous Cook-Torrance spheres and ground, point + sun"),
    "banks_torus": ("tables_banks_torus", 3, "a Banks torus (fibres along the UV tangent), Banks ground"),
    "shift_variant_textured": ("tables_sv_textured", 3, "textured Ashikhmin-Shirley, normal-mapped Ward, Lafortune"),
    "sbrdf_sphere": ("sbrdf_sphere", 3, "one Ward sphere with checker k_d and alpha_x, point + sun"),
    "ward_torus": ("factor_anisotropic", 3, "an anisotropic Ward torus under a point light"),
    "bump_plane": ("bump_plane", None, "a Blinn-Phong plane with a height map (an EXR), point + low sun"),
    "heightfield_grazing": ("heightfield_grazing", 3, "a displaced height field under a grazing sun, shadows on"),
    "heightfield_bounce": ("heightfield_bounce", 3, "a deep Lambertian height field, shadows and one bounce"),
    "diffuse_corner": ("diffuse_corner", 2, "a Lambertian floor, wall and sphere, a point light, one bounce"),
    "minnaert_torus": ("minnaert_torus", None, "Minnaert torus and ground, an isotropic Ward sphere, point + sun"),
    "rect_ground": ("rect_ground", 2, "a GGX teapot over a Lambertian ground under a rect light, shadows on"),
}


def _file_probe(name: str, subdivisions: int | None) -> dict:
    """The scene file ``name`` as a probe: coarsened to ``subdivisions`` unless None."""
    spec = _file(name)
    return spec if subdivisions is None else _coarsen(spec, subdivisions)


for _name, (_source, _level, _) in FILE_PROBES.items():
    PROBES[_name] = functools.partial(_file_probe, _source, _level)


@probe("blinn_phong_teapot")
def _():
    """Blinn-Phong teapot over a Blinn-Phong plane, a point and a directional light, unshadowed."""
    return {"objects": [{"name": "teapot", "geometry": {"type": "teapot", "subdivisions": 2},
                         "material": copy.deepcopy(BLINN_PHONG)},
                        {"name": "ground", "geometry": {"type": "plane", "size": 5, "subdivisions": 1},
                         "transform": {"translate": [0, -0.49, 0]},
                         "material": {"type": "blinn_phong", "kd": 0.5, "ks": 0.1, "exponent": 5}}],
            "lights": [{"type": "point", "position": [2, 3, 2], "intensity": [20, 20, 20]},
                       {"type": "directional", "direction": [0.3, -1, -0.2], "irradiance": [1, 0.8, 0.6]}],
            "cameras": [{"position": [0, 1.2, 3]}, {"position": [2.5, 0.8, 1.5]}], "shadows": False}


@probe("textured_blinn_phong")
def _():
    """A Blinn-Phong sphere and ground whose k_d are checker textures, a point light, shadows on (the
    materials' textures are sampled through ``Pixels.material_uv()``: no ``uv`` in ``needs``)."""
    checker = {"type": "checker", "values": [[0.6, 0.2, 0.1], [0.1, 0.3, 0.6]], "tiling": [8, 4]}
    return {"objects": [{"name": "ball", "geometry": {"type": "sphere", "radius": 0.5, "subdivisions": 3},
                         "material": {"type": "blinn_phong", "kd": copy.deepcopy(checker), "ks": 0.3, "exponent": 30}},
                        {"name": "ground", "geometry": {"type": "plane", "size": 4, "subdivisions": 1},
                         "transform": {"translate": [0, -0.5, 0]},
                         "material": {"type": "blinn_phong", "kd": copy.deepcopy(checker), "ks": 0.1, "exponent": 5}}],
            "lights": [copy.deepcopy(POINT)], "cameras": copy.deepcopy(TWO_CAMERAS), "shadows": True}


@probe("unlit_teapot")
def _():
    """The Blinn-Phong teapot without any light (local techniques need a point or directional one)."""
    return dict(PROBES["blinn_phong_teapot"](), lights=[])


@probe("mirror_sphere_point")
def _():
    """A mirror sphere under a point light: a delta BRDF nothing local can tabulate or evaluate."""
    return _sphere({"type": "mirror", "ks": [0.9, 0.9, 0.9]}, [copy.deepcopy(POINT)])


@probe("cook_torrance_textured")
def _():
    """A Cook-Torrance sphere whose roughness is a checker texture, under a point light."""
    return _sphere(dict(COOK_TORRANCE, roughness={"type": "checker", "values": [0.1, 0.4], "tiling": [4, 4]}),
                   [copy.deepcopy(POINT)])


@probe("banks_textured")
def _():
    """A Banks sphere whose exponent is a checker texture, under a point light."""
    return _sphere({"type": "banks", "kd": 0.3, "ks": 0.5, "exponent": {"type": "checker", "values": [10, 40],
                                                                         "tiling": [4, 4]}},
                   [copy.deepcopy(POINT)])


@probe("lafortune_aniso_point")
def _():
    """The anisotropic Lafortune sphere and torus (envphong_lafortune_aniso) under a point light."""
    return _coarsen(_file("envphong_lafortune_aniso", lights=[copy.deepcopy(POINT)]), 3)


@probe("heightfield_sky")
def _():
    """The Lambertian height field of heightfield_bounce under an environment (horizon maps need a
    point or directional light)."""
    return dict(PROBES["heightfield_bounce"](), lights=[{"type": "environment", "map": copy.deepcopy(SKY)}])


@probe("textured_diffuse_corner")
def _():
    """The diffuse corner with a checker k_d on the floor."""
    spec = PROBES["diffuse_corner"]()
    spec["objects"][0]["material"]["kd"] = {"type": "checker", "values": [0.8, 0.3], "tiling": [6, 6]}
    return spec


@probe("diffuse_corner_direct")
def _():
    """The diffuse corner without interreflections (bounces: 0)."""
    return dict(PROBES["diffuse_corner"](), bounces=0)


@probe("lambert_sphere_studio")
def _():
    """A Lambertian sphere in a 64x32 studio map, unshadowed."""
    return _sphere({"type": "lambert", "kd": [0.7, 0.6, 0.5]}, [{"type": "environment", "map": copy.deepcopy(STUDIO)}])


@probe("textured_lambert_sphere_studio")
def _():
    """A Lambertian sphere with a checker k_d in the studio."""
    return _sphere({"type": "lambert", "kd": {"type": "checker", "values": [[0.7, 0.3, 0.2], [0.2, 0.4, 0.7]],
                                              "tiling": [8, 4]}},
                   [{"type": "environment", "map": copy.deepcopy(STUDIO)}])


@probe("lambert_sphere_studio_point")
def _():
    """The Lambertian sphere in the studio plus a point light."""
    spec = PROBES["lambert_sphere_studio"]()
    spec["lights"].append(copy.deepcopy(POINT))
    return spec


@probe("mirror_sphere_sky")
def _():
    """A mirror sphere under a 64x32 sun and sky."""
    return _sphere({"type": "mirror", "ks": [0.9, 0.9, 0.9]},
                   [{"type": "environment", "map": copy.deepcopy(SKY), "rotate_deg": 20}])


@probe("phong_spheres_sky")
def _():
    """configs/scenes/envphong_sphere_sky (Phong sphere and torus) with a 64x32 sky."""
    return _coarsen(_file("envphong_sphere_sky", lights=[{"type": "environment", "map": copy.deepcopy(SKY)}]), 3)


@probe("phong_sphere_studio")
def _():
    """A Phong sphere (exponent 30) in the studio."""
    return _sphere({"type": "phong", "kd": [0.25, 0.15, 0.1], "ks": [0.6, 0.6, 0.6], "exponent": 30},
                   [{"type": "environment", "map": copy.deepcopy(STUDIO)}])


@probe("phong_textured_exponent_sky")
def _():
    """A Phong sphere whose exponent is a checker texture, under the sky."""
    return _sphere({"type": "phong", "kd": 0.2, "ks": 0.6, "exponent": {"type": "checker", "values": [10, 50]}},
                   [{"type": "environment", "map": copy.deepcopy(SKY)}])


@probe("lafortune_aniso_studio")
def _():
    """configs/scenes/envphong_lafortune_aniso (anisotropic Lafortune sphere and torus), 64x32 studio."""
    return _coarsen(_file("envphong_lafortune_aniso",
                          lights=[{"type": "environment", "map": copy.deepcopy(STUDIO)}]), 3)


@probe("banks_torus_studio")
def _():
    """A tilted Banks torus in the studio, unshadowed."""
    return {"objects": [{"name": "torus", "geometry": {"type": "torus", "subdivisions": 2, "major_radius": 0.6,
                                                       "minor_radius": 0.25},
                         "transform": {"rotate_deg": [55, 0, 15]},
                         "material": {"type": "banks", "kd": [0.2, 0.12, 0.06], "ks": [0.6, 0.6, 0.6],
                                      "exponent": 20}}],
            "lights": [{"type": "environment", "map": copy.deepcopy(STUDIO)}],
            "cameras": [{"position": [0, 0.8, 2.6]}, {"position": [-2.2, 0.6, 1.2]}], "shadows": False}


@probe("glossy_teapot_sky")
def _():
    """A Cook-Torrance teapot under the sky (isotropic, one environment light, nothing else)."""
    return {"objects": [{"name": "teapot", "geometry": {"type": "teapot", "subdivisions": 2},
                         "material": copy.deepcopy(COOK_TORRANCE)}],
            "lights": [{"type": "environment", "map": copy.deepcopy(SKY)}],
            "cameras": [{"position": [0, 1.0, 3.0]}, {"position": [2.4, 0.6, 1.6]}], "shadows": False}


@probe("ward_sphere_sky")
def _():
    """An anisotropic Ward sphere under the sky (refused by the isotropic environment techniques)."""
    return _sphere({"type": "ward", "kd": 0.2, "ks": 0.4, "alpha_x": 0.1, "alpha_y": 0.3},
                   [{"type": "environment", "map": copy.deepcopy(SKY)}])


@probe("lambert_sphere_sky")
def _():
    """The Lambertian sphere of lambert_sphere_studio under the 64x32 sun and sky (the sun makes a
    truncated SH irradiance ring)."""
    return _sphere({"type": "lambert", "kd": [0.7, 0.6, 0.5]}, [{"type": "environment", "map": copy.deepcopy(SKY)}])


@probe("lambert_sphere_sh_random")
def _():
    """The Lambertian sphere under a random 3-band SH environment (64x32 nodes), turned 30 degrees."""
    return _sphere({"type": "lambert", "kd": [0.7, 0.6, 0.5]},
                   [{"type": "environment", "map": {"type": "sh_random", "bands": 3, "seed": 2,
                                                    "resolution": [64, 32]}, "rotate_deg": 30}])


@probe("kautz_sh_brdf_textured_ward_torus_studio")
def _():
    """A tilted anisotropic Ward torus (fibres along the UV tangent) with checker k_d and k_s, studio."""
    return {"objects": [{"name": "torus", "geometry": {"type": "torus", "subdivisions": 2, "major_radius": 0.6,
                                                       "minor_radius": 0.25},
                         "transform": {"rotate_deg": [55, 0, 15]},
                         "material": {"type": "ward", "alpha_x": 0.25, "alpha_y": 0.6,
                                      "kd": {"type": "checker", "values": [[0.5, 0.2, 0.1], [0.1, 0.2, 0.4]],
                                             "tiling": [8, 2]},
                                      "ks": {"type": "checker", "values": [0.2, 0.5], "tiling": [4, 2]}}}],
            "lights": [{"type": "environment", "map": copy.deepcopy(STUDIO)}],
            "cameras": [{"position": [0, 0.8, 2.6]}, {"position": [-2.2, 0.6, 1.2]}], "shadows": False}


def _torus_over_ground(material: dict, **rest) -> dict:
    """A flat torus (about +Y) resting on a subdivided Lambertian ground (33 x 33 vertices, so that its
    per-vertex transfer resolves the cast shadow), in the studio, with shadows."""
    return {"objects": [{"name": "torus", "geometry": {"type": "torus", "subdivisions": 2, "major_radius": 0.55,
                                                       "minor_radius": 0.25},
                         "transform": {"rotate_deg": [20, 0, 0]}, "material": material},
                        {"name": "ground", "geometry": {"type": "plane", "size": 3.0, "subdivisions": 3},
                         "transform": {"translate": [0, -0.45, 0]},
                         "material": {"type": "lambert", "kd": [0.5, 0.5, 0.5]}}],
            "lights": [{"type": "environment", "map": copy.deepcopy(STUDIO)}],
            "cameras": [{"position": [0, 1.6, 2.6], "look_at": [0, -0.2, 0]},
                        {"position": [-2.2, 1.0, 1.2], "look_at": [0, -0.2, 0]}],
            "shadows": True, **rest}


@probe("prt_torus_ground_studio")
def _():
    """A Lambertian torus over the ground in the studio, shadows (self- and cast), no bounce."""
    return _torus_over_ground({"type": "lambert", "kd": [0.7, 0.6, 0.5]})


@probe("prt_torus_ground_studio_bounce")
def _():
    """prt_torus_ground_studio with one diffuse bounce in the reference (bounces: 1)."""
    return dict(PROBES["prt_torus_ground_studio"](), bounces=1)


@probe("prt_textured_torus_ground_studio")
def _():
    """prt_torus_ground_studio with a checker k_d on the torus."""
    return _torus_over_ground({"type": "lambert", "kd": {"type": "checker", "values": [[0.7, 0.3, 0.2],
                                                                                        [0.2, 0.4, 0.7]],
                                                          "tiling": [8, 4]}})


@probe("prt_glossy_torus_ground_studio")
def _():
    """A Phong torus (exponent 20) over the Lambertian ground in the studio, shadows."""
    return _torus_over_ground({"type": "phong", "kd": [0.25, 0.15, 0.1], "ks": [0.5, 0.5, 0.5], "exponent": 20})


@probe("prt_ward_torus_ground_studio")
def _():
    """An anisotropic Ward torus (checker k_d) over the Lambertian ground in the studio, shadows."""
    return _torus_over_ground({"type": "ward", "alpha_x": 0.25, "alpha_y": 0.6, "ks": 0.3,
                               "kd": {"type": "checker", "values": [[0.5, 0.2, 0.1], [0.1, 0.2, 0.4]],
                                      "tiling": [8, 2]}})



# ------------------------------------------------------------------------ the successors' probes (issue 17)

GGX = {"type": "ggx", "kd": [0.2, 0.12, 0.08], "ks": [0.8, 0.8, 0.8], "alpha": 0.3, "f0": [0.9, 0.8, 0.6]}
RECT = {"type": "rect", "position": [-0.6, 1.8, -0.2], "u": [1.2, 0.0, 0.0], "v": [0.0, 0.3, 0.52],
        "radiance": [6.0, 6.0, 6.0]}


@probe("ggx_sphere_studio")
def _():
    """A GGX sphere (alpha 0.3, a coloured conductor-like f0) in the studio, unshadowed."""
    return _sphere(copy.deepcopy(GGX), [{"type": "environment", "map": copy.deepcopy(STUDIO)}])


@probe("ggx_spheres_sky")
def _():
    """GGX spheres along the roughness range under the sky (configs/scenes/ggx_spheres_sky, coarsened,
    no ground: one environment light and nothing else, unshadowed)."""
    spec = _coarsen(_file("ggx_spheres_sky", shadows=False), 2)
    spec["objects"] = [o for o in spec["objects"] if o["material"]["type"] == "ggx"]
    for light in spec["lights"]:
        if light["type"] == "environment" and isinstance(light["map"], dict):
            light["map"]["resolution"] = [64, 32]
    return spec


@probe("ggx_sphere_rect")
def _():
    """A GGX sphere under one rect light, unshadowed (what ltc_area is exact for up to its fit)."""
    return _sphere(copy.deepcopy(GGX), [copy.deepcopy(RECT)])


# --------------------------------------------------------------------------- changed parts

def _turn(v, degrees: float) -> list:
    """``v`` (3 numbers) turned by ``degrees`` about world +Y."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    x, y, z = (float(a) for a in v)
    return [c * x + s * z, y, -s * x + c * z]


def moved_lights(spec: dict) -> dict:
    """``spec`` with every light moved: point lights and directions turned 50 degrees about +Y (and a
    point light raised a little), environments turned 40 degrees, area lights shifted."""
    spec = copy.deepcopy(spec)
    for light in spec["lights"]:
        kind = light["type"]
        if kind == "point":
            p = _turn(light["position"], 50.0)
            light["position"] = [p[0], p[1] + 0.3, p[2]]
        elif kind == "directional":
            light["direction"] = _turn(light["direction"], 50.0)
        elif kind == "environment":
            light["rotate_deg"] = float(light.get("rotate_deg", 0.0)) + 40.0
        elif kind == "rect":
            light["position"] = [float(a) + d for a, d in zip(light["position"], (0.2, 0.1, -0.2))]
        else:  # pragma: no cover - a new light type needs a rule here
            raise ValueError(f"no rule to move a {kind!r} light")
    return spec


def moved_objects(spec: dict) -> dict:
    """``spec`` with every object shifted by the same small offset (its shape and pose otherwise kept)."""
    spec = copy.deepcopy(spec)
    for o in spec["objects"]:
        t = o.setdefault("transform", {})
        t["translate"] = [float(a) + d for a, d in zip(t.get("translate", [0, 0, 0]), (0.06, 0.04, -0.05))]
    return spec


def _scaled(value, factor: float):
    """A reflectance scaled by ``factor``: a number, a list of numbers, or a procedural texture's
    ``values``; None if ``value`` is none of these."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return factor * value
    if isinstance(value, (list, tuple)) and all(isinstance(a, (int, float)) for a in value):
        return [factor * a for a in value]
    if isinstance(value, dict) and isinstance(value.get("values"), list):
        values = [_scaled(v, factor) for v in value["values"]]
        return None if any(v is None for v in values) else dict(value, values=values)
    return None


def changed_materials(spec: dict) -> dict:
    """``spec`` with every object's first reflectance (kd, ks, rd or rs: a constant or a procedural
    texture) scaled by 0.7."""
    spec = copy.deepcopy(spec)
    for o in spec["objects"]:
        mat = o["material"]
        for name in ("kd", "ks", "rd", "rs"):
            value = _scaled(mat.get(name), 0.7)
            if value is not None:
                mat[name] = value
                break
    return spec


#: Scene part -> how the dynamic-scene checks change it.
CHANGES: dict[str, Callable[[dict], dict]] = {"lights": moved_lights, "geometry": moved_objects,
                                              "materials": changed_materials}


# ------------------------------------------------------------------------------------ fixture

class Probes:
    """Builds the probes on first use and keeps them for the session (scenes and G-buffers are
    immutable; techniques only read them)."""

    names = PROBES
    size = PROBE_SIZE

    def __init__(self):
        self._kept: dict = {}

    def _keep(self, key: tuple, build: Callable):
        if key not in self._kept:
            self._kept[key] = build()
        return self._kept[key]

    def spec(self, name: str, change: str | None = None) -> dict:
        """A fresh copy of probe ``name``'s scene dict, with one part changed (:data:`CHANGES`)."""
        if name not in PROBES:
            raise KeyError(f"unknown probe scene {name!r}; known: {', '.join(sorted(PROBES))}")
        spec = PROBES[name]()
        return CHANGES[change](spec) if change else spec

    def scene(self, name: str, change: str | None = None):
        import shadelab as sl
        return self._keep(("scene", name, change), lambda: sl.load_scene(self.spec(name, change), base_dir=SCENES))

    def gbuffer(self, name: str, change: str | None = None):
        import shadelab as sl
        return self._keep(("gbuffer", name, change), lambda: sl.rasterize(self.scene(name, change), *PROBE_SIZE))

    def camera(self, name: str, index: int):
        """(scene, G-buffer) of camera ``index`` alone (``gb.select``)."""
        def build():
            gb = self.gbuffer(name).select([index])
            return gb.scene, gb
        return self._keep(("camera", name, index), build)


@pytest.fixture(scope="session")
def probes() -> Probes:
    return Probes()
