"""`input-design experiment` and `input-design demo`: the CLI side of :mod:`experiments`."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from . import report
from .experiments import SCENARIOS, Scenario, execute

DEFAULT_METHODS = "sdp,lp,auto,multisine,random,prbs"


def add_commands(sub) -> None:
    p = sub.add_parser("experiment", help="the paper's comparison on a simulated plant",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help=f"{' | '.join(SCENARIOS)} or a scenario YAML")
    p.add_argument("--runs", type=int, default=None, help="independent runs (default 100; 3 with --smoke)")
    p.add_argument("--methods", default=DEFAULT_METHODS, help="comma-separated planners and baselines")
    p.add_argument("--seed", type=int, default=0, help="run r uses seed + r")
    p.add_argument("--out", help="output folder (default results/<scenario>[-epochs])")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--epochs", type=int, default=0, help="Algorithm 1 epochs per method (0: one plan)")
    p.add_argument("--smoke", action="store_true", help="3 runs: a one-minute check")
    p.add_argument("--reference", default="multisine", help="epochs mode: baseline whose final RMSE is the target")
    p.add_argument("--no-figures", action="store_true")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("demo", help="the main job: Cessna 172 epochs, planners against multisine")
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", default="results/demo")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_demo)


def cmd_experiment(args) -> int:
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    runs = args.runs if args.runs is not None else (3 if args.smoke else 100)
    if runs < 1:
        raise ValueError("--runs must be at least 1")
    scenario = Scenario.load(args.scenario)
    out = Path(args.out or f"results/{scenario.name}{'-epochs' if args.epochs else ''}")
    out.mkdir(parents=True, exist_ok=True)
    rows, wall = execute(args.scenario, runs, methods, args.seed, max(1, args.jobs), args.epochs)
    plant_info = _plant_info(scenario, args.seed)
    summary = {"aircraft": scenario.name, "runs": runs, "mode": "epochs" if args.epochs else "single",
               "wall_time_s": wall, "jobs": args.jobs, "seed": args.seed, "out": str(out), **plant_info}
    report.write_rows(rows, out / "runs.csv")
    report.write_json(rows, out / "runs.json")
    if args.epochs:
        s = report.summarise_epochs(rows, methods, args.reference if args.reference in methods else None)
        summary.update(s)
        table = report.table_epochs(s)
        if not args.no_figures:
            report.figures_epochs(s, out)
    else:
        s = report.summarise_single(rows, methods)
        summary.update(s)
        table = report.table_single(s, plant_info["controls"])
        if not args.no_figures:
            report.figures_single(rows, methods, plant_info["controls"], plant_info["dt"], out)
    (out / "summary.md").write_text(
        f"# {scenario.name}: {runs} runs, {summary['mode']} mode, seed {args.seed}, "
        f"{wall:.0f} s wall on {args.jobs} jobs\n\n{table}\n")
    report.write_json(summary, out / "summary.json")
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        print(table)
        print(f"\n{runs} runs in {wall:.1f} s; rows, summary and figures in {out}/", file=sys.stderr)
    return 0


def _plant_info(scenario: Scenario, seed: int) -> dict:
    plant = scenario.make_plant(seed)
    return {"states": list(plant.state_names), "controls": list(plant.control_names), "dt": plant.dt}


def cmd_demo(args) -> int:
    ns = argparse.Namespace(
        scenario="c172", runs=args.runs, methods="auto,sdp,lp,multisine", seed=0, out=args.out,
        json=args.json, jobs=args.jobs, epochs=args.epochs, smoke=False, reference="multisine",
        no_figures=False,
    )
    return cmd_experiment(ns)
