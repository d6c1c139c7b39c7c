"""``shadelab figure11`` (issue 13, item 1): the survey's Figure 11 by measurement.

The catalogue parser gives every registered technique its survey marks; a tiny run (three techniques,
two columns, 24x18 pixels) writes figure11.md and figure11.csv with their columns, resumes its rows
on a rerun and reports a declared capability that fails its bound; the dynamic columns' cache logic
tells a technique whose precompute reads the lights from one that only reacts to them. Every declared
capability has a probe version its technique supports (a dynamic column may add frame-0 versions of its
own), and the bounce versions still discriminate (slow: a technique without the column's capability is
over the bound, one with it within).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from shadelab.lab import figure11 as F
from techniques.registry import FIGURE11, get_class, list_techniques, technique

SYNTHETIC = """# catalogue

| key | survey | precompute | per-frame kernel | time/error knob | Fig. 11 |
|---|---|---|---|---|---|
| `alpha` | §1 | none | x | none | certain iso, dyn. light, dyn. objects |
| `beta` | §1 | none | x | none | as above |
| `gamma` | §2 | t | x | `resolution` | bump self-shadowing |
| `delta` | §3 | t | x | `bands` | arbitrary iso and aniso (homogeneous), dyn. light (near-interactive) |
| `eps` | §3 | t | x | `bands` | as `delta`, faster |
| `zeta` | §3 | t | x | `bands` | specular only |

| key | source | precompute | per-frame kernel | time/error knob | compared with |
|---|---|---|---|---|---|
| `omega` | 2013 | t | x | `samples` | `alpha` |
"""


def test_the_parser_reads_words_references_and_qualifiers(tmp_path):
    path = tmp_path / "TECHNIQUES.md"
    path.write_text(SYNTHETIC)
    rows = F.parse_survey_marks(path)
    assert rows["alpha"].marks == {"certain_isotropic", "dynamic_lighting", "dynamic_objects"}
    assert rows["beta"].marks == rows["alpha"].marks                          # "as above"
    assert rows["gamma"].marks == {"bump_mapping", "self_shadowing"}          # two phrases, no comma
    assert rows["delta"].marks == {"isotropic", "anisotropic", "dynamic_lighting"}
    assert rows["delta"].qualifiers == ("homogeneous", "near-interactive")
    assert rows["eps"].marks == rows["delta"].marks                           # "as `delta`"
    assert rows["zeta"].marks == frozenset()
    assert rows["omega"].marks is None                                        # beyond the survey
    path.write_text(SYNTHETIC.replace("specular only", "glossy-ish"))
    with pytest.raises(ValueError, match="glossy-ish"):
        F.parse_survey_marks(path)


def test_every_registered_technique_has_survey_marks():
    cat = F.find_catalogue()
    if cat is None:
        pytest.skip("TECHNIQUES.md not found (set SHADELAB_TECHNIQUES)")
    rows = F.parse_survey_marks(cat)
    # the repository's techniques (plugins other tests register are not the catalogue's)
    registered = [k for k in list_techniques() if get_class(k).__module__.startswith("techniques.")]
    missing = [k for k in registered if k not in rows]
    assert not missing, f"no TECHNIQUES.md row for {missing}"
    for k in registered:
        if rows[k].marks is not None:
            assert rows[k].marks <= set(FIGURE11)
    assert rows["phong_per_pixel"].marks == {"certain_isotropic", "dynamic_lighting", "dynamic_objects"}
    assert rows["opengl_gouraud"].marks == rows["phong_per_pixel"].marks
    assert rows["cpca_prt"].marks == rows["prt_glossy"].marks
    assert rows["horizon_map"].marks == {"bump_mapping", "self_shadowing"}
    assert rows["env_specular"].marks == frozenset()


def test_every_column_has_a_probe_file():
    cols = F.load_columns()
    assert list(cols) == list(FIGURE11)
    for name in F.STATIC_COLUMNS:
        assert cols[name].versions, name
        kinds = {"point" if v.startswith("point") else "environment" for v in cols[name].versions}
        assert kinds == {"point", "environment"}, f"{name}: a point-light and an environment version"
    assert cols["dynamic_lighting"].change == "lights" and cols["dynamic_objects"].change == "geometry"
    assert all(v["bounces"] == 1 for v in cols["interreflections"].versions.values())
    assert all(v["shadows"] for v in cols["self_shadowing"].versions.values())


# ------------------------------------------------------------------------------------ the run

TECHS = ["sh_irradiance", "env_diffuse", "phong_per_pixel"]
COLS = ["diffuse", "certain_isotropic"]


#: The tiny run's own catalogue (TECHNIQUES.md's rows of its three techniques), so that it does not
#: depend on where the checkout finds TECHNIQUES.md.
TINY_CATALOGUE = """# catalogue

