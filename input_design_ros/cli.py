"""`input-design`: the command line over the same core the ROS nodes use."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from .config import ConfigError, load_params, method_param, plan_settings, session_settings
from .data_io import load_dataset
from .design.planner import METHODS
from .identification import DataError
from .session import IdentificationSession


def _names(text: str | None) -> list[str] | None:
    return [s.strip() for s in text.split(",") if s.strip()] if text else None


def _matrix(M: np.ndarray, rows: list[str], cols: list[str]) -> str:
    width = max(10, *(len(c) + 1 for c in cols))
    head = " " * 10 + "".join(f"{c:>{width}}" for c in cols)
    lines = [head] + [f"{r:<10}" + "".join(f"{v:>{width}.4g}" for v in row) for r, row in zip(rows, M)]
    return "\n".join(lines)


def _session(data, params: dict, center: str | None = None) -> IdentificationSession:
    """The one session over a data set: scaling from all of it, the file's parameters."""
    params = dict(params)
    params.update(state_names=data.state_names, control_names=data.control_names,
                  dt=data.dt if data.dt is not None else params.get("dt") or 1.0)
    if center is not None:
        params["scaling.offset"] = center
    return IdentificationSession.from_data(data.X, data.U, session_settings(params), Xnext=data.Xnext)


def cmd_identify(args) -> int:
    data = load_dataset(args.file, _names(args.states), _names(args.controls))
    params = load_params(args.config, node=args.node) if args.config else {}
    est = _session(data, params, args.center).estimate()
    out = est.summary()
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{data.X.shape[0]} states, {data.U.shape[0]} inputs, {est.samples:.0f} samples")
    print("A =\n" + _matrix(est.A, data.state_names, data.state_names))
    print("B =\n" + _matrix(est.B, data.state_names, data.control_names))
    print(f"sigma2 = {est.sigma2:.4g}   tr Gamma = {est.trace_gamma:.4g}   "
          f"tr Cov = {est.trace_cov:.4g}   RMSE = {est.rmse:.4g}  (normalised units)")
    return 0


def cmd_plan(args) -> int:
    data = load_dataset(args.file, _names(args.states), _names(args.controls))
    params = load_params(args.config, node=args.node)
    settings = plan_settings(params, data.state_names, data.control_names, dt=data.dt)
    method = method_param(params, args.method)
    session = _session(data, params)
    est = session.estimate()
    plan = session.plan(method, settings, data.last_state, data.U[:, -1])
    out = plan.to_dict()
    out.update(state_names=data.state_names, control_names=data.control_names,
               dt=settings.dt, current_objective=est.trace_gamma)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"method {plan.method}: {plan.status}{' - ' + plan.message if plan.message else ''}")
    print(f"tr Gamma {est.trace_gamma:.4g} now -> {plan.objective:.4g} predicted after "
          f"{settings.horizon_steps} steps ({plan.iterations} iterations, {plan.solve_time_s:.3f} s)")
    print("planned inputs (first rows):\n" + _matrix(plan.u[:10], [f"t+{i}" for i in range(10)],
                                                     data.control_names))
    return 0


def cmd_example_data(args) -> int:
    from .examples import CONTROL_NAMES, DT, STATE_NAMES, example_data

    X, U, plant = example_data(args.seconds, args.seed)
    np.savez(args.out, X=X, U=U, state_names=np.array(STATE_NAMES),
             control_names=np.array(CONTROL_NAMES), dt=DT, A_true=plant.A, B_true=plant.B)
    print(f"wrote {args.out}: X {X.shape}, U {U.shape}, dt {DT} s (true A, B as A_true, B_true)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="input-design",
        description="Informative input design for DMDc system identification.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def data_args(p):
        p.add_argument("file", help=".npz (arrays X n x (k+1), U m x k) or .csv (one row per sample)")
        p.add_argument("--states", help="CSV: comma-separated state columns")
        p.add_argument("--controls", help="CSV: comma-separated control columns")
        p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("identify", help="least-squares model and covariance from data")
    data_args(p)
    p.add_argument("--center", choices=("none", "mean", "trim", "auto"), default=None,
                   help="identify deviations from: none, each signal's mean (data around a non-zero "
                        "equilibrium), the config's x_trim/u_trim; default: the config's scaling.offset "
                        "(auto: trim when x_trim is known, else none)")
    p.add_argument("--config", help="ROS 2 parameters YAML (names, trim, scaling)")
    p.add_argument("--node", default="identifier", help="node whose parameters to read (default identifier)")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("plan", help="design the next informative inputs from data")
    data_args(p)
    p.add_argument("--config", required=True, help="ROS 2 parameters YAML (see config/)")
    p.add_argument("--method", choices=METHODS, help="planner or baseline (default: config 'method')")
    p.add_argument("--node", default="planner", help="node whose parameters to read (default planner)")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("example-data", help="write the built-in two-mass example data to an NPZ")
    p.add_argument("out", help="output .npz path")
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_example_data)

    from . import commands_experiment  # the experiment and demo commands live with their code

    commands_experiment.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        with warnings.catch_warnings():
            if not getattr(args, "verbose", False):
                warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except (DataError, ConfigError, ValueError) as exc:
        print(f"input-design: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("input-design: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
