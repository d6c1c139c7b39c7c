"""Scenes: the scene file (YAML or a dict) validated, normalised and built into meshes and materials.

``load_scene(path_or_dict) -> Scene``. The schema is DESIGN.md's "Scene files"; every error is one
:class:`~shadelab.errors.ConfigError` that names the file and the field (``objects[1].material.ks``).

A :class:`Scene` keeps its normalised spec (defaults filled in, paths absolute), from which the
canonical parts ``geometry``, ``materials``, ``lights`` (and ``cameras``, ``settings``) are hashed by
the caches: a precompute that reads only ``geometry`` and ``materials`` is reused when a light moves.
Objects hold their mesh already in world space (the transform applied), in float64.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import torch
import yaml

from shadelab.geometry import shapes
from shadelab.brdf.catalog import LAFORTUNE_LOBE, MODELS
from shadelab.geometry.camera import Camera
from shadelab.errors import ConfigError
from shadelab.imageio import HDR_SUFFIXES, LDR_SUFFIXES, read_image
from shadelab.geometry.mesh import MESH_SUFFIXES, Mesh, load_mesh_file, transform_matrix
from shadelab.schema import (OPTIONAL, REQUIRED, AnyOf, Boolean, Color, Ctx, FilePath, Integer, ListOf,
                     Number, Record, Spec, String, Tagged, Vector)
from shadelab.brdf.texture import Texture, make_texture

__all__ = ["load_scene", "build_mesh", "Scene", "SceneObject", "Material", "SCENE_SCHEMA", "canonical_json",
           "content_hash", "read_yaml"]


# ----------------------------------------------------------------------------------------- schema

_POS = Number(gt=0.0)

GEOMETRY = Tagged({
    "sphere": Record({"radius": (_POS, 1.0), "subdivisions": (Integer(ge=0, le=10), 3)}),
    "torus": Record({"major_radius": (_POS, 1.0), "minor_radius": (_POS, 0.35),
                     "subdivisions": (Integer(ge=0, le=10), 3)}),
    "teapot": Record({"subdivisions": (Integer(ge=0, le=8), 2)}),
    "torus_knot": Record({"p": (Integer(ge=1), 2), "q": (Integer(ge=1), 3), "radius": (_POS, 0.7),
                          "tube_offset": (_POS, 0.3), "tube_radius": (_POS, 0.12),
                          "subdivisions": (Integer(ge=0, le=8), 3)}),
    "bumpy_sphere": Record({"radius": (_POS, 1.0), "amplitude": (Number(ge=0.0, lt=1.0), 0.08),
                            "frequency": (_POS, 6.0), "subdivisions": (Integer(ge=0, le=8), 4)}),
    "heightfield": Record({
        "size": (_POS, 2.0), "amplitude": (Number(), 0.1),
        "function": (String(choices=tuple(shapes.HEIGHT_FUNCTIONS)), "bumps"),
        "frequency": (_POS, 4.0), "seed": (Integer(ge=0), 0),
        "path": (FilePath(suffixes=LDR_SUFFIXES + HDR_SUFFIXES), OPTIONAL),
        "subdivisions": (Integer(ge=0, le=8), 4)}),
    "plane": Record({"size": (_POS, 4.0), "subdivisions": (Integer(ge=0, le=10), 0)}),
    "file": Record({"path": (FilePath(suffixes=MESH_SUFFIXES), REQUIRED)}),
}, what="geometry type")


class _Scale(Spec):
    """A uniform scale (a number) or a per-axis one (3 numbers); never zero."""

    def check(self, value: Any, ctx: Ctx) -> tuple[float, float, float]:
        out = Vector(3).check(value, ctx) if isinstance(value, (list, tuple)) else (Number().check(value, ctx),) * 3
        if any(v == 0.0 for v in out):
            raise ctx.fail(f"a scale must be non-zero, got {value!r}")
        return out


TRANSFORM = Record({"translate": (Vector(3), (0.0, 0.0, 0.0)),
                    "rotate_deg": (Vector(3), (0.0, 0.0, 0.0)),
                    "scale": (_Scale(), (1.0, 1.0, 1.0))})

def _two_values(d: dict, ctx: Ctx) -> dict:
    if len(d["values"]) != 2:
        raise ctx.key("values").fail(f"expected exactly 2 values, got {len(d['values'])}")
    return d


TEXTURE = Tagged({
    "texture": Record({"path": (FilePath(suffixes=LDR_SUFFIXES + HDR_SUFFIXES), REQUIRED),
                       "scale": (Number(), 1.0), "tiling": (Vector(2, Number(gt=0.0)), (1.0, 1.0)),
                       "srgb": (Boolean(), OPTIONAL)}),
    "checker": Record({"values": (ListOf(Color(), min_len=2), REQUIRED),
                       "tiling": (Vector(2, Number(gt=0.0)), (8.0, 8.0))}, post=_two_values),
}, what="texture type")


def _param_spec(kind: str) -> Spec:
    const: Spec = {"color": Color(), "reflectance": Color(item=Number(ge=0.0, le=1.0)),
                   "positive": Number(gt=0.0), "nonnegative": Number(ge=0.0),
                   "unit": Number(ge=0.0, le=1.0), "vector3": Vector(3)}[kind]
    return AnyOf((const, TEXTURE), lambda v: 1 if isinstance(v, Mapping) else 0)


def _material_record(model: str) -> Record:
    fields: dict[str, tuple[Spec, Any]] = {}
    for name, p in MODELS[model].items():
        # A parameter without a default (cook_torrance's eta and k) is optional.
        fields[name] = (_param_spec(p.kind), OPTIONAL if p.default is None else p.default)
    if model == "lafortune":
        lobe = Record({k: (_param_spec(p.kind), REQUIRED) for k, p in LAFORTUNE_LOBE.items()})
        fields["lobes"] = (ListOf(lobe, min_len=1), REQUIRED)
    fields["height_map"] = (Record({"texture": (TEXTURE, REQUIRED), "amplitude": (Number(), 0.02)}),
                            OPTIONAL)
    fields["normal_map"] = (TEXTURE, OPTIONAL)

    def post(d: dict, ctx: Ctx) -> dict:
        if model == "cook_torrance" and ("eta" in d) != ("k" in d):
            raise ctx.key("k" if "eta" in d else "eta").fail("eta and k must be given together")
        if "height_map" in d and "normal_map" in d:
            raise ctx.key("normal_map").fail("give either a height_map or a normal_map, not both")
        return d

    return Record(fields, post=post)


MATERIAL = Tagged({m: _material_record(m) for m in MODELS}, what="material model")

def _readable_map(d: dict, ctx: Ctx) -> dict:
    """An environment map file is read when the scene loads: an unreadable or invalid one (truncated,
    NaN, negative) is an error naming the scene file and ``lights[i].map.path``, not a failure when the
    reference first reads it."""
    try:
        read_image(d["path"])
    except ConfigError as exc:
        raise ctx.key("path").fail(exc.message) from None
    return d


ENVMAP = Tagged({
    "file": Record({"path": (FilePath(suffixes=HDR_SUFFIXES), REQUIRED)}, post=_readable_map),
    "constant": Record({"radiance": (Color(), (1.0, 1.0, 1.0)),
                        "resolution": (Vector(2, Integer(ge=2)), (64, 32))}),
    "sky": Record({"sun_elevation_deg": (Number(ge=-90.0, le=90.0), 35.0),
                   "sun_azimuth_deg": (Number(), 45.0),
                   "sun_radius_deg": (Number(gt=0.0, le=30.0), 2.0),
                   "sun_radiance": (Color(), (2000.0, 1900.0, 1700.0)),
                   "turbidity": (Number(ge=1.7, le=10.0), 3.0),
                   "sky_scale": (Number(ge=0.0), 1.0),
                   "resolution": (Vector(2, Integer(ge=2)), (512, 256))}),
    "studio": Record({"lights": (ListOf(Record({
                          "direction": (Vector(3, nonzero=True), REQUIRED),
                          "size_deg": (Vector(2, Number(gt=0.0, lt=180.0)), (30.0, 20.0)),
                          "radiance": (Color(), (10.0, 10.0, 10.0))}), min_len=1), REQUIRED),
                      "background": (Color(), (0.05, 0.05, 0.05)),
                      "resolution": (Vector(2, Integer(ge=2)), (512, 256))}),
    "sh_random": Record({"bands": (Integer(ge=1, le=12), 3), "seed": (Integer(ge=0), 0),
                         "scale": (Number(gt=0.0), 1.0),
                         "resolution": (Vector(2, Integer(ge=2)), (128, 64))}),
    "texel": Record({"direction": (Vector(3, nonzero=True), REQUIRED),
                     "radiance": (Color(), (100.0, 100.0, 100.0)),
                     "resolution": (Vector(2, Integer(ge=2)), (64, 32))}),
}, what="environment map type")

#: The largest radiance, intensity or irradiance a light may carry: float32's range (3.4e38) less the
#: headroom its products need (BRDF values to ~1e6, sums over ~1e6 texels and samples).
MAX_RADIANCE = 1e26
_POWER = Color(item=Number(ge=0.0, le=MAX_RADIANCE))

def _rect_post(d: dict, ctx: Ctx) -> dict:
    """A rect light must span an area: non-zero edges, not parallel (|u x v| > 1e-9 |u| |v|)."""
    u, v = (torch.tensor(d[k], dtype=torch.float64) for k in ("u", "v"))
    for name, e in (("u", u), ("v", v)):
        if e.norm() == 0:
            raise ctx.key(name).fail("a rect light's edge must be non-zero (the rectangle has zero area)")
    if torch.linalg.cross(u, v).norm() <= 1e-9 * u.norm() * v.norm():
        raise ctx.key("v").fail(f"u and v are parallel (u = {list(d['u'])}, v = {list(d['v'])}): "
                                f"the rect light has zero area")
    return d


LIGHT = Tagged({
    "point": Record({"position": (Vector(3), REQUIRED), "intensity": (_POWER, (10.0, 10.0, 10.0))}),
    "directional": Record({"direction": (Vector(3, nonzero=True), REQUIRED),
                           "irradiance": (_POWER, (3.0, 3.0, 3.0))}),
    "environment": Record({"map": (ENVMAP, REQUIRED), "scale": (Number(ge=0.0, le=MAX_RADIANCE), 1.0),
                           "rotate_deg": (Number(), 0.0)}),
    "rect": Record({"position": (Vector(3), REQUIRED), "u": (Vector(3), REQUIRED), "v": (Vector(3), REQUIRED),
                    "radiance": (_POWER, (5.0, 5.0, 5.0))}, post=_rect_post),
}, what="light type")


def _camera_post(d: dict, ctx: Ctx) -> dict:
    pos, at, up = (torch.tensor(d[k], dtype=torch.float64) for k in ("position", "look_at", "up"))
    fwd = at - pos
    if fwd.norm() == 0:
        raise ctx.key("look_at").fail("look_at equals position")
    if torch.linalg.cross(fwd / fwd.norm(), up / up.norm()).norm() < 1e-6:
        raise ctx.key("up").fail("up is parallel to the viewing direction")
    return d


CAMERA = Record({"position": (Vector(3), REQUIRED), "look_at": (Vector(3), (0.0, 0.0, 0.0)),
                 "up": (Vector(3, nonzero=True), (0.0, 1.0, 0.0)),
                 "fov_deg": (Number(gt=0.0, lt=180.0), 45.0)}, post=_camera_post)

OBJECT = Record({"name": (String(), OPTIONAL), "geometry": (GEOMETRY, REQUIRED),
                 "transform": (TRANSFORM, {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 0.0, 0.0),
                                           "scale": (1.0, 1.0, 1.0)}),
                 "material": (MATERIAL, {"type": "lambert", "kd": (0.5, 0.5, 0.5)})})


def _scene_post(d: dict, ctx: Ctx) -> dict:
    names = set()
    objs = []
    for i, o in enumerate(d["objects"]):
        o = dict(o)
        o.setdefault("name", f"{o['geometry']['type']}{i}")
        if o["name"] in names:
            raise ctx.key("objects").key(i).key("name").fail(f"duplicate object name {o['name']!r}")
        names.add(o["name"])
        objs.append(o)
    d["objects"] = tuple(objs)
    envs = [i for i, light in enumerate(d["lights"]) if light["type"] == "environment"]
    if len(envs) > 1:
        raise ctx.key("lights").key(envs[1]).fail("at most one environment light per scene")
    return d


SCENE_SCHEMA = Record({
    "name": (String(), OPTIONAL),
    "objects": (ListOf(OBJECT, min_len=1), REQUIRED),
    "lights": (ListOf(LIGHT), ()),
    "cameras": (ListOf(CAMERA, min_len=1), REQUIRED),
    "shadows": (Boolean(), True),
    "bounces": (Integer(ge=0, le=64), 0),
}, post=_scene_post, name="scene (a mapping)")


# ------------------------------------------------------------------------------------- hashing

def _plain(x: Any) -> Any:
    if isinstance(x, dict) or isinstance(x, Mapping):       # dict first: typing's isinstance is slow
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, float) and x.is_integer():
        return float(x)
    return x


def canonical_json(x: Any) -> str:
    """Deterministic JSON (sorted keys, no spaces) of a normalised spec."""
    return json.dumps(_plain(x), sort_keys=True, separators=(",", ":"))


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _with_file_digests(x: Any) -> Any:
    """Replace every absolute file path in a spec by its path and content digest (a cache key must
    change when a file's content does, and must not change when only its folder does)."""
    if isinstance(x, Mapping):
        return {k: ({"name": Path(v).name, "sha256": _file_digest(v)}
                    if k == "path" and isinstance(v, str) else _with_file_digests(v)) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_with_file_digests(v) for v in x]
    return x


def content_hash(x: Any) -> str:
    """SHA-256 hex of the canonical JSON of ``x``, with file paths replaced by their contents' digests."""
    return hashlib.sha256(canonical_json(_with_file_digests(x)).encode()).hexdigest()


# ------------------------------------------------------------------------------------- building

@dataclass(eq=False)
class Material:
    """A BRDF model key with its parameters, each a constant ``[C]`` or a :class:`Texture` by UV.

    ``lobes`` holds Lafortune's lobes as dicts of the same. ``height_map`` (a Texture plus its
    amplitude) or ``normal_map`` (a tangent-space Texture) perturb the shading normal.
    """

    model: str
    params: dict[str, torch.Tensor | Texture]
    lobes: list[dict[str, torch.Tensor | Texture]] = field(default_factory=list)
    height_map: tuple[Texture, float] | None = None
    normal_map: Texture | None = None
    spec: dict = field(default_factory=dict)

    @property
    def is_textured(self) -> bool:
        values = list(self.params.values()) + [v for lobe in self.lobes for v in lobe.values()]
        return any(isinstance(v, Texture) for v in values)

    @property
    def has_bump(self) -> bool:
        return self.height_map is not None or self.normal_map is not None

    def sample(self, name: str, uv: torch.Tensor | None, count: int) -> torch.Tensor:
        """Parameter ``name`` at ``count`` points ``[count, C]`` (uv ``[count, 2]`` for textures)."""
        return _sample_value(self.params[name], uv, count, f"{self.model}.{name}")

    def params_at(self, uv: torch.Tensor | None, count: int, dtype: torch.dtype = torch.float32) -> dict:
        """Every parameter of the model at ``count`` points: ``{name: [count, C]}`` in ``dtype``, the
        form :mod:`shadelab.brdf` models take. Lafortune's lobes are stacked as ``lobes_rho``
        ``[count, L, 3]``, ``lobes_c`` ``[count, L, 3]`` and ``lobes_n`` ``[count, L, 1]``."""
        out = {k: self.sample(k, uv, count).to(dtype) for k in self.params}
        if self.lobes:
            for key in ("rho", "c", "n"):
                out[f"lobes_{key}"] = torch.stack(
                    [_sample_value(lobe[key], uv, count, f"lafortune.lobes.{key}").to(dtype)
                     for lobe in self.lobes], dim=1)
        return out


def _sample_value(v: torch.Tensor | Texture, uv: torch.Tensor | None, count: int, what: str) -> torch.Tensor:
    if isinstance(v, Texture):
        if uv is None:
            raise ConfigError("", f"{what} is a texture, but the mesh has no texture coordinates")
        return v.sample(uv)
    return v.expand(count, -1)


def _data_texture(spec: Mapping, channels: int) -> Texture:
    """A texture of data (not colour): 8-bit images are not sRGB-decoded unless the file says so."""
    return make_texture({**spec, "srgb": spec.get("srgb", False)}, channels)


def _build_value(v: Any, kind: str) -> torch.Tensor | Texture:
    channels = 3 if kind in ("color", "reflectance", "vector3") else 1
    if isinstance(v, Mapping):
        colour = kind in ("color", "reflectance")
        return make_texture(dict(v), channels) if colour else _data_texture(v, channels)
    return torch.as_tensor(v, dtype=torch.float64).reshape(-1)


def _build_material(spec: dict, where: str, source: str | None) -> Material:
    model = spec["type"]
    table = MODELS[model]
    try:
        params = {k: _build_value(v, table[k].kind) for k, v in spec.items() if k in table}
        lobes = [{k: _build_value(v, LAFORTUNE_LOBE[k].kind) for k, v in lobe.items()}
                 for lobe in spec.get("lobes", ())]
        hm = spec.get("height_map")
        height = (_data_texture(hm["texture"], 1), float(hm["amplitude"])) if hm else None
        nm = _data_texture(spec["normal_map"], 3) if "normal_map" in spec else None
    except ConfigError as exc:
        raise ConfigError(where, exc.message, source) from exc
    if "eta" in params:
        params.pop("f0", None)
    return Material(model=model, params=params, lobes=lobes, height_map=height, normal_map=nm,
                    spec=spec)


def _file_stamp(geometry: dict) -> tuple:
    """What identifies the contents of a geometry's file for the in-process memo: (mtime_ns, size)."""
    path = geometry.get("path")
    if not path:
        return ()
    try:
        st = os.stat(path)
    except OSError:
        return ()                                  # the loader reports the missing file
    return (st.st_mtime_ns, st.st_size)


def build_mesh(geometry: dict) -> Mesh:
    """The object-space mesh of a (validated) geometry spec, memoised per process by its spec and its file's stamp (a rewritten file is
    read again)."""
    return _build_mesh_cached(canonical_json(geometry), _file_stamp(geometry))


@functools.lru_cache(maxsize=64)
def _build_mesh_cached(geometry_json: str, stamp: tuple = ()) -> Mesh:
    g = json.loads(geometry_json)
    kind = g.pop("type")
    if kind == "file":
        return load_mesh_file(g["path"])
    if kind == "heightfield" and g.get("path"):
        img = _data_texture({"type": "texture", "path": g.pop("path")}, 1)
        g.pop("function", None)
        return shapes.heightfield(image=img, **g)
    g.pop("path", None)
    return getattr(shapes, kind)(**g)


@dataclass(eq=False)
class SceneObject:
    """One object: its name, its mesh in world space, its material, and the spec it came from."""

    name: str
    mesh: Mesh
    material: Material
    spec: dict
    transform: torch.Tensor        # 4x4 float64, object to world


@dataclass(eq=False)
class Scene:
    """A built scene. ``spec`` is the normalised scene file; ``source`` the file it came from."""

    objects: list[SceneObject]
    lights: list[dict]
    cameras: list[Camera]
    shadows: bool
    bounces: int
    spec: dict
    source: str | None = None
    name: str = "scene"

    @property
    def num_cameras(self) -> int:
        return len(self.cameras)

    def part(self, name: str) -> Any:
        """The canonical spec of one part: ``geometry``, ``materials``, ``lights``, ``cameras`` or
        ``settings`` (shadows and bounces)."""
        if name == "geometry":
            return [{"geometry": o["geometry"], "transform": o["transform"]} for o in self.spec["objects"]]
        if name == "materials":
            return [o["material"] for o in self.spec["objects"]]
        if name == "lights":
            return list(self.spec["lights"])
        if name == "cameras":
            return list(self.spec["cameras"])
        if name == "settings":
            return {"shadows": self.spec["shadows"], "bounces": self.spec["bounces"]}
        raise KeyError(f"unknown scene part {name!r}; known: geometry, materials, lights, cameras, settings")

    def part_hash(self, *names: str) -> str:
        """Content hash of the named parts (file contents included), for cache keys."""
        return content_hash({n: self.part(n) for n in names})

    def with_spec(self, **changes: Any) -> "Scene":
        """A new scene from this one's spec with top-level keys replaced (e.g. ``lights=[...]``)."""
        spec = copy.deepcopy(self.spec)
        spec.update(changes)
        return load_scene(spec, base_dir=Path(self.source).parent if self.source else None)

    def vertex_offsets(self) -> torch.Tensor:
        """Start of each object's vertices in the concatenation of all objects ``[num_objects + 1]``."""
        counts = torch.tensor([0] + [o.mesh.num_vertices for o in self.objects])
        return counts.cumsum(0)

    def face_offsets(self) -> torch.Tensor:
        counts = torch.tensor([0] + [o.mesh.num_faces for o in self.objects])
        return counts.cumsum(0)

    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        lo = torch.stack([o.mesh.bounds()[0] for o in self.objects]).min(0).values
        hi = torch.stack([o.mesh.bounds()[1] for o in self.objects]).max(0).values
        return lo, hi

    def light_types(self) -> set[str]:
        return {light["type"] for light in self.lights}


class _Yaml12Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's number rules: ``1e4``, ``1.0e39`` and ``.5`` are floats
    (YAML 1.1, PyYAML's, wants a dot and a signed exponent, so ``exponent: 1e4`` was the string '1e4')."""


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
               r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."))


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file (YAML 1.2 numbers: :class:`_Yaml12Loader`), with a ConfigError naming the file
    and line on a syntax error, and on a file that is not text."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("", f"file not found: {str(path)!r}")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("", f"not a YAML text file (byte {exc.start} is not UTF-8)", str(path)) from None
    return copy.deepcopy(_parse_yaml(text, str(path)))


@functools.lru_cache(maxsize=32)
def _parse_yaml(text: str, path: str) -> Any:
    """The document of ``text``, memoised per process by its text (an experiment's scene points each read
    their scene's file: 79 parses of 4 files in envmap_static.yaml); callers get a copy."""
    try:
        return yaml.load(text, Loader=_Yaml12Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError("", f"invalid YAML{at}: {getattr(exc, 'problem', exc)}", str(path)) from exc


def validate_scene(doc: Any, source: str | None = None, base_dir: Path | None = None,
                   field_prefix: str = "") -> dict:
    """Validate and normalise a scene document; returns the normalised spec (plain dicts/tuples)."""
    ctx = Ctx(field_prefix, source, base_dir or Path.cwd())
    return SCENE_SCHEMA.check(doc, ctx)


def load_scene(scene: str | Path | Mapping, base_dir: str | Path | None = None,
               source: str | None = None, field_prefix: str = "") -> Scene:
    """Load a scene from a YAML file or a dict (DESIGN.md's schema); see the module docstring.

    Relative paths in a file resolve against the file's folder; in a dict against ``base_dir``
    (default: the working directory).
    """
    if isinstance(scene, (str, Path)):
        path = Path(scene)
        doc = read_yaml(path)
        source = source or str(path)
        base = path.resolve().parent
        name = path.stem
    else:
        doc = scene
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        name = None
    spec = validate_scene(doc, source, base, field_prefix)
    name = spec.get("name") or name or "scene"
    where = f"{field_prefix}." if field_prefix else ""

    objects = []
    for i, o in enumerate(spec["objects"]):
        field_name = f"{where}objects[{i}].geometry"
        try:
            mesh = build_mesh(o["geometry"])
        except ConfigError as exc:
            raise ConfigError(f"{field_name}.path", exc.message, source) from exc
        t = o["transform"]
        m = transform_matrix(t["scale"], t["rotate_deg"], t["translate"])
        world = mesh.transformed(m)
        world.validate(field_name, source)
        material = _build_material(o["material"], f"{where}objects[{i}].material", source)
        if (material.is_textured or material.has_bump) and world.uvs is None:
            raise ConfigError(f"{where}objects[{i}].material",
                              "textures and bump maps need texture coordinates, and this mesh has none",
                              source)
        objects.append(SceneObject(name=o["name"], mesh=world, material=material, spec=o, transform=m))
    cameras = [Camera(tuple(c["position"]), tuple(c["look_at"]), tuple(c["up"]), float(c["fov_deg"]))
               for c in spec["cameras"]]
    return Scene(objects=objects, lights=[dict(x) for x in spec["lights"]], cameras=cameras,
                 shadows=spec["shadows"], bounces=spec["bounces"], spec=spec, source=source, name=name)


