"""The cylinder plant and its reduced-space plans, at the paper's 320 x 160 grid, one run.

- ``solver``: convective time units per second of the plant (``CylinderPlant.step`` under the
  paper's forcing: the lbmpy kernels plus the per-sample wall update and vorticity), against
  the bare lbmpy time loop for the same lattice steps (the baseline: the ratio is what the
  plant adds), and the lattice updates per second (MLUPS).
- ``strouhal``: the unforced wake's shedding frequency as St = f D / U (a known statistic:
  ~0.19-0.2 at Re_D = 200 unconfined, higher with this channel's 25 % blockage).
- ``plan``: after ``--initial`` convective units of the paper's forcing, DMDc (energy 0.9) and
  one ``plan_inputs`` call per method over the config's horizon (500 steps = 50 units) in
  reduced coordinates, each repeated; the ratio to flying that horizon in the solver.

The spin-up is read from ``--cache`` (computed and stored there on the first run, ~2 min).

Usage:  .venv/bin/python bench/bench_cylinder.py [--grid 320x160] [--cache runs/.cache] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
import numpy as np  # noqa: E402

from input_design_ros.config import plan_settings  # noqa: E402
from input_design_ros.experiments.cylinder import ENERGY, paper_forcing  # noqa: E402
from input_design_ros.experiments.scenarios import Scenario  # noqa: E402
from input_design_ros.identification.dmdc import dmdc  # noqa: E402
from input_design_ros.loop.epochs import fly  # noqa: E402
from input_design_ros.loop.session import IdentificationSession, SessionSettings  # noqa: E402


def strouhal(plant, units: float) -> dict:
    """Shedding frequency of the unforced wake from the spun-up flow: the spectral peak (Hann
    window) of the vorticity 4 radii behind the cylinder on the centre line."""
    plant.reset()
    rows = plant.field_shape[0]
    col = int(plant.center[0] + 4 * plant.radius)
    p = np.array([plant.step([0.0]).reshape(plant.field_shape)[rows // 2, col]
                  for _ in range(int(round(units / plant.dt)))])
    spectrum = np.abs(np.fft.rfft((p - p.mean()) * np.hanning(p.size)))
    freqs = np.fft.rfftfreq(p.size, plant.dt)  # per L / U
    f = float(freqs[1 + np.argmax(spectrum[1:])])
    d_over_l = 2.0 * plant.radius / plant.L
    return {"units": units, "frequency_per_L_over_U": f, "resolution_St": float(freqs[1] * d_over_l),
            "St_diameter": f * d_over_l, "reynolds_diameter": plant.reynolds * d_over_l}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", default="320x160")
    ap.add_argument("--cache", default="runs/.cache")
    ap.add_argument("--units", type=float, default=10.0, help="convective units timed for throughput")
    ap.add_argument("--initial", type=float, default=50.0, help="convective units of initial data")
    ap.add_argument("--methods", default="sdp,lp,multisine,random")
    ap.add_argument("--shedding-units", type=float, default=80.0, help="unforced units for the Strouhal number")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    t_start = time.perf_counter()
    scenario = Scenario.load("cylinder")
    scenario.params.update({"plant.grid": args.grid, "plant.cache_dir": args.cache})
    out = {"bench": "cylinder", "machine": machine(), "grid": args.grid}
    t0 = time.perf_counter()
    plant = scenario.make_plant(0)
    out["build_s"] = time.perf_counter() - t0
    out["n"] = plant.nx * plant.ny
    out["lattice_steps_per_sample"] = plant.steps_per_sample
    samples = int(round(args.units / plant.dt))
    u = paper_forcing(plant.dt * np.arange(1, samples + 1))[:, None]

    def plant_run():
        plant.reset()
        fly(plant, u)

    def bare_run():
        plant.reset()
        plant._lbm.run(plant.steps_per_sample * samples)

    log(f"solver: {args.units} units, {samples} samples ...")
    t_plant, _ = timed(plant_run, args.repeats)
    t_bare, _ = timed(bare_run, args.repeats)
    cells_steps = out["n"] * plant.steps_per_sample * samples
    out["solver"] = {"units": args.units, "plant": summary(t_plant), "bare_lbmpy": summary(t_bare),
                     "units_per_s": args.units / np.median(t_plant),
                     "mlups_bare": cells_steps / np.median(t_bare) / 1e6,
                     "plant_over_bare": float(np.median(t_plant) / np.median(t_bare))}
    log(f"  {out['solver']['units_per_s']:.2f} units/s, plant/bare {out['solver']['plant_over_bare']:.2f}")

    out["strouhal"] = strouhal(plant, args.shedding_units)
    log(f"  St = f D / U = {out['strouhal']['St_diameter']:.3f}")

    k0 = int(round(args.initial / plant.dt))
    x0 = plant.reset()
    log(f"initial data: {args.initial} units ...")
    Xf, U0 = fly(plant, paper_forcing(plant.dt * np.arange(1, k0 + 1))[:, None])
    X0 = np.hstack([x0[:, None], Xf])
    del Xf
    model = dmdc(X0, U0, energy=ENERGY, solver="randomized")
    Xr = model.project(X0)
    names = tuple(f"mode{i}" for i in range(model.r))
    session = IdentificationSession.from_data(Xr, U0, SessionSettings(names, ("theta",), plant.dt, offset="none",
                                                                      max_kept=0))
    settings = plan_settings(scenario.params, names, plant.control_names, dt=plant.dt)
    H = settings.horizon_steps
    fly_horizon_s = np.median(t_plant) * H / samples
    out["plan"] = {"r": model.r, "horizon_steps": H, "fly_horizon_s": fly_horizon_s, "methods": {}}
    for method in args.methods.split(","):
        log(f"plan {method} ...")
        times, plan = timed(lambda: session.plan(method, settings, Xr[:, -1], U0[:, -1]), args.repeats)  # noqa: B023
        out["plan"]["methods"][method] = {**summary(times), "status": plan.status, "iterations": plan.iterations,
                                          "predicted_trace_gamma": plan.objective,
                                          "plan_over_flying_it": float(np.median(times) / fly_horizon_s)}
        log(f"  median {np.median(times):.2f} s, {plan.status}, {plan.iterations} iterations")
    out["total_s"] = time.perf_counter() - t_start
    emit(out)


if __name__ == "__main__":
    main()
