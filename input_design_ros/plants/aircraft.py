"""Per-aircraft defaults for :class:`~input_design_ros.plants.jsbsim_plant.JSBSimPlant`.

Everything the plant reports is SI (m, m/s, rad, rad/s); JSBSim's properties are in
ft, ft/s, deg or rad, so every state names its property and the factor that converts it.
Controls are JSBSim's normalised pilot commands, applied *on top of* the trimmed values, so
a control value is a deviation in normalised command units (no conversion).

Default state vector (both aircraft, 9 states, deviation from trim is what the truth models)::

    vt     true airspeed          m/s    velocities/vt-fps  x 0.3048
    alpha  angle of attack        rad    aero/alpha-rad
    beta   sideslip               rad    aero/beta-rad
    phi    roll angle             rad    attitude/phi-rad
    theta  pitch angle            rad    attitude/theta-rad
    p      body roll rate         rad/s  velocities/p-rad_sec
    q      body pitch rate        rad/s  velocities/q-rad_sec
    r      body yaw rate          rad/s  velocities/r-rad_sec
    h      altitude above MSL     m      position/h-sl-ft   x 0.3048

Why these: they are exactly the states of JSBSim's ``FGLinearization`` that feed back into
the dynamics (Vt, Alpha, Theta, Q, Beta, Phi, P, R, Alt), so the discrete truth model on this
vector is closed.  Heading, latitude and longitude are left out: nothing depends on them
(their columns of A are zero), they only integrate.  Body velocities ``u, v, w`` (the Cessna
demo's choice) are available by name but are *not* added on top of ``vt, alpha, beta``: to
first order they are linear combinations of them, which would make ``Z Z^T`` singular for
least squares.  ``psi`` is available by name too (unwrapped, so it never jumps by 2 pi).

Default controls (both aircraft): ``elevator, aileron, rudder, throttle`` =
``fcs/elevator-cmd-norm, fcs/aileron-cmd-norm, fcs/rudder-cmd-norm, fcs/throttle-cmd-norm[0]``.

F-16 (``f16``): 3000 m, 150 m/s true airspeed (Mach 0.46), 15 Hz design rate (the paper's),
120 Hz integration.  The fly-by-wire is bypassed (``fcs/fbw-override = 1``) so the commands
move the surfaces directly, like the paper's AeroBench model (a bare airframe driven by
surface deflections); the yaw damper, which the override does not bypass, stays in.  At this
condition the bare airframe is stable (short period -0.81 +- 0.66j rad/s, phugoid lightly
damped).  With the fly-by-wire on, its PID integrators would be hidden states the truth
model cannot see.  Limits: the paper's +-1 deg of surface deflection around trim,
converted with the FCS file's surface scaling:

- elevator: ``elevator-pos-rad = 0.436 * norm``  ->  1 deg = 0.0400
- aileron: ``0.375 rad * mach gain (1 - 0.85 M = 0.61 at M 0.46) * norm``  ->  1 deg = 0.076
- rudder: ``0.524 * norm``  ->  1 deg = 0.0333 (the yaw damper then takes back ~25 % of it
  within one design step)
- throttle: +-0.05 (throttle-cmd-norm; the F-16's FCS doubles it into throttle-pos-norm).

The aileron figure depends on Mach; re-derive it (``test_jsbsim_plant`` measures it) when
flying elsewhere.

Cessna 172P (``c172p``): 1200 m, 55 m/s true airspeed (107 kt, throttle 0.72), 10 Hz design
rate, 120 Hz integration.  Why 10 Hz and not the live demo's 2 Hz: the fastest modes at this
condition are the roll subsidence (time constant 0.15 s) and the short period (7 rad/s,
1.1 Hz); at 2 Hz both decay within one sample, so a model sampled that slowly sees only the
slow modes and the stabiliser cannot damp anything.  10 Hz puts ~4.5 samples per short-period
half-cycle and is still slow enough for 25-step plans to span 2.5 s.  Limits: about +-1 deg of
surface, +-0.1 throttle:

- elevator +-0.05 (23 deg per unit down, 28 up: 1.15 deg / 1.4 deg),
- aileron +-0.03: the c172p's aileron map changes slope by a third at zero command
  (15 deg per unit one way, 20 the other) and the trim sits at +0.033, so this keeps the
  aileron on one side of that kink (0.45-0.6 deg),
- rudder +-0.05 (16 deg per unit: 0.8 deg),
- throttle +-0.1.

Known limits of the truth model (``FGLinearization``), measured in ``test_jsbsim_plant``:
the engine is quasi-steady in it (the F-16's spool-up and the Cessna's manifold/propeller lag
are not states), so the throttle column is the least accurate; and JSBSim integrates a
command one integration step after it is set (1/8 of a design step for the F-16), which the
ZOH model cannot represent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

FT = 0.3048  # metres per foot
DEG = math.pi / 180.0


@dataclass(frozen=True)
class StateSpec:
    """One reported state: ``value_SI = scale * fdm[prop]``.

    ``wrap``: an angle that JSBSim wraps to [0, 2 pi) (heading); the plant unwraps it so the
    reported value is continuous.  ``typical_deviation`` (SI) is a size of excursion from trim
    that is "a lot" for this state: the stabiliser's default LQR weight (Bryson's rule).
    """

    name: str
    prop: str
    scale: float = 1.0
    wrap: bool = False
    typical_deviation: float | None = None


@dataclass(frozen=True)
class ControlSpec:
    """One input: a normalised JSBSim command (deviation from trim), ``[lo, hi]`` its
    physical absolute range (``[-1, 1]`` for surfaces, ``[0, 1]`` for throttle)."""

    name: str
    prop: str
    lo: float = -1.0
    hi: float = 1.0


# States the plant knows by name; a config may list names only, or give (name, property,
# scale) triples for anything else JSBSim offers.
STATE_CATALOGUE: dict[str, StateSpec] = {
    s.name: s
    for s in (
        StateSpec("vt", "velocities/vt-fps", FT, typical_deviation=5.0),
        StateSpec("alpha", "aero/alpha-rad", 1.0, typical_deviation=2 * DEG),
        StateSpec("beta", "aero/beta-rad", 1.0, typical_deviation=2 * DEG),
        StateSpec("phi", "attitude/phi-rad", 1.0, typical_deviation=3 * DEG),
        StateSpec("theta", "attitude/theta-rad", 1.0, typical_deviation=2 * DEG),
        StateSpec("psi", "attitude/psi-rad", 1.0, wrap=True, typical_deviation=10 * DEG),
        StateSpec("p", "velocities/p-rad_sec", 1.0, typical_deviation=5 * DEG),
        StateSpec("q", "velocities/q-rad_sec", 1.0, typical_deviation=5 * DEG),
        StateSpec("r", "velocities/r-rad_sec", 1.0, typical_deviation=5 * DEG),
        StateSpec("h", "position/h-sl-ft", FT, typical_deviation=10.0),
        StateSpec("u", "velocities/u-fps", FT, typical_deviation=5.0),
        StateSpec("v", "velocities/v-fps", FT, typical_deviation=2.0),
        StateSpec("w", "velocities/w-fps", FT, typical_deviation=2.0),
        # The reference's F-16 state vector also has the position and the engine: they are
        # here by name for that scenario; FGLinearization has no truth for them (its engine
        # is quasi-steady), so a plant reporting them has no truth() - truth_of() a subset.
        StateSpec("pn", "position/distance-from-start-lat-mt", 1.0, typical_deviation=100.0),
        StateSpec("pe", "position/distance-from-start-lon-mt", 1.0, typical_deviation=100.0),
        StateSpec("pow", "propulsion/engine/n2", 1.0, typical_deviation=5.0),
    )
}

CONTROL_CATALOGUE: dict[str, ControlSpec] = {
    c.name: c
    for c in (
        ControlSpec("elevator", "fcs/elevator-cmd-norm", -1.0, 1.0),
        ControlSpec("aileron", "fcs/aileron-cmd-norm", -1.0, 1.0),
        ControlSpec("rudder", "fcs/rudder-cmd-norm", -1.0, 1.0),
        ControlSpec("throttle", "fcs/throttle-cmd-norm[0]", 0.0, 1.0),
    )
}

DEFAULT_STATES = ("vt", "alpha", "beta", "phi", "theta", "p", "q", "r", "h")
DEFAULT_CONTROLS = ("elevator", "aileron", "rudder", "throttle")


@dataclass(frozen=True)
class AircraftDefaults:
    """What a config may leave out for one aircraft (SI, limits in normalised command units)."""

    model: str
    altitude_m: float
    airspeed_mps: float
    design_rate_hz: float
    integration_rate_hz: float
    states: tuple[str, ...]
    controls: tuple[str, ...]
    u_max: tuple[float, ...]  # symmetric deviation limits, same order as controls
    fcs_overrides: dict[str, float] = field(default_factory=dict)
    note: str = ""


AIRCRAFT_DEFAULTS: dict[str, AircraftDefaults] = {
    "f16": AircraftDefaults(
        model="f16",
        altitude_m=3000.0,
        airspeed_mps=150.0,
        design_rate_hz=15.0,
        integration_rate_hz=120.0,
        states=DEFAULT_STATES,
        controls=DEFAULT_CONTROLS,
        u_max=(0.0400, 0.076, 0.0333, 0.05),
        fcs_overrides={"fcs/fbw-override": 1.0},
        note="bare airframe (FBW bypassed), +-1 deg surfaces around trim, as in the paper",
    ),
    "c172p": AircraftDefaults(
        model="c172p",
        altitude_m=1200.0,
        airspeed_mps=55.0,
        design_rate_hz=10.0,
        integration_rate_hz=120.0,
        states=DEFAULT_STATES,
        controls=DEFAULT_CONTROLS,
        u_max=(0.05, 0.03, 0.05, 0.1),
        note="about +-1 deg surfaces around trim, aileron kept off its zero-command kink",
    ),
}
