"""The technique protocol and registry (DESIGN.md, "Techniques: the protocol").

A technique is a class registered under its key (``@register("key")``), one file per technique named by
the key. It declares:

- its description, one sentence, as the class docstring's first paragraph (``register`` copies it to
  ``description``, what :func:`list_techniques` and the catalogue show; a class may set ``description``
  itself instead);
- ``survey``: the section and reference in the survey, e.g. ``"§6.1 [7]"``;
- ``capabilities``: a subset of :data:`FIGURE11` (the survey's Figure 11 columns);
- ``Params``: a frozen dataclass of its parameters, each declared with :func:`param` (its default, its
  :mod:`shadelab.schema` spec and what it means), the knob names of TECHNIQUES.md among them; every
  value is checked against its spec when the technique is built, so a bad value is one
  :class:`~shadelab.errors.ConfigError` naming the parameter, in the schema's words (a ``validate()``
  method, where present, adds the rules that tie parameters together, raising the same error);
  ``knob``: the parameter its time/error curve sweeps (None if it has none);
- ``reads``: the scene parts its precompute depends on (subset of ``geometry``, ``materials``,
  ``lights``); the precompute's cache key hashes exactly those parts, the parameters and the code, so a
  light that moves reuses every precompute that does not read lights;
- ``needs``: the G-buffer channels its kernel reads (only these are derived); most kernels read the
  hemisphere rule's frame (:data:`FRAME_CHANNELS`) or that and the position (:data:`SHADING_CHANNELS`);
- ``supports(scene) -> None | reason``; ``precompute(scene) -> state`` (pure: a dict of tensors and plain
  values, cached, timed once); ``shade(gbuffer, scene, state) -> [B, H, W, 3]`` linear radiance, 0 on
  the background;
- optionally ``binds_view() -> True`` (an instance's answer, from its parameters): the precompute is
  per pixel of a fixed view (the survey's §7.5.1 [60] does it so), so it takes the G-buffer of the run's
  cameras at the run's size, ``precompute(scene, gbuffer)``, and its cache key adds the cameras, the
  image size and the G-buffer's dtype; moving the camera or changing the size then recomputes it, as it
  must. Everything else about the protocol is unchanged (``prepare(scene, gbuffer)`` passes it on);
- optionally ``react_reads`` and ``react(scene, state) -> state``: the reaction to a change of the scene
  parts in ``react_reads`` (disjoint from ``reads``; for the §7.4 techniques the lights: projecting or
  filtering a new environment). Its cache key adds those parts to the precompute's, it is timed apart
  (results.csv's ``react_s``), and a new environment re-runs it alone: what depends on geometry and
  materials only is not recomputed. ``prepare(scene)`` is both steps, for callers without a cache. A
  class that defines ``react`` and declares no ``react_reads`` (itself or a base) reacts to the lights
  (:data:`REACTS_TO`, set by ``register``), so the runner never skips a reaction a class defines.

Nothing outside a technique reaches into its state: the runner only passes it from precompute to shade.

``register`` checks what it can at import: the key is the name of the file that defines the class,
``needs`` are G-buffer channels, ``capabilities`` Figure 11 columns, ``reads`` scene parts.

Techniques outside the repository (plugins) register the same way, from a module found in one of two
ways: an entry point of the group ``shadelab.techniques`` in an installed distribution (loaded with the
registry), or a ``plugins:`` list in an experiment file (module names, or ``.py`` files relative to
that file; :func:`load_plugin`). Either way the runner's local and Ray workers load them too.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.machinery
import importlib.metadata
import importlib.util
import inspect
import pkgutil
import sys
from pathlib import Path
from typing import Any, ClassVar

from shadelab.errors import ConfigError
from shadelab.raster.gbuffer import CHANNELS
from shadelab.schema import Ctx, Spec

__all__ = ["FIGURE11", "SCENE_PARTS", "FRAME_CHANNELS", "SHADING_CHANNELS", "REACTS_TO", "ENTRY_POINT_GROUP", "Technique", "register", "technique", "get_class",
           "list_techniques", "load_plugin", "param", "REGISTRY"]

#: The survey's Figure 11 columns, in its order.
FIGURE11 = ("diffuse", "certain_isotropic", "certain_anisotropic", "isotropic", "anisotropic",
            "shift_variant", "bump_mapping", "self_shadowing", "interreflections", "dynamic_lighting",
            "dynamic_objects")
SCENE_PARTS = ("geometry", "materials", "lights")
#: The G-buffer channels of the hemisphere rule's frame at a pixel (world, ``[B, H, W, 3]`` each): what
#: :func:`techniques.common.pixel_frame` reads (``shading_frame(shading_normal, geometric_normal, tangent,
#: view)``); the ``needs`` of a kernel that shades in that frame without the position.
FRAME_CHANNELS = ("geometric_normal", "shading_normal", "tangent", "view")
#: The position and the frame (world, ``[B, H, W, 3]`` each): what :func:`techniques.common.shade_delta`
#: reads to loop over point and directional lights; the ``needs`` of most techniques.
SHADING_CHANNELS = ("position",) + FRAME_CHANNELS
#: ``react_reads`` of a class that defines ``react`` and declares none: the lights (the §7.4 techniques
#: project or filter the environment there).
REACTS_TO = frozenset({"lights"})
#: The entry-point group through which an installed distribution adds techniques.
ENTRY_POINT_GROUP = "shadelab.techniques"

REGISTRY: dict[str, type["Technique"]] = {}


def param(default: Any, spec: Spec | None = None, doc: str = "") -> Any:
    """A technique parameter: ``field = param(16, Integer(ge=2, le=256), "K horizon directions")``.

    ``spec`` (a :mod:`shadelab.schema` node) checks the value when the technique is built; ``doc`` is
    what :func:`list_techniques` and the catalogue show.
    """
    return dataclasses.field(default=default, metadata={"schema": spec, "doc": doc})


@dataclasses.dataclass(frozen=True)
class NoParams:
    """A technique without parameters."""


class Technique:
    """Base class; see the module docstring. Instances hold validated parameters (``self.params``)."""

    key: ClassVar[str]
    survey: ClassVar[str]
    #: What it does, in a sentence: the class docstring's first paragraph (``register`` sets it where the
    #: class does not).
    description: ClassVar[str] = ""
    capabilities: ClassVar[frozenset[str]] = frozenset()
    Params: ClassVar[type] = NoParams
    knob: ClassVar[str | None] = None
    reads: ClassVar[frozenset[str]] = frozenset()
    react_reads: ClassVar[frozenset[str]] = frozenset()
    needs: ClassVar[tuple[str, ...]] = ()
    # What the protocol suite (tests/techniques/test_protocol.py) runs for every technique: the probe
    # scenes (tests/techniques/conftest.py) it serves and those it must refuse with a reason; the
    # parameter sets it shades them with (the ends of the knob's useful range and other extremes, each
    # cheap on a probe; none: the defaults); parameter sets it must refuse (beyond each field's schema).
    # The parameters a Figure 11 column is measured with, where a capability is a mode the defaults leave
    # off (``{"interreflections": {"transfer": "interreflected"}}``); every other column is measured at
    # the defaults (``shadelab figure11``).
    capability_params: ClassVar[dict[str, dict]] = {}
    probes: ClassVar[tuple[str, ...]] = ()
    unsupported: ClassVar[tuple[str, ...]] = ()
    extremes: ClassVar[tuple[dict, ...]] = ()
    invalid: ClassVar[tuple[dict, ...]] = ()

    def __init__(self, **params: Any):
        fields = {f.name: f for f in dataclasses.fields(self.Params)}
        unknown = sorted(set(params) - set(fields))
        where = f"technique {self.key!r}"
        if unknown:
            known = ", ".join(fields) or "(none)"
            raise ConfigError(unknown[0], f"unknown parameter(s) {', '.join(unknown)}; known: {known}", where)
        self.params = self.Params(**params)
        try:
            for name, f in fields.items():
                spec = f.metadata.get("schema")
                if spec is not None:
                    spec.check(getattr(self.params, name), Ctx(name))
            check = getattr(self.params, "validate", None)
            if check is not None:
                check()
        except ConfigError as exc:          # the same error, said to come from this technique
            raise ConfigError(exc.field, exc.message, where) from None

    # --------------------------------------------------------------------------- protocol

    def supports(self, scene) -> str | None:
        """None if the technique can shade ``scene``, else the reason it cannot."""
        return None

    def precompute(self, scene) -> dict:
        """The state ``shade`` needs, from the scene parts in ``reads`` only (pure, cached). A technique
        whose :meth:`binds_view` is true takes the run's G-buffer too: ``precompute(scene, gbuffer)``."""
        return {}

    def binds_view(self) -> bool:
        """Whether this instance's precompute is per pixel of the run's view (module docstring)."""
        return False

    def react(self, scene, state: dict) -> dict:
        """The state completed from the scene parts in ``react_reads`` (pure, cached, timed apart).

        ``state`` is :meth:`precompute`'s; the default (no ``react_reads``) returns it unchanged."""
        return state

    def prepare(self, scene, gbuffer=None) -> dict:
        """What ``shade`` takes: ``react(scene, precompute(scene))``, uncached; ``gbuffer``: the view a
        view-bound precompute (:meth:`binds_view`) is computed for (ignored by the others)."""
        return self.react(scene, self.precompute_for(scene, gbuffer))

    def precompute_for(self, scene, gbuffer=None) -> dict:
        """:meth:`precompute`, with the G-buffer where the instance binds the view."""
        if not self.binds_view():
            return self.precompute(scene)
        return self.precompute(scene, self._bound_view(gbuffer))

    def _bound_view(self, gbuffer):
        if gbuffer is None:
            raise ValueError(f"technique {self.key!r} with {self.param_dict()} precomputes per pixel of a fixed "
                             "view: pass the G-buffer it is for (prepare(scene, gbuffer))")
        return gbuffer

    def shade(self, gbuffer, scene, state: dict):  # pragma: no cover - interface
        raise NotImplementedError

    # ------------------------------------------------------------------------------ helpers

    def param_dict(self) -> dict:
        return dataclasses.asdict(self.params)

    def precompute_inputs(self, scene, gbuffer=None) -> dict:
        """What the precompute's cache key hashes: the parts it reads, its key and parameters; for a
        view-bound instance (:meth:`binds_view`) also the cameras, the image size and the dtype of
        ``gbuffer`` (required then, ignored otherwise)."""
        inputs = {"technique": self.key, "params": self.param_dict(),
                  "scene": {p: scene.part(p) for p in sorted(self.reads)}}
        if self.binds_view():
            gb = self._bound_view(gbuffer)
            inputs["view"] = {"cameras": scene.part("cameras"), "width": gb.width, "height": gb.height,
                              "dtype": str(gb.dtype)}
        return inputs

    def react_inputs(self, scene, gbuffer=None) -> dict:
        """What the reaction's cache key hashes: the precompute's inputs and the parts in ``react_reads``."""
        return {**self.precompute_inputs(scene, gbuffer),
                "react": {p: scene.part(p) for p in sorted(self.react_reads)}}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.param_dict().items())
        return f"{self.key}({args})"


