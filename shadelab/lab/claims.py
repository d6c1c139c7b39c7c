"""The survey's claims as one table: ``shadelab claims [--out DIR] [--compact]`` (issue 13, item 2).

Each claim of TECHNIQUES.md's "What the survey claims, to reproduce" and each claim that a
``scripts/repro_*.py`` reproduces (the survey's §6.1-§7.5 comparisons, e.g. [65]'s 9-coefficient
irradiance, §7.4.1 Eq. 39-40; [66]'s SHRM, §7.4.3 Eq. 41-43; [45]'s matrix radiance transfer, §7.4.4
Eq. 49) becomes one :class:`Claim` row: its id, its source in the survey's reference list, its words
(short), the measured figure(s), the configuration that produced them, the rule that turns the
figures into a verdict, and the verdict itself: ``holds``, ``holds with a condition`` (the condition
stated) or ``refuted``. A script that raises becomes one ``failed`` row with its error.

The verdict is computed, never written by hand: :func:`judge` applies a claim's rule (a predicate)
to each measured case (a map, a material, a resolution): every case passes, ``holds``; some pass, or
all pass only a stated relaxed rule, ``holds with a condition`` (which cases, or the relaxed rule);
none passes, ``refuted``.

Where the measurements live: each ``scripts/repro_*.py`` keeps its own measurement (its sizes, its
tables) and exposes ``measure(compact: bool = False, echo=None) -> list[Claim]``; the scripts stay
runnable as before (``python scripts/repro_x.py`` prints its tables, formatted from the same
structured rows). ``scripts/`` is not a package: :func:`load_script` imports a script by its path
with importlib (the scripts are found beside the ``shadelab`` package, in the repository).
``compact`` runs small sizes (the whole table in a few minutes on two cores), the default the
scripts' own sizes.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import statistics
import time
import traceback
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

__all__ = ["Claim", "HOLDS", "CONDITION", "REFUTED", "FAILED", "VERDICTS", "SCRIPTS", "UNMEASURED",
           "judge", "make_claim", "measure_from", "main_from", "verdict_line", "timed", "failed_claim", "load_script", "run_claims", "claims_markdown",
           "claims_csv", "write_claims", "unmeasured_markdown", "fmt"]

HOLDS = "holds"
CONDITION = "holds with a condition"
REFUTED = "refuted"
FAILED = "failed"
VERDICTS = (HOLDS, CONDITION, REFUTED, FAILED)

#: The claim scripts, in the table's order (TECHNIQUES.md's claims first, then the per-technique notes).
SCRIPTS = (
    "repro_sh_irradiance", "repro_shrm", "repro_matrix_radiance_transfer", "repro_wavelet_shadows",
    "repro_svd_reparameterization", "repro_kautz_mccool_2d_3d", "repro_banks_env_leak",
    "repro_paraboloid_filtering", "repro_gouraud_tessellation", "repro_heidrich_seidel_tables",
    "repro_shadow_map_vs_volume", "repro_horizon_storage", "repro_env_parameterizations", "repro_env_phong",
    "repro_kautz_sh_brdf", "repro_cpca_prt", "repro_prt_diffuse",
    "repro_split_sum",
    "repro_sg_lighting",
    "repro_ltc_area",
)

#: Claims the survey (or TECHNIQUES.md's catalogue) makes that no script measures yet: (source, words).
UNMEASURED = (
    ("§6.4.3, [25]", "heightfield_interreflection needs more than 50 directions D for quality"),
    ("§7.3.5, [44]", "Latta-Kolb simulate a material with only two textures (`latta_kolb` variant two_factor, its "
                     "default, is that form; its error beside three_factor is in its tests, not yet a claim script)"),
    ("§7.3.5, [9]", "a few sparse view directions, warped and blended, serve an arbitrary isotropic BRDF"),
    ("§7.4.3, [66]", "SHRM rendering is near-interactive (the per-frame 2D map for a new view)"),
    ("§7.4.2, [39]", "the absolute rates, 70 fps at N = 10 and 11 fps at N = 500 (a GeForce 4; the lab "
                     "measures the ratio on a CPU)"),
    ("Fig. 11", "the survey's capability marks (measured by `shadelab figure11`, not here)"),
)

_SCRIPTS_DIR = Path(__file__).resolve().parents[2] / "scripts"


@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    ``id``: short and unique (``sh9-accuracy``); ``source``: the survey's section or reference
    (``[65]``, ``§6.1``); ``claim``: the claim's words, short; ``figure``: the measured figure(s);
    ``config``: the configuration that produced them (scene, sizes, knobs); ``rule``: how the
    verdict follows from the figures (``holds if mean error < 2 %``); ``verdict``: one of
    :data:`VERDICTS`; ``condition``: for ``holds with a condition``, the condition (for ``failed``,
    the error); ``script``: the script that measured it.
    """

    id: str
    source: str
    claim: str
    figure: str
    config: str
    rule: str
    verdict: str
    condition: str = ""
    script: str = ""


