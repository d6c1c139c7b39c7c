"""The technique protocol (DESIGN.md, "Techniques: the protocol"), checked once for every registered
technique, so that a technique added later is covered without new test code.

Each technique declares, next to ``needs``: ``probes`` (the probe scenes of ``conftest.py`` it serves),
``unsupported`` (probes it must refuse, with a reason), ``extremes`` (the parameter sets this suite
runs: the ends of its knob's useful range and other extreme values, each cheap on a probe) and
``invalid`` (parameter sets it must refuse, beside those derived from each parameter's schema).

Checked here, always shading through ``gb.restricted(needs)`` so that a kernel reading a channel it did
not declare fails:

- B = 1 against B > 1: the batched G-buffer shades as each camera's G-buffer alone, to float32 rounding;
- an ``unsupported`` probe gets a non-empty one-line reason (the runner skips on it); a served probe none;
- an unknown parameter is a ConfigError naming it and listing the known ones; an invalid value one whose
  ``field`` is the parameter;
- a scene part that the precompute does not read (``reads``) can change (a light moves, the objects
  move, the materials change) keeping ``precompute_inputs`` and so the cache key, and the old state
  shades the changed scene as a fresh precompute does; a part it reads changes the key;
- no NaN or Inf, and nothing on the background, on every probe at every ``extremes`` setting;
- the image does not depend on the block size of a kernel that walks its pixels in blocks.

Technique-specific properties (analytic cases, convergence along the knob, error bounds, the claims)
stay in each technique's own ``test_<key>.py``.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
import torch

from shadelab import schema as S
from shadelab.errors import ConfigError
from shadelab.raster.gbuffer import UndeclaredChannelError
from shadelab.scene import content_hash
from techniques.registry import SCENE_PARTS, Technique, get_class, list_techniques

KEYS = sorted(list_techniques())
CLASSES = {key: get_class(key) for key in KEYS}


def settings(cls) -> tuple[dict, ...]:
    """The parameter sets the protocol runs: the declared extremes (the defaults when none)."""
    return tuple(cls.extremes) or ({},)


def _show(params: dict) -> str:
    return json.dumps(params, sort_keys=True, default=str).replace(" ", "") if params else "defaults"


def _cases(rows):
    return [pytest.param(*row[:-1], id=row[-1]) for row in rows]


SERVED = _cases([(k, n, f"{k}-{n}") for k in KEYS for n in CLASSES[k].probes])
REFUSED = _cases([(k, n, f"{k}-{n}") for k in KEYS for n in CLASSES[k].unsupported])
RUNS = _cases([(k, n, i, f"{k}-{n}-{_show(p)}") for k in KEYS for n in CLASSES[k].probes
               for i, p in enumerate(settings(CLASSES[k]))])
PARTS = _cases([(k, n, part, f"{k}-{n}-{part}") for k in KEYS for n in CLASSES[k].probes for part in SCENE_PARTS])


# ------------------------------------------------------------------------------------ helpers

def shade(tech, gb, scene, state) -> torch.Tensor:
    """``tech.shade`` through the G-buffer restricted to the technique's declared ``needs``, and the
    shape and dtype the protocol promises."""
    img = tech.shade(gb.restricted(type(tech).needs), scene, state)
    assert isinstance(img, torch.Tensor), type(img)
    assert tuple(img.shape) == (gb.batch_size, gb.height, gb.width, 3), tuple(img.shape)
    assert img.dtype == gb.dtype, img.dtype
    return img


_STATES: dict = {}
_IMAGES: dict = {}


def state_of(probes, key: str, i: int, name: str):
    """The precompute of technique ``key`` at its ``i``-th setting on probe ``name`` (kept for the run)."""
    k = (key, i, name)
    if k not in _STATES:
        tech = CLASSES[key](**settings(CLASSES[key])[i])
        _STATES[k] = tech.prepare(probes.scene(name))
    return _STATES[k]


def image_of(probes, key: str, i: int, name: str) -> torch.Tensor:
    """The batched image of probe ``name`` (all its cameras) at setting ``i`` (kept for the run)."""
    k = (key, i, name)
    if k not in _IMAGES:
        tech = CLASSES[key](**settings(CLASSES[key])[i])
        _IMAGES[k] = shade(tech, probes.gbuffer(name), probes.scene(name), state_of(probes, key, i, name))
    return _IMAGES[k]


def assert_float32_equal(a: torch.Tensor, b: torch.Tensor, what: str) -> None:
    """Equal to float32 rounding: relative 1e-5, absolute 1e-6 of the image's largest value."""
    scale = max(float(b.abs().max()) if b.numel() else 0.0, 1e-30)
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6 * scale, msg=lambda m: f"{what}: {m}")


