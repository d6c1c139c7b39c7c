"""A content-addressed cache on disk, safe for concurrent workers and interrupted runs.

Entries live at ``<root>/<kind>/<key[:2]>/<key>.pt`` (``torch.save`` of a dict of tensors and plain
values, loaded with ``weights_only=True``). A key is the SHA-256 of the canonical JSON of an entry's
inputs plus :func:`code_version`, the hash of the project's source files, so that any change to the code
invalidates what it computed. Writes go to a temporary file in the same folder and are renamed into
place (atomic on POSIX), so a reader sees a whole entry or none, and two workers computing the same
entry both succeed. The root is ``$SHADELAB_CACHE`` or ``.shadelab-cache`` at the repository root.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import Any

import torch

from shadelab.imageio import atomic_path
from shadelab.scene import content_hash

__all__ = ["Cache", "code_version", "default_cache"]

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


class Cache:
    """``get(kind, inputs)`` / ``put(kind, inputs, value)``; counts its hits and misses."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root or os.environ.get("SHADELAB_CACHE") or _ROOT / ".shadelab-cache")
        self.hits = 0
        self.misses = 0

    def key(self, kind: str, inputs: Any) -> str:
        return content_hash({"kind": kind, "inputs": inputs, "code": code_version()})

    def path(self, kind: str, key: str) -> Path:
        return self.root / kind / key[:2] / f"{key}.pt"

    def get(self, kind: str, inputs: Any) -> dict | None:
        p = self.path(kind, self.key(kind, inputs))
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

    def put(self, kind: str, inputs: Any, value: dict) -> Path:
        p = self.path(kind, self.key(kind, inputs))
        with atomic_path(p) as tmp:
            torch.save(value, tmp)
        return p


def default_cache() -> Cache:
    return Cache()
