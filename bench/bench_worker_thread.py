"""Does a replan on a worker thread leave the caller's thread free (as a ROS node needs)?

A node runs its solve on a worker thread while its executor keeps serving timers, /clock and
subscriptions.  That only works if the solvers release the GIL.  This bench runs
``plan_inputs`` on a thread while the main thread sleeps in 10 ms ticks, and reports the
largest gap between ticks (the worst stall a 100 Hz timer would see) against the same
ticks with no solve running (the baseline, measured in the same run).

    .venv/bin/python bench/bench_worker_thread.py   # ~20 s
"""

from __future__ import annotations

import threading
import time
import warnings

import numpy as np
from _util import emit, log, machine, protect_stdout


def ticks_while(fn=None, seconds: float = 1.0, tick: float = 0.01) -> dict:
    done = threading.Event()
    worker = None
    if fn is not None:
        worker = threading.Thread(target=lambda: (fn(), done.set()))
        worker.start()
    gaps, last, t0 = [], time.perf_counter(), time.perf_counter()
    while (not done.is_set()) if fn is not None else (time.perf_counter() - t0 < seconds):
        time.sleep(tick)
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    if worker is not None:
        worker.join()
    return {"duration_s": time.perf_counter() - t0, "ticks": len(gaps),
            "max_gap_s": max(gaps), "median_gap_s": float(np.median(gaps))}


def main() -> None:
    protect_stdout()
    warnings.simplefilter("ignore", RuntimeWarning)
    from bench_design import SIZES, Case  # the same seeded F-16-size case

    case = Case("b", **SIZES["b"])
    out = {"bench": "worker_thread", "machine": machine(), "case": case.describe(),
           "idle": ticks_while(None, seconds=2.0)}
    for method in ("lp", "auto", "sdp"):
        case.plan(method)  # warm-up
        log(f"{method} on a worker thread ...")
        out[method] = ticks_while(lambda m=method: case.plan(m))
        out[method]["max_gap_over_idle"] = out[method]["max_gap_s"] / out["idle"]["max_gap_s"]
    emit(out)


if __name__ == "__main__":
    main()
