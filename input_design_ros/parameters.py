"""The one table of parameters: name, kind, default, range, description and the nodes that read it.

Every default is written here once.  The CLI validates a ``--config`` file against this table
(:mod:`input_design_ros.config`), and every node declares its parameters from it
(``ParameterDescriptor`` with the description, the range and ``read_only``), so ``ros2 param
describe`` and docs/parameters.md say the same thing as the code.  A params file may carry
keys for several nodes in one ``/**:`` section; a key no node knows is an error with the
nearest known name.  The settings objects built in code (``PlanSettings``, ``SessionSettings``,
``CommandGate``) take their defaults from here too, and the defaults that are derived from other
values (the real-time deadline, the CCP iteration caps, the watchdog) are named constants beside
the table, which the rows' descriptions quote.  No imports from the package: every layer may
read it.
"""

from __future__ import annotations

import difflib
import logging
import os
import site
import sys
import sysconfig
from collections.abc import MutableMapping
from dataclasses import dataclass
from pathlib import Path

PLANNER = "planner"
IDENTIFIER = "identifier"
BRIDGE = "sim_bridge"
RECORDER = "recorder"
REPLAY = "replay"
EXPERIMENT = "experiment"  # the batch experiments' scenario keys
NODES = (BRIDGE, IDENTIFIER, PLANNER, RECORDER, REPLAY)

# Groups of readers, so each row names who reads it once.
_SIGNALS = (IDENTIFIER, PLANNER, EXPERIMENT)
_PLAN = (PLANNER, EXPERIMENT)
_LIMITS = (PLANNER, BRIDGE, EXPERIMENT)

DOUBLE, INTEGER, BOOL, STRING = "double", "integer", "bool", "string"
DOUBLES, STRINGS = "double[]", "string[]"  # a double[] also takes one number for every signal


@dataclass(frozen=True)
class Param:
    """One parameter.  ``default`` None: no default (required, or derived as the text says)."""

    name: str
    kind: str
    default: object
    description: str
    nodes: tuple[str, ...]
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = True  # what a node reads once at start; the few it follows live say so


def _p(name, kind, default, description, nodes, **kw) -> Param:
    return Param(name, kind, default, description, tuple(nodes), **kw)


# Defaults derived from other values, for rows whose default is None or 0 (the row's text says
# so, from these numbers; the code reads these names).
# ccp_max_iters unset; lp_priced: the LP with validity_model's sigma^2 (design/ccp.py), which
# line-searches every step and so may take more of them than the paper's 3
CCP_MAX_ITERS = {"sdp": 10, "lp": 3, "lp_priced": 10, "fw": 30, "dopt": 30}
DEADLINE_SHARE = 0.8  # deadline_s unset, planner node in real time: this share of an epoch (H dt)
WATCHDOG_SAMPLES = 2  # watchdog_s 0: commands older than this many samples


