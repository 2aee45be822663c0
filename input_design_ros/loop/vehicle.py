"""The vehicle's side of a flight: what flies each sample, decided as a vehicle would.

:class:`VehicleSide` is the simulator bridge's rule without ROS (the batch flight loop runs the
same object): the newest command through the :class:`~input_design_ros.loop.command_gate.CommandGate`;
in replace mode it is the input, in additive mode it is added to the vehicle's own controller
(the limits then apply to the sum); nobody commanding means the controller flies.  The vehicle
also keeps its **own envelope**, independent of the planner: while a measured state is outside
it (until every state is back inside the hysteresis band) commands are ignored and the
controller flies, counted as ``envelope_overrides``.
"""

from __future__ import annotations

import numpy as np

from .command_gate import COMMANDED, STABILISER, CommandGate
from .envelope import FlightEnvelope

ENVELOPE = "envelope"  # who flew a sample: the controller, because the vehicle's envelope said so


class VehicleSide:
    """gate: the command gate (``additive`` set for additive excitation); controller(k, x) (m,)
    the vehicle's own command at sample k from state x (n,) (the bridge's initial flight, then
    its stabiliser); envelope: the vehicle's own, or None; dt [s]."""

    def __init__(self, gate: CommandGate, controller, envelope: FlightEnvelope | None, dt: float):
        self.gate = gate
        self.controller = controller
        self.envelope = envelope
        self.dt = dt
        self.protecting = False
        self.counts = {"envelope_overrides": 0, "envelope_protections": 0}

    def input_for(self, k: int, stamp_ns: int, x: np.ndarray, x_prev: np.ndarray | None,
                  u_prev: np.ndarray | None) -> tuple[np.ndarray, str]:
        """The input (m,) to hold over sample k (stamped ``stamp_ns``) from measured state x (n,)
        (x_prev (n,) the one before, for rates; u_prev (m,) the input applied over the last
        sample), and who flies it: COMMANDED, STABILISER or ENVELOPE."""
        cmd, who = self.gate.select(stamp_ns, u_prev)
        if self.envelope is not None:
            if self.envelope.breaches(x, x_prev, self.dt, stamp_ns):
                if not self.protecting:
                    self.counts["envelope_protections"] += 1
                self.protecting = True
            elif self.protecting and self.envelope.inside_band(x, x_prev, self.dt):
                self.protecting = False
        own = np.asarray(self.controller(k, x), float)
        if cmd is None:
            return own, STABILISER
        if self.protecting:
            self.counts["envelope_overrides"] += 1
            return own, ENVELOPE
        if self.gate.additive:
            return self.gate.limit_sum(own + cmd, u_prev), COMMANDED
        return cmd, COMMANDED