| key | survey | precompute | per-frame kernel | time/error knob | Fig. 11 |
|---|---|---|---|---|---|
| `phong_per_pixel` | §6.1 | none | Blinn-Phong | none | certain iso, dyn. light, dyn. objects |
| `env_diffuse` | §7.3.2 | irradiance map | lookup | `resolution` | diffuse |
| `sh_irradiance` | §7.4.1 | SH projection | Eq. 40 | `bands` | diffuse, dyn. light |
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("figure11")
    catalogue = out.parent / "tiny_catalogue.md"
    catalogue.write_text(TINY_CATALOGUE)
    result = F.run_figure11(out, size=(24, 18), spp=8, techniques=TECHS, columns=COLS, progress=False, workers=1,
                            catalogue=catalogue)
    return out, result


def test_a_tiny_run_writes_the_table_and_the_csv(tiny):
    out, result = tiny
    assert result.status == "complete"
    with open(out / "figure11.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == F.CSV_COLUMNS
    assert {(r["technique"], r["column"]) for r in rows} == {(k, c) for k in TECHS for c in COLS}
    by = {(r["technique"], r["column"]): r for r in rows}
    # phong_per_pixel is the exact Blinn-Phong: served on the Blinn-Phong probe to float precision,
    # refused (not shaded) on the Lambertian one, whose probe it cannot read
    pp = by[("phong_per_pixel", "certain_isotropic")]
    assert pp["measured"] == F.SERVED and float(pp["relmse"]) < 1e-6 and pp["version"] == "point_blinn_phong"
    assert by[("phong_per_pixel", "diffuse")]["measured"] == F.REFUSED
    assert "needs blinn_phong" in by[("phong_per_pixel", "diffuse")]["reason"]
    # the environment techniques shade the Lambertian probe's environment version only
    for k in ("sh_irradiance", "env_diffuse"):
        r = by[(k, "diffuse")]
        assert r["measured"] in (F.SERVED, F.OVER) and r["version"] == "environment" and float(r["relmse"]) > 0
        assert by[(k, "diffuse")]["survey"] == F.SERVED
    md = (out / "figure11.md").read_text()
    assert "| technique | row | diffuse | certain iso |" in md
    assert "## Differences from the survey's marks" in md and "## Declared but not measured" in md
    assert (out / "figure11.png").stat().st_size > 1000
    assert (out / "static" / "results.csv").is_file()               # the runner's own run folder


def test_a_declared_capability_over_its_bound_is_reported(tiny, monkeypatch):
    """The same run again (its rows resumed from the first) with the diffuse bound made impossible:
    env_diffuse declares diffuse, so the measurement that fails it is listed, with its figure."""
    out, first = tiny
    monkeypatch.setitem(F.BOUNDS, "diffuse", 1e-12)
    again = F.run_figure11(out, size=(24, 18), spp=8, techniques=TECHS, columns=COLS, progress=False, workers=1,
                           catalogue=out.parent / "tiny_catalogue.md")
    cell = again.cells[("env_diffuse", "diffuse")]
    assert cell.measured == F.OVER and cell.relmse == first.cells[("env_diffuse", "diffuse")].relmse
    md = (out / "figure11.md").read_text()
    declared = md.split("## Declared but not measured")[1].split("##")[0]
    assert "`env_diffuse` declares diffuse: measured o" in declared
    assert "`sh_irradiance` declares diffuse" in declared
    diffs = md.split("## Differences from the survey's marks")[1].split("##")[0]
    assert "`env_diffuse` / diffuse: marked by the survey, not served (relMSE" in diffs


def test_a_column_is_measured_with_the_techniques_capability_params(tiny, tmp_path, monkeypatch):
    """A technique whose capability is a mode its defaults leave off (``capability_params``: prt_diffuse's
    interreflected transfer) is shaded on that column with those parameters, and the cell says so; here
    sh_irradiance measured on the diffuse column with 2 bands instead of its default 3."""
    from techniques.registry import get_class

    monkeypatch.setattr(get_class("sh_irradiance"), "capability_params", {"diffuse": {"bands": 2}})
    result = F.run_figure11(tmp_path, size=(24, 18), spp=8, techniques=["sh_irradiance"], columns=["diffuse"],
                            progress=False, workers=1, catalogue=tmp_path.parent / "tiny_catalogue.md")
    cell = result.cells[("sh_irradiance", "diffuse")]
    assert cell.notes.startswith("with bands=2") and cell.relmse is not None
    assert cell.relmse != tiny[1].cells[("sh_irradiance", "diffuse")].relmse
    with open(tmp_path / "static" / "results.csv") as f:
        (row,) = [r for r in csv.DictReader(f) if r["technique"] == "sh_irradiance"]
    assert json.loads(row["params"])["bands"] == 2


def test_capability_params_name_declared_capabilities():
    """The registry refuses parameters for a column the technique does not declare, and the transfer
    techniques measure interreflections with their interreflected transfer."""
    from techniques.registry import get_class, register
    from techniques.registry import Technique as Base

    with pytest.raises(ValueError, match="undeclared capabilities"):
        register("test_figure11")(type("Bad", (Base,), {"survey": "test", "capabilities": frozenset({"diffuse"}),
                                                         "capability_params": {"interreflections": {}},
                                                         "__module__": "test_figure11"}))
    for key in ("prt_diffuse", "prt_glossy", "cpca_prt"):
        assert get_class(key).capability_params == {"interreflections": {"transfer": "interreflected"}}


# ------------------------------------------------------------------------- the dynamic columns

@pytest.fixture(scope="module")
def frames():
    import shadelab as sl

    spec = F.load_columns(columns=["diffuse"])["diffuse"].versions["environment"]
    rule_l = F.load_columns(columns=["dynamic_lighting"])["dynamic_lighting"].rule
    rule_o = F.load_columns(columns=["dynamic_objects"])["dynamic_objects"].rule
    return (sl.load_scene(spec), sl.load_scene(F.moved_lights(spec, rule_l)),
            sl.load_scene(F.moved_object(spec, rule_o)))


def test_a_moved_light_keeps_the_key_of_a_technique_that_only_reacts_to_lights(frames):
    scene0, lit, _ = frames
    assert lit.part("lights") != scene0.part("lights") and lit.part("geometry") == scene0.part("geometry")
    # env_diffuse prefilters the environment in its precompute (reads lights): a new precompute
    assert F.dynamic_reuse(technique("env_diffuse"), scene0, lit) == (False, False)
    # sh_irradiance projects the environment in its reaction (react_reads lights): the key stays, react reruns
    assert F.dynamic_reuse(technique("sh_irradiance"), scene0, lit) == (True, True)


def test_a_moved_object_changes_the_key_of_a_technique_that_reads_geometry(frames):
    scene0, _, moved = frames
    assert moved.part("geometry") != scene0.part("geometry") and moved.part("lights") == scene0.part("lights")
    assert F.dynamic_reuse(technique("env_diffuse"), scene0, moved) == (True, False)
    assert F.dynamic_reuse(technique("prt_diffuse"), scene0, moved)[0] is False


def test_the_dynamic_cell_needs_the_key_and_the_bound():
    col = F.ColumnSpec("dynamic_lighting", F.DEFAULT_CONFIGS / "dynamic_lighting.yaml", change="lights")
    plan = {"base": ("diffuse", "environment"), "relmse0": 0.01, "scene1": "s1"}
    changed = F._dynamic_cell("env_diffuse", "dynamic_lighting", col, technique("env_diffuse"),
                              dict(plan, same=False, reacts=False), {})
    assert changed.measured == F.OVER and "cache key changes with the lights (reads: lights)" in changed.reason
    ok = F._dynamic_cell("sh_irradiance", "dynamic_lighting", col, technique("sh_irradiance"),
                         dict(plan, same=True, reacts=True), {("s1", "sh_irradiance"): {"status": "ok", "relmse": 0.02}})
    assert ok.measured == F.SERVED and ok.relmse == 0.02 and "react reruns" in ok.notes
    over = F._dynamic_cell("sh_irradiance", "dynamic_lighting", col, technique("sh_irradiance"),
                           dict(plan, same=True, reacts=True), {("s1", "sh_irradiance"): {"status": "ok", "relmse": 0.5}})
    assert over.measured == F.OVER and "frame 1 relMSE 0.5" in over.reason


def test_moved_lights_turn_about_world_y():
    spec = {"lights": [{"type": "point", "position": [1.0, 2.0, 0.0], "intensity": 1},
                       {"type": "directional", "direction": [0.0, -1.0, 1.0], "irradiance": 1},
                       {"type": "environment", "map": {"type": "constant", "radiance": 1}, "rotate_deg": 10}]}
    moved = F.moved_lights(spec, {"point_turn_deg": 90, "point_raise": 0.5, "directional_turn_deg": 90,
                                  "environment_turn_deg": 40})
    assert moved["lights"][0]["position"] == pytest.approx([0.0, 2.5, -1.0], abs=1e-12)
    assert moved["lights"][1]["direction"] == pytest.approx([1.0, -1.0, 0.0], abs=1e-12)
    assert moved["lights"][2]["rotate_deg"] == 50.0
    assert spec["lights"][0]["position"] == [1.0, 2.0, 0.0]                   # the input is not changed


def test_parse_size():
    assert F.parse_size("96x72") == (96, 72)
    with pytest.raises(Exception, match="WIDTHxHEIGHT"):
        F.parse_size("96")


def test_compact_keeps_one_point_and_one_environment_version_and_covers_every_technique():
    names = ["point_a", "point_b", "environment_a", "environment_b"]
    assert F.compact_versions(names) == ["point_a", "environment_a"]
    assert F.compact_versions(["environment", "point"]) == ["environment", "point"]
    reasons = {"t1": {"point_a": "", "point_b": "", "environment_a": "no", "environment_b": "no"},
               "t2": {"point_a": "no", "point_b": "", "environment_a": "no", "environment_b": ""},
               "t3": {v: "no" for v in names}}
    # t2 supports neither first version: its first supported one (point_b) joins; t3 supports none
    assert F.compact_versions(names, reasons) == ["point_a", "point_b", "environment_a"]
    cols = F.load_columns()
    for name in F.STATIC_COLUMNS:
        assert len(F.compact_versions(list(cols[name].versions))) == 2, name


# ------------------------------------------------------------- declared capabilities and their probes

def _version_scene(spec: dict):
    import shadelab as sl

    spec = dict(spec)
    file = spec.pop("__file__", None)
    base = F.DEFAULT_CONFIGS if file is None else Path(file).parent
    return sl.load_scene(spec, base_dir=base, source=file)


@pytest.fixture(scope="module")
def probe_scenes():
    """``{column: {version: Scene}}`` of every probe file (the dynamic columns: their own versions)."""
    return {c: {v: _version_scene(s) for v, s in col.versions.items()} for c, col in F.load_columns().items()}


def test_every_declared_capability_has_a_probe_version_its_technique_supports(probe_scenes):
    """A declared capability the probes cannot even shade is refused, never measured (issue 13: the
    height-field bounce technique refused every bump and self-shadowing version, Lafortune's environment
    maps every certain-anisotropic one, the mirror lookup every frame 0). A static column needs a version
    of its own the technique supports; a dynamic column one of any static column or of its own file."""
    static = [s for c in F.STATIC_COLUMNS for s in probe_scenes[c].values()]
    missing = []
    for key in sorted(list_techniques()):
        tech = technique(key)
        for c in type(tech).capabilities:
            pool = list(probe_scenes[c].values()) + (static if c in F.DYNAMIC_COLUMNS else [])
            if all(tech.supports(s) for s in pool):
                missing.append(f"{key}: {c}")
    assert not missing, f"declared, but every probe version is refused: {missing}"


def test_a_dynamic_column_may_add_frame0_versions_of_its_own():
    cols = F.load_columns(columns=["dynamic_objects", "dynamic_lighting"])
    own = cols["dynamic_objects"].versions
    assert "environment_mirror_teapot" in own and own["environment_mirror_teapot"]["objects"][0]["material"]["type"] == "mirror"
    assert "versions" not in cols["dynamic_objects"].rule                   # not a rule of the move
    assert cols["dynamic_lighting"].versions == {}                          # optional


def test_the_compact_run_keeps_the_bounce_versions_for_the_height_field_bounce(probe_scenes):
    """heightfield_interreflection supports only the bounce versions, which are not the first point or
    environment ones: --compact adds them for it (and shades every technique that supports them there)."""
    tech = technique("heightfield_interreflection")
    for column, version in (("bump_mapping", "height_map_bounce"), ("self_shadowing", "heightfield_bounce")):
        names = list(probe_scenes[column])
        reasons = {"heightfield_interreflection": {v: tech.supports(probe_scenes[column][v]) or "" for v in names}}
        assert version in F.compact_versions(names, reasons), column
        assert not version.startswith(("point", "environment"))


@pytest.mark.slow
@pytest.mark.parametrize("column, version, fail, serve", [
    # the environment interreflection probe: a shadows-only transfer misses the bounce, one bounce serves it
    ("interreflections", "environment_corner", [("wavelet_shadows", {}), ("prt_diffuse", {"transfer": "shadowed"})],
     [("prt_diffuse", {"transfer": "interreflected"})]),
    # the bounce twins still test their column: the perturbed normal, the shadows
    ("bump_mapping", "height_map_bounce", [("opengl_gouraud", {})], [("phong_per_pixel", {})]),
    ("self_shadowing", "heightfield_bounce", [("phong_per_pixel", {})], [("shadow_volume", {}), ("horizon_map", {})]),
])
def test_the_bounce_versions_discriminate(column, version, fail, serve):
    """At the compact size (48x36, 32 spp): a technique without the column's capability is over the
    column's bound, one with it within (measured: environment_corner wavelet_shadows 0.088, prt_diffuse
    shadowed 0.066, interreflected 0.038; height_map_bounce opengl_gouraud 0.106, phong_per_pixel 1e-5;
    heightfield_bounce phong_per_pixel 0.24, shadow_volume 0.0044, horizon_map 0.017)."""
    import shadelab as sl

    scene = _version_scene(F.load_columns(columns=[column])[column].versions[version])
    gb = sl.rasterize(scene, *F.COMPACT["size"])
    ref = sl.render_reference(scene, gb, spp=F.COMPACT["spp"], seed=0)
    bound = F.BOUNDS[column]
    for (key, params), served in [(f, False) for f in fail] + [(s, True) for s in serve]:
        tech = sl.technique(key, **params)
        assert tech.supports(scene) is None, key
        err = float(sl.compare(tech.shade(gb, scene, tech.prepare(scene)), ref.radiance, gb.mask, ref.variance,
                               metrics=["relmse"])["relmse"])
        assert (err <= bound) == served, f"{key}{params}: relMSE {err:.4g} against the bound {bound}"
