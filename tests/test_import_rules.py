"""The import rules of DESIGN.md, enforced on the source (every import, at module or function level).

- ``shadelab``'s subpackages are floors along the data path; a module imports only from its own floor
  or below (:data:`FLOORS`), and the module graph has no cycle.
- Only the lab layer (``shadelab.lab``) and the public facade (``shadelab/__init__.py``) import
  ``techniques`` and ``metrics``.
- ``metrics`` imports from ``shadelab`` only what lies below the lab (it is scored on images, not runs).
- No technique imports another technique's module: they share family helpers (``techniques/_*.py``,
  ``techniques/common.py``) and the registry.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: shadelab's floors, lowest first: a module may import its own floor and the floors below.
FLOORS = (
    ("shadelab.errors", "shadelab.imageio", "shadelab.schema"),
    ("shadelab.geometry",),
    ("shadelab.brdf",),
    ("shadelab.scene", "shadelab.cache"),
    ("shadelab.lighting",),
    ("shadelab.raster",),
    ("shadelab.reference",),
    ("shadelab.lab",),
)


def floor_of(module: str) -> int | None:
    for i, names in enumerate(FLOORS):
        if any(module == n or module.startswith(n + ".") for n in names):
            return i
    return None


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved; ``from a import b``
    counts ``a.b`` when ``a.b`` is a module of the project, else ``a``)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            for a in node.names:
                sub = f"{mod}.{a.name}"
                is_module = (ROOT / sub.replace(".", "/")).with_suffix(".py").is_file() or \
                    (ROOT / sub.replace(".", "/") / "__init__.py").is_file()
                out.add(sub if is_module else mod)
    return {m for m in out if m.split(".")[0] in ("shadelab", "techniques", "metrics")}


SOURCES = sorted(p for d in ("shadelab", "techniques", "metrics") for p in (ROOT / d).rglob("*.py"))
GRAPH = {module_name(p): imports_of(p) for p in SOURCES}


def test_every_shadelab_module_has_a_floor():
    missing = [m for m in GRAPH if m.startswith("shadelab.") and floor_of(m) is None]
    assert not missing, f"modules outside every floor of FLOORS: {missing}"


@pytest.mark.parametrize("module", [m for m in GRAPH if m.startswith("shadelab.")])
def test_imports_run_down_the_data_path(module):
    own = floor_of(module)
    up = sorted(m for m in GRAPH[module] if m.startswith("shadelab.") and (floor_of(m) or 0) > own)
    assert not up, f"{module} (floor {own}) imports from a higher floor: {up}"
    outward = sorted(m for m in GRAPH[module] if m.split(".")[0] in ("techniques", "metrics"))
    if floor_of(module) != floor_of("shadelab.lab"):
        assert not outward, f"{module} imports {outward}: only shadelab.lab and the facade may"


def test_metrics_import_only_below_the_lab():
    for module, deps in GRAPH.items():
        if module.split(".")[0] == "metrics":
            bad = sorted(d for d in deps if d.startswith("shadelab") and
                         (d == "shadelab" or floor_of(d) is None or floor_of(d) >= floor_of("shadelab.lab")))
            assert not bad, f"{module} imports {bad}"
            assert not any(d.split(".")[0] == "techniques" for d in deps), module


def test_no_technique_imports_another_technique():
    helpers = {"techniques", "techniques.registry", "techniques.common"}
    for module, deps in GRAPH.items():
        if module.split(".")[0] != "techniques":
            continue
        bad = sorted(d for d in deps if d.startswith("techniques.") and d not in helpers
                     and not d.rpartition(".")[2].startswith("_"))
        assert not bad, f"{module} imports technique module(s) {bad}: share a family helper instead"
        assert not any(d.startswith("shadelab.lab") or d == "metrics" or d.startswith("metrics.") for d in deps), module


def test_no_import_cycles():
    """Tarjan's strongly connected components over the module graph (function-level imports included)."""
    index, low, on, stack, cycles, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH.get(v, ()):
            if w not in GRAPH:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"
