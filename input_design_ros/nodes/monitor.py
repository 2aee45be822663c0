"""The demo's eyes: a node that listens to the figures every other node publishes.

It keeps the newest ``/diagnostics`` status of each node, every epoch's figures and the
identifier's newest uncertainty, and calls back on each new epoch (the demo prints a status
line).  Nothing here steers the graph.
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from . import messages as M


class Monitor(Node):
    def __init__(self, on_epoch: Callable[[dict], None] | None = None,
                 on_status: Callable[[str, dict], None] | None = None):
        super().__init__("demo_monitor")
        self.status: dict[str, dict] = {}
        self.epochs: list[dict] = []
        self.uncertainty: dict = {}
        self.on_epoch, self.on_status = on_epoch, on_status
        self.create_subscription(DiagnosticArray, M.DIAGNOSTICS, self._diag, M.VIEW_QOS)
        self.create_subscription(JointState, M.EPOCH, self._epoch, M.VIEW_QOS)
        self.create_subscription(JointState, M.UNCERTAINTY, self._uncertainty, M.VIEW_QOS)

    def _diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.status[s.name] = {kv.key: kv.value for kv in s.values}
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

    def uncertainty_now(self) -> dict:
        return {f"now_{k}": v for k, v in self.uncertainty.items()}

    def figure(self, node: str, key: str, default=None):
        """A node's newest diagnostic value as a number (or ``default``)."""
        value = self.status.get(f"input_design: {node}", {}).get(key)
        if value is None:
            return default
        try:
            return float(value)
        except ValueError:
            return value
