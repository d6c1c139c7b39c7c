"""The CI gate: every row's relMSE against its recorded baseline.

A row passes when ``relmse <= 1.1 * baseline + 3 * ref_noise`` (a 10 % regression margin plus the
reference's own noise, in relMSE units). A row without a baseline, a failed row, or a baseline whose
row is missing fails the check. Baselines (``configs/ci_baseline.csv``) change only on purpose:
``shadelab check RESULTS --baseline FILE --update`` rewrites them from a run, and the commit says why.
"""

from __future__ import annotations

import csv
from pathlib import Path

__all__ = ["check_against_baseline"]

_KEY = ("scene", "scene_params", "technique", "params")


def _read(path: str | Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def check_against_baseline(results: str | Path, baseline: str | Path, update: bool = False) -> tuple[bool, str]:
    rows = _read(results)
    if update:
        import metrics
        keep = [{**{k: r[k] for k in _KEY}, "status": r["status"], "relmse": r["relmse"],
                 "ref_noise": r["ref_noise"]} for r in rows]
        metrics.write_csv(keep, baseline, list(_KEY) + ["status", "relmse", "ref_noise"])
        return True, f"wrote {len(keep)} baselines to {baseline}"
    base = {tuple(b[k] for k in _KEY): b for b in _read(baseline)} if Path(baseline).is_file() else {}
    lines = [f"{'scene':20s} {'technique':26s} {'relmse':>11s} {'limit':>11s}  verdict   params"]
    ok = True
    seen = set()
    for r in rows:
        key = tuple(r[k] for k in _KEY)
        seen.add(key)
        b = base.get(key)
        if r["status"] == "failed":
            verdict, limit, ok = "FAILED", "", False
        elif b is None:
            verdict, limit, ok = "NO BASELINE", "", False
        elif r["status"] != b["status"]:
            verdict, limit, ok = f"status {r['status']} != {b['status']}", "", False
        elif r["status"] != "ok":
            verdict, limit = r["status"], ""
        else:
            lim = 1.1 * float(b["relmse"]) + 3.0 * float(r["ref_noise"] or 0.0)
            limit = f"{lim:11.4g}"
            good = float(r["relmse"]) <= lim
            verdict = "ok" if good else "REGRESSED"
            ok &= good
        rel = f"{float(r['relmse']):11.4g}" if r.get("relmse") not in (None, "") else f"{'':11s}"
        lines.append(f"{r['scene'][:20]:20s} {r['technique'][:26]:26s} {rel} {limit:>11s}  {verdict:9s} {r['params']}")
    missing = [k for k in base if k not in seen]
    for k in missing:
        ok = False
        lines.append(f"{k[0][:20]:20s} {k[2][:26]:26s} {'':11s} {'':11s}  MISSING   {k[3]}")
    lines.append("\nCI check: " + ("passed" if ok else "FAILED") + f" ({len(rows)} rows, {len(base)} baselines)")
    return ok, "\n".join(lines)
