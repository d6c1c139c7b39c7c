"""The technique protocol and registry (DESIGN.md, "Techniques: the protocol").

A technique is a class registered under its key (``@register("key")``), one file per technique named by
the key. It declares:

- ``survey``: the section and reference in the survey, e.g. ``"§6.1 [7]"``;
- ``capabilities``: a subset of :data:`FIGURE11` (the survey's Figure 11 columns);
- ``Params``: a dataclass of its parameters with defaults (the knob names of TECHNIQUES.md among them);
  ``knob``: the parameter its time/error curve sweeps (None if it has none);
- ``reads``: the scene parts its precompute depends on (subset of ``geometry``, ``materials``,
  ``lights``); the precompute's cache key hashes exactly those parts, the parameters and the code, so a
  light that moves reuses every precompute that does not read lights;
- ``needs``: the G-buffer channels its kernel reads (only these are derived);
- ``supports(scene) -> None | reason``; ``precompute(scene) -> state`` (pure: a dict of tensors and plain
  values, cached, timed once); ``shade(gbuffer, scene, state) -> [B, H, W, 3]`` linear radiance, 0 on
  the background.

Nothing outside a technique reaches into its state: the runner only passes it from precompute to shade.
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
from typing import Any, ClassVar

__all__ = ["FIGURE11", "SCENE_PARTS", "Technique", "register", "technique", "get_class", "list_techniques",
           "REGISTRY"]

#: The survey's Figure 11 columns, in its order.
FIGURE11 = ("diffuse", "certain_isotropic", "certain_anisotropic", "isotropic", "anisotropic",
            "shift_variant", "bump_mapping", "self_shadowing", "interreflections", "dynamic_lighting",
            "dynamic_objects")
SCENE_PARTS = ("geometry", "materials", "lights")

REGISTRY: dict[str, type["Technique"]] = {}


@dataclasses.dataclass(frozen=True)
class NoParams:
    """A technique without parameters."""


class Technique:
    """Base class; see the module docstring. Instances hold validated parameters (``self.params``)."""

    key: ClassVar[str]
    survey: ClassVar[str]
    description: ClassVar[str] = ""
    capabilities: ClassVar[frozenset[str]] = frozenset()
    Params: ClassVar[type] = NoParams
    knob: ClassVar[str | None] = None
    reads: ClassVar[frozenset[str]] = frozenset()
    needs: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **params: Any):
        fields = {f.name: f for f in dataclasses.fields(self.Params)}
        unknown = sorted(set(params) - set(fields))
        if unknown:
            known = ", ".join(fields) or "(none)"
            raise ValueError(f"technique {self.key!r}: unknown parameter(s) {', '.join(unknown)}; known: {known}")
        self.params = self.Params(**params)
        check = getattr(self.params, "validate", None)
        if check is not None:
            check()

    # --------------------------------------------------------------------------- protocol

    def supports(self, scene) -> str | None:
        """None if the technique can shade ``scene``, else the reason it cannot."""
        return None

    def precompute(self, scene) -> dict:
        """The state ``shade`` needs, from the scene parts in ``reads`` only (pure, cached)."""
        return {}

    def shade(self, gbuffer, scene, state: dict):  # pragma: no cover - interface
        raise NotImplementedError

    # ------------------------------------------------------------------------------ helpers

    def param_dict(self) -> dict:
        return dataclasses.asdict(self.params)

    def precompute_inputs(self, scene) -> dict:
        """What the precompute's cache key hashes: the parts it reads, its key and parameters."""
        return {"technique": self.key, "params": self.param_dict(),
                "scene": {p: scene.part(p) for p in sorted(self.reads)}}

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
        if cls.knob is not None and cls.knob not in {f.name for f in dataclasses.fields(cls.Params)}:
            raise ValueError(f"technique {key!r}: knob {cls.knob!r} is not one of its parameters")
        cls.key = key
        REGISTRY[key] = cls
        return cls
    return wrap


_loaded = False


def _load_all() -> None:
    """Import every technique module of the package (each registers itself)."""
    global _loaded
    if _loaded:
        return
    import techniques
    for info in pkgutil.iter_modules(techniques.__path__):
        if info.name not in ("registry", "common") and not info.name.startswith("_"):
            importlib.import_module(f"techniques.{info.name}")
    _loaded = True


def get_class(key: str) -> type[Technique]:
    _load_all()
    if key not in REGISTRY:
        raise KeyError(f"unknown technique {key!r}; known: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[key]


def technique(key: str, **params: Any) -> Technique:
    """An instance of the technique ``key`` with ``params`` (unknown ones are an error listing the known)."""
    return get_class(key)(**params)


def list_techniques() -> dict[str, dict]:
    """``{key: {survey, description, capabilities, params (defaults), knob, reads, needs}}``."""
    _load_all()
    out = {}
    for key in sorted(REGISTRY):
        cls = REGISTRY[key]
        out[key] = {"survey": cls.survey, "description": cls.description,
                    "capabilities": [c for c in FIGURE11 if c in cls.capabilities],
                    "params": {f.name: f.default for f in dataclasses.fields(cls.Params)},
                    "knob": cls.knob, "reads": sorted(cls.reads), "needs": list(cls.needs)}
    return out
