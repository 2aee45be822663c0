"""The demo's eyes: a node that listens to the figures every other node publishes.

It keeps the newest ``/diagnostics`` status of each node, every epoch's figures, the
identifier's newest uncertainty, every abort event the planner publishes (latched, so none is
missed by joining late) and the newest ``/clock`` (with the bridge's figures or plant_info: the
flight's sim time), and calls back on each new epoch and abort (the demo prints a status
line).  Nothing here steers the graph.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from . import messages as M

# The planner's abort events, one YAML document each (reason, t_s, state, value, limit, ...) on a
# latched topic whose depth keeps every event of a flight for a late joiner.
ABORT_KEYS = ("reason", "t_s", "state", "value", "limit")
BRIDGE_STATUS = "input_design: sim_bridge"


class Monitor(Node):
    def __init__(self, on_epoch: Callable[[dict], None] | None = None,
                 on_status: Callable[[str, dict], None] | None = None,
                 on_abort: Callable[[dict], None] | None = None, lockstep: bool = False):
        """``lockstep``: the bridge's time starts at 0 (else its figures tell when it started)."""
        super().__init__("demo_monitor")
        self.status: dict[str, dict] = {}
        self.epochs: list[dict] = []
        self.uncertainty: dict = {}
        self.aborts: list[dict] = []
        self.clock_ns: int | None = None  # the newest sim stamp heard: /clock, the figures' stamps
        self._bridge_start_ns: int | None = 0 if lockstep else None  # the bridge's sample 0 on its clock
        self.on_epoch, self.on_status, self.on_abort = on_epoch, on_status, on_abort
        self.create_subscription(DiagnosticArray, M.DIAGNOSTICS, self._diag, M.VIEW_QOS)
        self.create_subscription(JointState, M.EPOCH, self._epoch, M.EVENTS_QOS)
        self.create_subscription(JointState, M.UNCERTAINTY, self._uncertainty, M.VIEW_QOS)
        self.create_subscription(String, M.ABORT, self._abort, M.EVENTS_QOS)
        self.create_subscription(Clock, M.CLOCK, self._on_clock, M.CLOCK_QOS)
        self.create_subscription(String, M.PLANT_INFO, self._plant_info, M.LATCHED_QOS)

    def _diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.status[s.name] = {kv.key: kv.value for kv in s.values}
            if s.name == BRIDGE_STATUS:
                try:  # the bridge stamps its figures on its sample grid: start = stamp - sim time
                    sim_ns = int(round(float(self.status[s.name]["sim_time_s"]) * 1e9))
                except (KeyError, ValueError):
                    sim_ns = 0
                if sim_ns > 0:  # before its first step a real-time bridge's start is not set yet
                    self._bridge_start_ns = M.from_time(msg.header.stamp) - sim_ns
            if self.on_status is not None:
                self.on_status(s.name, self.status[s.name])

    def _epoch(self, msg: JointState) -> None:
        stamp, names, values = M.named_values(msg)
        record = dict(zip(names, values), start_s=stamp / 1e9)
        record.update(self.uncertainty_now())
        self.epochs.append(record)
        if self.on_epoch is not None:
            self.on_epoch(record)

    def _uncertainty(self, msg: JointState) -> None:
        stamp, names, values = M.named_values(msg)
        self.uncertainty = dict(zip(names, values), stamp_s=stamp / 1e9)
        self._heard(stamp)  # the identifier's newest sample: sim time before this hears the bridge

    def _abort(self, msg: String) -> None:
        try:
            data = yaml.safe_load(msg.data)
        except yaml.YAMLError:
            data = None
        if not isinstance(data, dict):
            data = {"reason": str(msg.data).strip()}
        event = {key: data.get(key) for key in ABORT_KEYS}
        event.update((k, v) for k, v in data.items() if k not in event)
        self.aborts.append(event)
        if self.on_abort is not None:
            self.on_abort(event)

    def _plant_info(self, msg: String) -> None:
        try:
            info = M.parse_yaml_string(msg)
        except (ValueError, yaml.YAMLError):
            return
        if info.get("mode") == "lockstep" and self._bridge_start_ns is None:
            self._bridge_start_ns = 0  # lockstep time starts at 0

    def _on_clock(self, msg: Clock) -> None:
        self._heard(M.from_time(msg.clock))

    def _heard(self, stamp_ns: int) -> None:
        if stamp_ns > 0 and (self.clock_ns is None or stamp_ns > self.clock_ns):
            self.clock_ns = stamp_ns

    def uncertainty_now(self) -> dict:
        return {f"now_{k}": v for k, v in self.uncertainty.items()}

    def sim_time_s(self) -> float:
        """The flight's sim time now (seconds from the bridge's first sample): the newest sim
        stamp heard (``/clock``; the identifier's figures, which may be heard first) against the
        bridge's start (0 in lockstep, else from its figures), else its last figure (NaN before
        either)."""
        if self.clock_ns is not None and self._bridge_start_ns is not None:
            return max(0.0, (self.clock_ns - self._bridge_start_ns) / 1e9)
        return float(self.figure("sim_bridge", "sim_time_s", math.nan))

    def figure(self, node: str, key: str, default=None):
        """A node's newest diagnostic value as a number (or ``default``)."""
        value = self.status.get(f"input_design: {node}", {}).get(key)
        if value is None:
            return default
        try:
            return float(value)
        except ValueError:
            return value