# ------------------------------------------------------------------------------- declarations

@pytest.mark.parametrize("key", KEYS)
def test_declarations_name_probe_scenes_and_parameters(probes, key):
    """Every declared probe exists, none is both served and refused, at least one served probe has
    several cameras, extremes and invalid sets name real parameters."""
    cls = CLASSES[key]
    for attr in ("probes", "unsupported", "extremes", "invalid"):
        assert isinstance(getattr(cls, attr), tuple), f"{key}.{attr} must be a tuple"
    assert cls.probes, f"{key} declares no probe scene it serves"
    unknown = sorted(set(cls.probes + cls.unsupported) - set(probes.names))
    assert not unknown, f"{key} names unknown probe scenes {unknown}; known: {', '.join(sorted(probes.names))}"
    both = sorted(set(cls.probes) & set(cls.unsupported))
    assert not both, f"{key} both serves and refuses {both}"
    assert any(len(probes.spec(n)["cameras"]) >= 2 for n in cls.probes), f"{key}: no probe with B > 1"
    fields = {f.name for f in dataclasses.fields(cls.Params)}
    for params in cls.extremes + cls.invalid:
        assert isinstance(params, dict) and params and set(params) <= fields, (params, sorted(fields))
    if "dynamic_lighting" in cls.capabilities:
        assert "lights" not in cls.reads, f"{key} claims dynamic lighting but its precompute reads the lights"


def test_every_probe_scene_is_named_by_a_technique(probes):
    named = {n for cls in CLASSES.values() for n in cls.probes + cls.unsupported}
    assert not set(probes.names) - named, f"probes no technique names: {sorted(set(probes.names) - named)}"


@pytest.mark.parametrize("key, name", SERVED)
def test_served_probes_are_supported(probes, key, name):
    scene = probes.scene(name)
    for params in settings(CLASSES[key]):
        reason = CLASSES[key](**params).supports(scene)
        assert reason is None, f"{key}({_show(params)}) refuses its probe {name!r}: {reason}"


@pytest.mark.parametrize("key, name", REFUSED)
def test_unsupported_probes_say_why(probes, key, name):
    """The reason is what the runner writes in a ``skipped`` row (it skips on any non-empty reason)."""
    scene = probes.scene(name)
    for params in settings(CLASSES[key]):
        reason = CLASSES[key](**params).supports(scene)
        assert isinstance(reason, str) and reason.strip(), f"{key} serves {name!r} (reason {reason!r})"
        assert "\n" not in reason, reason


# --------------------------------------------------------------------------------- parameters

@pytest.mark.parametrize("key", KEYS)
def test_an_unknown_parameter_is_named_with_the_known_ones(key):
    cls = CLASSES[key]
    with pytest.raises(ConfigError) as exc:
        cls(no_such_parameter=1)
    text = str(exc.value)
    assert exc.value.field == "no_such_parameter" and "no_such_parameter" in text
    known = [f.name for f in dataclasses.fields(cls.Params)]
    assert all(name in text for name in known), (text, known)
    if not known:
        assert "(none)" in text


