"""A content-addressed cache on disk, safe for concurrent workers and interrupted runs.

Entries live at ``<root>/<kind>/<key[:2]>/<key>.pt`` (``torch.save`` of a dict of tensors and plain
values, loaded with ``weights_only=True``). A key is the SHA-256 of the canonical JSON of an entry's
inputs plus the hash of the code it depends on: :func:`code_hash` of the modules that compute it (a
technique's precompute: its own file and, transitively, every project module it imports; a reference:
the reference's modules), so that editing one technique recomputes that technique alone. An entry
that names no code hashes every source file (:func:`code_version`). Writes go to a temporary file in the same folder and are renamed into
place (atomic on POSIX), so a reader sees a whole entry or none, and two workers computing the same
entry both succeed. The root is ``$SHADELAB_CACHE`` or ``.shadelab-cache`` at the repository root.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import os
import sys
from pathlib import Path
from typing import Any

import torch

from shadelab.imageio import atomic_path
from shadelab.scene import content_hash

__all__ = ["Cache", "code_version", "code_hash", "code_files", "default_cache"]

_ROOT = Path(__file__).resolve().parent.parent
_SOURCE_DIRS = ("shadelab", "techniques", "metrics")


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """SHA-256 over the project's source files (``*.py`` and shaders of shadelab/, techniques/, metrics/)."""
    h = hashlib.sha256()
    for d in _SOURCE_DIRS:
        for p in sorted((_ROOT / d).rglob("*")):
            if p.is_file() and p.suffix in (".py", ".vert", ".frag") and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(_ROOT)).encode())
                h.update(p.read_bytes())
    return h.hexdigest()


#: Top-level packages whose modules count as the project's code (a plugin's own package is added).
_PROJECT = frozenset(_SOURCE_DIRS)


def _module_file(name: str) -> Path | None:
    mod = sys.modules.get(name)
    origin = getattr(mod, "__file__", None) if mod is not None else None
    if origin is None:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError, AttributeError):
            return None
        origin = spec.origin if spec is not None else None
    if not origin or not origin.endswith(".py"):
        return None
    return Path(origin).resolve()


def _imported_modules(path: Path, name: str, module_level_only: bool) -> set[str]:
    """Modules that ``path`` (module ``name``) imports: every import statement, or only the top-level
    ones (a package's ``__init__`` runs only those when a submodule is imported)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    nodes = tree.body if module_level_only else ast.walk(tree)
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)      # `from pkg import module`
    return out


@functools.lru_cache(maxsize=None)
def code_files(*modules: str) -> tuple[Path, ...]:
    """The source files whose code ``modules`` run: each module's file and every project module it
    imports, at module or function level, transitively, with the ``__init__`` of every package on the
    way. A package's ``__init__`` counts its module-level imports only (importing a submodule runs
    those, not the facade's lazy ones)."""
    tops = _PROJECT | {m.split(".")[0] for m in modules}
    seen: set[str] = set()
    todo = list(modules)
    files: set[Path] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _module_file(name)
        if path is None:
            continue
        files.add(path)
        parts = name.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        for dep in _imported_modules(path, name, module_level_only=path.name == "__init__.py"):
            if dep.split(".")[0] in tops:
                todo.append(dep)
    return tuple(sorted(files))


@functools.lru_cache(maxsize=None)
def code_hash(*modules: str) -> str:
    """SHA-256 over :func:`code_files` of ``modules`` (paths relative to the repository where inside it).

    Computed once per process, as :func:`code_version` is: the runner asks for it at every entry."""
    h = hashlib.sha256()
    for p in code_files(*modules):
        try:
            rel = str(p.relative_to(_ROOT))
        except ValueError:
            rel = p.name
        h.update(rel.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


class Cache:
    """``get(kind, inputs)`` / ``put(kind, inputs, value)``; counts its hits and misses."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root or os.environ.get("SHADELAB_CACHE") or _ROOT / ".shadelab-cache")
        self.hits = 0
        self.misses = 0

    def key(self, kind: str, inputs: Any, code: str | None = None) -> str:
        """The entry's key: its kind, its inputs and ``code`` (a :func:`code_hash`; None: every source file)."""
        return content_hash({"kind": kind, "inputs": inputs, "code": code_version() if code is None else code})

    def path(self, kind: str, key: str) -> Path:
        return self.root / kind / key[:2] / f"{key}.pt"

    def get(self, kind: str, inputs: Any, code: str | None = None) -> dict | None:
        p = self.path(kind, self.key(kind, inputs, code))
        if not p.is_file():
            self.misses += 1
            return None
        try:
            value = torch.load(p, weights_only=True)
        except Exception:          # a foreign or damaged file: recompute rather than fail
            self.misses += 1
            return None
        self.hits += 1
        return value

    def put(self, kind: str, inputs: Any, value: dict, code: str | None = None) -> Path:
        p = self.path(kind, self.key(kind, inputs, code))
        with atomic_path(p) as tmp:
            torch.save(value, tmp)
        return p


def default_cache() -> Cache:
    return Cache()