def register(key: str):
    """Class decorator: register a Technique subclass under ``key`` (a duplicate key is an error)."""
    def wrap(cls: type[Technique]) -> type[Technique]:
        if key in REGISTRY and REGISTRY[key] is not cls:
            raise ValueError(f"technique key {key!r} is registered twice ({REGISTRY[key].__module__} and {cls.__module__})")
        bad = set(cls.capabilities) - set(FIGURE11)
        if bad:
            raise ValueError(f"technique {key!r}: unknown capabilities {sorted(bad)}; known: {', '.join(FIGURE11)}")
        bad = set(cls.reads) - set(SCENE_PARTS)
        if bad:
            raise ValueError(f"technique {key!r}: unknown scene parts in reads {sorted(bad)}")
        if not cls.react_reads and cls.react is not Technique.react:
            cls.react_reads = REACTS_TO
        bad = set(cls.react_reads) - set(SCENE_PARTS)
        if bad:
            raise ValueError(f"technique {key!r}: unknown scene parts in react_reads {sorted(bad)}")
        bad = set(cls.capability_params) - set(cls.capabilities)
        if bad:
            raise ValueError(f"technique {key!r}: capability_params for undeclared capabilities {sorted(bad)}")
        if set(cls.react_reads) & set(cls.reads):
            raise ValueError(f"technique {key!r}: react_reads and reads overlap in "
                             f"{sorted(set(cls.react_reads) & set(cls.reads))}; each part is read by one step")
        bad = [n for n in cls.needs if n not in CHANNELS]
        if bad:
            raise ValueError(f"technique {key!r}: unknown G-buffer channels in needs {bad}; known: {', '.join(CHANNELS)}")
        stem = _defining_file_stem(cls)
        if stem is not None and stem != key:
            raise ValueError(f"technique {key!r} is defined in {stem}.py: one technique per file, named by its key")
        if cls.knob is not None and cls.knob not in {f.name for f in dataclasses.fields(cls.Params)}:
            raise ValueError(f"technique {key!r}: knob {cls.knob!r} is not one of its parameters")
        if "description" not in cls.__dict__:
            cls.description = _first_paragraph(cls.__doc__)
        cls.key = key
        REGISTRY[key] = cls
        return cls
    return wrap


