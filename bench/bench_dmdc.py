"""DMDc at cylinder-flow size against a plain SVD of the same snapshots, in one run.

Synthetic snapshots standing in for the paper's cylinder wake (n = 51,200 vorticity values,
k = 1000 samples, one input): a few tens of latent oscillating modes (lightly damped 2 x 2
rotations driven by the input) lifted to n states by a random orthonormal basis, plus white
measurement noise.  Times :func:`input_design_ros.identification.dmdc.dmdc` with ``energy=0.9`` (the paper's
setting) and with a fixed rank ``r`` (= the latent dimension, ``p = r + m``), and as the
baseline ``numpy.linalg.svd(Z, full_matrices=False)`` of the same ``Z = [X; U]`` (only the SVD
is timed; DMDc also needs the SVD of X', so an SVD-based DMDc costs at least this) and
``scipy.sparse.linalg.svds(Z, k=p)`` (ARPACK, only the p leading triplets).

Memory: X is n x (k+1) float64 (410 MB at the default size); Z and the SVD's factors add
about three times that.

Usage:  .venv/bin/python bench/bench_dmdc.py [--n 51200] [--k 1000] [--quick] [--no-svds]
"""

from __future__ import annotations

import argparse
import time

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

from input_design_ros.identification.dmdc import dmdc  # noqa: E402


def synthetic(n: int, k: int, pairs: int, noise: float, seed: int):
    """X (n x (k+1)), U (1 x k) and the true latent eigenvalues (2 * pairs,)."""
    rng = np.random.default_rng(seed)
    r = 2 * pairs
    rho = rng.uniform(0.985, 0.999, pairs)
    omega = np.sort(rng.uniform(0.02, 0.6, pairs))  # rad per sample
    A = np.zeros((r, r))
    for j in range(pairs):
        c, s = np.cos(omega[j]), np.sin(omega[j])
        A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = rho[j] * np.array([[c, -s], [s, c]])
    B = rng.standard_normal((r, 1))
    t = np.arange(k)
    # Slow sinusoidal forcing as in the cylinder experiment, plus a random part so the input
    # is persistently exciting.
    U = (np.sin(0.0125 * t) + 0.5 * rng.standard_normal(k))[None, :]
    L = np.zeros((r, k + 1))
    L[:, 0] = rng.standard_normal(r)
    for i in range(k):
        L[:, i + 1] = A @ L[:, i] + B[:, 0] * U[0, i]
    Q, _ = np.linalg.qr(rng.standard_normal((n, r)))
    X = Q @ L
    scale = noise * np.sqrt(np.mean(L**2) * r / n)  # noise relative to the typical entry
    rows = max(1, (64 << 20) // (8 * (k + 1)))  # add the noise in ~64 MB slabs
    for i in range(0, n, rows):
        X[i:i + rows] += scale * rng.standard_normal((min(rows, n - i), k + 1))
    return X, U, np.linalg.eigvals(A)


def eig_error(A_est: np.ndarray, true_eigs: np.ndarray) -> float:
    """Largest distance from a true latent eigenvalue to the nearest identified one."""
    est = np.linalg.eigvals(A_est)
    return float(np.max(np.min(np.abs(true_eigs[:, None] - est[None, :]), axis=1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=51200)
    ap.add_argument("--k", type=int, default=1000)
    ap.add_argument("--pairs", type=int, default=20, help="latent oscillating mode pairs")
    ap.add_argument("--noise", type=float, default=0.05, help="noise / typical entry")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--repeats", type=int, default=None, help="dmdc repeats (default 5)")
    ap.add_argument("--svd-repeats", type=int, default=None, help="SVD repeats (default 3)")
    ap.add_argument("--no-svds", action="store_true", help="skip scipy.sparse.linalg.svds")
    args = ap.parse_args()
    repeats = args.repeats or (2 if args.quick else 5)
    svd_repeats = args.svd_repeats or (1 if args.quick else 3)
    t_start = time.perf_counter()
    out = {"bench": "dmdc", "machine": machine(), "n": args.n, "k": args.k, "m": 1,
           "latent_dim": 2 * args.pairs, "noise_rel": args.noise}

    log(f"generating n={args.n}, k={args.k} ...")
    t0 = time.perf_counter()
    X, U, true_eigs = synthetic(args.n, args.k, args.pairs, args.noise, seed=0)
    out["generate_s"] = time.perf_counter() - t0
    out["X_MB"] = X.nbytes / 2**20

    r_fixed = 2 * args.pairs
    runs = {
        "energy_0.9": dict(energy=0.9),
        f"fixed_r{r_fixed}": dict(r=r_fixed, p=r_fixed + 1),
    }
    out["dmdc"] = {}
    for label, kw in runs.items():
        log(f"dmdc {label} ...")
        times, model = timed(lambda: dmdc(X, U, **kw), repeats)
        out["dmdc"][label] = {
            **summary(times), "kwargs": kw, "p": model.p, "r": model.r,
            "energy_z": model.energy_z, "energy_x": model.energy_x,
            "max_latent_eig_error": eig_error(model.A, true_eigs) if model.r >= r_fixed else None,
        }
        log(f"  median {np.median(times):.2f} s, min {min(times):.2f} s, p={model.p}, r={model.r}")

    # Baselines on the same Z; building Z is not timed.
    Z = np.vstack([X[:, :-1], U])
    log("numpy.linalg.svd(Z, full_matrices=False) ...")
    times, (Us, s, Vt) = timed(lambda: np.linalg.svd(Z, full_matrices=False), svd_repeats,
                               warmup=0)
    out["numpy_svd"] = summary(times)
    log(f"  median {np.median(times):.2f} s")
    del Us, Vt
    p_fixed = out["dmdc"][f"fixed_r{r_fixed}"]["p"]
    if not args.no_svds:
        log(f"scipy.sparse.linalg.svds(Z, k={p_fixed}) ...")
        times, (_, s_arp, _) = timed(
            lambda: spla.svds(Z, k=p_fixed, random_state=0), svd_repeats, warmup=0)
        out["scipy_svds"] = {**summary(times), "k": p_fixed,
                             "max_rel_sv_error": float(np.max(np.abs(
                                 np.sort(s_arp)[::-1] - s[:p_fixed]) / s[:p_fixed]))}
        log(f"  median {np.median(times):.2f} s")

    ratios = {}
    for label, r in out["dmdc"].items():
        ratios[f"numpy_svd_over_dmdc_{label}"] = out["numpy_svd"]["median_s"] / r["median_s"]
        if "scipy_svds" in out:
            ratios[f"scipy_svds_over_dmdc_{label}"] = out["scipy_svds"]["median_s"] / r["median_s"]
    out["speedup_median"] = ratios
    out["total_s"] = time.perf_counter() - t_start
    emit(out)


if __name__ == "__main__":
    main()
