"""A JSBSim aircraft as a :class:`~input_design_ros.plants.base.Plant`, with its linear truth.

The plant trims the aircraft at a configured flight condition, then steps it at a fixed
design rate (several JSBSim integration steps per design step).  Inputs are normalised
command deviations added to the trimmed commands; states are SI (see
:mod:`~input_design_ros.plants.aircraft` for the defaults and why they are what they are).

Ground truth: JSBSim's ``FGLinearization`` at the trim point (continuous ``A``, ``B`` over its
own states Vt, Alpha, Theta, Q, [Rpm], Beta, Phi, P, Psi, R, Latitude, Longitude, Alt and
inputs ThtlCmd, DaCmd, DeCmd, DrCmd), mapped onto the plant's state and input vectors by the
chain rule (``y = C x_lin`` at trim, ``A_y = C A C^+``, ``B_y = C B``, units converted), then
discretised with a zero-order hold at the design rate.  It is computed once, right after
trimming, on a JSBSim instance of its own and cached: ``FGLinearization`` re-initialises the
model it is given (it perturbs the initial condition), leaves the time step at 0 (JSBSim issue
989) and has been seen to hang when called far from trim.

JSBSim pitfalls handled here:

- ``do_trim`` raises ``TrimFailureError('Trim Failed')`` and prints the reason; the reason is
  captured and raised as :class:`TrimError` naming the aircraft and the flight condition.
- The banner and load messages are printed unless JSBSim's (process-wide) debug level is 0;
  the plant sets it to 0.
- Heading is wrapped to [0, 2 pi) by JSBSim; wrapped states are unwrapped.
- Fuel burn changes the mass and so the dynamics; fuel is frozen by default so the truth
  stays the truth for long runs.
- ``reset`` builds a fresh ``FGFDMExec`` (4 ms) and re-trims, so no FCS integrator, engine or
  turbulence state survives a reset and a reset flight is bit-identical to the first.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from .aircraft import (
    AIRCRAFT_DEFAULTS,
    CONTROL_CATALOGUE,
    FT,
    STATE_CATALOGUE,
    ControlSpec,
    StateSpec,
)

try:  # imported lazily so the rest of the package works without jsbsim installed
    import jsbsim as _jsbsim
except ImportError:  # pragma: no cover - exercised only without jsbsim
    _jsbsim = None


class JSBSimConfigError(ValueError):
    """A JSBSim plant config that cannot work; the message names the field and the fix."""


class TrimError(RuntimeError):
    """JSBSim could not trim the aircraft at the requested flight condition."""


class TruthError(RuntimeError):
    """The linear truth cannot be expressed on the plant's state / input vectors."""


# --------------------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------------------

TURBULENCE_TYPES = {"none": 0, "milspec": 3, "tustin": 4}


@dataclass
class JSBSimPlantConfig:
    """Everything a :class:`JSBSimPlant` needs; ``None`` means "the aircraft's default".

    Units are SI except where the name says otherwise.  ``states`` entries are catalogue
    names (``'vt'``, ``'alpha'``, ... see :data:`aircraft.STATE_CATALOGUE`) or
    ``(name, jsbsim_property, scale_to_SI)`` triples; ``controls`` entries are catalogue
    names or ``(name, jsbsim_property)`` / ``(name, property, lo, hi)`` tuples.
    ``u_min`` / ``u_max`` are deviation-from-trim limits in normalised command units
    (``u_min`` defaults to ``-u_max``).  ``turbulence``: ``{'type': 'none'|'milspec'|'tustin',
    'windspeed_20ft_mps': float, 'severity': int 0-7}``.  ``measurement_noise_std``: a scalar
    or one standard deviation per state (SI), added to every returned state.
    ``fcs_overrides``: JSBSim properties set before trimming (the F-16 default bypasses the
    fly-by-wire).  ``truth_ignore``: ``FGLinearization`` states the truth may treat as frozen
    at trim (e.g. ``['Alt']`` for a plant that does not report altitude).
    """

    aircraft: str = "f16"
    altitude_m: float | None = None
    altitude_ft: float | None = None
    airspeed_mps: float | None = None
    heading_rad: float = 0.0
    design_rate_hz: float | None = None
    integration_rate_hz: float | None = None
    states: Sequence[Any] | None = None
    controls: Sequence[Any] | None = None
    u_min: Sequence[float] | None = None
    u_max: Sequence[float] | None = None
    turbulence: Mapping[str, Any] | None = None
    measurement_noise_std: float | Sequence[float] | None = None
    seed: int = 0
    fcs_overrides: Mapping[str, float] | None = None
    fuel_freeze: bool = True
    compute_truth: bool = True
    truth_ignore: Sequence[str] = ()

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> JSBSimPlantConfig:
        """Build from a dict (e.g. parsed YAML); unknown keys are an error naming them."""
        if isinstance(mapping, cls):
            return mapping
        if not isinstance(mapping, Mapping):
            raise JSBSimConfigError(
                f"JSBSim plant config must be a mapping or JSBSimPlantConfig, got {type(mapping).__name__}"
            )
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise JSBSimConfigError(
                f"unknown JSBSim plant config key(s) {unknown}; known keys: {sorted(known)}"
            )
        return cls(**dict(mapping))