def _first_paragraph(doc: str | None) -> str:
    """The first paragraph of a docstring on one line (``""`` for none)."""
    return " ".join(inspect.cleandoc(doc or "").split("\n\n")[0].split())


def _defining_file_stem(cls) -> str | None:
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    return Path(file).stem if file else None


_loaded = False


def _load_all() -> None:
    """Import every technique module of the package and every installed plugin's entry point (each
    registers itself)."""
    global _loaded
    if _loaded:
        return
    import techniques
    for info in pkgutil.iter_modules(techniques.__path__):
        if info.name not in ("registry", "common") and not info.name.startswith("_"):
            importlib.import_module(f"techniques.{info.name}")
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as exc:
            raise ImportError(f"technique plugin {ep.name!r} ({ep.value}) of entry-point group "
                              f"{ENTRY_POINT_GROUP!r} failed to load: {type(exc).__name__}: {exc}") from exc
    _loaded = True


def load_plugin(spec: str, base_dir: str | Path | None = None) -> list[str]:
    """Import a technique plugin and return the keys it registered (none if it was loaded before).

    ``spec`` is a module name (``my_lab.techniques.my_key``, importable from ``sys.path``) or the path of
    a ``.py`` file, relative to ``base_dir`` (an experiment file's folder); a file is imported as the
    module ``shadelab_plugin_<hash of its path>.<stem>`` so that ``register`` finds its file name.
    """
    _load_all()
    before = set(REGISTRY)
    if spec.endswith(".py"):
        path = Path(spec) if Path(spec).is_absolute() else Path(base_dir or Path.cwd()) / spec
        path = path.resolve()
        if not path.is_file():
            raise FileNotFoundError(f"plugin file not found: {spec!r} (looked for {path})")
        package = "shadelab_plugin_" + hashlib.sha256(str(path.parent).encode()).hexdigest()[:12]
        name = f"{package}.{path.stem}"
        if name not in sys.modules:
            if package not in sys.modules:
                pkg = importlib.util.module_from_spec(importlib.machinery.ModuleSpec(package, None, is_package=True))
                pkg.__path__ = [str(path.parent)]
                sys.modules[package] = pkg
            mod_spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(mod_spec)
            sys.modules[name] = module
            try:
                mod_spec.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(name, None)
                raise
    else:
        importlib.import_module(spec)
    return sorted(set(REGISTRY) - before)


def get_class(key: str) -> type[Technique]:
    _load_all()
    if key not in REGISTRY:
        raise KeyError(f"unknown technique {key!r}; known: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[key]


def technique(key: str, **params: Any) -> Technique:
    """An instance of the technique ``key`` with ``params`` (unknown ones are an error listing the known)."""
    return get_class(key)(**params)


def list_techniques() -> dict[str, dict]:
    """``{key: {survey, description, capabilities, params (defaults), param_docs, knob, reads, react_reads,
    needs}}``."""
    _load_all()
    out = {}
    for key in sorted(REGISTRY):
        cls = REGISTRY[key]
        out[key] = {"survey": cls.survey, "description": cls.description,
                    "capabilities": [c for c in FIGURE11 if c in cls.capabilities],
                    "params": {f.name: f.default for f in dataclasses.fields(cls.Params)},
                    "param_docs": {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls.Params)},
                    "knob": cls.knob, "reads": sorted(cls.reads), "react_reads": sorted(cls.react_reads),
                    "needs": list(cls.needs)}
    return out
