#!/usr/bin/env python3
"""The multisine an engineer would fly instead: shrunk until it stops hurting sigma^2.

The baselines do not know the model, so they cannot keep to the envelope the planners keep
to (``x_envelope``); the fair comparison is a multisine whose amplitude was chosen *in
hindsight*.  For runs 0..N-1 of a scenario (the same seeds, initial flights and scoring as
``input-design experiment``), fly the scenario's multisine with every share of its amplitude
and print the paper's objective (tr Cov with sigma^2 re-estimated) per run and share.

    tools/shrunk_multisine.py SCENARIO [--runs 30] [--shares 1,0.75,0.5,0.35,0.25]

Prints one JSON object: {"shares": [...], "runs": [{"seed", "objective": {share: value}}],
"median": {share: value}}.  Share 1 reproduces the experiment's multisine row exactly.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import warnings

import numpy as np

from input_design_ros.design.planner import baseline_inputs
from input_design_ros.experiments.scenarios import Scenario, _score
from input_design_ros.loop.epochs import fly, plant_session_settings
from input_design_ros.loop.session import IdentificationSession


def run(scenario_name: str, seed: int, shares: list[float]) -> dict:
    scenario = Scenario.load(scenario_name)
    plant = scenario.make_plant(seed)
    truth = plant.truth()
    settings = dataclasses.replace(scenario.settings(plant), seed=seed)
    session_settings = plant_session_settings(plant)
    X0, U0 = scenario.fly_initial(plant, seed)
    session = IdentificationSession.from_data(X0, U0, session_settings)
    sigma2 = session.estimate().sigma2
    u_last = U0[:, -1]
    u = baseline_inputs("multisine", settings, u_last, plant.u_trim.size, seed)  # (H, m)
    out = {}
    for share in shares:
        # about the last input, so the first step's slew from it shrinks with the rest
        u_share = u_last[None, :] + share * (u - u_last[None, :])
        X0, U0 = scenario.fly_initial(plant, seed)
        Xp, Up = fly(plant, u_share)
        score = _score(np.hstack([X0, Xp]), np.hstack([U0, Up]), session_settings, session.scaling, truth, sigma2)
        out[f"{share:g}"] = score["objective"]
    return {"seed": seed, "objective": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0, help="run r uses seed + r, as the experiment")
    ap.add_argument("--shares", default="1,0.75,0.5,0.35,0.25")
    args = ap.parse_args()
    shares = [float(s) for s in args.shares.split(",")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        runs = [run(args.scenario, args.seed + r, shares) for r in range(args.runs)]
    median = {k: statistics.median(r["objective"][k] for r in runs) for k in runs[0]["objective"]}
    print(json.dumps({"scenario": args.scenario, "shares": shares, "runs": runs, "median": median}))


if __name__ == "__main__":
    main()
