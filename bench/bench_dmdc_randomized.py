"""DMDc at cylinder size: the randomized range finder against the exact (Gram) path, one run.

Same synthetic snapshots as ``bench_dmdc.py`` (n = 51,200, k = 1000, one input, 20 latent
oscillating pairs plus white noise).  Times ``dmdc(..., solver="gram")`` (the baseline) and
``solver="randomized"`` at the paper's ``energy=0.9`` and at a fixed ``r = 40``, each
repeated after a warm-up; reports the ratio, the largest eigenvalue difference between the
two models and the error against the true latent eigenvalues, and the peak memory each call
allocates beyond the data (``tracemalloc``: numpy reports its buffers to it).

Usage:  .venv/bin/python bench/bench_dmdc_randomized.py [--n 51200] [--k 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
import numpy as np  # noqa: E402
from bench_dmdc import eig_error, synthetic  # noqa: E402

from input_design_ros.identification.dmdc import dmdc  # noqa: E402


def peak_mb(fn) -> float:
    tracemalloc.start()
    tracemalloc.reset_peak()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=51200)
    ap.add_argument("--k", type=int, default=1000)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--noise", type=float, default=0.05)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    t_start = time.perf_counter()
    out = {"bench": "dmdc_randomized", "machine": machine(), "n": args.n, "k": args.k, "m": 1,
           "latent_dim": 2 * args.pairs}
    X, U, true_eigs = synthetic(args.n, args.k, args.pairs, args.noise, seed=0)
    out["X_MB"] = X.nbytes / 2**20
    cases = {"energy_0.9": dict(energy=0.9), "fixed_r40": dict(r=2 * args.pairs, p=2 * args.pairs + 1)}
    out["cases"] = {}
    for label, kw in cases.items():
        res = {}
        for solver in ("gram", "randomized"):
            log(f"{label} {solver} ...")
            times, model = timed(lambda: dmdc(X, U, solver=solver, **kw), args.repeats)  # noqa: B023
            res[solver] = {**summary(times), "r": model.r, "p": model.p,
                           "peak_alloc_MB": peak_mb(lambda: dmdc(X, U, solver=solver, **kw)),  # noqa: B023
                           "latent_eig_error": eig_error(model.A, true_eigs) if model.r >= 2 * args.pairs else None,
                           "eigs": np.linalg.eigvals(model.A)}
            log(f"  median {res[solver]['median_s']:.3f} s, r={model.r}, peak {res[solver]['peak_alloc_MB']:.0f} MB")
        eg, er = res["gram"].pop("eigs"), res["randomized"].pop("eigs")
        res["max_eig_difference"] = float(np.max(np.min(np.abs(eg[:, None] - er[None, :]), axis=1)))
        res["speedup_gram_over_randomized"] = res["gram"]["median_s"] / res["randomized"]["median_s"]
        out["cases"][label] = res
    out["total_s"] = time.perf_counter() - t_start
    emit(out)


if __name__ == "__main__":
    main()
