"""The registry's own checks and its two plugin routes (experiment ``plugins:`` and entry points)."""

from __future__ import annotations

import sys

import pytest

import techniques.registry as R
from shadelab.errors import ConfigError


def _write(path, key, needs='("view",)', name=None, extra=""):
    path.write_text(f'''
from techniques.registry import Technique, register

@register("{key}")
class T(Technique):
    survey = "test"
    needs = {needs}
    {extra}

    def shade(self, gb, scene, state):
        return gb.pixels().scatter(gb.pixels().view)
''')
    return path


def test_every_technique_lives_in_the_file_named_by_its_key():
    R._load_all()
    assert len(R.REGISTRY) >= 24
    for key, cls in R.REGISTRY.items():
        assert sys.modules[cls.__module__].__file__.endswith(f"{key}.py")


@pytest.mark.parametrize("body, description", [
    ('"""one sentence\n    on two lines.\n\n    More that the catalogue does not show."""', "one sentence on two lines."),
    ('"""the docstring"""\n    description = "said apart"', "said apart"),
    ("pass", ""),
])
def test_the_description_is_the_docstrings_first_paragraph(tmp_path, clean_registry, body, description):
    (tmp_path / "described.py").write_text(f'''
from techniques.registry import Technique, register

@register("described")
class T(Technique):
    {body}
    survey = "test"
''')
    R.load_plugin(str(tmp_path / "described.py"))
    assert R.list_techniques()["described"]["description"] == description


def test_every_technique_says_what_it_does():
    """The repository's techniques (plugins other tests register in this process need not)."""
    R._load_all()
    assert all(cls.description for cls in R.REGISTRY.values() if cls.__module__.startswith("techniques."))


def test_a_key_that_is_not_its_file_name_is_refused(tmp_path, clean_registry):
    with pytest.raises(ValueError, match="defined in wrong_name.py"):
        R.load_plugin(str(_write(tmp_path / "wrong_name.py", "right_name")))


def test_needs_must_be_g_buffer_channels(tmp_path, clean_registry):
    with pytest.raises(ValueError, match=r"unknown G-buffer channels in needs \['albedo'\]"):
        R.load_plugin(str(_write(tmp_path / "needs_albedo.py", "needs_albedo", needs='("view", "albedo")')))


@pytest.mark.parametrize("extra, message", [
    ('react_reads = frozenset({"cameras"})', r"unknown scene parts in react_reads \['cameras'\]"),
    ('reads = frozenset({"lights"}); react_reads = frozenset({"lights"})', r"react_reads and reads overlap in \['lights'\]"),
])
def test_react_reads_are_scene_parts_the_precompute_does_not_read(tmp_path, clean_registry, extra, message):
    with pytest.raises(ValueError, match=message):
        R.load_plugin(str(_write(tmp_path / "reacts_badly.py", "reacts_badly", extra=extra)))


@pytest.mark.parametrize("extra, reads, react_reads", [
    ("", frozenset(), frozenset()),                                           # no react: nothing to react to
    ("def react(self, scene, state): return state", frozenset(), frozenset({"lights"})),
    ('reads = frozenset({"materials"})\n    def react(self, scene, state): return state',
     frozenset({"materials"}), frozenset({"lights"})),
    ('react_reads = frozenset({"materials"})\n    def react(self, scene, state): return state',
     frozenset(), frozenset({"materials"})),                                  # declared: kept as it is
])
def test_a_class_that_defines_react_reacts_to_the_lights_unless_it_says(tmp_path, clean_registry, extra, reads,
                                                                          react_reads):
    """``react_reads`` defaults to R.REACTS_TO (the lights) for a class that defines ``react``, so the
    runner, which runs a reaction only where ``react_reads`` is non-empty, never skips one."""
    R.load_plugin(str(_write(tmp_path / "reacts_default.py", "reacts_default", extra=extra)))
    cls = R.get_class("reacts_default")
    assert (cls.reads, cls.react_reads) == (reads, react_reads)
    assert R.list_techniques()["reacts_default"]["react_reads"] == sorted(react_reads)


def test_the_shared_channel_tuples_are_g_buffer_channels_in_the_frames_order():
    """SHADING_CHANNELS is the position and FRAME_CHANNELS, what common.pixel_frame and shade_delta read."""
    assert R.FRAME_CHANNELS == ("geometric_normal", "shading_normal", "tangent", "view")
    assert R.SHADING_CHANNELS == ("position", *R.FRAME_CHANNELS)
    from shadelab.raster.gbuffer import CHANNELS
    assert set(R.SHADING_CHANNELS) <= set(CHANNELS)


def test_a_plugin_file_registers_once_and_is_found_by_key(tmp_path, clean_registry):
    path = _write(tmp_path / "plug_once.py", "plug_once")
    assert R.load_plugin("plug_once.py", base_dir=tmp_path) == ["plug_once"]
    assert R.load_plugin(str(path)) == []                    # loaded before: nothing new, no duplicate
    assert R.technique("plug_once").key == "plug_once"
    with pytest.raises(FileNotFoundError, match="plugin file not found"):
        R.load_plugin("missing.py", base_dir=tmp_path)


def test_an_experiment_names_a_bad_plugin_by_its_field(tmp_path, clean_registry):
    from shadelab.lab.experiment import load_experiment

    (tmp_path / "broken.py").write_text("raise RuntimeError('boom')\n")
    doc = {"name": "p", "plugins": ["broken.py"], "scenes": {"s": {"objects": [], "cameras": []}},
           "techniques": [{"type": "phong_per_pixel"}]}
    with pytest.raises(ConfigError, match=r"plugins\[0\]: plugin 'broken.py' failed to load: RuntimeError: boom"):
        load_experiment(doc, base_dir=tmp_path, out_dir=tmp_path / "out")


def test_installed_entry_points_are_loaded_with_the_registry(tmp_path, monkeypatch, clean_registry):
    """A distribution on sys.path that declares the entry-point group shadelab.techniques."""
    pkg = tmp_path / "fake_dist_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    _write(pkg / "ep_flat.py", "ep_flat")
    info = tmp_path / "fake_dist_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-dist-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{R.ENTRY_POINT_GROUP}]\nep_flat = fake_dist_plugin.ep_flat\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(R, "_loaded", False)
    assert "ep_flat" in R.list_techniques()
    assert R.get_class("ep_flat").__module__ == "fake_dist_plugin.ep_flat"


def test_bad_parameter_values_are_config_errors_naming_the_parameter():
    with pytest.raises(ConfigError) as exc:
        R.technique("phong_per_pixel", no_such=1)
    assert exc.value.field == "no_such" and "known:" in str(exc.value)
