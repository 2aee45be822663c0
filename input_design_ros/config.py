"""The one config schema: a ROS 2 parameters file that the nodes read with ``--params-file``
and the CLI reads with ``--config``, validated against :mod:`input_design_ros.parameters`.

A file holds sections per node (``planner:``, ``/ns/identifier:``) or for every node
(``/**:``), each with ``ros__parameters``.  Sections are merged like ROS does: wildcards first,
then the node's own section.  Nested keys flatten to dotted names (``plant.aircraft``).
Every value is validated here with one clear message naming the field; the nodes call the same
functions on the values ROS hands them, so a file means the same thing on every path.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from input_design_ros.design.feedback import Feedback
from input_design_ros.design.planner import BASELINES, METHODS, PlanSettings
from input_design_ros.design.slew import delta_max_from_frequency
from input_design_ros.loop.envelope import FlightEnvelope
from input_design_ros.loop.session import DMDC, SessionSettings
from input_design_ros.loop.stop_rules import StopTargets, entry_mask
from input_design_ros.loop.supervisor import FlightSettings

from .parameters import (
    BOOL,
    BY_NAME,
    DOUBLE,
    DOUBLES,
    INTEGER,
    OPEN_SECTIONS,
    STRING,
    STRINGS,
    default,
    params_for,
    unknown_keys,
)

# What a planner or identifier must know of the vehicle; the bridge publishes exactly these keys
# (plants.factory.plant_info) and a params file may give any of them instead.
PLANT_INFO_KEYS = ("state_names", "control_names", "dt", "x_trim", "u_trim", "u_min", "u_max")


class ConfigError(ValueError):
    """A config value a user must fix; the message names the file, field and the fix."""


def _key_matches(key: str, fqn: str) -> bool:
    key = key if key.startswith("/") else "/" + key
    pattern = re.escape(key).replace(r"/\*\*", "(/.*)?").replace(r"\*\*", ".*").replace(r"\*", "[^/]*")
    return re.fullmatch(pattern, fqn) is not None


def flatten(prefix: str, value: Any, out: dict) -> None:
    """Nested params into ``out`` as dotted names, as ROS flattens them (``plant: {aircraft: f16}``
    is ``plant.aircraft``)."""
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def load_params(path: str | Path, node: str = "planner", namespace: str = "") -> dict[str, Any]:
    """Parameters for ``node`` from a ROS 2 params file, wildcard sections merged first.

    Keys no node knows are an error (with the nearest known name): ROS itself would ignore a
    misspelt ``u_mx`` silently.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"config {path} is not valid YAML: {exc}") from exc
    if not isinstance(doc, dict):
        raise ConfigError(f"config {path} must map node names to ros__parameters")
    fqn = "/".join(["", *filter(None, namespace.strip("/").split("/")), node])
    fqn = fqn if fqn.startswith("/") else "/" + fqn
    # Exact names override wildcards, as in rcl's parser.
    keys = sorted((k for k in doc if _key_matches(str(k), fqn)), key=lambda k: "*" not in str(k))
    if not keys:
        raise ConfigError(
            f"config {path} has no section for node '{node}': expected '/**:' or '{node}:' "
            f"with 'ros__parameters:' under it (found: {', '.join(map(str, doc)) or 'nothing'})"
        )
    params: dict[str, Any] = {}
    for key in keys:
        section = doc[key]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError(f"config {path}: section '{key}' needs a 'ros__parameters:' mapping")
        flatten("", section["ros__parameters"] or {}, params)
    bad = unknown_keys(params)
    if bad:
        raise ConfigError(f"config {path}: {'; '.join(bad)}")
    return params


