"""Shared helpers for the bench scripts: repeated timing, machine facts, JSON output.

Every bench prints exactly one JSON object on stdout; progress goes to stderr.  Timings are
repeated after a warm-up and reported as median and min, because these 2-core machines are
noisy; compare ratios measured in the same run, not absolute numbers across runs.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as `python bench/x.py` from a checkout
    sys.path.insert(0, str(ROOT))


def log(*args) -> None:
    print(*args, file=sys.stderr, flush=True)


def timed(fn, repeats: int, warmup: int = 1, slow_s: float | None = None,
          slow_repeats: int = 3):
    """Call fn() warmup + repeats times; return (times of the timed calls, last result).

    With ``slow_s``, a warm-up call slower than that many seconds cuts the repeats to
    ``slow_repeats`` (keeps the whole bench within its time budget)."""
    out = None
    for _ in range(warmup):
        t0 = time.perf_counter()
        out = fn()
        if slow_s is not None and time.perf_counter() - t0 > slow_s:
            repeats = min(repeats, slow_repeats)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def summary(times) -> dict:
    return {"median_s": statistics.median(times), "min_s": min(times), "repeats": len(times)}


def machine() -> dict:
    import numpy

    env = {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
           if k in os.environ}
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except Exception:  # noqa: BLE001 - a missing git only loses a label
        commit = ""
    try:
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                                "input_design_ros"], capture_output=True, text=True,
                               timeout=10).stdout.split("\n")
        dirty = [line[3:] for line in dirty if line.strip()]
    except Exception:  # noqa: BLE001
        dirty = []
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu_count": os.cpu_count(),
        "loadavg_at_start": list(os.getloadavg()),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "thread_env": env,
        "git_head": commit,
        "core_uncommitted_changes": dirty,
        "argv": sys.argv,
    }


_JSON_OUT = None


def protect_stdout() -> None:
    """Send everything written to fd 1 (e.g. HiGHS' banner, printed from C++ when the first
    ``highspy.Highs()`` is created, before its output flag can be cleared) to stderr, and keep
    the real stdout for the one JSON object :func:`emit` writes."""
    global _JSON_OUT
    if _JSON_OUT is not None:
        return
    sys.stdout.flush()
    _JSON_OUT = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr


def emit(obj: dict) -> None:
    """Write the result (with the load average now, to judge how noisy the run was)."""
    obj.setdefault("loadavg_at_end", list(os.getloadavg()))
    out = _JSON_OUT or sys.stdout
    json.dump(obj, out, indent=1, default=_default)
    out.write("\n")
    out.flush()


def _default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