def fmt(x: float, digits: int = 3) -> str:
    """A figure in ``digits`` significant digits (``nan`` for a missing one)."""
    if x is None or x != x:
        return "nan"
    return f"{x:.{digits}g}"


def judge(cases: Mapping[str, Any], test: Callable[[Any], bool], *, relaxed: Callable[[Any], bool] | None = None,
          relaxed_text: str = "") -> tuple[str, str]:
    """``(verdict, condition)`` of a rule over measured cases.

    ``cases`` maps a case's name (a map, a material, a resolution) to its figure(s); ``test`` is the
    claim's rule on one case. Every case passes: ``holds``. Every case passes ``test`` or the
    ``relaxed`` rule (``relaxed_text`` says which): ``holds with a condition`` with that text.
    Some cases pass ``test``: ``holds with a condition``, the condition naming the cases that pass
    and those that do not. None passes: ``refuted``. No case at all: ``failed`` (nothing measured).
    """
    if not cases:
        return FAILED, "nothing was measured"
    passed = {k: bool(test(v)) for k, v in cases.items()}
    good = [k for k, ok in passed.items() if ok]
    bad = [k for k, ok in passed.items() if not ok]
    if not bad:
        return HOLDS, ""
    if relaxed is not None and all(relaxed(cases[k]) for k in bad):
        return CONDITION, relaxed_text or "under the relaxed rule"
    if good:
        return CONDITION, f"only for {', '.join(good)} (not for {', '.join(bad)})"
    return REFUTED, ""


def measure_from(parser: Callable[[], Any], compact_args: list[str], collect: Callable[..., Any],
                 claims_of: Callable[[Any, Any], list[Claim]]) -> Callable[..., list[Claim]]:
    """The ``measure(compact=False, echo=None) -> list[Claim]`` of a claim script built the usual way:
    its arguments parsed from ``compact_args`` (compact) or from nothing (its defaults), its
    ``collect(args, echo)`` run silently unless ``echo`` is given, and ``claims_of(rows, args)``."""
    def measure(compact: bool = False, echo=None) -> list[Claim]:
        """The claim rows of this script (``compact``: small sizes)."""
        args = parser().parse_args(compact_args if compact else [])
        return claims_of(collect(args, echo or (lambda *a, **k: None)), args)
    return measure


def main_from(parser: Callable[[], Any], collect: Callable[..., Any],
              claims_of: Callable[[Any, Any], list[Claim]] | None = None) -> Callable[..., int]:
    """The command line of a claim script, ``main(argv=None) -> 0``: ``argv`` parsed by ``parser()``,
    ``collect(args)`` run (it prints the script's tables); with ``claims_of``, then one
    :func:`verdict_line` per claim of ``claims_of(rows, args)``."""
    def main(argv=None) -> int:
        args = parser().parse_args(argv)
        rows = collect(args)
        if claims_of is not None:
            for c in claims_of(rows, args):
                print(verdict_line(c))
        return 0
    return main


def verdict_line(claim: Claim) -> str:
    """``id: verdict (condition): figure`` (no parentheses without a condition)."""
    condition = f" ({claim.condition})" if claim.condition else ""
    return f"{claim.id}: {claim.verdict}{condition}: {claim.figure}"


def timed(fn: Callable[[], Any], repeats: int = 5) -> tuple[Any, float]:
    """``(fn()'s result, the median wall time of one call in seconds)`` over ``repeats`` calls after
    one untimed warm-up call."""
    out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def make_claim(id: str, source: str, claim: str, *, config: str, rule: str, cases: Mapping[str, Any],
               test: Callable[[Any], bool], figure: str | Callable[[str, Any], str] | None = None,
               relaxed: Callable[[Any], bool] | None = None, relaxed_text: str = "", script: str = "") -> Claim:
    """A :class:`Claim` whose verdict :func:`judge` computes from ``cases`` by ``test``.

    ``figure``: the figure text, or a function ``(case name, case value) -> str`` joined over the
    cases with ``; `` (default: ``name: value`` with :func:`fmt` for numbers).
    """
    verdict, condition = judge(cases, test, relaxed=relaxed, relaxed_text=relaxed_text)
    if figure is None or callable(figure):
        one = figure or (lambda k, v: f"{k}: {fmt(v) if isinstance(v, float) else v}")
        figure = "; ".join(one(k, v) for k, v in cases.items())
    return Claim(id=id, source=source, claim=claim, figure=figure, config=config, rule=rule, verdict=verdict,
                 condition=condition, script=script)