@dataclass(frozen=True)
class Linearization:
    """``FGLinearization``'s output in its own units (ft, ft/s, rad, rad/s, norm)."""

    x_names: tuple[str, ...]
    x_units: tuple[str, ...]
    u_names: tuple[str, ...]
    u_units: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    seconds: float  # wall time FGLinearization took


@dataclass(frozen=True)
class _Resolved:
    model: str
    altitude_ft: float
    airspeed_fps: float
    heading_rad: float
    dt: float
    dt_int: float
    substeps: int
    states: tuple[StateSpec, ...]
    controls: tuple[ControlSpec, ...]
    u_min_cfg: np.ndarray
    u_max_cfg: np.ndarray
    noise_std: np.ndarray
    turbulence: tuple[int, float, int]  # (turb-type, windspeed fps, severity)
    fcs_overrides: tuple[tuple[str, float], ...]
    fuel_freeze: bool
    truth_ignore: tuple[str, ...]


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise JSBSimConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise JSBSimConfigError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _state_spec(entry: Any, index: int) -> StateSpec:
    if isinstance(entry, StateSpec):
        return entry
    if isinstance(entry, str):
        if entry not in STATE_CATALOGUE:
            raise JSBSimConfigError(
                f"states[{index}]: unknown state name {entry!r}; use one of "
                f"{sorted(STATE_CATALOGUE)} or a (name, jsbsim_property, scale_to_SI) triple"
            )
        return STATE_CATALOGUE[entry]
    if isinstance(entry, Mapping):
        entry = (entry.get("name"), entry.get("property"), entry.get("scale", 1.0))
    if isinstance(entry, (list, tuple)) and len(entry) in (2, 3):
        name, prop = str(entry[0]), str(entry[1])
        scale = float(entry[2]) if len(entry) == 3 else 1.0
        known = STATE_CATALOGUE.get(name)
        wrap = prop in _WRAPPED_PROPS
        typical = known.typical_deviation if known is not None and known.prop == prop else None
        return StateSpec(name, prop, scale, wrap=wrap, typical_deviation=typical)
    raise JSBSimConfigError(
        f"states[{index}] must be a state name or (name, jsbsim_property, scale_to_SI), got {entry!r}"
    )


def _control_spec(entry: Any, index: int) -> ControlSpec:
    if isinstance(entry, ControlSpec):
        return entry
    if isinstance(entry, str):
        if entry not in CONTROL_CATALOGUE:
            raise JSBSimConfigError(
                f"controls[{index}]: unknown control name {entry!r}; use one of "
                f"{sorted(CONTROL_CATALOGUE)} or a (name, jsbsim_property) pair"
            )
        return CONTROL_CATALOGUE[entry]
    if isinstance(entry, Mapping):
        entry = tuple(entry.get(k) for k in ("name", "property", "lo", "hi") if entry.get(k) is not None)
    if isinstance(entry, (list, tuple)) and len(entry) in (2, 4):
        name, prop = str(entry[0]), str(entry[1])
        if len(entry) == 4:
            lo, hi = float(entry[2]), float(entry[3])
        else:
            lo, hi = (0.0, 1.0) if "throttle" in prop or "mixture" in prop else (-1.0, 1.0)
        if not lo < hi:
            raise JSBSimConfigError(f"controls[{index}] ({name}): physical range [{lo}, {hi}] is empty")
        return ControlSpec(name, prop, lo, hi)
    raise JSBSimConfigError(
        f"controls[{index}] must be a control name, (name, property) or (name, property, lo, hi), got {entry!r}"
    )