def coerce(name: str, value: Any) -> Any:
    """``value`` as the table's kind for ``name`` (ints taken as doubles, one number as a list);
    :class:`ConfigError` naming the field otherwise.  Open-section keys pass unchanged."""
    param = BY_NAME.get(name)
    if param is None or value is None:
        return value
    kind = param.kind
    try:
        if kind == DOUBLE:
            if isinstance(value, bool):
                raise TypeError
            out: Any = float(value)
            if not math.isfinite(out):
                raise ConfigError(f"{name} must be finite, got {value!r}")
        elif kind == INTEGER:
            if isinstance(value, bool) or float(value) != int(float(value)):
                raise TypeError
            out = int(float(value))
        elif kind == BOOL:
            if not isinstance(value, bool):
                raise TypeError
            out = value
        elif kind == STRING:
            if not isinstance(value, str):
                raise TypeError
            out = value
        elif kind == DOUBLES:
            # One number stands for every signal and stays a number: a one-element list for
            # two signals is a mistake _vector reports.
            scalar = not isinstance(value, (list, tuple, np.ndarray))
            items = [value] if scalar else list(value)
            if any(isinstance(v, bool) for v in items):
                raise TypeError
            out = [float(v) for v in items]
            if any(math.isnan(v) for v in out):
                raise ConfigError(f"{name} must not hold NaN, got {value!r}")
            out = out[0] if scalar else out
        elif kind == STRINGS:
            items = value if isinstance(value, (list, tuple)) else [value]
            if not all(isinstance(v, str) for v in items):
                raise TypeError
            out = list(items)
        else:  # pragma: no cover - the table only uses the kinds above
            raise AssertionError(kind)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be {_kind_text(kind)}, got {value!r}") from None
    if param.choices and out not in param.choices:
        raise ConfigError(f"{name} must be one of {', '.join(param.choices)}, got {out!r}")
    numbers = (out if isinstance(out, list) else [out]) if kind in (DOUBLE, INTEGER, DOUBLES) else []
    for v in numbers:
        if param.minimum is not None and v < param.minimum:
            raise ConfigError(f"{name} must be >= {param.minimum:g}, got {v:g}")
        if param.maximum is not None and v > param.maximum:
            raise ConfigError(f"{name} must be <= {param.maximum:g}, got {v:g}")
    return out


def _kind_text(kind: str) -> str:
    return {DOUBLE: "a number", INTEGER: "an integer", BOOL: "true or false", STRING: "a string",
            DOUBLES: "a list of numbers", STRINGS: "a list of names"}[kind]


def resolve(params: Mapping[str, Any], node: str) -> dict[str, Any]:
    """``params`` validated for ``node``: every row the node reads, coerced, defaults filled in
    (None where the table has no default); open-section keys (``plant.*``) passed through."""
    out = {k: v for k, v in params.items() if k.startswith(OPEN_SECTIONS)}
    for p in params_for(node):
        out[p.name] = coerce(p.name, params.get(p.name, default(p.name)))
    return out


def with_plant_info(params: Mapping[str, Any], info: Mapping[str, Any] | None) -> dict[str, Any]:
    """``params`` with what the vehicle reports (names, dt, trim, limits) filling what the file
    leaves out; a value in the file always wins."""
    out = dict(params)
    for key in PLANT_INFO_KEYS:
        if out.get(key) is None and info is not None and info.get(key) is not None:
            out[key] = coerce(key, info[key])
    return out


def missing_plant_info(params: Mapping[str, Any], keys: Sequence[str] = ("state_names", "control_names", "dt")):
    """The keys among ``keys`` that neither the file nor the vehicle has given yet."""
    return [k for k in keys if params.get(k) in (None, [])]


def _get(params: Mapping[str, Any], name: str):
    value = params.get(name)
    return coerce(name, default(name) if value is None else value)


