#!/usr/bin/env python3
"""Why a plan's flown data raises sigma^2: one-step residuals on a flown plan segment.

For a scenario (default the F-16), fly the initial data, identify, plan with each method, fly
the plan at its full amplitude and scaled down, and print per state the standard deviation of
the one-step residual on the plan segment divided by the initial data's (the issue's "within 2x
the initial sigma" figure), for

- the identified model, and the simulator's own linearisation (the truth): if both are large,
  no identification can fix it;
- refits with a candidate hidden variable as an extra regressor (the command one step earlier,
  the engine's spool state, the surface positions) and with every quadratic product of the
  states: a hidden state shows as a residual that the candidate removes; a nonlinearity as
  a residual that grows with the square of the amplitude and that the products remove.

    tools/residuals.py [SCENARIO] [--methods sdp,multisine] [--seed 0] [--json]

Prints a table, or one JSON object with every figure.  Takes ~10 s per method for the F-16.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import warnings

import numpy as np

from input_design_ros.experiments.scenarios import Scenario
from input_design_ros.loop.epochs import plant_session_settings
from input_design_ros.loop.session import IdentificationSession
from input_design_ros.plants.jsbsim_truth import TruthError

AMPLITUDES = (1.0, 0.5, 0.25)
# JSBSim properties that would be states of a "state-complete" F-16 if the linear model missed them.
CANDIDATES = {
    "engine_n2": "propulsion/engine/n2",
    "elevator_pos": "fcs/elevator-pos-norm",
    "aileron_pos": "fcs/left-aileron-pos-norm",
    "rudder_pos": "fcs/rudder-pos-norm",
}


def _fly(plant, scenario, seed, u_seq):
    """Initial data, then u_seq (H, m) open loop; X (n, k+1), U (m, k), candidates (c, k), k0."""
    plant.reset(seed)
    X0, U0 = scenario.fly_initial(plant, seed)
    fdm = getattr(plant, "fdm", None)
    xs, us, hs = [], [], []
    for u in u_seq:
        hs.append([fdm[p] for p in CANDIDATES.values()] if fdm is not None else [])
        xs.append(plant.step(u))
        us.append(plant.last_u)
    X = np.hstack([X0, np.array(xs).T])
    U = np.hstack([U0, np.array(us).T])
    H = np.zeros((len(hs[0]), U.shape[1]))
    H[:, U0.shape[1]:] = np.array(hs).T - np.array(hs[0])[:, None]
    return X, U, H, U0.shape[1]


def _residual_std(Xs, Us, k0, extra=None):
    """Refit x' on [x; u; extra] over all samples; residual std (n,) on the initial data and on the plan."""
    Z = np.vstack([Xs[:, :-1], Us] + ([extra] if extra is not None else []))
    Y = Xs[:, 1:]
    theta = np.linalg.lstsq(Z.T, Y.T, rcond=None)[0].T
    R = Y - theta @ Z
    return R[:, :k0].std(axis=1), R[:, k0:].std(axis=1)


def measure(scenario_name: str, methods: list[str], seed: int) -> dict:
    scenario = Scenario.load(scenario_name)
    plant = scenario.make_plant(seed)
    settings = dataclasses.replace(scenario.settings(plant), seed=seed)
    X0, U0 = scenario.fly_initial(plant, seed)
    session = IdentificationSession.from_data(X0, U0, plant_session_settings(plant, scenario.params))
    est, sc = session.estimate(), session.scaling
    try:  # a state FGLinearization does not know (the paper's pn, pe, N2) leaves no truth
        A_true, B_true = plant.truth() if hasattr(plant, "truth") else (None, None)
    except TruthError:
        A_true, B_true = None, None
    x_trim = np.asarray(plant.x_trim, float)[:, None]
    k_init = U0.shape[1]

    def fixed_model(Xs, Us, A, B):
        return Xs[:, 1:] - A @ Xs[:, :-1] - B @ Us

    sigma_init = fixed_model(sc.x(X0), sc.u(U0), est.fit.A, est.fit.B).std(axis=1)
    out = {"scenario": scenario_name, "seed": seed, "states": list(plant.state_names),
           "initial_sigma_normalised": sigma_init.tolist(), "methods": {}}
    for method in methods:
        plan = session.plan(method, settings, X0[:, -1], U0[:, -1])
        rows = {}
        for a in AMPLITUDES:
            X, U, H, k0 = _fly(plant, scenario, seed, a * plan.u)
            Xs, Us = sc.x(X[:, k_init:]), sc.u(U[:, k_init:])
            row = {"identified": (fixed_model(Xs, Us, est.fit.A, est.fit.B).std(axis=1) / sigma_init).tolist()}
            if A_true is not None:
                D = X[:, k_init:] - x_trim
                R = D[:, 1:] - A_true @ D[:, :-1] - B_true @ U[:, k_init:]
                row["simulator_linearisation"] = ((R / sc.x_scale[:, None]).std(axis=1) / sigma_init).tolist()
            row["max_state_excursion"] = np.abs(X[:, k_init:] - X[:, k_init:k_init + 1]).max(axis=1).tolist()
            rows[f"x{a:g}"] = row
        X, U, H, k0 = _fly(plant, scenario, seed, plan.u)
        Xs, Us = sc.x(X), sc.u(U)
        extras = {"none": None, "command_one_step_earlier": sc.u(np.hstack([U[:, :1], U[:, :-1]]))}
        for j, name in enumerate(list(CANDIDATES)[:H.shape[0]]):
            extras[name] = (H[j] / (np.abs(H[j]).max() or 1.0))[None, :]
        n = Xs.shape[0]
        extras["quadratic_state_products"] = np.array([Xs[i, :-1] * Xs[j, :-1] for i in range(n) for j in range(i, n)])
        base_initial, _ = _residual_std(Xs, Us, k0)
        refits = {}
        for name, extra in extras.items():
            initial, plan_seg = _residual_std(Xs, Us, k0, extra)
            # both against the plain refit's initial sigma, so a candidate that explains the
            # initial data shows as a smaller "initial", not as a larger plan ratio
            refits[name] = {"plan": (plan_seg / base_initial).tolist(), "initial": (initial / base_initial).tolist()}
        out["methods"][method] = {"amplitude": rows, "refit_with": refits}
    return out


def _print(result: dict) -> None:
    names = result["states"]
    head = " ".join(f"{n:>7s}" for n in names)
    print(f"{result['scenario']}, seed {result['seed']}: plan-segment residual std / initial sigma, per state")
    for method, r in result["methods"].items():
        print(f"\n{method:38s} {head}")
        for amp, row in r["amplitude"].items():
            for what in ("identified", "simulator_linearisation"):
                if what in row:
                    print(f"  {amp:>5s} amplitude, {what:24s}", " ".join(f"{v:7.2f}" for v in row[what]))
        print("  refit on initial + plan with an extra regressor: plan residual (initial residual)"
              " / plain initial sigma")
        for what, v in r["refit_with"].items():
            print(f"  + {what:34s}", " ".join(f"{x:7.2f}" for x in v["plan"]))
            print(f"  {'':36s}", " ".join(f"({x:5.2f})" for x in v["initial"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?", default="f16")
    ap.add_argument("--methods", default="sdp,multisine")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = measure(args.scenario, args.methods.split(","), args.seed)
    if args.json:
        print(json.dumps(result))
    else:
        _print(result)


if __name__ == "__main__":
    main()
