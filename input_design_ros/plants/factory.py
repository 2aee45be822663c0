"""One way to build a plant, its stabiliser and its description, for the experiments and the nodes.

The experiments (:class:`~input_design_ros.experiments.scenarios.Scenario`) and the ROS nodes read the same
``plant.*`` parameters; both build from them here, so neither imports the other:

- :func:`make_plant` builds a plant from the flat ``plant.*`` keys (prefix removed);
- :func:`make_stabilizer` gives the controller the initial data are flown under (and a bridge
  holds the vehicle with);
- :func:`plant_info` describes a plant as plain lists / floats for a planner that has none
  (with its truth ``A``, ``B`` where it has a small one, to score a fit against);
- :class:`InitialFlight` (re-exported from :mod:`~input_design_ros.plants.stabilizer`) flies the
  initial data one sample at a time, bit-identical to :func:`fly_initial_data`.

A ROS bridge flies its initial data as::

    plant = make_plant(params, seed)
    flight = InitialFlight(plant, seconds, share, seed, controller=make_stabilizer(plant))
    x = flight.x0
    # every timer tick k: x = plant.step(flight.command(k, x)); for k >= flight.steps the
    # command is the stabiliser's alone (hold-only mode)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .base import Plant, PlantConfigError
from .jsbsim_truth import TruthError
from .linear import FieldLinearPlant, LinearPlant
from .stabilizer import (
    STABILIZER_TYPES,
    InitialFlight,
    LQRStabilizer,
    StabilizerSettings,
    fly_initial_data,
    linear_plant_lqr,
)
from .two_mass import example_plant

__all__ = [
    "KINDS",
    "InitialFlight",
    "controller_info",
    "PlantConfigError",
    "fly_initial_data",
    "make_plant",
    "make_stabilizer",
    "plant_info",
]

KINDS = ("jsbsim", "example", "linear", "cylinder")

# Sections of a known linear plant's keys, nested ({disturbance: {std: ..}}) or flat and dotted
# (disturbance.std: .., as a ROS params file flattens them): the keys each one takes.
_SECTIONS = {"disturbance": ("std", "tau_s"), "stabilizer": ("type", "typical_deviation")}
_EXAMPLE_KEYS = ("noise_std", *_SECTIONS)
_LINEAR_KEYS = ("A", "B", "npz", "noise_std", "dt", "u_min", "u_max", "state_names", "control_names", "x0",
                "field_shape", *_SECTIONS)
# plant_info lists a plant's truth A, B only up to this many states (n^2 floats in a latched message).
TRUTH_MAX_STATES = 100


def make_plant(params: Mapping[str, Any], seed: int = 0) -> Plant:
    """Build the plant the flat ``plant.*`` parameters describe (``plant.`` prefix removed).

    ``kind`` chooses the plant:

    - ``"jsbsim"`` (default): a :class:`~input_design_ros.plants.jsbsim_plant.JSBSimPlant`; the
      other keys are :class:`~input_design_ros.plants.jsbsim_config.JSBSimPlantConfig` fields.
      Dotted keys, as a ROS params file flattens nested ones, are nested back one level
      (``turbulence.type: milspec`` -> ``turbulence: {type: milspec}``).
    - ``"example"``: the built-in two-mass system (:func:`~input_design_ros.plants.two_mass.example_plant`);
      key ``noise_std`` (process noise std, state units; default 0.01), and ``disturbance.*``,
      ``stabilizer.*`` as for ``linear``.
    - ``"linear"``: a known :class:`~input_design_ros.plants.linear.LinearPlant`
      ``x' = A x + B u + v``; ``A`` (n, n) and ``B`` (n, m) as lists of rows (or flat row-major
      lists, since ROS parameters cannot nest), or ``npz``: a path to an ``.npz`` with arrays
      ``A`` and ``B``; optional ``noise_std`` (>= 0, state units; default 0), ``dt`` (s; default
      1), ``u_min`` / ``u_max`` (scalar or (m,), absolute; default unbounded, but an initial
      flight needs finite limits), ``state_names`` (n,), ``control_names`` (m,), ``x0`` (n,)
      the state every reset starts from (default zeros).  With ``field_shape`` ``[rows, cols]``
      it is a :class:`~input_design_ros.plants.linear.FieldLinearPlant`: ``A``, ``B`` are the
      latent (q, q), (q, m) dynamics and the measured state is their lift into a rows x cols
      field (n = rows * cols), a field plant with exact truth.

      Both known linear kinds take two sections, nested (``disturbance: {std: 0.01}``) or dotted
      (``disturbance.std: 0.01``), "per state" meaning the latent state for a field plant:
      ``disturbance.std`` (>= 0, scalar or per state, state units; default 0 = off) and
      ``disturbance.tau_s`` (s, >= 0; default 0 = white): a coloured process disturbance added
      to the state update, outside the identification model (seeded by ``seed``; see
      :mod:`~input_design_ros.plants.linear`); ``stabilizer.type`` (``auto`` default: an LQR
      when ``A`` is open-loop unstable, spectral radius >= 1; ``lqr``; ``none``; the bare
      string ``stabilizer: lqr`` says the same) and ``stabilizer.typical_deviation`` (> 0,
      scalar or per state, state units: Bryson's weights; default derived, see
      :func:`~input_design_ros.plants.stabilizer.reach_deviation`) for :func:`make_stabilizer`.

    - ``"cylinder"``: flow past a rotating cylinder (:class:`~input_design_ros.plants.cylinder.CylinderPlant`,
      lbmpy); keys ``grid`` (``"320x160"``), ``reynolds``, ``length`` (``radius``/``diameter``),
      ``u_lattice``, ``spinup``, ``max_rate``, ``u_max``, ``cache_dir``, ``threads``.

    ``seed`` seeds the plant's noise (and turbulence); it overrides a ``seed`` key.  Raises
    :class:`PlantConfigError` (a ``ValueError``) naming the field and the fix.
    """
    if not isinstance(params, Mapping):
        raise PlantConfigError(f"plant parameters must be a mapping of plant.* keys, got {type(params).__name__}")
    cfg = dict(params)
    kind = cfg.pop("kind", "jsbsim")
    if kind == "jsbsim":
        from .jsbsim_plant import JSBSimPlant

        return JSBSimPlant(_nest_dotted(cfg), seed=seed)
    if kind == "example":
        cfg = _nest_sections(cfg)
        _check_keys("example", cfg, _EXAMPLE_KEYS)

        plant = example_plant(seed=seed, noise_std=_noise_std(cfg.get("noise_std", 0.01)))
        plant.kind = "example"  # a LinearPlant; plant_info reports what it was built as
        n = plant.A.shape[0]
        std, tau_s = _disturbance(cfg.get("disturbance"), n)
        if np.any(std > 0):  # restarts the disturbance from the seed: as if built with it
            plant.set_disturbance(std, tau_s)
        plant.stabilizer_settings = _stabilizer_settings(cfg.get("stabilizer"), n)
        return plant
    if kind == "linear":
        return _linear_plant(cfg, seed)
    if kind == "cylinder":
        from .cylinder import CylinderPlant

        return CylinderPlant(cfg, seed=seed)
    raise PlantConfigError(f"plant.kind: {kind!r} is not a plant kind; use one of {', '.join(map(repr, KINDS))}")


def make_stabilizer(plant) -> LQRStabilizer:
    """The controller initial data are flown under: ``u = -K (x - x_trim)``, (n,) -> (m,).

    Plants with a truth linearisation (JSBSim aircraft) get
    :meth:`LQRStabilizer.from_plant` (an LQR on their discrete truth).  Known linear plants
    (``linear``, ``example``) that are open-loop stable (spectral radius of ``A`` < 1) need no
    stabiliser and get a zero gain about ``x_trim``, so their initial data are the excitation
    alone; an unstable one gets a Bryson LQR on its exact ``A``, ``B``
    (:func:`~input_design_ros.plants.stabilizer.linear_plant_lqr`; ``plant.stabilizer.*``
    chooses otherwise).  Other plants (the cylinder) get a zero gain.  Uses the plant's
    ``x_trim`` and limits as its last reset left them (a JSBSim plant trims to the same point
    at every reset).  Raises :class:`PlantConfigError` for an LQR the limits cannot weigh
    (unbounded inputs) or an unstabilisable plant.
    """
    if hasattr(plant, "linearization"):
        return LQRStabilizer.from_plant(plant)
    if isinstance(plant, LinearPlant):
        try:
            lqr = linear_plant_lqr(plant, plant.stabilizer_settings)
        except ValueError as exc:
            raise PlantConfigError(f"plant.stabilizer: {exc}") from None
        if lqr is not None:
            return lqr
    return LQRStabilizer(np.zeros((len(plant.control_names), len(plant.state_names))),
                         np.asarray(plant.x_trim, float))


def controller_info(stabilizer: LQRStabilizer) -> dict[str, Any]:
    """The vehicle controller ``u = u_ref - K (x - x_ref)`` as plant_info keys (flat lists of
    floats): ``feedback_gain`` K (m, n) row-major, ``feedback_x_ref`` (n,), ``feedback_u_ref``
    (m,) - what a planner exciting on top of that controller (additive) must know."""
    K = np.asarray(stabilizer.K, float)
    return {"feedback_gain": [float(v) for v in K.ravel()],
            "feedback_x_ref": [float(v) for v in np.ravel(stabilizer.x_ref)],
            "feedback_u_ref": [0.0] * K.shape[0]}  # the stabiliser commands deviations from trim


def plant_info(plant) -> dict[str, Any]:
    """What a planner without the plant must know of it, as plain (YAML/JSON-safe) values.

    Keys (also the planner's parameter names): ``state_names`` (n,) and ``control_names`` (m,)
    lists of str; ``dt`` float (s); ``x_trim`` (n,) absolute state at the operating point (SI);
    ``u_trim``, ``u_min``, ``u_max`` (m,) in the plant's command units (``u_min``/``u_max`` may
    be +-inf for an unbounded linear plant); plus ``kind`` and ``aircraft`` where known.

    ``truth_A`` (n * n) and ``truth_B`` (n * m), flat row-major lists of floats, where the
    plant has a truth of at most :data:`TRUTH_MAX_STATES` states (so a planner can score its
    fit): a known linear plant's exact discrete ``x' = A x + B u`` (``linear``, ``example``),
    a JSBSim aircraft's linearisation at trim, discretised at ``dt``, about ``x_trim`` (already
    computed when the plant was built; none with ``compute_truth: false``).  Field plants (whose
    truth is latent) and the cylinder have none.
    """
    info: dict[str, Any] = {}
    kind = getattr(plant, "kind", None)
    if kind is not None:
        info["kind"] = str(kind)
    aircraft = getattr(plant, "aircraft", None)
    if aircraft is not None:
        info["aircraft"] = str(aircraft)
    field_shape = getattr(plant, "field_shape", None)
    if field_shape is not None:
        # A field plant's n values are not listed (a 1 MB YAML message): its states are the field,
        # row-major, named by fields.field_names; no trim (identify about the mean or zero).
        info["field_shape"] = [int(v) for v in field_shape]
    else:
        info["state_names"] = [str(s) for s in plant.state_names]
    info["control_names"] = [str(c) for c in plant.control_names]
    info["dt"] = float(plant.dt)
    for key in ("u_trim", "u_min", "u_max") if field_shape is not None else ("x_trim", "u_trim", "u_min", "u_max"):
        info[key] = [float(v) for v in np.asarray(getattr(plant, key), dtype=float).ravel()]
    truth = None if field_shape is not None else _small_truth(plant)
    if truth is not None:
        info["truth_A"], info["truth_B"] = ([float(v) for v in M.ravel()] for M in truth)
    return info


# -- helpers ----------------------------------------------------------------------------

def _small_truth(plant) -> tuple[np.ndarray, np.ndarray] | None:
    """The plant's discrete truth (A (n, n), B (n, m)) on its own state vector, or None."""
    if len(plant.state_names) > TRUTH_MAX_STATES:
        return None
    if isinstance(plant, LinearPlant):
        A, B = plant.truth()
    elif getattr(plant, "linearization", None) is not None:
        try:  # mapped and discretised once, then cached by the plant
            A, B = plant.truth()
        except TruthError:  # a state the linearisation does not reach: no truth, not an error
            return None
    else:
        return None
    n, m = len(plant.state_names), len(plant.control_names)
    return (A, B) if A.shape == (n, n) and B.shape == (n, m) else None


