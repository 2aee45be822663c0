"""identifier: the online model of the vehicle (least squares, or streaming DMDc for a field) and its uncertainty.

Pairs ``aircraft/state`` with ``aircraft/applied_controls`` by the one pairing rule
(:mod:`input_design_ros.identification.pairing`), adds every sample to an
:class:`~input_design_ros.loop.session.IdentificationSession` (O(d^2) per sample) and publishes

- ``input_design/model`` (Float64MultiArray, latched): ``[A B]`` row-major in data units, dims
  labelled ``state`` (n) and ``regressor`` (n + m); A and B act on deviations from the scaling
  offsets (the trim by default), which ``/diagnostics`` lists;
- ``input_design/uncertainty`` (JointState, stamped with the newest sample): the figures by
  name - trace_gamma, trace_cov, rmse, sigma2 (normalised units), samples, rank - so every
  plotting tool plots the shrinking uncertainty;
- ``/diagnostics``: the same figures plus every counter of accepted and rejected messages.

With ``model: dmdc`` (a field plant, ``auto`` above 1000 states) the model is the reduced one,
``[A~ B~]`` (k, k + m) in the POD coordinates of the normalised field, and the figures add
``modes`` (k), ``basis_columns`` and ``energy`` (the share of the field's energy kept).

Services ``~/reset`` (forget every sample) and ``~/save`` (the kept samples as NPZ with X, U,
Xnext, stamps_ns and names; ``input-design identify FILE.npz`` reads it).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from input_design_ros.parameters import IDENTIFIER

from . import messages as M
from .ros_params import declare
from .runtime import run
from .sample_stream import SampleStream

SUMMARY = "Identify [A B] and its covariance online from the vehicle's state and applied inputs."
STATUS_NAME = "input_design: identifier"


class Identifier(Node):
    def __init__(self):
        super().__init__(IDENTIFIER)
        self.params = declare(self, IDENTIFIER)
        self.pub_model = self.create_publisher(Float64MultiArray, M.MODEL, M.LATCHED_QOS)
        self.pub_figures = self.create_publisher(JointState, M.UNCERTAINTY, M.VIEW_QOS)
        self.pub_diag = self.create_publisher(M.DiagnosticArray, M.DIAGNOSTICS, M.VIEW_QOS)
        self.stream = SampleStream(self, self.params, self._on_settled)
        self.create_service(Trigger, "~/reset", self._reset)
        self.create_service(Trigger, "~/save", self._save)
        self.create_timer(1.0, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._published_version = -1
        self._last_publish_stamp: int | None = None
        self._stale = False

    def _on_settled(self, settled) -> None:
        if settled.sample is None:
            return
        self._stale = False
        period = self.get_parameter("model_period_s").value or 0.0
        last = self._last_publish_stamp
        if last is None or settled.sample.stamp_ns - last >= period * 1e9:
            self._publish_model()

    def _publish_model(self) -> None:
        session = self.stream.session
        est, _ = session.try_estimate()
        if est is None or est.version == self._published_version:
            return
        self.pub_model.publish(M.model_array(est.theta))
        self.pub_figures.publish(M.figures(est.last_stamp_ns or 0, self._figures(est)))
        self._published_version = est.version
        self._last_publish_stamp = est.last_stamp_ns

    @staticmethod
    def _figures(est) -> dict:
        out = {"trace_gamma": est.trace_gamma, "trace_cov": est.trace_cov, "rmse": est.rmse,
               "sigma2": est.sigma2, "samples": est.samples, "rank": est.rank}
        red = getattr(est, "reduction", None)  # dmdc: the reduced model's size and what it captures
        if red is not None:
            out.update(modes=red.basis.k, basis_columns=red.basis.r, energy=red.energy)
        return out

    def _tick(self) -> None:
        """Once a second: stale-vehicle detection (then the last model goes out unthrottled) and
        the diagnostics."""
        silent = self.stream.silent_for()
        if silent is not None and silent > self.params["stale_after_s"] and not self._stale:
            self._stale = True
            self.get_logger().warning(f"no state for {silent:.1f} s: the vehicle is silent")
            if self.stream.session is not None:
                self._publish_model()
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        stream = self.stream
        values: dict = dict(stream.counts())
        level, message = M.OK, "identifying"
        stamp = self.get_clock().now().nanoseconds
        if stream.session is None:
            level, message = M.WARN, stream.last_error or "waiting for the vehicle's plant_info (names, dt)"
        else:
            est, why = stream.session.try_estimate()
            if est is None:
                level, message = M.WARN, why
                values["samples"] = stream.session.samples
            else:
                values.update(self._figures(est))
                values["offsets_x"] = ", ".join(f"{v:.6g}" for v in est.scaling.x_offset)
                values["offsets_u"] = ", ".join(f"{v:.6g}" for v in est.scaling.u_offset)
        if self._stale:
            level, message = M.STALE, f"vehicle silent: {message}"
        self.pub_diag.publish(M.diagnostics(stamp, STATUS_NAME, level, message, values))

    def _reset(self, request, response):
        self.stream.reset()
        self._published_version = -1
        self._last_publish_stamp = None
        response.success = True
        response.message = "every sample forgotten; the scaling is frozen again from the next ones"
        self.get_logger().info(response.message)
        return response

    def _save(self, request, response):
        session = self.stream.session
        if session is None:
            response.success, response.message = False, "nothing to save: the signals are not known yet"
            return response
        data = session.data()
        if data["X"].shape[1] == 0 and session.samples:
            response.success = False
            response.message = "a dmdc session keeps no raw samples (k x n fields); the recorder's bag has them"
            return response
        folder = Path(self.get_parameter("save_dir").value or ".")
        path = folder / f"identifier_{time.strftime('%Y%m%d-%H%M%S')}_{data['X'].shape[1]}.npz"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            s = session.settings
            np.savez(path, **data, state_names=np.array(s.state_names), control_names=np.array(s.control_names),
                     dt=s.dt)
        except OSError as exc:
            response.success, response.message = False, f"cannot write {path}: {exc.strerror}"
            return response
        response.success, response.message = True, str(path)
        return response


    def close(self) -> None:
        """The last model (whatever model_period_s held back) and figures go out before exit."""
        if self.stream.session is not None:
            self._publish_model()
        self._publish_diagnostics()


def main(args=None) -> int:
    return run(IDENTIFIER, "identifier", SUMMARY, Identifier, args)


if __name__ == "__main__":
    raise SystemExit(main())
