"""Results tables: ``results.csv`` (exact, machine-read) and ``results.md`` (rounded, human-read).

Rows are dicts, columns a list of keys whose order is the file's; a key missing from a row is an empty
cell. Cell text (:func:`format_cell`):

- float: Python's ``repr`` (the shortest string that reads back to the same double, Steele and White /
  David Gay's algorithm, Python >= 3.1): ``float(cell) == value`` for every finite value; ``nan``, ``inf``,
  ``-inf`` for the others (``float()`` reads them back). numpy and 0-d torch scalars are converted first.
- bool: ``true`` / ``false``; int: decimal; None: empty; dict, list, tuple: JSON with sorted keys
  (``params`` and ``scene_params`` are normally given as JSON strings already); anything else: ``str``.

The CSV is RFC 4180 (comma separated, fields quoted only where they must be, ``\\n`` line ends), UTF-8, and
written atomically (:class:`shadelab.imageio.atomic_path`): a reader never sees a half-written table.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from shadelab.imageio import atomic_path

__all__ = ["RESULT_COLUMNS", "format_cell", "write_csv", "markdown_table"]

#: DESIGN.md's results.csv columns, in order.
RESULT_COLUMNS = ("scene", "scene_params", "technique", "params", "rmse", "relmse", "mae", "max_abs", "bias", "psnr",
                  "ssim", "flip", "ldr_flip", "ref_noise", "precompute_s", "shade_s", "peak_mem_mb", "status",
                  "reason")


def _scalar(value: Any) -> Any:
    """numpy / torch scalars -> Python scalars (anything else unchanged)."""
    item = getattr(value, "item", None)
    if item is not None and getattr(value, "ndim", None) == 0:
        return item()
    if item is not None and type(value).__module__ == "numpy":
        return item()
    return value


def format_cell(value: Any) -> str:
    """The CSV text of one value (rules in the module docstring)."""
    value = _scalar(value)
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True)
    return str(value)


def _columns(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None) -> list[str]:
    if columns is not None:
        cols = list(columns)
        if len(set(cols)) != len(cols):
            raise ValueError(f"duplicate column(s): {sorted({c for c in cols if cols.count(c) > 1})}")
        return cols
    seen: dict[str, None] = {}
    for row in rows:
        for key in row:
            seen.setdefault(key, None)
    return list(seen)


def write_csv(rows: Iterable[Mapping[str, Any]], path: str | Path, columns: Sequence[str] | None = None, *,
              extras: str = "ignore") -> Path:
    """Write ``rows`` as a CSV table with a header line, atomically.

    Args:
        rows: dicts, one per line.
        path: the target file (its folder is created).
        columns: the columns, in order (default: every key, in order of first appearance).
        extras: what to do with a row key that is not a column: ``"ignore"`` (the default: ``columns`` selects
            what is written) or ``"raise"`` (ValueError naming them).

    Returns:
        ``path`` as a Path.
    """
    rows = list(rows)
    cols = _columns(rows, columns)
    if extras not in ("raise", "ignore"):
        raise ValueError(f"extras must be 'raise' or 'ignore', got {extras!r}")
    if extras == "raise":
        known = set(cols)
        extra = sorted({k for row in rows for k in row if k not in known})
        if extra:
            raise ValueError(f"row key(s) not among the columns: {', '.join(extra)}")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    for row in rows:
        writer.writerow([format_cell(row.get(c)) for c in cols])
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
    return path


def _md_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("\r\n", " ").replace("\n", " ")


def _md_cell(value: Any, fmt: str) -> tuple[str, bool]:
    """(text, is_number) of one Markdown cell."""
    value = _scalar(value)
    if value is None:
        return "", False
    if isinstance(value, bool):
        return ("true" if value else "false"), False
    if isinstance(value, int):
        return str(value), True
    if isinstance(value, float):
        if math.isnan(value):
            return "nan", True
        if math.isinf(value):
            return ("inf" if value > 0 else "-inf"), True
        return format(value, fmt), True
    if isinstance(value, (dict, list, tuple)):
        return _md_escape(json.dumps(value, sort_keys=True)), False
    return _md_escape(str(value)), False


def markdown_table(rows: Iterable[Mapping[str, Any]], columns: Sequence[str] | None = None,
                   floatfmt: str | Mapping[str, str] = ".4g") -> str:
    """A GitHub-flavoured Markdown table of ``rows``.

    Args:
        rows: dicts, one per table row.
        columns: the columns, in order (default: every key, in order of first appearance).
        floatfmt: a ``format()`` spec for floats (default ``".4g"``), or ``{column: spec}`` (columns not in
            it get ``".4g"``). Integers print whole, NaN and infinities as ``nan``, ``inf``, ``-inf``.

    Returns:
        The table, one line per row after the header and the alignment line, ending in a newline; columns
        whose every non-empty cell is a number are right-aligned, ``|`` in a cell is escaped, line breaks
        become spaces.
    """
    rows = list(rows)
    cols = _columns(rows, columns)
    fmts = {c: (floatfmt.get(c, ".4g") if isinstance(floatfmt, Mapping) else floatfmt) for c in cols}
    cells = [[_md_cell(row.get(c), fmts[c]) for c in cols] for row in rows]
    numeric = [all(is_num for text, is_num in (r[i] for r in cells) if text != "") and any(r[i][0] for r in cells)
               for i in range(len(cols))]
    lines = ["| " + " | ".join(_md_escape(c) for c in cols) + " |",
             "|" + "|".join("---:" if num else "---" for num in numeric) + "|"]
    lines += ["| " + " | ".join(text for text, _ in r) + " |" for r in cells]
    return "\n".join(lines) + "\n"