def _vector(name: str, value: Any, size: int, default: float | None = None) -> np.ndarray:
    if value is None:
        if default is None:
            raise JSBSimConfigError(f"{name} is required")
        return np.full(size, float(default))
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        per = "state" if "noise" in name else "control"
        raise JSBSimConfigError(f"{name} must have {size} entries (one per {per}), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise JSBSimConfigError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def resolve_config(config: JSBSimPlantConfig) -> _Resolved:
    """Merge a config with its aircraft's defaults and validate it (errors name the field)."""
    if config.aircraft not in AIRCRAFT_DEFAULTS:
        raise JSBSimConfigError(
            f"aircraft: {config.aircraft!r} has no defaults here; choose one of {sorted(AIRCRAFT_DEFAULTS)}"
        )
    d = AIRCRAFT_DEFAULTS[config.aircraft]

    if config.altitude_m is not None and config.altitude_ft is not None:
        raise JSBSimConfigError("give altitude_m or altitude_ft, not both")
    if config.altitude_ft is not None:
        altitude_ft = _positive("altitude_ft", config.altitude_ft)
    else:
        altitude_ft = _positive("altitude_m", d.altitude_m if config.altitude_m is None else config.altitude_m) / FT
    airspeed = d.airspeed_mps if config.airspeed_mps is None else config.airspeed_mps
    airspeed_fps = _positive("airspeed_mps", airspeed) / FT

    design = _positive("design_rate_hz", d.design_rate_hz if config.design_rate_hz is None else config.design_rate_hz)
    integ = _positive(
        "integration_rate_hz",
        d.integration_rate_hz if config.integration_rate_hz is None else config.integration_rate_hz,
    )
    ratio = integ / design
    substeps = int(round(ratio))
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * ratio:
        raise JSBSimConfigError(
            f"integration_rate_hz ({integ:g}) must be an integer multiple of design_rate_hz ({design:g}); "
            f"the ratio is {ratio:g} - e.g. design {design:g} Hz with integration "
            f"{max(1, math.ceil(ratio)) * design:g} Hz"
        )

    states = tuple(_state_spec(e, i) for i, e in enumerate(d.states if config.states is None else config.states))
    control_entries = d.controls if config.controls is None else config.controls
    controls = tuple(_control_spec(e, i) for i, e in enumerate(control_entries))
    for kind, specs in (("states", states), ("controls", controls)):
        names = [s.name for s in specs]
        if not names:
            raise JSBSimConfigError(f"{kind} must not be empty")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise JSBSimConfigError(f"{kind}: duplicate name(s) {dup}")
    m, n = len(controls), len(states)

    if config.u_max is None and config.controls is not None:
        by_name = dict(zip(d.controls, d.u_max))
        missing = [c.name for c in controls if c.name not in by_name]
        if missing:
            raise JSBSimConfigError(f"u_max is required for control(s) {missing} (no default for them)")
        u_max = np.array([by_name[c.name] for c in controls])
    else:
        u_max = _vector("u_max", d.u_max if config.u_max is None else config.u_max, m)
    u_min = -u_max if config.u_min is None else _vector("u_min", config.u_min, m)
    if np.any(u_min > 0) or np.any(u_max < 0):
        raise JSBSimConfigError(
            f"u_min <= 0 <= u_max is required (limits are deviations from trim), "
            f"got u_min={u_min.tolist()}, u_max={u_max.tolist()}"
        )

    noise = _vector("measurement_noise_std", config.measurement_noise_std, n, default=0.0)
    if np.any(noise < 0):
        raise JSBSimConfigError(f"measurement_noise_std must be >= 0, got {noise.tolist()}")

    turb = dict(config.turbulence or {})
    unknown = sorted(set(turb) - {"type", "windspeed_20ft_mps", "severity"})
    if unknown:
        raise JSBSimConfigError(f"turbulence: unknown key(s) {unknown}; use type, windspeed_20ft_mps, severity")
    ttype = str(turb.get("type", "none"))
    if ttype not in TURBULENCE_TYPES:
        raise JSBSimConfigError(f"turbulence.type: {ttype!r} is not one of {sorted(TURBULENCE_TYPES)}")
    wind = float(turb.get("windspeed_20ft_mps", 0.0))
    severity = int(turb.get("severity", 0))
    if ttype != "none" and not (0 <= severity <= 7):
        raise JSBSimConfigError(f"turbulence.severity must be 0..7 (MIL-F-8785C), got {severity}")
    if wind < 0:
        raise JSBSimConfigError(f"turbulence.windspeed_20ft_mps must be >= 0, got {wind}")

    overrides = dict(d.fcs_overrides if config.fcs_overrides is None else config.fcs_overrides)
    return _Resolved(
        model=d.model,
        altitude_ft=altitude_ft,
        airspeed_fps=airspeed_fps,
        heading_rad=float(config.heading_rad),
        dt=1.0 / design,
        dt_int=1.0 / integ,
        substeps=substeps,
        states=states,
        controls=controls,
        u_min_cfg=u_min,
        u_max_cfg=u_max,
        noise_std=noise,
        turbulence=(TURBULENCE_TYPES[ttype], wind / FT, severity),
        fcs_overrides=tuple((str(k), float(v)) for k, v in overrides.items()),
        fuel_freeze=bool(config.fuel_freeze),
        truth_ignore=tuple(str(s) for s in config.truth_ignore),
    )


# --------------------------------------------------------------------------------------
# Mapping the linearisation onto the plant's vectors
# --------------------------------------------------------------------------------------

_WRAPPED_PROPS = {"attitude/psi-rad", "attitude/heading-true-rad", "attitude/psi-deg"}

_R2D = 180.0 / math.pi


def _simple(state: str, factor: float = 1.0) -> Callable[[Mapping[str, float]], dict[str, float]]:
    return lambda trim: {state: factor}


def _u_row(t):
    a, b, v = t["Alpha"], t["Beta"], t["Vt"]
    return {"Vt": math.cos(a) * math.cos(b), "Alpha": -v * math.sin(a) * math.cos(b),
            "Beta": -v * math.cos(a) * math.sin(b)}


def _v_row(t):
    b, v = t["Beta"], t["Vt"]
    return {"Vt": math.sin(b), "Beta": v * math.cos(b)}


def _w_row(t):
    a, b, v = t["Alpha"], t["Beta"], t["Vt"]
    return {"Vt": math.sin(a) * math.cos(b), "Alpha": v * math.cos(a) * math.cos(b),
            "Beta": -v * math.sin(a) * math.sin(b)}


# JSBSim property -> its first-order dependence on FGLinearization's states at trim, in the
# property's own units per the linearisation state's unit (ft/s, rad, rad/s, ft).
LINEARIZATION_MAP: dict[str, Callable[[Mapping[str, float]], dict[str, float]]] = {
    "velocities/vt-fps": _simple("Vt"),
    "aero/alpha-rad": _simple("Alpha"),
    "aero/alpha-deg": _simple("Alpha", _R2D),
    "aero/beta-rad": _simple("Beta"),
    "aero/beta-deg": _simple("Beta", _R2D),
    "attitude/phi-rad": _simple("Phi"),
    "attitude/roll-rad": _simple("Phi"),
    "attitude/phi-deg": _simple("Phi", _R2D),
    "attitude/theta-rad": _simple("Theta"),
    "attitude/pitch-rad": _simple("Theta"),
    "attitude/theta-deg": _simple("Theta", _R2D),
    "attitude/psi-rad": _simple("Psi"),
    "attitude/heading-true-rad": _simple("Psi"),
    "attitude/psi-deg": _simple("Psi", _R2D),
    "velocities/p-rad_sec": _simple("P"),
    "velocities/q-rad_sec": _simple("Q"),
    "velocities/r-rad_sec": _simple("R"),
    "velocities/p-aero-rad_sec": _simple("P"),
    "velocities/q-aero-rad_sec": _simple("Q"),
    "velocities/r-aero-rad_sec": _simple("R"),
    "position/h-sl-ft": _simple("Alt"),
    "position/h-sl-meters": _simple("Alt", FT),
    "velocities/u-fps": _u_row,
    "velocities/v-fps": _v_row,
    "velocities/w-fps": _w_row,
    "velocities/u-aero-fps": _u_row,
    "velocities/v-aero-fps": _v_row,
    "velocities/w-aero-fps": _w_row,
}

# Control property (index suffix stripped) -> FGLinearization input.
LINEARIZATION_INPUTS = {
    "fcs/throttle-cmd-norm": "ThtlCmd",
    "fcs/aileron-cmd-norm": "DaCmd",
    "fcs/elevator-cmd-norm": "DeCmd",
    "fcs/rudder-cmd-norm": "DrCmd",
}

# FGLinearization states that never enter the truth: latitude/longitude only integrate, and
# the propeller RPM row is not a dynamic (FGStateSpace re-settles the propeller to steady state
# at every evaluation, so its thrust is already quasi-steady in the other rows).
_ALWAYS_DROPPED = ("Latitude", "Longitude", "Rpm0", "Rpm1", "Rpm2", "Rpm3")
# ... and states that may be dropped when not reported, because nothing depends on them.
_DROPPED_UNLESS_REPORTED = ("Psi",)


def map_linearization(
    lin: Linearization,
    states: Sequence[StateSpec],
    controls: Sequence[ControlSpec],
    ignore: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A, B)`` of the plant's SI state deviation for its command deviation.

    ``y = C x_S`` with ``x_S`` the linearisation states the truth keeps; requires ``C`` to have
    full column rank (every kept state recoverable from the reported ones), else the truth is
    not closed on the plant's vector and :class:`TruthError` says what is missing.
    """
    names = list(lin.x_names)
    unknown = sorted(set(ignore) - set(names))
    if unknown:
        raise TruthError(f"truth_ignore: {unknown} are not FGLinearization states; they are {names}")
    trim = dict(zip(names, lin.x0))
    rows = []
    for s in states:
        if s.prop not in LINEARIZATION_MAP:
            raise TruthError(
                f"state {s.name!r} ({s.prop}) has no known relation to FGLinearization's states "
                f"{names}; known properties: {sorted(LINEARIZATION_MAP)}"
            )
        row = np.zeros(len(names))
        for k, v in LINEARIZATION_MAP[s.prop](trim).items():
            row[names.index(k)] = v * s.scale
        rows.append(row)
    C = np.array(rows)

    used = {names[j] for j in np.flatnonzero(np.any(C != 0, axis=0))}
    keep = [
        j for j, nm in enumerate(names)
        if nm not in _ALWAYS_DROPPED and nm not in ignore and (nm not in _DROPPED_UNLESS_REPORTED or nm in used)
    ]
    C_S = C[:, keep]
    sv = np.linalg.svd(C_S, compute_uv=False)
    if C_S.shape[0] < C_S.shape[1] or sv[-1] < 1e-9 * sv[0]:
        covered = np.linalg.matrix_rank(C_S, tol=1e-9 * sv[0])
        missing = [names[j] for j in keep if not np.any(C[:, j] != 0)]
        raise TruthError(
            f"the truth is not closed on the plant's states: FGLinearization needs "
            f"{[names[j] for j in keep]} but the reported states {[s.name for s in states]} "
            f"determine only {covered} of them (not reported at all: {missing}). Add states "
            f"that measure them, or list them in truth_ignore to freeze them at trim."
        )
    C_pinv = np.linalg.pinv(C_S)
    A = C_S @ lin.A[np.ix_(keep, keep)] @ C_pinv

    u_names = list(lin.u_names)
    cols = []
    for c in controls:
        key = c.prop.split("[")[0]
        if key not in LINEARIZATION_INPUTS:
            raise TruthError(
                f"control {c.name!r} ({c.prop}) is not one of FGLinearization's inputs "
                f"({sorted(LINEARIZATION_INPUTS)} -> {u_names}); no truth for it"
            )
        cols.append(u_names.index(LINEARIZATION_INPUTS[key]))
    B = C_S @ lin.B[np.ix_(keep, cols)]
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt)``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


# --------------------------------------------------------------------------------------
# The plant
# --------------------------------------------------------------------------------------

class _CaptureLogger(_jsbsim.FGLogger if _jsbsim is not None else object):
    """Collects JSBSim's log text (e.g. why a trim failed) instead of printing it."""

    def __init__(self):
        super().__init__()
        self.text: list[str] = []

    def set_level(self, level):
        pass

    def file_location(self, filename, line):
        pass

    def message(self, message):
        self.text.append(str(message))

    def format(self, fmt):
        pass

    def flush(self):
        pass


def _quiet_jsbsim() -> None:
    # JSBSim's debug level is a process-wide static read when an FGFDMExec is built; 0 stops
    # the banner and the per-file load messages.  Every plant wants the same, so setting it is
    # harmless to other instances.
    _jsbsim.FGJSBBase().debug_lvl = 0


class JSBSimPlant:
    """A trimmed JSBSim aircraft stepped at a fixed design rate.

    ``JSBSimPlant(config=None, **fields)`` with a :class:`JSBSimPlantConfig`, a mapping with its
    fields, or keyword fields (which override the config's).

    Attributes (see :class:`~input_design_ros.plants.base.Plant`): ``state_names`` (n,),
    ``control_names`` (m,), ``dt`` (s), ``x_trim`` (n,) SI state at trim, ``u_trim`` (m,) zeros
    (inputs are deviations), ``u_min`` / ``u_max`` (m,) effective deviation limits (the
    configured ones intersected with the physical command range around trim),
    ``trim_commands`` (m,) absolute normalised commands at trim, ``trim_settings`` (dict of the
    trim's JSBSim properties), ``last_clamped`` (bool) and ``last_u`` (m,) the deviation the
    last ``step`` actually applied, ``last_x`` (n,) the last measured state returned, ``time`` (s since reset),
    ``linearization``
    (:class:`Linearization` or ``None``), ``timings`` (dict, seconds).
    """

    def __init__(self, config: JSBSimPlantConfig | Mapping[str, Any] | None = None, **fields: Any):
        if _jsbsim is None:  # pragma: no cover
            raise ImportError("JSBSimPlant needs the jsbsim package (pip install jsbsim)")
        if config is None:
            cfg = JSBSimPlantConfig.from_mapping(fields)
        else:
            cfg = JSBSimPlantConfig.from_mapping(config)
            if fields:
                current = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
                cfg = JSBSimPlantConfig.from_mapping({**current, **fields})
        self.config = cfg
        self._r = r = resolve_config(cfg)
        self.aircraft = cfg.aircraft
        self.state_names = tuple(s.name for s in r.states)
        self.control_names = tuple(c.name for c in r.controls)
        self.state_units = tuple(_si_unit(s) for s in r.states)
        self.dt = r.dt
        self.integration_dt = r.dt_int
        self.substeps = r.substeps
        self.u_trim = np.zeros(len(r.controls))
        self.timings: dict[str, float] = {}
        self.linearization: Linearization | None = None
        self._truth_c: tuple[np.ndarray, np.ndarray] | None = None
        self._truth_d: tuple[np.ndarray, np.ndarray] | None = None
        self._rng = np.random.default_rng(cfg.seed)
        self._fdm = None
        self._prev_raw = None

        if cfg.compute_truth:
            t0 = time.perf_counter()
            # Calm air: the truth is the linearisation of the trimmed aircraft, and
            # FGLinearization on a turbulent instance did not return within 5 minutes.
            fdm = self._build_trimmed(jsbsim_seed=0, turbulence=False)
            self.linearization = _linearize(fdm, r.dt_int)
            del fdm  # FGLinearization re-initialised it; fly a fresh, untouched instance
            self.timings["linearization"] = self.linearization.seconds
            self.timings["trim_and_linearization"] = time.perf_counter() - t0
        self.reset(cfg.seed)

    # -- construction helpers ---------------------------------------------------------
    def _condition(self) -> str:
        r = self._r
        return (f"{self.aircraft} at altitude {r.altitude_ft * FT:.1f} m ({r.altitude_ft:.0f} ft), "
                f"true airspeed {r.airspeed_fps * FT:.2f} m/s ({r.airspeed_fps:.1f} ft/s)")

    def _build_trimmed(self, jsbsim_seed: int, turbulence: bool = True):
        r = self._r
        _quiet_jsbsim()
        fdm = _jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model(r.model):
            raise TrimError(f"JSBSim could not load the bundled aircraft {r.model!r}")
        fdm.set_dt(r.dt_int)
        for prop, value in r.fcs_overrides:
            try:
                fdm[prop] = value
            except KeyError:
                raise JSBSimConfigError(f"fcs_overrides: {self.aircraft} has no property {prop!r}") from None
        fdm["ic/h-sl-ft"] = r.altitude_ft
        fdm["ic/vt-fps"] = r.airspeed_fps
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/psi-true-rad"] = r.heading_rad
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        capture = _CaptureLogger()
        previous = _jsbsim.get_logger()
        _jsbsim.set_logger(capture)
        try:
            fdm.do_trim(1)
        except _jsbsim.BaseError as exc:
            reason = " ".join(t.strip() for t in capture.text if t.strip()) or str(exc)
            raise TrimError(
                f"JSBSim could not trim the {self._condition()}: {reason}. "
                f"Try another altitude_m / airspeed_mps (default: {AIRCRAFT_DEFAULTS[self.aircraft].altitude_m} m, "
                f"{AIRCRAFT_DEFAULTS[self.aircraft].airspeed_mps} m/s)."
            ) from None
        finally:
            _jsbsim.set_logger(previous)
        if r.fuel_freeze:
            fdm["propulsion/fuel_freeze"] = 1
        fdm["simulation/randomseed"] = int(jsbsim_seed)
        ttype, wind_fps, severity = r.turbulence
        if ttype and turbulence:
            fdm["atmosphere/turb-type"] = ttype
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = wind_fps
            fdm["atmosphere/turbulence/milspec/severity"] = severity
        return fdm

    # -- Plant protocol ---------------------------------------------------------------
    def reset(self, seed: int | None = None) -> np.ndarray:
        """Re-trim a fresh JSBSim instance; return the first measured state (n,), absolute.

        ``seed`` re-seeds measurement noise and turbulence; ``None`` continues this plant's
        random stream (so successive resets differ but the whole run is reproducible).
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        jsb_seed = int(self._rng.integers(0, 2**31 - 1))
        t0 = time.perf_counter()
        fdm = self._build_trimmed(jsb_seed)
        self.timings["trim"] = time.perf_counter() - t0
        r = self._r
        pm = fdm.get_property_manager()
        self._state_nodes = [_node(pm, s.prop, "states", s.name) for s in r.states]
        self._control_nodes = [_node(pm, c.prop, "controls", c.name) for c in r.controls]
        self._scales = np.array([s.scale for s in r.states])
        self._wrap = np.array([s.wrap for s in r.states])
        # the reported value wraps at 2 pi (or 360 deg) times the state's scale
        self._period = np.array([(360.0 if s.prop.endswith("-deg") else 2 * math.pi) * s.scale for s in r.states])
        self._fdm = fdm
        self.trim_commands = np.array([nd.get_double_value() for nd in self._control_nodes])
        lo = np.array([c.lo for c in r.controls]) - self.trim_commands
        hi = np.array([c.hi for c in r.controls]) - self.trim_commands
        self.u_min = np.minimum(np.maximum(r.u_min_cfg, lo), 0.0)
        self.u_max = np.maximum(np.minimum(r.u_max_cfg, hi), 0.0)
        self.trim_settings = {
            p: fdm[p] for p in (
                "fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm",
                "fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm",
                "fcs/throttle-cmd-norm", "aero/alpha-rad", "attitude/theta-rad",
            )
        }
        # A new flight: wrapped angles start in (-pi, pi], not on the last flight's branch.
        self._prev_raw = None
        raw = self._raw_state()
        self.x_trim = raw.copy()
        self.time = 0.0
        self.last_clamped = False
        self.last_u = np.zeros(len(r.controls))
        self.last_x = self._measure(raw)
        return self.last_x.copy()

    def step(self, u: np.ndarray) -> np.ndarray:
        """Hold the command deviation ``u`` (m,) for ``dt`` seconds; return the next measured state.

        ``u`` is clamped to ``[u_min, u_max]`` (``last_clamped`` tells whether it was) and the
        clamped value is kept in ``last_u``.
        """
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != self.u_trim.shape:
            raise ValueError(f"u must have {self.u_trim.size} entries ({', '.join(self.control_names)}), got {u.size}")
        if not np.all(np.isfinite(u)):
            raise ValueError(f"u contains NaN/inf: {u.tolist()}")
        applied = np.clip(u, self.u_min, self.u_max)
        self.last_clamped = bool(np.any(applied != u))
        self.last_u = applied
        for node, value in zip(self._control_nodes, self.trim_commands + applied):
            node.set_double_value(float(value))
        run = self._fdm.run
        for _ in range(self.substeps):
            if not run():
                raise RuntimeError(f"JSBSim stopped the simulation of the {self._condition()} at t={self.time:.2f} s")
        self.time += self.dt
        raw = self._raw_state()
        if not np.all(np.isfinite(raw)):
            bad = [n for n, v in zip(self.state_names, raw) if not math.isfinite(v)]
            raise RuntimeError(f"JSBSim state became NaN/inf ({bad}) at t={self.time:.2f} s")
        self.last_x = self._measure(raw)
        return self.last_x.copy()

    # -- truth ------------------------------------------------------------------------
    def truth_continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``(A, B)``: ``d/dt (x - x_trim) = A (x - x_trim) + B u`` (SI, u in norm)."""
        if self._truth_c is None:
            if self.linearization is None:
                raise TruthError("this plant was built with compute_truth=False; no truth available")
            r = self._r
            self._truth_c = map_linearization(self.linearization, r.states, r.controls, r.truth_ignore)
        A, B = self._truth_c
        return A.copy(), B.copy()

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """Discrete ``(A_d, B_d)`` at the design rate (zero-order hold of :meth:`truth_continuous`).

        ``x_{k+1} - x_trim = A_d (x_k - x_trim) + B_d u_k`` for small deviations.
        """
        if self._truth_d is None:
            self._truth_d = zoh(*self.truth_continuous(), self.dt)
        A, B = self._truth_d
        return A.copy(), B.copy()

    # -- internals ------------------------------------------------------------------
    def _raw_state(self) -> np.ndarray:
        raw = np.array([nd.get_double_value() for nd in self._state_nodes]) * self._scales
        if self._wrap.any():  # unwrap against the previous sample: continuous heading
            prev = self._prev_raw if self._prev_raw is not None else np.zeros_like(raw)
            half = self._period / 2
            d = (raw - prev + half) % self._period - half
            raw = np.where(self._wrap, prev + d, raw)
            self._prev_raw = raw.copy()
        return raw

    def _measure(self, raw: np.ndarray) -> np.ndarray:
        std = self._r.noise_std
        if np.any(std > 0):
            return raw + std * self._rng.standard_normal(raw.size)
        return raw

    @property
    def fdm(self):
        """The underlying ``jsbsim.FGFDMExec`` (read properties freely; writing may break trim)."""
        return self._fdm

    def __repr__(self) -> str:
        return (f"JSBSimPlant({self.aircraft}, n={len(self.state_names)}, m={len(self.control_names)}, "
                f"dt={self.dt:g} s, substeps={self.substeps})")


def _node(pm, prop: str, kind: str, name: str):
    node = pm.get_node(prop)
    if node is None:
        raise JSBSimConfigError(f"{kind}: {name!r} uses JSBSim property {prop!r}, which this aircraft does not have")
    return node


_UNIT_SUFFIXES = (("-rad_sec", "rad/s"), ("-deg_sec", "deg/s"), ("-rad", "rad"), ("-deg", "deg"),
                  ("-fps", "ft/s"), ("-ft", "ft"), ("-meters", "m"), ("-norm", "norm"))
_TO_SI = {("ft/s", FT): "m/s", ("ft", FT): "m", ("deg", math.pi / 180): "rad", ("deg/s", math.pi / 180): "rad/s"}


def _si_unit(s: StateSpec) -> str:
    """The unit of ``scale * fdm[prop]``, read off JSBSim's property-name suffix."""
    base = next((u for suffix, u in _UNIT_SUFFIXES if s.prop.split("[")[0].endswith(suffix)), None)
    if base is None:
        return "unknown" if s.scale == 1.0 else f"{s.scale:g} x JSBSim units"
    if s.scale == 1.0:
        return base
    for (b, k), si in _TO_SI.items():
        if b == base and abs(s.scale - k) < 1e-12 * k:
            return si
    return f"{s.scale:g} {base}"


def _linearize(fdm, dt_int: float) -> Linearization:
    """``FGLinearization`` of a freshly trimmed instance (it leaves dt at 0: restore it)."""
    t0 = time.perf_counter()
    lin = _jsbsim.FGLinearization(fdm)
    seconds = time.perf_counter() - t0
    fdm.set_dt(dt_int)  # JSBSim issue 989
    return Linearization(
        x_names=tuple(lin.x_names),
        x_units=tuple(lin.x_units),
        u_names=tuple(lin.u_names),
        u_units=tuple(lin.u_units),
        A=np.array(lin.system_matrix, dtype=float),
        B=np.array(lin.input_matrix, dtype=float),
        x0=np.array(lin.x0, dtype=float),
        u0=np.array(lin.u0, dtype=float),
        seconds=seconds,
    )


def truth_doublet_errors(
    plant: JSBSimPlant, amplitude: Sequence[float] | None = None, hold_s: float = 1.0, tail_s: float = 2.0
) -> dict[str, np.ndarray]:
    """How well the discrete truth predicts the nonlinear plant: one doublet per input.

    For input ``j`` a doublet ``+a_j`` for ``hold_s``, ``-a_j`` for ``hold_s``, then 0 for
    ``tail_s`` is flown from trim (``a`` defaults to the plant's limits ``u_max``) and
    predicted open loop by ``(A_d, B_d)``.  Returns, as (m, n) arrays (rows = inputs,
    columns = states):

    - ``'relative'``: rms prediction error / rms response, per doublet and state;
    - ``'normalized'``: rms prediction error / the largest rms response of that state over
      all the doublets (so tiny cross-couplings do not read as large errors);
    - ``'response_rms'``: rms response (SI).

    Resets the plant before and after; needs a noise-free, turbulence-free plant to mean much.
    """
    A, B = plant.truth()
    n, m = B.shape
    a = plant.u_max if amplitude is None else np.asarray(amplitude, dtype=float)
    k_hold, k_tail = int(round(hold_s / plant.dt)), int(round(tail_s / plant.dt))
    err = np.zeros((m, n))
    rms = np.zeros((m, n))
    for j in range(m):
        plant.reset()
        x_lin = np.zeros(n)
        sq_e, sq_r = np.zeros(n), np.zeros(n)
        for k in range(2 * k_hold + k_tail):
            u = np.zeros(m)
            u[j] = a[j] if k < k_hold else (-a[j] if k < 2 * k_hold else 0.0)
            dx = plant.step(u) - plant.x_trim
            x_lin = A @ x_lin + B @ plant.last_u
            sq_e += (dx - x_lin) ** 2
            sq_r += dx ** 2
        steps = 2 * k_hold + k_tail
        err[j], rms[j] = np.sqrt(sq_e / steps), np.sqrt(sq_r / steps)
    plant.reset()
    tiny = np.finfo(float).tiny
    return {
        "relative": err / np.maximum(rms, tiny),
        "normalized": err / np.maximum(rms.max(axis=0, keepdims=True), tiny),
        "response_rms": rms,
    }