def outside(spec) -> list:
    """Values that ``spec`` (a :mod:`shadelab.schema` node) refuses: wrong types, and the first values
    beyond each bound."""
    if isinstance(spec, S.Integer):
        out = [2.5, "8", True]
        out += [spec.ge - 1] if spec.ge is not None else []
        out += [spec.gt] if spec.gt is not None else []
        out += [spec.le + 1] if spec.le is not None else []
        out += [spec.lt] if spec.lt is not None else []
        return [int(v) if isinstance(v, float) and v.is_integer() else v for v in out]
    if isinstance(spec, S.Number):
        out = ["0.5", float("nan"), float("inf"), True]
        out += [spec.ge - max(1.0, abs(spec.ge))] if spec.ge is not None else []
        out += [spec.gt] if spec.gt is not None else []
        out += [spec.le + max(1.0, abs(spec.le))] if spec.le is not None else []
        out += [spec.lt] if spec.lt is not None else []
        return out
    if getattr(S, "Nullable", None) is not None and isinstance(spec, S.Nullable):
        return outside(spec.item)
    if getattr(S, "OneOf", None) is not None and isinstance(spec, S.OneOf):
        numbers = [c for c in spec.choices if isinstance(c, (int, float)) and not isinstance(c, bool)]
        return [[1]] + ([max(numbers) + 1] if numbers else []) + ([] if "no-such-choice" in spec.choices
                                                                     else ["no-such-choice"])
    if isinstance(spec, S.String):
        return [3] + (["no-such-choice"] if spec.choices is not None else [])
    if isinstance(spec, S.Boolean):
        return ["yes", 1]
    if isinstance(spec, S.Vector):
        items = [v for v in outside(spec.item) if isinstance(v, (int, float)) and not isinstance(v, bool)
                 and math.isfinite(v)]
        return ["x", [0.5] * (spec.n + 1)] + [[v] * spec.n for v in items]
    if isinstance(spec, S.ListOf):
        return ["x"] + ([[]] if spec.min_len > 0 else [])
    if isinstance(spec, (S.Record, S.Tagged)):
        return ["x"]
    return []                                       # AnyOf, Free, FilePath: nothing generic to refuse


def _invalid_rows():
    rows = []
    for key in KEYS:
        cls = CLASSES[key]
        for f in dataclasses.fields(cls.Params):
            spec = f.metadata.get("schema")
            rows += [(key, {f.name: v}, f"{key}-{_show({f.name: v})}") for v in outside(spec)]
        rows += [(key, dict(bad), f"{key}-{_show(bad)}") for bad in cls.invalid]
    return _cases(rows)


def _names(field: str, name: str) -> bool:
    return field == name or field.startswith((name + "[", name + "."))


@pytest.mark.parametrize("key, bad", _invalid_rows())
def test_an_invalid_value_is_a_config_error_naming_the_parameter(key, bad):
    """From each parameter's schema (type and bounds) and the technique's own ``invalid`` sets (rules
    between parameters): one ConfigError whose ``field`` is the parameter (one of the set's names when
    it has several), from ``technique '<key>'``."""
    with pytest.raises(ValueError) as exc:
        CLASSES[key](**bad)
    err = exc.value
    assert isinstance(err, ConfigError), f"{type(err).__name__}: {err}"
    assert any(_names(err.field, name) for name in bad), (err.field, bad, str(err))
    assert err.source == f"technique {key!r}", err.source


# ------------------------------------------------------------------------------ shading

@pytest.mark.parametrize("key, name, i", RUNS)
def test_batched_cameras_equal_single_cameras(probes, key, name, i):
    """Shading the batched G-buffer equals shading each camera's G-buffer alone (``gb.select``), with
    the state precomputed once (cameras are no part of its key)."""
    cls = CLASSES[key]
    tech = cls(**settings(cls)[i])
    gb, scene = probes.gbuffer(name), probes.scene(name)
    state = state_of(probes, key, i, name)
    both = image_of(probes, key, i, name)
    for b in range(gb.batch_size):
        one_scene, one_gb = probes.camera(name, b)
        assert content_hash(tech.precompute_inputs(one_scene)) == content_hash(tech.precompute_inputs(scene))
        one = shade(tech, one_gb, one_scene, state)
        assert_float32_equal(one[0], both[b], f"{key} on {name}, camera {b} alone against the batch")


@pytest.mark.parametrize("key, name, i", RUNS)
def test_extreme_parameters_stay_finite(probes, key, name, i):
    """No NaN or Inf anywhere, zero on the background, at every ``extremes`` setting on every probe."""
    img = image_of(probes, key, i, name)
    mask = probes.gbuffer(name).mask
    bad = int((~torch.isfinite(img)).sum())
    assert bad == 0, f"{bad} NaN or Inf values"
    assert bool((img[~mask] == 0).all()), "light on the background"