def _check_keys(kind: str, cfg: Mapping[str, Any], known: tuple[str, ...]) -> None:
    unknown = sorted(set(cfg) - set(known))
    if unknown:
        raise PlantConfigError(
            f"plant: unknown key(s) {['plant.' + k for k in unknown]} for plant.kind {kind!r}; "
            f"known keys: {', '.join('plant.' + k for k in ('kind', *known))}"
        )


def _nest_dotted(cfg: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in cfg.items():
        head, dot, tail = str(key).partition(".")
        if dot:
            nested.setdefault(head, {})[tail] = value
        else:
            out[key] = value
    for head, sub in nested.items():
        if head in out:
            raise PlantConfigError(
                f"plant.{head} is given both as a value and as plant.{head}.* keys "
                f"({sorted(sub)}); give one of them"
            )
        out[head] = sub
    return out


def _nest_sections(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``cfg`` with each of :data:`_SECTIONS`' dotted keys (``disturbance.std``) nested under its
    head; other keys, dotted or not, untouched (so an unknown one is reported as written)."""
    out: dict[str, Any] = {}
    dotted: dict[str, dict[str, Any]] = {}
    for key, value in cfg.items():
        head, dot, tail = str(key).partition(".")
        if dot and head in _SECTIONS:
            dotted.setdefault(head, {})[tail] = value
        else:
            out[key] = value
    for head, sub in dotted.items():
        given = out.get(head)
        if head == "stabilizer" and isinstance(given, str) and "type" not in sub:
            sub = {"type": given, **sub}  # plant.stabilizer: lqr beside plant.stabilizer.typical_deviation
        elif given is not None:
            raise PlantConfigError(
                f"plant.{head} is given both as a value and as plant.{head}.* keys "
                f"({sorted(sub)}); give one of them"
            )
        out[head] = sub
    return out


def _section(head: str, value: Any) -> dict[str, Any]:
    """The section ``plant.<head>`` as a dict of its known keys (None: empty)."""
    if value is None:
        return {}
    known = _SECTIONS[head]
    if not isinstance(value, Mapping):
        raise PlantConfigError(
            f"plant.{head} must be a mapping of {', '.join(known)} (or the dotted keys "
            f"{', '.join(f'plant.{head}.{k}' for k in known)}), got {value!r}"
        )
    unknown = sorted(set(map(str, value)) - set(known))
    if unknown:
        raise PlantConfigError(
            f"plant.{head}: unknown key(s) {[f'plant.{head}.{k}' for k in unknown]}; known keys: "
            f"{', '.join(f'plant.{head}.{k}' for k in known)}"
            + (" (it is seeded by the plant's seed)" if head == "disturbance" and "seed" in unknown else "")
        )
    return {str(k): v for k, v in value.items()}


def _per_state(field: str, value: Any, n: int, positive: bool) -> np.ndarray:
    """A number or n numbers (one per state), finite and >= 0 (> 0 if ``positive``), as (n,)."""
    bound = "> 0" if positive else ">= 0"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlantConfigError(f"{field} must be a number or {n} numbers {bound} (one per state, state "
                               f"units), got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise PlantConfigError(f"{field} must be a number or {n} numbers (one per state, state units), "
                               f"got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0 if positive else arr < 0):
        raise PlantConfigError(f"{field} must be finite numbers {bound} (state units), got {arr.tolist()}")
    return arr


def _disturbance(value: Any, n: int) -> tuple[np.ndarray, float]:
    """``plant.disturbance`` -> (std (n,), tau_s); std 0 (off) unless given."""
    sec = _section("disturbance", value)
    std = _per_state("plant.disturbance.std", sec.get("std", 0.0), n, positive=False)
    tau_s = sec.get("tau_s", 0.0)
    try:
        tau_s = float(tau_s)
    except (TypeError, ValueError):
        raise PlantConfigError(f"plant.disturbance.tau_s must be a time constant in seconds (>= 0; 0 = white), "
                               f"got {tau_s!r}") from None
    if not math.isfinite(tau_s) or tau_s < 0:
        raise PlantConfigError(f"plant.disturbance.tau_s must be a time constant in seconds (>= 0; 0 = white), "
                               f"got {tau_s!r}")
    return std, tau_s


def _stabilizer_settings(value: Any, n: int) -> StabilizerSettings:
    """``plant.stabilizer`` (a section, or the bare type as a string) -> its settings."""
    sec = _section("stabilizer", {"type": value} if isinstance(value, str) else value)
    kind = sec.get("type", "auto")
    if kind not in STABILIZER_TYPES:
        raise PlantConfigError(f"plant.stabilizer.type: {kind!r} is not one of {', '.join(STABILIZER_TYPES)} "
                               f"(auto: an LQR only when the plant is open-loop unstable)")
    dev = sec.get("typical_deviation")
    if dev is not None:
        dev = tuple(_per_state("plant.stabilizer.typical_deviation", dev, n, positive=True).tolist())
    return StabilizerSettings(type=kind, typical_deviation=dev)


def _noise_std(value: Any, field: str = "plant.noise_std") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PlantConfigError(f"{field} must be a number >= 0 (state units), got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise PlantConfigError(f"{field} must be a finite number >= 0 (state units), got {value!r}")
    return v


def _matrix(field: str, value: Any, rows: int | None = None) -> np.ndarray:
    """``value`` as a finite 2-D float array; a flat list is read row-major (``rows`` known or square)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlantConfigError(f"{field} must be a list of rows of numbers, got {value!r}") from None
    if arr.ndim == 1 and arr.size:
        if rows is None:
            n = math.isqrt(arr.size)
            if n * n != arr.size:
                raise PlantConfigError(
                    f"{field}: a flat list must have n*n entries (row-major), got {arr.size}; "
                    f"or give a list of rows"
                )
            rows = n
        if arr.size % rows:
            raise PlantConfigError(
                f"{field}: a flat list must have a multiple of {rows} entries (row-major, {rows} rows), "
                f"got {arr.size}; or give a list of rows"
            )
        arr = arr.reshape(rows, -1)
    if arr.ndim != 2 or arr.size == 0:
        raise PlantConfigError(f"{field} must be a non-empty list of rows (a matrix), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PlantConfigError(f"{field} must be finite numbers")
    return arr


def _model(cfg: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    if "npz" in cfg:
        if "A" in cfg or "B" in cfg:
            raise PlantConfigError("plant: give plant.A and plant.B, or plant.npz, not both")
        A_raw, B_raw = _load_npz(Path(str(cfg["npz"])).expanduser())
        a_field, b_field = "plant.npz array A", "plant.npz array B"
    else:
        missing = [k for k in ("A", "B") if k not in cfg]
        if missing:
            raise PlantConfigError(
                f"plant.kind 'linear' needs {' and '.join('plant.' + k for k in missing)}: give plant.A (n x n) "
                f"and plant.B (n x m) as lists of rows, or plant.npz (a path to an .npz with arrays A and B)"
            )
        A_raw, B_raw = cfg["A"], cfg["B"]
        a_field, b_field = "plant.A", "plant.B"
    A = _matrix(a_field, A_raw)
    n = A.shape[0]
    if A.shape != (n, n):
        raise PlantConfigError(f"{a_field} must be square (n x n), got {A.shape[0]} x {A.shape[1]}")
    B = _matrix(b_field, B_raw, rows=n)
    if B.shape[0] != n:
        raise PlantConfigError(
            f"{b_field} must have one row per state: A is {n} x {n} but B is {B.shape[0]} x {B.shape[1]}"
        )
    return A, B


def _load_npz(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise PlantConfigError(f"plant.npz: cannot read {path} as an .npz with arrays A and B: {exc}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise PlantConfigError(f"plant.npz: {path} is a single array, not an .npz; save numpy.savez(path, A=A, B=B)")
    with data:
        missing = [k for k in ("A", "B") if k not in data.files]
        if missing:
            raise PlantConfigError(
                f"plant.npz: {path} has no array(s) {missing} (it has {sorted(data.files)}); "
                f"save the model with numpy.savez(path, A=A, B=B)"
            )
        return data["A"], data["B"]


def _limit(field: str, value: Any, m: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(m, default)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlantConfigError(f"{field} must be a number or {m} numbers (one per input), got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,) or np.any(np.isnan(arr)):
        raise PlantConfigError(f"{field} must be a number or {m} numbers (one per input), got {value!r}")
    return arr


def _names(field: str, value: Any, size: int, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str) or not hasattr(value, "__len__"):
        raise PlantConfigError(f"{field} must be a list of {size} names (one per {what}), got {value!r}")
    names = tuple(str(v) for v in value)
    if len(names) != size:
        raise PlantConfigError(f"{field} must have {size} names (one per {what}), got {len(names)}")
    dup = sorted({s for s in names if names.count(s) > 1})
    if dup:
        raise PlantConfigError(f"{field}: duplicate name(s) {dup}")
    return names


def _field_shape(value: Any) -> tuple[int, int]:
    try:
        rows, cols = (int(v) for v in value)
    except (TypeError, ValueError):
        raise PlantConfigError(f"plant.field_shape must be [rows, cols] (two integers), got {value!r}") from None
    if rows < 1 or cols < 1 or [rows, cols] != [float(v) for v in value]:
        raise PlantConfigError(f"plant.field_shape must be two positive integers [rows, cols], got {value!r}")
    return rows, cols


def _linear_plant(cfg: Mapping[str, Any], seed: int) -> LinearPlant:
    cfg = _nest_sections(cfg)
    _check_keys("linear", cfg, _LINEAR_KEYS)
    A, B = _model(cfg)
    n, m = B.shape
    # Sizes per dynamic state: a field plant's latent one (its disturbance and LQR live there).
    disturbance_std, disturbance_tau_s = _disturbance(cfg.get("disturbance"), n)
    stabilizer = _stabilizer_settings(cfg.get("stabilizer"), n)
    field_shape = None
    if cfg.get("field_shape") is not None:
        field_shape = _field_shape(cfg["field_shape"])
        if field_shape[0] * field_shape[1] < n:
            raise PlantConfigError(f"plant.field_shape {list(field_shape)} has fewer values than the {n} latent "
                                   f"states of plant.A")
        for key in ("x0", "state_names"):
            if cfg.get(key) is not None:
                raise PlantConfigError(f"plant.{key} does not apply to a field plant (plant.field_shape): "
                                       f"it starts at rest and its states are the field's values")
    dt = cfg.get("dt", 1.0)
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise PlantConfigError(f"plant.dt must be the sample period in seconds (> 0), got {dt!r}") from None
    if not math.isfinite(dt) or dt <= 0:
        raise PlantConfigError(f"plant.dt must be the sample period in seconds (> 0), got {dt!r}")
    u_min = _limit("plant.u_min", cfg.get("u_min"), m, -math.inf)
    u_max = _limit("plant.u_max", cfg.get("u_max"), m, math.inf)
    if np.any(u_min > u_max):
        raise PlantConfigError(f"plant.u_min must be <= plant.u_max, got {u_min.tolist()} > {u_max.tolist()}")
    x0 = cfg.get("x0")
    if x0 is not None:
        try:
            x0 = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            raise PlantConfigError(f"plant.x0 must be {n} numbers (one per state), got {x0!r}") from None
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            raise PlantConfigError(f"plant.x0 must be {n} finite numbers (one per state), got {x0.tolist()}")
    plant = (LinearPlant if field_shape is None else partial(FieldLinearPlant, field_shape=field_shape))(
        A, B,
        noise_std=_noise_std(cfg.get("noise_std", 0.0)),
        dt=dt,
        x0=x0,
        u_min=u_min,
        u_max=u_max,
        state_names=_names("plant.state_names", cfg.get("state_names"), n, "state"),
        control_names=_names("plant.control_names", cfg.get("control_names"), m, "input"),
        seed=seed,
        disturbance_std=disturbance_std,
        disturbance_tau_s=disturbance_tau_s,
    )
    plant.stabilizer_settings = stabilizer
    return plant
