"""Streaming DMDc at cylinder-wake size: the identifier's per-sample update, its memory over
10^4 samples, and (``--demo``) the fast field demo's real-time factor.

Samples stand in for the wake (n = 51,200 values, one input): ``pairs`` lightly damped latent
oscillators (r = 2 pairs states) driven by the input, lifted by a random orthonormal basis,
with white field noise of ``noise`` times the typical entry (0: exactly low rank, the basis
stops growing at r; > 0: nearly every sample has residual above ``grow_tol`` and grows it, so
it is truncated every GROW_SLACK samples - the worst case).  Each sample goes through
``IdentificationSession.add`` (checks, scaling, the streaming update) of a ``model: dmdc``
session, exactly the identifier's per-sample path; ``estimate()`` (the reduced fit, O(r^3)) is
timed separately.  Baseline, same run: batch :func:`input_design_ros.identification.dmdc.dmdc` of the last
``window`` samples - the refit a batch identifier would need per sample.

Usage:  .venv/bin/python bench/bench_dmdc_online.py [--n 51200] [--samples 2000] [--memory-samples 10000]
            [--quick] [--demo]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import time
import tracemalloc

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import ROOT, emit, log, machine, protect_stdout, summary, timed

protect_stdout()
import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from input_design_ros.identification.dmdc import dmdc  # noqa: E402
from input_design_ros.loop.session import DMDC, IdentificationSession, SessionSettings  # noqa: E402


class LatentField:
    """Samples one at a time: x (n,), u (1,), x' (n,)."""

    def __init__(self, n: int, pairs: int, noise: float, seed: int):
        rng = np.random.default_rng(seed)
        self.rng, self.r = rng, 2 * pairs
        rho = rng.uniform(0.985, 0.999, pairs)
        omega = np.sort(rng.uniform(0.02, 0.6, pairs))
        self.A = np.zeros((self.r, self.r))
        for j in range(pairs):
            c, s = np.cos(omega[j]), np.sin(omega[j])
            self.A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = rho[j] * np.array([[c, -s], [s, c]])
        self.B = rng.standard_normal(self.r)
        self.Q, _ = np.linalg.qr(rng.standard_normal((n, self.r)))
        self.z = rng.standard_normal(self.r)
        self.noise = noise * np.sqrt(self.r / n) * 3.0  # relative to the typical entry
        self.t = 0
        self.x = self._measure()

    def _measure(self) -> np.ndarray:
        x = self.Q @ self.z
        if self.noise:
            x += self.noise * self.rng.standard_normal(x.size)
        return x

    def sample(self):
        u = np.array([np.sin(0.0125 * self.t) + 0.5 * self.rng.standard_normal()])
        self.z = self.A @ self.z + self.B * u[0]
        x, self.x = self.x, self._measure()
        self.t += 1
        return x, u, self.x


def session(n: int, max_rank: int) -> IdentificationSession:
    names = tuple(f"f{i}" for i in range(n))
    return IdentificationSession(SessionSettings(names, ("u0",), 0.1, model=DMDC, min_samples=50,
                                                 dmdc_max_rank=max_rank, dmdc_energy=0.999))


def per_sample(n: int, pairs: int, noise: float, samples: int, window: int, seed: int = 0) -> dict:
    field = LatentField(n, pairs, noise, seed)
    s = session(n, max_rank=max(10, 2 * pairs))
    kept = []
    add_s, est_s = [], []
    blas_one_thread = threadpool_limits(limits=1, user_api="blas")  # as the field nodes run
    for t in range(samples):
        x, u, xn = field.sample()
        if t >= samples - window:
            kept.append((x, u, xn))
        t0 = time.perf_counter()
        s.add(x, u, xn)
        add_s.append(time.perf_counter() - t0)
        if t >= 50 and t % 10 == 0:
            t0 = time.perf_counter()
            s.estimate()
            est_s.append(time.perf_counter() - t0)
    blas_one_thread.restore_original_limits()  # the batch baseline gets every thread
    steady = add_s[100:]  # after the scaling freeze (sample 50) and the basis' first growth
    est = s.estimate()
    # Consecutive snapshots (k + 1 states): dmdc's cheapest form, one Gram product.
    S = np.array([k[0] for k in kept] + [kept[-1][2]]).T
    U = np.array([k[1] for k in kept]).T
    sc = est.scaling
    del kept
    # One call (no warm-up): at n = 51,200 and 500 samples it is seconds, and it is the baseline only.
    times, batch = timed(lambda: dmdc(sc.x(S), sc.u(U), energy=0.999), repeats=1, warmup=0)
    dm = s._stats
    out = {
        "n": n, "latent_r": 2 * pairs, "noise": noise, "samples": samples,
        "update_s": {"median": statistics.median(steady), "p90": float(np.percentile(steady, 90)),
                     "p99": float(np.percentile(steady, 99)), "max": max(steady)},
        "estimate_s": {"median": statistics.median(est_s), "max": max(est_s)},
        "modes": est.reduction.basis.k, "basis_columns_max": dm._cap, "truncations": dm.truncations,
        "energy_kept": est.reduction.energy, "trace_gamma": est.trace_gamma,
        "batch_dmdc_window": window, "batch_dmdc": summary(times), "batch_modes": batch.r,
        "batch_over_update": statistics.median(times) / statistics.median(steady),
        "rate_hz_at_median_update": 1.0 / statistics.median(steady),
    }
    log(f"n {n} r {2 * pairs} noise {noise}: update median {out['update_s']['median'] * 1e3:.2f} ms "
        f"p99 {out['update_s']['p99'] * 1e3:.2f} ms, estimate {out['estimate_s']['median'] * 1e3:.2f} ms, "
        f"{out['modes']} modes; batch dmdc of {window}: {statistics.median(times):.3f} s")
    return out