def failed_claim(script: str, exc: BaseException) -> Claim:
    """The row of a claim script that raised: verdict ``failed``, its error as the condition."""
    where = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    at = f" (at {Path(where[0].filename).name}:{where[0].lineno})" if where else ""
    return Claim(id=f"{script.removeprefix('repro_')}", source="-", claim=f"the claims of scripts/{script}.py",
                 figure="-", config="-", rule="-", verdict=FAILED,
                 condition=f"{type(exc).__name__}: {exc}{at}".replace("\n", " "), script=script)


def load_script(name: str, directory: Path | str | None = None):
    """Import ``scripts/<name>.py`` by its path (``scripts/`` is not a package) and return the module."""
    path = Path(directory or _SCRIPTS_DIR) / f"{name}.py"
    if not path.is_file():
        raise FileNotFoundError(f"no claim script {path}")
    spec = importlib.util.spec_from_file_location(f"shadelab_claims_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_claims(compact: bool = False, scripts: Sequence[str] | None = None, *, directory: Path | str | None = None,
               progress: bool = True, timings: dict | None = None,
               on_script: Callable[[str, list[Claim]], None] | None = None) -> list[Claim]:
    """Run each claim script's ``measure(compact)`` and return all their rows, in order.

    One script failing (on import or while measuring) becomes one ``failed`` row; the others still
    run. ``timings``, when given, receives each script's seconds; ``on_script(name, rows so far)`` is
    called after each script (the CLI rewrites the table then, so an interrupted run leaves the rows
    finished so far). A tqdm bar counts the scripts.
    """
    from tqdm import tqdm

    names = list(scripts or SCRIPTS)
    out: list[Claim] = []
    bar = tqdm(names, desc="claims", unit="script", disable=None if progress else True)
    for name in bar:
        bar.set_postfix_str(name.removeprefix("repro_"))
        t0 = time.perf_counter()
        try:
            rows = load_script(name, directory).measure(compact=compact)
            out += [r if r.script else replace(r, script=name) for r in rows]
        except Exception as exc:                       # one failing script is one failed row
            out.append(failed_claim(name, exc))
        if timings is not None:
            timings[name] = time.perf_counter() - t0
        if on_script is not None:
            on_script(name, list(out))
    bar.close()
    return out


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def claims_markdown(claims: Iterable[Claim], title: str = "The survey's claims, measured") -> str:
    """The claims as a Markdown table (id, source, claim, figure, configuration, rule, verdict) and a
    count of the verdicts."""
    claims = list(claims)
    cols = ("id", "source", "claim", "figure", "config", "rule", "verdict")
    lines = [f"# {title}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for c in claims:
        verdict = c.verdict + (f": {c.condition}" if c.condition else "")
        lines.append("| " + " | ".join(_cell(x) for x in (c.id, c.source, c.claim, c.figure, c.config, c.rule,
                                                           verdict)) + " |")
    counts = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    lines += ["", f"{len(claims)} claims: " + ", ".join(f"{n} {v}" for v, n in counts.items() if n)]
    return "\n".join(lines) + "\n"


def claims_csv(claims: Iterable[Claim]) -> str:
    """The claims as CSV, one column per :class:`Claim` field."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[f.name for f in fields(Claim)], lineterminator="\n")
    w.writeheader()
    for c in claims:
        w.writerow(asdict(c))
    return buf.getvalue()


def write_claims(claims: Iterable[Claim], out_dir: Path | str, title: str = "The survey's claims, measured",
                 notes: str = "") -> tuple[Path, Path]:
    """Write ``out_dir/claims.md`` (the table, ``notes`` below it) and ``out_dir/claims.csv``."""
    claims = list(claims)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md, cs = out / "claims.md", out / "claims.csv"
    md.write_text(claims_markdown(claims, title) + (f"\n{notes}" if notes else ""))
    cs.write_text(claims_csv(claims))
    return md, cs


def unmeasured_markdown() -> str:
    """The claims no script measures yet, as a Markdown list."""
    return "Not measured yet:\n\n" + "\n".join(f"- {s}: {w}" for s, w in UNMEASURED) + "\n"