@pytest.mark.parametrize("key, name", SERVED)
def test_the_image_does_not_depend_on_the_pixel_block(probes, key, name, monkeypatch):
    """A kernel that walks the compacted pixels in blocks (:mod:`techniques._chunk`, so that its peak
    memory is bounded by the block) shades the same image, to float32 rounding, with blocks of a few
    dozen pixels (many blocks, a ragged last one, boundaries inside objects) as with the defaults."""
    from techniques import _chunk

    cls = CLASSES[key]
    tech = cls(**settings(cls)[0])
    gb, scene = probes.gbuffer(name), probes.scene(name)
    whole = image_of(probes, key, 0, name)
    monkeypatch.setattr(_chunk, "DEFAULT_BLOCK", 61)
    monkeypatch.setattr(_chunk, "DEFAULT_ROWS", 61 * 16)
    assert _chunk.block_size() == 61 and int(gb.mask.sum()) > 3 * 61
    blocked = shade(tech, gb, scene, state_of(probes, key, 0, name))
    assert_float32_equal(blocked, whole, f"{key} on {name} in blocks of 61 pixels against the defaults")


@pytest.mark.parametrize("key, name, part", PARTS)
def test_a_changed_scene_part_keeps_the_key_unless_read(probes, key, name, part):
    """On every probe, at the technique's first setting: if ``part`` is not in ``reads``, changing it
    (a light moved, the objects moved, the materials changed) keeps ``precompute_inputs`` and its cache
    key, and the old state shades the changed scene exactly as a fresh precompute does (and not as the
    unchanged scene: the change is seen); if ``part`` is in ``reads``, the key changes. A part in
    ``react_reads`` (the environment of the §7.4 techniques) changes the reaction's key only: the old
    precompute, reacting to the changed part, shades as a fresh ``prepare`` does."""
    cls = CLASSES[key]
    tech = cls(**settings(cls)[0])
    scene, changed = probes.scene(name), probes.scene(name, part)
    assert changed.part(part) != scene.part(part), f"the probe {name!r} has no {part} to change"
    same_key = content_hash(tech.precompute_inputs(changed)) == content_hash(tech.precompute_inputs(scene))
    if part in cls.reads:
        assert not same_key, f"{key} reads {part} but its precompute key does not change with them"
        return
    assert same_key, f"{key} does not read {part} but its precompute key changes with them"
    reacts = part in cls.react_reads
    assert (content_hash(tech.react_inputs(changed)) == content_hash(tech.react_inputs(scene))) != reacts, \
        f"{key}: the reaction's key must change with {part} exactly when react_reads has it"
    gb = probes.gbuffer(name, part)
    old_state = tech.react(changed, tech.precompute(scene)) if reacts else state_of(probes, key, 0, name)
    old = shade(tech, gb, changed, old_state)
    fresh = shade(tech, gb, changed, tech.prepare(changed))
    assert_float32_equal(old, fresh, f"{key} on {name} with changed {part}: old state against a fresh one")
    before = image_of(probes, key, 0, name)
    assert not torch.equal(old, before), f"{key}: the image does not change when the {part} change"


# ---------------------------------------------------------------------- undeclared channels

class _ReadsUndeclaredUV(Technique):
    """Not registered (register() wants the key to be its file's name): declares ``view`` only and
    reads ``uv`` too."""

    key = "reads_undeclared_uv"
    survey = "test"
    needs = ("view",)

    def shade(self, gbuffer, scene, state):
        px = gbuffer.pixels()
        return px.scatter(px.view.abs() + px.uv.sum(-1, keepdim=True))


class _DeclaresUV(_ReadsUndeclaredUV):
    key = "declares_uv"
    needs = ("view", "uv")


def test_a_kernel_reading_an_undeclared_channel_fails(probes):
    """What every shading test above relies on: through ``gb.restricted(needs)``, reading a channel
    outside ``needs`` is an UndeclaredChannelError naming it; declared, the same kernel runs."""
    gb, scene = probes.gbuffer("blinn_phong_teapot"), probes.scene("blinn_phong_teapot")
    with pytest.raises(UndeclaredChannelError, match="uv"):
        shade(_ReadsUndeclaredUV(), gb, scene, {})
    assert torch.isfinite(shade(_DeclaresUV(), gb, scene, {})).all()
