"""planner: plans informative inputs each epoch and streams them, one command per sample.

It keeps its own :class:`~input_design_ros.loop.session.IdentificationSession`, fed by the same
topics and the same pairing rule as the identifier (so its model is the identifier's, sample
for sample, with no extra topic to wait for), and runs
:class:`~input_design_ros.loop.streaming.EpochStreamer`: every settled state gets an answer on
``aircraft/controls`` (a command, or a *release* - a JointState with names and no values - when
excitation is off), and the plan for epoch e+1 is solved on a worker thread while epoch e
flies.  When a plan starts it is published on ``input_design/plan`` and
``input_design/predicted`` (JointTrajectory, latched, stamped with the sim time of the first
sample) with its figures on ``input_design/epoch`` and ``/diagnostics``.

Flight-test supervision (:class:`~input_design_ros.loop.supervisor.FlightSupervisor`, see
docs/flight-test.md): every settled state is checked against the measured-state envelope, the
model's residual and its prediction; an abort releases in the same sample and goes out on
``input_design/abort`` (latched, every event, YAML) and as ERROR on ``/diagnostics``; the stop
rule ends excitation when the model is good enough, and each epoch's figures carry the time
left to the target.  ``excitation: additive`` sends perturbations the vehicle adds to its own
controller instead of replacing it.

Services ``~/enable`` (SetBool: excitation on/off; on also re-arms after any abort or stop),
``~/abort`` (Trigger: release at once, no re-arm until enabled) and ``~/replan`` (Trigger).
Pilot inputs on ``input_design/pilot`` (JointState, share of full stick) above
``pilot.threshold`` abort.  Parameters ``method`` and ``enabled`` may be changed live.
"""

from __future__ import annotations

import queue
import threading
import traceback
from concurrent.futures import ThreadPoolExecutor

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from input_design_ros.config import ConfigError, flight_settings, method_param, plan_settings
from input_design_ros.design.planner import warm_up
from input_design_ros.loop.session import DMDC
from input_design_ros.loop.streaming import COMMAND, RELEASE, EpochStreamer, Reply, SolveRequest
from input_design_ros.loop.supervisor import ABORTED, ENVELOPE, TARGET, FlightSupervisor, closed_loop_settings
from input_design_ros.parameters import PLANNER

from . import messages as M
from .ros_params import declare
from .runtime import run
from .sample_stream import SampleStream

SUMMARY = "Plan informative inputs every epoch (SDP/LP/Frank-Wolfe or a baseline) and stream them."
STATUS_NAME = "input_design: planner"