def memory(n: int, pairs: int, noise: float, samples: int, seed: int = 1) -> dict:
    """Bytes the session holds (tracemalloc: numpy reports its buffers) every 1000 samples."""
    field = LatentField(n, pairs, noise, seed)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    s = session(n, max_rank=max(10, 2 * pairs))
    threadpool_limits(limits=1, user_api="blas")
    held, peak = [], 0
    for t in range(1, samples + 1):
        s.add(*field.sample())
        if t % 1000 == 0:
            s.estimate()
            cur, pk = tracemalloc.get_traced_memory()
            held.append(cur - base)
            peak = max(peak, pk - base)
            log(f"memory after {t} samples: {(cur - base) / 2**20:.1f} MiB")
    tracemalloc.stop()
    field_bytes = n * 8
    return {"n": n, "latent_r": 2 * pairs, "noise": noise, "samples": samples,
            "held_bytes_every_1000": held, "held_mib_first": held[0] / 2**20, "held_mib_last": held[-1] / 2**20,
            "growth_last_over_first": held[-1] / held[0], "peak_mib": peak / 2**20,
            "snapshots_if_kept_mib": samples * 2 * field_bytes / 2**20,
            "note": "held includes the generator's own (n, r) basis and the last sample, ~n (r + 3) * 8 bytes"}


def demo() -> dict:
    """The fast field demo (`input-design demo --plant linear_field --fast --json`), its summary."""
    out_dir = ROOT / "runs" / f"bench_field_{time.strftime('%Y%m%d-%H%M%S')}"
    cmd = [sys.executable, "-m", "input_design_ros.cli", "demo", "--plant", "linear_field", "--fast", "--json",
           "--no-report", "--out", str(out_dir)]
    log("running " + " ".join(cmd))
    # A private DDS domain on this host: another graph on the same domain mixes into the demo.
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 101)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=900, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"error": proc.stderr[-2000:], "returncode": proc.returncode}
    s = json.loads(proc.stdout.strip().splitlines()[-1])
    bag = out_dir / "bag"
    bag_bytes = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    keys = ("epochs", "final_trace_gamma", "final_rmse", "solve_time_median_s", "solve_time_max_s",
            "commands_sent", "commands_outside_limits", "watchdog_takeovers", "samples_rejected", "late_samples",
            "sim_time_s", "wall_time_s", "real_time_factor")
    out = {k: s.get(k) for k in keys}
    first = s["epoch_figures"][0] if s.get("epoch_figures") else {}
    out.update(trace_gamma_first_epoch=first.get("trace_gamma"), command_wall_s=wall, bag_bytes=bag_bytes,
               bag_mib=bag_bytes / 2**20, raw_field_mib=(s["sim_time_s"] / 0.1 + 1) * 51200 * 4 / 2**20,
               out=str(out_dir))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=51200)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--memory-samples", type=int, default=10_000)
    ap.add_argument("--window", type=int, default=500, help="samples of the batch DMDc baseline")
    ap.add_argument("--quick", action="store_true", help="r = 20 only, 600 samples, 3000 for memory")
    ap.add_argument("--demo", action="store_true", help="also run the fast field demo")
    ap.add_argument("--no-memory", action="store_true", help="skip the 10^4-sample memory run")
    a = ap.parse_args()
    if a.quick:
        a.samples, a.memory_samples, a.window = 600, 3000, 300
    cases = [(10, 0.0), (10, 0.01)] if a.quick else [(5, 0.0), (5, 0.01), (10, 0.0), (10, 0.01), (15, 0.0),
                                                      (15, 0.01)]
    result = {"machine": machine(), "per_sample": [per_sample(a.n, p, nz, a.samples, a.window) for p, nz in cases]}
    if not a.no_memory:
        result["memory"] = memory(a.n, 10, 0.01, a.memory_samples)
    if a.demo:
        result["demo"] = demo()
    emit(result)


if __name__ == "__main__":
    main()
