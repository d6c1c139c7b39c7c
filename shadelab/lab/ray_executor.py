"""The ``ray`` executor: scene points as Ray tasks, on a local Ray or the cluster at ``$RAY_ADDRESS``.

Ray (``pip install shadelab[ray]``) is optional; the runner imports this module only when asked. Each
task runs the same function as a local worker process, so results are the same rows; timed sections
still take the output folder's file lock (one at a time per machine sharing that folder).
"""

from __future__ import annotations

import os
from typing import Callable, Iterator

__all__ = ["run"]


def run(fn: Callable, args: list, workers: int) -> Iterator[dict]:
    """Run ``fn(a)`` for each of ``args`` as Ray tasks; yields results in order."""
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError("the ray executor needs Ray: pip install 'shadelab[ray]'") from exc
    started = False
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1)(fn)
        refs = [task.remote(a) for a in args]
        for ref in refs:
            yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()