PARAMETERS: tuple[Param, ...] = (
    # -- what the vehicle is (the bridge publishes these on aircraft/plant_info; a YAML value wins)
    _p("state_names", STRINGS, None, "states to identify, by JointState name (default: the plant's)",
       _SIGNALS),
    _p("control_names", STRINGS, None, "inputs to identify and command, by name (default: the plant's)",
       _SIGNALS),
    _p("dt", DOUBLE, None, "sample period [s] of the design-rate grid (default: the plant's)",
       _SIGNALS + (BRIDGE,), minimum=1e-6, maximum=3600.0),
    _p("x_trim", DOUBLES, None, "operating point per state, data units (default: the plant's trim)",
       _SIGNALS),
    _p("u_trim", DOUBLES, None, "operating point per input, data units (default: the plant's, else 0)",
       _SIGNALS),
    _p("u_min", DOUBLES, None, "lowest command per input, data units (default: the plant's limit)", _LIMITS),
    _p("u_max", DOUBLES, None, "highest command per input, data units (default: the plant's limit)", _LIMITS),
    _p("u_bounds", STRING, "absolute", "u_min/u_max are absolute, or relative_to_trim (u_trim added)",
       _LIMITS, choices=("absolute", "relative_to_trim")),
    _p("delta_max", DOUBLES, None, "slew limit per step and input, data units; 0 holds that input "
       "(default: derived from f_max_hz)", _LIMITS),
    _p("f_max_hz", DOUBLE, None, "highest excitation frequency [Hz]: the multisine band's top and, "
       "without delta_max, the slew limit (mean step of a full-amplitude sine)", _LIMITS, minimum=1e-9),
    _p("f_min_hz", DOUBLE, None, "lowest excitation frequency [Hz]: the multisine's and the chirps' band "
       "bottom; the multi-steps are sized to the band's centre (default 1 / horizon)", _PLAN, minimum=0.0),
    # -- identification (identifier, planner, the CLI and the bag path share one session)
    _p("scaling.offset", STRING, "auto", "identify deviations from: trim (x_trim/u_trim), mean (of the first "
       "min_samples), min (each signal's smallest: min-max scaled to [0, 1], the reference's), none; auto = trim "
       "when x_trim is known, else none", _SIGNALS, choices=("auto", "trim", "mean", "min", "none")),
    _p("min_samples", INTEGER, 50, "pairs collected before the first fit; the scaling is frozen from them",
       (IDENTIFIER, PLANNER), minimum=1),
    _p("forgetting", DOUBLE, 1.0, "exponential forgetting per sample (1 = none)", (IDENTIFIER, PLANNER),
       minimum=1e-6, maximum=1.0),
    _p("pairing.tolerance", DOUBLE, 0.25, "stamps within this fraction of dt are on the same grid point",
       (IDENTIFIER, PLANNER), minimum=0.01, maximum=0.49),
    _p("pairing.max_pending", INTEGER, 10, "samples kept waiting for their input before they are dropped",
       (IDENTIFIER, PLANNER), minimum=1, maximum=10000),
    _p("max_future_s", DOUBLE, 0.5, "messages stamped further ahead of this node's clock are rejected [s]",
       (IDENTIFIER, PLANNER, BRIDGE), minimum=0.0),
    _p("stale_after_s", DOUBLE, 1.0, "no state for this long (wall clock) = the vehicle is silent [s]",
       (IDENTIFIER, PLANNER), minimum=0.01),
    _p("model_period_s", DOUBLE, 0.0, "publish input_design/model at most this often, in stamp time "
       "(0: after every sample) [s]", (IDENTIFIER,), minimum=0.0, read_only=False),
    _p("save_dir", STRING, ".", "folder for identifier/save NPZ files", (IDENTIFIER,), read_only=False),
    _p("max_kept_samples", INTEGER, 1_000_000, "paired samples kept for identifier/save (oldest dropped)",
       (IDENTIFIER,), minimum=0),
    _p("model", STRING, "auto", "least_squares: the full [A B] (small states); dmdc: streaming DMDc in a "
       "POD basis updated per sample (fields); auto: dmdc above 1000 states", (IDENTIFIER, PLANNER),
       choices=("auto", "least_squares", "dmdc")),
    _p("dmdc.energy", DOUBLE, 0.999, "dmdc: share of the states' energy the reduced model keeps",
       (IDENTIFIER, PLANNER), minimum=1e-6, maximum=1.0),
    _p("dmdc.max_rank", INTEGER, 30, "dmdc: most reduced modes", (IDENTIFIER, PLANNER), minimum=1, maximum=1000),
    _p("dmdc.grow_tol", DOUBLE, 1e-3, "dmdc: a state grows the basis when its residual outside it exceeds "
       "this share of its norm", (IDENTIFIER, PLANNER), minimum=1e-7, maximum=1.0),
    _p("dmdc.solver", STRING, "randomized", "batch DMDc of a whole flight (experiment cylinder): randomized "
       "range finder while the kept ranks are small (exact once its sketch passes k / 2 columns), or gram: "
       "always the exact method of snapshots", (EXPERIMENT,), choices=("randomized", "gram")),
    _p("state_message", STRING, "auto", "the state arrives as joint_state (aircraft/state, named) or, for "
       "a field, image (aircraft/field, 32FC1) or multiarray (aircraft/field_array, Float32MultiArray, "
       "stamped on arrival); auto: image when the vehicle reports a field_shape", (IDENTIFIER, PLANNER),
       choices=("auto", "joint_state", "image", "multiarray")),
    # -- the design problem
    _p("method", STRING, "auto", "planner or baseline", _PLAN,
       choices=("sdp", "lp", "fw", "dopt", "auto", "multisine", "random", "prbs", "chirp", "chirp_log", "3-2-1-1",
                "doublet"), read_only=False),
    _p("horizon_steps", INTEGER, None, "plan length H = one epoch [samples]", _PLAN, minimum=2,
       maximum=100_000),
    _p("x_min", DOUBLES, None, "state lower bounds, data units (.inf = none)", _PLAN),
    _p("x_max", DOUBLES, None, "state upper bounds, data units (.inf = none)", _PLAN),
    _p("x_bounds", STRING, "absolute", "x_min/x_max absolute, relative_to_trim (x_trim added) or "
       "relative_to_last (the plan's first state added)", _PLAN,
       choices=("absolute", "relative_to_trim", "relative_to_last")),
    _p("u_amplitude", DOUBLES, None, "each plan's inputs within +-this of the last applied input (narrowed to "
       "stay symmetric inside u_min/u_max; slew scaled with it), data units; unset = u_min/u_max only", _PLAN),
    _p("x_envelope", DOUBLE, 0.0, "> 0: state bounds also within the range of the states the model was fitted "
       "on, scaled about its centre by this factor (1 = that range); 0 = off", _PLAN, minimum=0.0),
    _p("validity_model", STRING, "off", "quadratic: regress the squared one-step residual on z^2 and z^4 "
       "of every scaled regressor (z the deviation of [x; u]) over the data so far, predict the sigma^2 a "
       "plan will leave, and blend each planner's plan with the quietest feasible plan (one LP) by the "
       "validity_amplitudes value (all inputs, then each input) with the smallest predicted sigma^2 tr W^-1; "
       "off: plan with the identified sigma^2",
       _PLAN, choices=("off", "quadratic")),
    _p("validity_amplitudes", DOUBLES, [1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.0], "validity_model: the "
       "amplitudes tried (1 = the plan as optimised, 0 = the quietest feasible plan; 1 is always tried)", _PLAN),
    _p("validity_buildup", DOUBLE, 0.0, "validity_model: > 0 tries only amplitudes whose predicted states stay "
       "within this many times the furthest excursion from trim seen so far (the quiet plan always); 0 = off",
       _PLAN, minimum=0.0),
    _p("validity_significance", DOUBLE, 0.0, "validity_model: > 0 counts the residual's growth only when its "
       "terms are jointly significant at this level (0.003: 3 sigma; keeps a near-linear plant's plans whole, "
       "but on the C172 loses most of the gain); 0 = as estimated", _PLAN, minimum=0.0, maximum=1.0),
    _p("validity_delta_max", DOUBLES, None, "the planners' own slew limit per step and input, data units, "
       "within delta_max: the rate where the model holds (a field driven by the input's rate, e.g. the "
       "cylinder wake); the baselines keep delta_max; unset = delta_max", _PLAN),
    _p("beta", DOUBLE, 1.96, "state bounds tightened by beta x predicted state std", _PLAN, minimum=0.0),
    _p("trim_return", STRINGS, [], "states that must end each plan near x_trim", _PLAN),
    _p("trim_return_tol", DOUBLES, [0.0], "tolerance per trim_return state, data units", _PLAN),
    _p("terminal_input_hold", BOOL, False, "last planned input equals the one before", _PLAN),
    _p("ccp_max_iters", INTEGER, None, f"CCP iterations (default {CCP_MAX_ITERS['sdp']} sdp, {CCP_MAX_ITERS['lp']} lp, "
       f"{CCP_MAX_ITERS['fw']} fw/dopt; {CCP_MAX_ITERS['lp_priced']} lp with validity_model)", _PLAN, minimum=1),
    _p("ccp_tol", DOUBLE, 1e-3, "stop when the objective improves by less than this share", _PLAN, minimum=0.0),
    _p("sdp_init", STRING, "fw", "SDP start: fw (Frank-Wolfe first), best (of the starts), sinusoid "
       "(the reference's)", _PLAN, choices=("fw", "best", "sinusoid")),
    _p("starts", STRINGS, ["prbs", "random"], "cheap feasible signals every planner may start from", _PLAN),
    _p("standard_inputs.multi", STRING, "sequence", "chirp, chirp_log, 3-2-1-1, doublet with several inputs: sequence "
       "(the field's one axis at a time: input j flies in the j-th of m equal slots of the horizon, the others "
       "hold the box centre) or bands (chirps only, all inputs at once over the horizon, input j sweeping the "
       "j-th log-spaced sub-band of [f_min_hz, f_max_hz]; the 3-2-1-1 and doublet always sequence)", _PLAN,
       choices=("sequence", "bands")),
    _p("standard_inputs.fade", DOUBLE, 0.1, "chirp, chirp_log: share of each sweep over which its amplitude fades "
       "in, and again out (raised cosine, as ArduPilot's SystemID chirp)", _PLAN, minimum=0.0, maximum=0.5),
    _p("sdp_solver", STRING, "ipm", "SDP steps: ipm (structure-exploiting interior point) or clarabel "
       "(generic SDP, the reference)", _PLAN, choices=("ipm", "clarabel")),
    _p("deadline_s", DOUBLE, None, "each plan returns within this long with its best feasible iterate "
       f"(default: the planner node uses {DEADLINE_SHARE * 100:g} % of an epoch in real time, none in lockstep "
       "or batch) [s]",
       _PLAN, minimum=0.0),
    _p("seed", INTEGER, 0, "seed of every random choice (plans, baselines, plant noise)",
       _PLAN + (BRIDGE,), minimum=0),
    # -- the planner node's epochs
    _p("enabled", BOOL, True, "excite at start (service planner/enable switches it)", (PLANNER,), read_only=False),
    _p("max_hold_s", DOUBLE, 0.0, "hold a safe input at most this long for a late plan, then release to "
       "the vehicle's controller (0: one epoch) [s]", (PLANNER,), minimum=0.0),
    # -- flying it over a vehicle (docs/flight-test.md): the envelope, the modes, aborts and stops
    _p("excitation", STRING, "replace", "replace: the planner's command is the vehicle's input (the paper's open "
       "loop); additive: the vehicle's own controller keeps flying and adds the planner's perturbation to its "
       "output, the limits applying to the sum", _LIMITS, choices=("replace", "additive")),
    _p("feedback_gain", DOUBLES, None, "additive: the vehicle controller's gain K (m x n, row-major), "
       "u = u_trim - K (x - x_trim) in data units (default: the vehicle's plant_info feedback_gain)",
       (PLANNER, EXPERIMENT)),
    _p("additive_share", DOUBLE, 0.5, "additive: the plan's total inputs stay within this share of the box "
       "about its centre; the rest of the authority is left to the vehicle's controller", (PLANNER, EXPERIMENT),
       minimum=0.01, maximum=1.0),
    _p("envelope.x_min", DOUBLES, None, "measured-state envelope, lower limit per state, data units "
       "(.inf = none; unset = no envelope)", _LIMITS),
    _p("envelope.x_max", DOUBLES, None, "measured-state envelope, upper limit per state, data units "
       "(.inf = none)", _LIMITS),
    _p("envelope.bounds", STRING, "relative_to_trim", "envelope.x_min/x_max absolute, or relative_to_trim "
       "(x_trim added)", _LIMITS, choices=("absolute", "relative_to_trim")),
    _p("envelope.rate_max", DOUBLES, None, "largest |rate of change| per state between two samples, data units "
       "per second (.inf = none)", _LIMITS),
    _p("envelope.rearm_band", DOUBLE, 0.8, "re-arm only inside this share of each envelope limit (about trim "
       "or the limits' centre): the hysteresis band", _LIMITS, minimum=0.0, maximum=1.0),
    _p("envelope.rearm_s", DOUBLE, 2.0, "an automatic abort re-arms after the states stayed inside the band "
       "this long (0: only the operator re-arms) [s]", _LIMITS, minimum=0.0),
    _p("envelope.predict_steps", INTEGER, 10, "before each command, the model's prediction of this many next "
       "states (plus beta x their std) must stay inside the envelope, else the rest of the plan shrinks toward "
       "the hold plan or excitation aborts (0: off)", (PLANNER, EXPERIMENT), minimum=0, maximum=100_000),
    _p("abort.residual_sigmas", DOUBLE, 0.0, "abort when a state's one-step residual exceeds this many "
       "sigma for abort.residual_samples samples in a row (0: off)", (PLANNER, EXPERIMENT), minimum=0.0),
    _p("abort.residual_samples", INTEGER, 5, "samples in a row for the residual abort", (PLANNER, EXPERIMENT),
       minimum=1),
    _p("abort.failed_epochs", INTEGER, 3, "abort after this many epochs in a row whose plan failed or came late "
       "(0: off)", (PLANNER, EXPERIMENT), minimum=0),
    _p("pilot.threshold", DOUBLE, 0.05, "pilot input above this share of full stick on any control aborts "
       "and hands back (input_design/pilot)", (PLANNER,), minimum=0.0, maximum=1.0),
    _p("fade_s", DOUBLE, 0.0, "the excitation's amplitude ramps in over this long after arming and out before "
       "a stop (aborts are immediate) [s]", (PLANNER, EXPERIMENT), minimum=0.0),
    _p("stop.trace_gamma", DOUBLE, 0.0, "stop exciting once tr Gamma (normalised) is at or below this (0: off)",
       (PLANNER, EXPERIMENT), minimum=0.0),
    _p("stop.rel_std", DOUBLE, 0.0, "stop exciting once every stop.entries entry's standard deviation is at or "
       "below this share of its magnitude (0: off)", (PLANNER, EXPERIMENT), minimum=0.0),
    _p("stop.entries", STRINGS, [], "the entries stop.rel_std watches: A[state,state] or B[state,control], "
       "* for all (e.g. B[*,elevator]); empty: every entry of B", (PLANNER, EXPERIMENT)),
    _p("stop.time_s", DOUBLE, 0.0, "stop exciting after this much flight time (0: off) [s]", (PLANNER, EXPERIMENT),
       minimum=0.0),
    # -- the simulator bridge
    _p("plant.kind", STRING, "jsbsim", "plant the bridge owns: jsbsim, linear, example, cylinder",
       (BRIDGE, EXPERIMENT), choices=("jsbsim", "linear", "example", "cylinder")),
    _p("plant.aircraft", STRING, None, "JSBSim aircraft: c172p (the default) and f16 are hand-tuned presets; any "
       "other model JSBSim ships (pa28, J3Cub, 737, ...) gets defaults derived from its own files "
       "(docs/plants.md)", (BRIDGE, EXPERIMENT)),
    _p("mode", STRING, "real_time", "real_time: paced by a steady clock; lockstep: /clock, one sample per "
       "command round trip (deterministic, as fast as the graph)", (BRIDGE,),
       choices=("real_time", "lockstep")),
    _p("real_time_factor", DOUBLE, 1.0, "real_time mode: simulated seconds per wall second", (BRIDGE,),
       minimum=0.01, maximum=1000.0, read_only=False),
    _p("duration_s", DOUBLE, 0.0, "stop after this much simulated time (0: run until stopped) [s]", (BRIDGE,),
       minimum=0.0),
    _p("watchdog_s", DOUBLE, 0.0, "commands older than this hand control to the stabiliser "
       f"(0: {WATCHDOG_SAMPLES} samples) [s]", (BRIDGE,), minimum=0.0),
    _p("lockstep_timeout_s", DOUBLE, 5.0, "lockstep: wall seconds to wait for a sample's command before "
       "the hold rule applies", (BRIDGE,), minimum=0.01),
    _p("startup_wait_s", DOUBLE, 30.0, "wall seconds to wait before the first sample for wait_for_subscribers "
       "subscribers and, in lockstep, a commander", (BRIDGE, REPLAY), minimum=0.0),
    _p("wait_for_subscribers", INTEGER, 0, "subscribers to wait for before the first sample (bridge: of the "
       "state, e.g. identifier, planner, recorder: 3; replay: of every replayed topic)", (BRIDGE, REPLAY), minimum=0),
    _p("initial_flight.seconds", DOUBLE, 60.0, "stabilised, excited initial flight [s]", (BRIDGE, EXPERIMENT),
       minimum=0.0),
    _p("initial_flight.excitation", DOUBLE, 0.5, "its held random excitation, share of each input's limit",
       (BRIDGE, EXPERIMENT), minimum=0.0, maximum=1.0),
    _p("initial_flight.autopilot", STRING, "stabilizer", "who flies it: stabilizer (LQR about trim) or waypoints "
       "(heading and altitude changes over the same LQR, the reference's F-16 flight)", (EXPERIMENT,),
       choices=("stabilizer", "waypoints")),
    _p("initial_flight.waypoints", INTEGER, 14, "waypoints of the waypoints autopilot (legs of equal time)",
       (EXPERIMENT,), minimum=1),
    _p("validation.input", STRING, "doublet", "each run's held-out validation flight, after every method has "
       "flown: this baseline from trim, one input at a time, in the plan's box and band (docs/experiments.md)",
       (EXPERIMENT,), choices=("doublet", "3-2-1-1", "chirp", "chirp_log", "multisine", "prbs", "random")),
    _p("validation.seconds", DOUBLE, 20.0, "its length [s]; 0 = no validation flight (the val_* scores NaN)",
       (EXPERIMENT,), minimum=0.0),
    _p("publish_odom", BOOL, True, "publish aircraft/odom (REP-103/105) for viewers", (BRIDGE,)),
    # -- recorder and replay
    _p("bag_path", STRING, "", "bag folder (recorder: must not exist; default runs/<date-time>/bag)",
       (RECORDER, REPLAY)),
    _p("topics", STRINGS, [], "topics to record / replay (empty: all)", (RECORDER, REPLAY)),
    _p("topics_regex", STRING, "", "record topics matching this regular expression too", (RECORDER,)),
    _p("exclude_regex", STRING, "", "never record topics matching this", (RECORDER,)),
    _p("discovery_period_s", DOUBLE, 0.5, "look for new topics this often [s]", (RECORDER,), minimum=0.01),
    _p("flush_period_s", DOUBLE, 1.0, "close a chunk at least this often: what a crash can lose [s]",
       (RECORDER,), minimum=0.01),
    _p("compression", STRING, "zstd", "chunk compression", (RECORDER,), choices=("zstd", "none")),
    _p("split_max_bytes", INTEGER, 0, "start a new .mcap file after this many bytes (0: never)", (RECORDER,),
       minimum=0),
    _p("split_max_duration_s", DOUBLE, 0.0, "start a new .mcap file after this long (0: never)", (RECORDER,),
       minimum=0.0),
    _p("rate", DOUBLE, 1.0, "replay speed factor", (REPLAY,), minimum=0.001, maximum=1000.0, read_only=False),
    _p("loop", BOOL, False, "replay again from the start when the bag ends", (REPLAY,)),
    _p("start_s", DOUBLE, 0.0, "skip this much of the bag [s]", (REPLAY,), minimum=0.0),
    _p("replay_duration_s", DOUBLE, 0.0, "replay this much of the bag (0: all) [s]", (REPLAY,), minimum=0.0),
    _p("publish_clock", BOOL, True, "publish /clock from the bag's time", (REPLAY,)),
)

