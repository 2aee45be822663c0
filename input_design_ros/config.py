"""The one config schema: a ROS 2 parameters file that the nodes read with ``--params-file``
and the CLI reads with ``--config``.

A file holds sections per node (``planner:``, ``/ns/identifier:``) or for every node
(``/**:``), each with ``ros__parameters``.  Sections are merged like ROS does: wildcards first,
then the node's own section.  Nested keys flatten to dotted names (``plant.aircraft``).
Every value is validated here with one clear message naming the field.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .design.baselines import delta_max_from_frequency
from .design.planner import METHODS, PlanSettings


class ConfigError(ValueError):
    """A config value a user must fix; the message names the file, field and the fix."""


def _key_matches(key: str, fqn: str) -> bool:
    key = key if key.startswith("/") else "/" + key
    pattern = re.escape(key).replace(r"/\*\*", "(/.*)?").replace(r"\*\*", ".*").replace(r"\*", "[^/]*")
    return re.fullmatch(pattern, fqn) is not None


def _flatten(prefix: str, value: Any, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def load_params(path: str | Path, node: str = "planner", namespace: str = "") -> dict[str, Any]:
    """Parameters for ``node`` from a ROS 2 params file, wildcard sections merged first."""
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
        _flatten("", section["ros__parameters"] or {}, params)
    return params


def _vector(params: dict, name: str, size: int, default=None, allow_inf: bool = False,
            positive: bool = False) -> np.ndarray | None:
    value = params.get(name, default)
    if value is None:
        return None
    arr = np.asarray(value if isinstance(value, (list, tuple)) else [value] * size, dtype=object)
    try:
        arr = arr.astype(float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be numbers, got {value!r}") from exc
    if arr.size != size:
        raise ConfigError(f"{name} has {arr.size} values but there are {size} signals")
    if np.any(np.isnan(arr)) or (not allow_inf and np.any(np.isinf(arr))):
        raise ConfigError(f"{name} must be finite numbers{' (or .inf)' if allow_inf else ''}, got {value!r}")
    if positive and np.any(arr <= 0):
        raise ConfigError(f"{name} must be positive, got {value!r}")
    return arr


def _number(params: dict, name: str, default, kind=float, minimum=None, maximum=None):
    value = params.get(name, default)
    try:
        value = kind(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a {kind.__name__}, got {value!r}") from exc
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ConfigError(f"{name} must be <= {maximum}, got {value}")
    return value


def _indices(names: Sequence[str], wanted: Sequence[str], field: str) -> tuple[int, ...]:
    out = []
    for w in wanted:
        if w not in names:
            raise ConfigError(f"{field}: unknown state '{w}'; states are {', '.join(names)}")
        out.append(list(names).index(w))
    return tuple(out)


def plan_settings(params: dict, state_names: Sequence[str], control_names: Sequence[str],
                  dt: float | None = None) -> PlanSettings:
    """Validated :class:`PlanSettings` for these signals from flat ``params``."""
    n, m = len(state_names), len(control_names)
    dt = _number(params, "dt", dt, float, minimum=1e-9) if params.get("dt", dt) is not None else None
    if dt is None:
        raise ConfigError("dt (sample period in seconds) is required")
    for required in ("horizon_steps", "u_min", "u_max"):
        if required not in params:
            raise ConfigError(f"{required} is required (see config/example_planner.yaml)")
    H = _number(params, "horizon_steps", None, int, minimum=2)
    u_min = _vector(params, "u_min", m)
    u_max = _vector(params, "u_max", m)
    if np.any(u_min > u_max):
        bad = [control_names[j] for j in np.flatnonzero(u_min > u_max)]
        raise ConfigError(f"u_min > u_max for {', '.join(bad)}")
    f_max = params.get("f_max_hz")
    f_max = None if f_max is None else _number(params, "f_max_hz", None, float, minimum=1e-9)
    f_min = params.get("f_min_hz")
    f_min = None if f_min is None else _number(params, "f_min_hz", None, float, minimum=0.0)
    if "delta_max" in params:
        delta = _vector(params, "delta_max", m)
        if np.any(delta < 0):
            raise ConfigError(f"delta_max must be >= 0 (0 holds that input), got {params['delta_max']!r}")
    elif f_max is not None:
        # The reference's rule: the mean step of a full-amplitude sine at f_max.
        delta = np.atleast_1d(delta_max_from_frequency(0.5 * (u_max - u_min), f_max, dt))
    else:
        raise ConfigError("give delta_max (per control) or f_max_hz to derive it")
    relative = params.get("u_bounds", "absolute")
    if relative not in ("absolute", "relative_to_trim"):
        raise ConfigError(f"u_bounds must be 'absolute' or 'relative_to_trim', got {relative!r}")
    trim_names = list(params.get("trim_return", []) or [])
    trim_idx = _indices(state_names, trim_names, "trim_return")
    tol = params.get("trim_return_tol", 0.0)
    tol = _vector({"t": tol}, "t", len(trim_idx)) if trim_idx else 0.0
    if trim_idx and np.any(tol < 0):
        raise ConfigError("trim_return_tol must be >= 0")
    sdp_init = params.get("sdp_init", "fw")
    if sdp_init not in ("best", "sinusoid", "fw"):
        raise ConfigError(f"sdp_init must be 'best', 'sinusoid' or 'fw', got {sdp_init!r}")
    starts = tuple(params.get("starts", ("prbs", "random")) or ())
    unknown = [s for s in starts if s not in ("multisine", "random", "prbs")]
    if unknown:
        raise ConfigError(f"starts: unknown baseline(s) {', '.join(unknown)}; use multisine, random, prbs")
    iters = params.get("ccp_max_iters")
    x_trim = _vector(params, "x_trim", n)
    x_min = _vector(params, "x_min", n, allow_inf=True)
    x_max = _vector(params, "x_max", n, allow_inf=True)
    x_rel = params.get("x_bounds", "absolute")
    if x_rel not in ("absolute", "relative_to_trim"):
        raise ConfigError(f"x_bounds must be 'absolute' or 'relative_to_trim', got {x_rel!r}")
    if x_rel == "relative_to_trim":
        if x_trim is None:
            raise ConfigError("x_bounds: relative_to_trim needs x_trim (or a plant that trims)")
        x_min = None if x_min is None else x_trim + x_min
        x_max = None if x_max is None else x_trim + x_max
    if x_min is not None and x_max is not None and np.any(x_min > x_max):
        bad = [state_names[i] for i in np.flatnonzero(x_min > x_max)]
        raise ConfigError(f"x_min > x_max for {', '.join(bad)}")
    return PlanSettings(
        horizon_steps=H, u_min=u_min, u_max=u_max, delta_max=delta, dt=dt,
        u_trim=_vector(params, "u_trim", m), u_bounds_relative=relative == "relative_to_trim",
        x_min=x_min, x_max=x_max, x_trim=x_trim,
        beta=_number(params, "beta", 1.96, float, minimum=0.0),
        trim_return=trim_idx, trim_return_tol=tol,
        terminal_input_hold=bool(params.get("terminal_input_hold", False)),
        ccp_max_iters=None if iters is None else _number(params, "ccp_max_iters", None, int, minimum=1),
        ccp_tol=_number(params, "ccp_tol", 1e-3, float, minimum=0.0),
        sdp_init=sdp_init, starts=starts, f_min=f_min, f_max=f_max,
        seed=_number(params, "seed", 0, int, minimum=0),
    )


def method_param(params: dict, override: str | None = None) -> str:
    method = override or params.get("method", "sdp")
    if method not in METHODS:
        raise ConfigError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method