def _vector(params: Mapping[str, Any], name: str, size: int, allow_inf: bool = False) -> np.ndarray | None:
    value = _get(params, name)
    if value is None:
        return None
    arr = np.full(size, float(value)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.size != size:
        raise ConfigError(f"{name} has {arr.size} values but there are {size} signals")
    if not allow_inf and np.any(np.isinf(arr)):
        raise ConfigError(f"{name} must be finite numbers, got {value!r}")
    return arr


def _indices(names: Sequence[str], wanted: Sequence[str], field: str) -> tuple[int, ...]:
    out = []
    for w in wanted:
        if w not in names:
            raise ConfigError(f"{field}: unknown state '{w}'; states are {', '.join(names)}")
        out.append(list(names).index(w))
    return tuple(out)


def _input_limits(params: Mapping[str, Any], control_names: Sequence[str], dt: float):
    """(u_min, u_max, delta_max or None) (m,) as configured (relative to trim if so said)."""
    m = len(control_names)
    u_min = _vector(params, "u_min", m)
    u_max = _vector(params, "u_max", m)
    if np.any(u_min > u_max):
        bad = [control_names[j] for j in np.flatnonzero(u_min > u_max)]
        raise ConfigError(f"u_min > u_max for {', '.join(bad)}")
    f_max = _get(params, "f_max_hz")
    delta = None
    if params.get("delta_max") is not None:
        delta = _vector(params, "delta_max", m)
        if np.any(delta < 0):
            raise ConfigError(f"delta_max must be >= 0 (0 holds that input), got {params['delta_max']!r}")
    elif f_max is not None:
        # The reference's rule: the mean step of a full-amplitude sine at f_max.
        delta = np.atleast_1d(delta_max_from_frequency(0.5 * (u_max - u_min), f_max, dt))
    return u_min, u_max, delta


def command_limits(params: Mapping[str, Any], control_names: Sequence[str], dt: float):
    """The absolute command box lo, hi (m,) and slew limit (m,) (None: not configured) that a
    vehicle checks every received command against - the planner's own limits."""
    u_min, u_max, delta = _input_limits(params, control_names, dt)
    if _get(params, "u_bounds") == "relative_to_trim":
        trim = _vector(params, "u_trim", len(control_names))
        u_min, u_max = (u_min, u_max) if trim is None else (u_min + trim, u_max + trim)
    return u_min, u_max, delta


def plan_settings(params: Mapping[str, Any], state_names: Sequence[str], control_names: Sequence[str],
                  dt: float | None = None) -> PlanSettings:
    """Validated :class:`PlanSettings` for these signals from flat ``params`` (data units)."""
    n, m = len(state_names), len(control_names)
    dt = _get(params, "dt") if params.get("dt") is not None else (None if dt is None else coerce("dt", dt))
    if dt is None:
        raise ConfigError("dt (sample period in seconds) is required")
    for required in ("horizon_steps", "u_min", "u_max"):
        if params.get(required) is None:
            raise ConfigError(f"{required} is required (see config/example_planner.yaml)")
    H = _get(params, "horizon_steps")
    u_min, u_max, delta = _input_limits(params, control_names, dt)
    if delta is None:
        raise ConfigError("give delta_max (per control) or f_max_hz to derive it")
    f_max = _get(params, "f_max_hz")
    trim_idx = _indices(state_names, _get(params, "trim_return") or [], "trim_return")
    tol = _vector(params, "trim_return_tol", len(trim_idx)) if trim_idx else 0.0
    if trim_idx and np.any(tol < 0):
        raise ConfigError("trim_return_tol must be >= 0")
    unknown = [s for s in _get(params, "starts") if s not in BASELINES]
    if unknown:
        raise ConfigError(f"starts: unknown baseline(s) {', '.join(unknown)}; use {', '.join(BASELINES)}")
    x_trim = _vector(params, "x_trim", n)
    x_min = _vector(params, "x_min", n, allow_inf=True)
    x_max = _vector(params, "x_max", n, allow_inf=True)
    x_from_start = _get(params, "x_bounds") == "relative_to_last"
    amplitudes = tuple(float(a) for a in np.atleast_1d(_get(params, "validity_amplitudes")))
    if not amplitudes or any(not 0.0 <= a <= 1.0 for a in amplitudes):
        raise ConfigError(f"validity_amplitudes must lie in [0, 1], got {params.get('validity_amplitudes')!r}")
    validity_delta = _vector(params, "validity_delta_max", m)
    if validity_delta is not None and np.any(validity_delta < 0):
        raise ConfigError(f"validity_delta_max must be >= 0 (0 holds that input), got {params['validity_delta_max']!r}")
    u_amplitude = _vector(params, "u_amplitude", m)
    if u_amplitude is not None and np.any(u_amplitude < 0):
        raise ConfigError(f"u_amplitude must be >= 0, got {params['u_amplitude']!r}")
    if u_amplitude is not None and params.get("delta_max") is None and f_max is not None:
        # the reference's rule on the amplitude the plan may use, not on the whole box
        delta = np.atleast_1d(delta_max_from_frequency(u_amplitude, f_max, dt))
    if _get(params, "x_bounds") == "relative_to_trim":
        if x_trim is None:
            raise ConfigError("x_bounds: relative_to_trim needs x_trim (from the file or the vehicle)")
        x_min = None if x_min is None else x_trim + x_min
        x_max = None if x_max is None else x_trim + x_max
    if x_min is not None and x_max is not None and np.any(x_min > x_max):
        bad = [state_names[i] for i in np.flatnonzero(x_min > x_max)]
        raise ConfigError(f"x_min > x_max for {', '.join(bad)}")
    return PlanSettings(
        horizon_steps=H, u_min=u_min, u_max=u_max, delta_max=delta, dt=dt,
        u_trim=_vector(params, "u_trim", m), u_bounds_relative=_get(params, "u_bounds") == "relative_to_trim",
        x_min=x_min, x_max=x_max, x_trim=x_trim, beta=_get(params, "beta"),
        trim_return=trim_idx, trim_return_tol=tol,
        terminal_input_hold=_get(params, "terminal_input_hold"),
        ccp_max_iters=_get(params, "ccp_max_iters"), ccp_tol=_get(params, "ccp_tol"),
        sdp_init=_get(params, "sdp_init"), starts=tuple(_get(params, "starts")),
        f_min=_get(params, "f_min_hz"), f_max=f_max, seed=_get(params, "seed"),
        standard_inputs_multi=_get(params, "standard_inputs.multi"),
        standard_inputs_fade=_get(params, "standard_inputs.fade"),
        x_envelope=_get(params, "x_envelope"), u_amplitude=u_amplitude, x_bounds_from_start=x_from_start,
        deadline_s=_get(params, "deadline_s"), sdp_solver=_get(params, "sdp_solver"),
        validity_model=_get(params, "validity_model"), validity_amplitudes=amplitudes,
        validity_buildup=_get(params, "validity_buildup"),
        validity_significance=_get(params, "validity_significance"), validity_delta_max=validity_delta,
    )


def method_param(params: Mapping[str, Any], override: str | None = None) -> str:
    method = override or _get(params, "method")
    if method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method


def session_settings(params: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> SessionSettings:
    """Validated :class:`~input_design_ros.loop.session.SessionSettings` from flat ``params``, with
    what the vehicle reports (``info``, e.g. the bridge's plant_info) filling the gaps."""
    p = with_plant_info(params, info)
    missing = missing_plant_info(p)
    if missing:
        raise ConfigError(f"{', '.join(missing)} unknown: give them in the params file, or run a vehicle that "
                          f"publishes them (the bridge's aircraft/plant_info)")
    names, controls = _get(p, "state_names"), _get(p, "control_names")
    for key, values in (("state_names", names), ("control_names", controls)):
        if len(set(values)) != len(values):
            raise ConfigError(f"{key} repeats a name: {values}")
    try:
        return SessionSettings(
            tuple(names), tuple(controls), _get(p, "dt"), x_trim=_vector(p, "x_trim", len(names)),
            u_trim=_vector(p, "u_trim", len(controls)), offset=_get(p, "scaling.offset"),
            min_samples=_get(p, "min_samples"), forgetting=_get(p, "forgetting"),
            max_kept=_get(p, "max_kept_samples"), model=_get(p, "model"),
            dmdc_energy=_get(p, "dmdc.energy"), dmdc_max_rank=_get(p, "dmdc.max_rank"),
            dmdc_grow_tol=_get(p, "dmdc.grow_tol"), quadratic_stats=_get(p, "validity_model") != "off")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def flight_envelope(params: Mapping[str, Any], state_names: Sequence[str], x_trim=None) -> FlightEnvelope | None:
    """The measured-state envelope (``envelope.*``) in absolute data units, or None when no limit
    is set; the planner and the vehicle build theirs from the same keys."""
    n = len(state_names)
    lo = _vector(params, "envelope.x_min", n, allow_inf=True)
    hi = _vector(params, "envelope.x_max", n, allow_inf=True)
    rate = _vector(params, "envelope.rate_max", n, allow_inf=True)
    trim = _vector(params, "x_trim", n) if x_trim is None else np.asarray(x_trim, float)
    if _get(params, "envelope.bounds") == "relative_to_trim" and (lo is not None or hi is not None):
        if trim is None:
            raise ConfigError("envelope.bounds: relative_to_trim needs x_trim (from the file or the vehicle)")
        lo = None if lo is None else trim + lo
        hi = None if hi is None else trim + hi
    try:
        return FlightEnvelope.build(state_names, lo, hi, rate, x_trim=trim, band=_get(params, "envelope.rearm_band"))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def flight_settings(params: Mapping[str, Any], session: SessionSettings,
                    info: Mapping[str, Any] | None = None) -> FlightSettings:
    """Validated :class:`~input_design_ros.loop.supervisor.FlightSettings` for a session's signals:
    the envelope, aborts, stop rule and excitation mode; the additive mode's controller gain
    from ``feedback_gain`` or the vehicle's plant_info (``feedback_gain``, ``feedback_x_ref``,
    ``feedback_u_ref``), the truth from plant_info's ``truth_A``/``truth_B`` where it has one."""
    info = info or {}
    n, m = session.n, session.m
    excitation = _get(params, "excitation")
    if excitation == "additive" and session.model == DMDC:
        raise ConfigError("excitation: additive needs a least-squares model of the states (model: least_squares); "
                          "a dmdc model has reduced coordinates the vehicle's controller does not act on")
    feedback = None
    trim = (session.x_trim if session.x_trim is not None else np.zeros(n),
            session.u_trim if session.u_trim is not None else np.zeros(m))
    if params.get("feedback_gain") is not None:  # a configured gain acts about the configured trim
        gain, (x_ref, u_ref) = params["feedback_gain"], trim
    else:  # the vehicle's, about its own reference
        gain = info.get("feedback_gain")
        x_ref, u_ref = info.get("feedback_x_ref", trim[0]), info.get("feedback_u_ref", trim[1])
    if gain is not None:
        try:
            feedback = Feedback.build(np.asarray(gain, float).ravel(), x_ref, u_ref)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    truth = None
    if info.get("truth_A") is not None and info.get("truth_B") is not None:
        try:
            truth = (np.asarray(info["truth_A"], float).reshape(n, n), np.asarray(info["truth_B"], float).reshape(n, m))
        except ValueError:
            truth = None  # the vehicle's truth is of other signals than the ones identified
    try:
        mask = entry_mask(_get(params, "stop.entries"), session.state_names, session.control_names)
        targets = StopTargets(_get(params, "stop.trace_gamma"), _get(params, "stop.rel_std"), mask,
                              _get(params, "stop.time_s"))
        return FlightSettings(
            excitation=excitation, envelope=flight_envelope(params, session.state_names, session.x_trim),
            rearm_s=_get(params, "envelope.rearm_s"), predict_steps=_get(params, "envelope.predict_steps"),
            beta=_get(params, "beta"), residual_sigmas=_get(params, "abort.residual_sigmas"),
            residual_samples=_get(params, "abort.residual_samples"), failed_epochs=_get(params, "abort.failed_epochs"),
            fade_s=_get(params, "fade_s"), targets=targets, feedback=feedback, truth=truth,
            additive_share=_get(params, "additive_share"))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