BY_NAME: dict[str, Param] = {p.name: p for p in PARAMETERS}

# Keys of the nested section whose content its component validates itself: the plant factory
# knows JSBSim's and the linear plant's keys.
OPEN_SECTIONS = ("plant.",)


def params_for(node: str) -> tuple[Param, ...]:
    """The rows ``node`` declares, in table order."""
    return tuple(p for p in PARAMETERS if node in p.nodes)


def default(name: str):
    """The table's default for ``name`` (a fresh copy of list defaults)."""
    value = BY_NAME[name].default
    return list(value) if isinstance(value, list) else value


def unknown_keys(keys) -> list[str]:
    """Messages for keys no node knows, each with the nearest known name when there is one."""
    out = []
    for key in keys:
        if key in BY_NAME or key.startswith(OPEN_SECTIONS) or key in ("use_sim_time",):
            continue
        near = difflib.get_close_matches(key, list(BY_NAME), n=1)
        out.append(f"unknown parameter '{key}'" + (f" (did you mean '{near[0]}'?)" if near else ""))
    return out


# The shipped params files (config/*.yaml): beside the package in a checkout or an editable
# install, under share/input_design_ros/config in an installed prefix (colcon, pip).
CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"


# What marks an install prefix as holding ROS packages: the ament index's package list (a file
# per package), which the ROS wheels and this package's own install put under share/.
AMENT_INDEX = Path("share") / "ament_index" / "resource_index" / "packages"


