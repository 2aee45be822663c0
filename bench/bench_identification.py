"""Online identification (``SufficientStats.add`` + ``fit()``) against refitting the batch
least squares (``fit_least_squares``) from scratch, for n = 13 states and m = 4 inputs.

For each data length k the online path pays one ``add`` per new sample and one ``fit()`` per
refit (both independent of k); the batch path refactorises all k samples.  Reported per k:
``add`` time per sample, ``fit()`` time, ``add_block`` time for the whole set, batch refit
time, and the ratio batch / (add + fit), i.e. the speed-up of the online update per new sample
when the model is refitted after every sample.  The two fits are also checked to agree.

Usage:  .venv/bin/python bench/bench_identification.py [--quick] [--ks 100,1000,10000]
"""

from __future__ import annotations

import argparse
import time

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
import numpy as np  # noqa: E402

from input_design_ros.identification.least_squares import fit_least_squares  # noqa: E402
from input_design_ros.identification.statistics import SufficientStats  # noqa: E402

N, M = 13, 4


def data(k: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    Mx = rng.standard_normal((N, N))
    A = 0.95 * Mx / np.max(np.abs(np.linalg.eigvals(Mx)))
    B = rng.standard_normal((N, M))
    U = rng.uniform(-1, 1, (M, k))
    X = np.zeros((N, k + 1))
    w = 0.05 * rng.standard_normal((N, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + w[:, t]
    return X, U


def per_call(fn, calls: int, repeats: int):
    """Times (per call) of ``calls`` back-to-back calls, repeated after one warm-up loop."""

    def loop():
        for _ in range(calls):
            fn()

    times, _ = timed(loop, repeats)
    return [t / calls for t in times]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ks", default="100,1000,10000")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7
    ks = [int(k) for k in args.ks.split(",")]
    t_start = time.perf_counter()
    X, U = data(max(ks))
    out = {"bench": "identification", "machine": machine(), "n": N, "m": M,
           "repeats": repeats, "by_k": {}}
    for k in ks:
        Xk, Uk = X[:, :k + 1], U[:, :k]

        def add_all():
            s = SufficientStats(N, M)
            for t in range(k):
                s.add(Xk[:, t], Uk[:, t], Xk[:, t + 1])
            return s

        t_add, stats = timed(add_all, repeats)
        t_add = [t / k for t in t_add]
        calls = max(1, 2000 // max(1, k // 100))
        t_fit = per_call(stats.fit, 200, repeats)
        t_block, _ = timed(lambda: SufficientStats.from_data(Xk, Uk), repeats)
        t_batch = per_call(lambda: fit_least_squares(Xk, Uk), max(1, calls // 20), repeats)
        online, batch = stats.fit(), fit_least_squares(Xk, Uk)
        err = float(np.max(np.abs(online.theta - batch.theta)) / np.max(np.abs(batch.theta)))
        per_sample = np.median(t_add) + np.median(t_fit)
        entry = {
            "add_per_sample": summary(t_add),
            "fit": summary(t_fit),
            "add_block_all": summary(t_block),
            "batch_fit_least_squares": summary(t_batch),
            "online_add_plus_fit_median_s": per_sample,
            "speedup_batch_over_add_plus_fit": float(np.median(t_batch) / per_sample),
            "speedup_batch_over_fit_only": float(np.median(t_batch) / np.median(t_fit)),
            "theta_rel_diff": err,
            "sigma2_rel_diff": abs(online.sigma2 - batch.sigma2) / batch.sigma2,
        }
        out["by_k"][str(k)] = entry
        log(f"k={k:6d}: add {np.median(t_add) * 1e6:7.2f} us/sample, fit {np.median(t_fit) * 1e6:7.1f} us, "
            f"batch {np.median(t_batch) * 1e3:8.3f} ms, ratio {entry['speedup_batch_over_add_plus_fit']:.1f}, "
            f"theta diff {err:.1e}")
    out["total_s"] = time.perf_counter() - t_start
    emit(out)


if __name__ == "__main__":
    main()