class Planner(Node):
    def __init__(self):
        super().__init__(PLANNER)
        self.params = declare(self, PLANNER)
        self.method = method_param(self.params)
        self.streamer: EpochStreamer | None = None
        self.supervisor: FlightSupervisor | None = None
        self._events_sent = 0
        self._last_stamp: int | None = None
        self.pub_cmd = self.create_publisher(JointState, M.COMMANDS, M.STREAM_QOS)
        self.pub_plan = self.create_publisher(JointTrajectory, M.PLAN, M.LATCHED_QOS)
        self.pub_pred = self.create_publisher(JointTrajectory, M.PREDICTED, M.LATCHED_QOS)
        self.pub_epoch = self.create_publisher(JointState, M.EPOCH, M.EVENTS_QOS)
        self.pub_diag = self.create_publisher(M.DiagnosticArray, M.DIAGNOSTICS, M.VIEW_QOS)
        self.pub_abort = self.create_publisher(String, M.ABORT, M.EVENTS_QOS)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner_solve")
        self._solved: queue.Queue = queue.Queue()
        self._closing = threading.Event()
        self._wake = self.create_guard_condition(self._drain_solved)
        self._stale = False
        self._first_stamp: int | None = None  # the first state seen: epochs' flight time counts from it
        self.last_error = ""
        # keep_samples=False: the planner has no ~/save, and kept samples grew it 35 MB per flight
        # hour at 10 Hz (bench/bench_soak.py); its session needs only the sufficient statistics.
        self.stream = SampleStream(self, self.params, self._on_settled, on_ready=self._start,
                                   on_bad_state=self._on_bad_state, keep_samples=False)
        self.create_service(SetBool, "~/enable", self._enable)
        self.create_service(Trigger, "~/replan", self._replan)
        self.create_service(Trigger, "~/abort", self._abort)
        self.create_subscription(JointState, M.PILOT, self._on_pilot, M.STREAM_QOS)
        self.create_timer(1.0, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(self._on_params)

    # -- setup --------------------------------------------------------------------------------
    def _start(self) -> None:
        s = self.stream.session.settings
        try:
            settings = plan_settings(self.stream.merged_params, s.state_names, s.control_names, dt=s.dt)
            flight = flight_settings(self.stream.merged_params, s, self.stream.info)
            box = settings.input_box()  # the vehicle's: additive plans keep to a share of it
            settings = closed_loop_settings(settings, flight)
        except ConfigError as exc:
            self.last_error = str(exc)
            self.get_logger().error(f"cannot plan: {exc}")
            return
        warm = warm_up(self.method, settings.starts)
        self.get_logger().info(f"solver warm-up {warm:.2f} s (imports and start-up paid before streaming)")
        lockstep = (self.stream.info or {}).get("mode") == "lockstep"
        self.streamer = EpochStreamer(self.stream.session, settings, self.method, self._submit, lockstep=lockstep,
                                      max_hold_s=self.params["max_hold_s"], enabled=self.params["enabled"])
        self.supervisor = FlightSupervisor(self.streamer, flight, box=box)
        if s.model == DMDC and (flight.envelope is not None or flight.targets.any or flight.residual_sigmas):
            self.get_logger().warning("a dmdc model has no state prediction: the predictive envelope check, the "
                                      "residual abort, the stop rule and truth scoring are off (the measured "
                                      "envelope holds)")
        env = flight.envelope
        self.get_logger().info(
            f"{self.method}: {settings.horizon_steps}-sample epochs ({settings.horizon_steps * s.dt:g} s)"
            f"{', lockstep' if lockstep else ''}; excitation {flight.excitation}, "
            f"{'on' if self.params['enabled'] else 'off'}; envelope "
            f"{'none' if env is None else 'on'}; "
            f"solve deadline {self._deadline_text()}")

    def _deadline_text(self) -> str:
        d = self.streamer.settings.deadline_s
        return "none" if d is None else f"{d:.3g} s"

    def _on_params(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "method":
                try:
                    self.method = method_param({"method": p.value})
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                if self.streamer is not None:
                    self.streamer.method = self.method
            elif p.name == "enabled" and self.supervisor is not None:
                self._send(self.supervisor.enable(bool(p.value), self._last_stamp))
        return SetParametersResult(successful=True)

    # -- the stream ---------------------------------------------------------------------------
    def _on_settled(self, settled) -> None:
        self._stale = False
        if self._first_stamp is None:
            self._first_stamp = settled.stamp_ns
        self._last_stamp = settled.stamp_ns
        if self.supervisor is None:
            return
        self._send(self.supervisor.on_settled(settled))

    def _on_bad_state(self, stamp_ns: int, why: str) -> None:
        """A state that cannot be used (NaN, wrong size): the vehicle cannot be judged, so the
        excitation aborts as for a breach, and the sample gets its answer (a release)."""
        if self.supervisor is None:
            return
        self._send(self.supervisor.abort(stamp_ns, ENVELOPE, f"unusable state ({why})"))
        self._send(Reply(RELEASE, stamp_ns))

    def _send(self, reply: Reply | None) -> None:
        if reply is None:
            return
        names = self.stream.session.settings.control_names
        if reply.kind == COMMAND:
            self.pub_cmd.publish(M.joint_state(reply.stamp_ns, names, reply.u))
        elif reply.kind == RELEASE:
            self.pub_cmd.publish(M.joint_state(reply.stamp_ns, names, None))
        if reply.started is not None:
            self._announce(reply.started)
        self._publish_events()

    def _publish_events(self) -> None:
        """Every new abort or stop: on input_design/abort, in the log and as ERROR on /diagnostics."""
        sup = self.supervisor
        if sup is None or len(sup.events) == self._events_sent:
            return
        for event in sup.events[self._events_sent:]:
            self.pub_abort.publish(M.yaml_string(dict(event.to_dict(), count=sup.counts["aborts"])))
            if event.reason == TARGET:
                self.get_logger().info(f"excitation stopped at t={event.t_s:.2f} s: {event.text}")
            else:
                self.get_logger().error(f"excitation aborted at t={event.t_s:.2f} s ({event.reason}): {event.text}")
        self._events_sent = len(sup.events)
        self._publish_diagnostics()

    def _announce(self, record) -> None:
        s = self.stream.session.settings
        plan = record.plan
        self.pub_plan.publish(M.trajectory(record.start_stamp_ns, s.control_names, plan.u, s.dt))
        self.pub_pred.publish(M.trajectory(record.start_stamp_ns, self.stream.session.plan_state_names(plan), plan.x,
                                           s.dt))
        first = record.start_stamp_ns if self._first_stamp is None else self._first_stamp
        flight_s = (record.start_stamp_ns - first) / 1e9
        figures = {"epoch": record.epoch, "flight_time_s": flight_s, "solve_time_s": record.solve_time_s,
                   "iterations": record.iterations,
                   "predicted_trace_gamma": record.predicted_trace_gamma,
                   "trace_gamma": record.trace_gamma_at_launch, "rmse": record.rmse_at_launch,
                   "samples": record.samples_at_launch, "late_samples": record.late_samples,
                   "time_to_target_s": record.time_to_target_s, "truth_rmse": record.truth_rmse,
                   # design/holding.py: the hold's predicted tr Gamma and the share of the plan flown
                   "hold_trace_gamma": plan.hold_objective, "amplitude": plan.amplitude}
        self.pub_epoch.publish(M.figures(record.start_stamp_ns, figures))
        self._publish_diagnostics()
        late = f", {record.late_samples} samples late" if record.late_samples else ""
        self.get_logger().info(
            f"epoch {record.epoch} t={flight_s:.1f} s {record.method} {record.status}: "
            f"tr Gamma {record.trace_gamma_at_launch:.4g} -> {record.predicted_trace_gamma:.4g} predicted, "
            f"RMSE {record.rmse_at_launch:.4g}, solve {record.solve_time_s:.3f} s{late}"
            + (f" ({record.message})" if record.message else ""))

    # -- the worker -----------------------------------------------------------------------------
    def _submit(self, request: SolveRequest) -> None:
        future = self._pool.submit(self._solve, request)
        future.add_done_callback(lambda f: self._hand_back(request, f))

    def _hand_back(self, request: SolveRequest, future) -> None:
        """On the worker thread: queue the result and wake the executor's thread for it."""
        self._solved.put((request, future))
        if not self._closing.is_set():  # a solve that outlives the node has nobody to tell
            self._wake.trigger()

    def _solve(self, request: SolveRequest):
        return self.streamer.solve(request)

    def _drain_solved(self) -> None:
        while True:
            try:
                request, future = self._solved.get_nowait()
            except queue.Empty:
                return
            plan, error = None, ""
            exc = future.exception()
            if exc is None:
                plan = future.result()
            else:
                error = f"{type(exc).__name__}: {exc}"
                self.get_logger().error(f"the solve for epoch {request.epoch} raised {error}; holding\n"
                                        + "".join(traceback.format_exception(exc)[-3:]))
            if self.supervisor is not None:
                self._send(self.supervisor.on_solved(request, plan, error))

    # -- services, figures -----------------------------------------------------------------------
    def _enable(self, request, response):
        if self.supervisor is None:
            response.success, response.message = False, "not ready: " + (self.last_error or "no vehicle yet")
            return response
        self._send(self.supervisor.enable(request.data, self._last_stamp))
        self._publish_diagnostics()
        response.success, response.message = True, f"excitation {'on' if request.data else 'off'}"
        return response

    def _abort(self, request, response):
        if self.supervisor is None:
            response.success, response.message = False, "not ready: " + (self.last_error or "no vehicle yet")
            return response
        stamp = self._last_stamp if self._last_stamp is not None else 0
        self._send(self.supervisor.abort(stamp))
        self._publish_events()
        response.success, response.message = True, "excitation aborted; released to the vehicle until enabled"
        return response

    def _on_pilot(self, msg: JointState) -> None:
        if self.supervisor is None:
            return
        stamp, names, values = M.named_values(msg)
        if len(names) != len(values):
            self.get_logger().warning("pilot message with names and values of different lengths: ignored",
                                      throttle_duration_sec=5.0)
            return
        now = self._last_stamp if self._last_stamp is not None else stamp
        self._send(self.supervisor.on_pilot(now, names, values, self.params["pilot.threshold"]))
        self._publish_events()

    def _replan(self, request, response):
        if self.streamer is None:
            response.success, response.message = False, "not ready: " + (self.last_error or "no vehicle yet")
            return response
        self._send(self.supervisor.replan())
        response.success, response.message = True, "the current plan is dropped; replanning from the next state"
        return response

    def _tick(self) -> None:
        silent = self.stream.silent_for()
        if silent is not None and silent > self.params["stale_after_s"] and not self._stale:
            self._stale = True
            self.get_logger().warning(f"no state for {silent:.1f} s: the vehicle is silent; streaming stopped")
            if self.supervisor is not None:
                self.supervisor.on_stale()
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        values: dict = dict(self.stream.counts())
        level, message = M.OK, "streaming"
        st = self.streamer
        if st is None:
            level, message = M.WARN, self.last_error or "waiting for the vehicle's plant_info"
        else:
            values.update({f"{k}_total": v for k, v in st.counts.items()})
            values["method"] = st.method
            values["enabled"] = st.enabled
            sup = self.supervisor
            values.update(sup.figures())
            if st.records:
                r = st.records[-1]
                values.update(epoch=r.epoch, status=r.status, solve_time_s=r.solve_time_s,
                              iterations=r.iterations, predicted_trace_gamma=r.predicted_trace_gamma,
                              trace_gamma=r.trace_gamma_at_launch, rmse=r.rmse_at_launch,
                              late_samples=r.late_samples)
                if not r.feasible:
                    level, message = M.WARN, f"epoch {r.epoch}: {r.status} {r.message}".strip()
            elif not st.enabled:
                message = "excitation off"
            else:
                message = "collecting the first samples"
        if st is not None and self.supervisor.state == ABORTED:
            e = self.supervisor.events[-1]
            level = M.ERROR
            message = f"excitation aborted at t={e.t_s:.2f} s ({e.reason}): {e.text}"
            values.update(last_abort_reason=e.reason, last_abort_state=e.state, last_abort_value=e.value,
                          last_abort_limit=e.limit, last_abort_stamp_ns=e.stamp_ns)
        elif st is not None and self.supervisor.stop_reason and not self.supervisor.excitation_on:
            message = f"excitation stopped: {self.supervisor.stop_reason}"
        if self._stale:
            level, message = M.STALE, "vehicle silent"
        self.pub_diag.publish(M.diagnostics(self.get_clock().now().nanoseconds, STATUS_NAME, level, message,
                                            values))

    def close(self) -> None:
        self._closing.set()
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._publish_diagnostics()


def main(args=None) -> int:
    return run(PLANNER, "planner", SUMMARY, Planner, args)


if __name__ == "__main__":
    raise SystemExit(main())