def interpreter_prefixes() -> list[str]:
    """Where pip installs wheels' data files (``share/...``) for this interpreter: its scheme's
    ``data`` path (the venv, or sys.prefix), then the user scheme's when user site-packages are on."""
    found = [sysconfig.get_path("data"), sys.prefix]
    if site.ENABLE_USER_SITE:
        found.append(sysconfig.get_path("data", sysconfig.get_preferred_scheme("user")))
    return list(dict.fromkeys(p for p in found if p))


def fill_ament_prefix_path(environ: MutableMapping[str, str] | None = None,
                           prefixes: list[str] | None = None) -> str | None:
    """Point an unset or empty ``AMENT_PREFIX_PATH`` at this interpreter's own install prefix.

    The ROS wheels (rclpy, the message packages) put their ament index and ``share/<pkg>/msg``
    files in the prefix pip installed them into; a ROS install's ``setup.bash`` would name that
    prefix in ``AMENT_PREFIX_PATH``, a venv's ``activate`` does not.  When the variable is unset or
    empty and some of ``prefixes`` (default: :func:`interpreter_prefixes`) hold ``share/ament_index``
    packages, they are set in ``environ`` (default ``os.environ``, so ament_index_python and child
    processes agree), joined by ``os.pathsep``, and the value is returned (logged at debug level).
    None, with nothing changed or logged, when the variable was set or no prefix holds an index.
    Imports nothing of ROS: the numerical core stays importable without it."""
    environ = os.environ if environ is None else environ
    if environ.get("AMENT_PREFIX_PATH"):
        return None
    found = [p for p in (interpreter_prefixes() if prefixes is None else prefixes) if (Path(p) / AMENT_INDEX).is_dir()]
    if not found:
        return None
    value = os.pathsep.join(found)
    environ["AMENT_PREFIX_PATH"] = value
    logging.getLogger("input_design_ros").debug("AMENT_PREFIX_PATH was unset: set to %s (this Python's prefix)", value)
    return value


def shipped_config(filename: str) -> Path:
    """The shipped params file ``filename`` (``c172.yaml``, ...): from the checkout's config/,
    else from the installed package's share directory (its prefix found by
    :func:`fill_ament_prefix_path` when AMENT_PREFIX_PATH is unset); FileNotFoundError when
    neither has it."""
    bases = [CONFIG_DIR]
    if not (CONFIG_DIR / filename).exists():
        fill_ament_prefix_path()
    try:
        from ament_index_python.packages import get_package_share_directory  # ROS: only when needed

        bases.append(Path(get_package_share_directory("input_design_ros")) / "config")
    except Exception:  # not installed in an ament prefix: only the checkout's config/
        pass
    for base in bases:
        if (base / filename).exists():
            return base / filename
    raise FileNotFoundError(f"no shipped params file {filename} (looked in {', '.join(str(b) for b in bases)})")
