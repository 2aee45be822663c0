"""Messages <-> numpy for every node, and the QoS each topic is published with (one place).

Only ``common_interfaces`` types (no custom package is buildable from PyPI).  Stamps are
integer nanoseconds on the node's clock (sim time when ``use_sim_time``).
"""

from __future__ import annotations

import array
import math
from collections.abc import Mapping, Sequence

import numpy as np
import yaml
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float32MultiArray, Float64MultiArray, MultiArrayDimension, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from input_design_ros.plants.fields import FIELD_ENCODING, image_values

# Topic names, relative so a namespace or a remap moves them.
STATE = "aircraft/state"
APPLIED = "aircraft/applied_controls"
COMMANDS = "aircraft/controls"
ODOM = "aircraft/odom"
FIELD = "aircraft/field"  # a field plant's state as an image (viewers show it live)
FIELD_ARRAY = "aircraft/field_array"  # the same as Float32MultiArray, for sources without images
PLANT_INFO = "aircraft/plant_info"
MODEL = "input_design/model"
UNCERTAINTY = "input_design/uncertainty"
PLAN = "input_design/plan"
PREDICTED = "input_design/predicted"
EPOCH = "input_design/epoch"
ABORT = "input_design/abort"  # every abort or stop of the excitation, YAML (reason, stamp, state, value, limit)
PILOT = "input_design/pilot"  # pilot inputs, share of full stick (-1..1) by control name
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"

# Streams that identification must not lose: reliable, and deep enough for a second of bursts
# at 100 Hz (a subscriber that still falls behind drops the oldest and the pairer counts the gap).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# The latest value is what matters (model, plan, plant description): late joiners - a viewer,
# the recorder, a restarted planner - get it at once.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Events a late joiner must still see all of (the aborts of a flight, the epochs' figures:
# the demo's monitor matching a moment after the first epoch must still count it): latched, deep.
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Viewers only: reliable publishers serve both reliable and best-effort subscribers.
VIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


# -- time --------------------------------------------------------------------------------------
def to_time(stamp_ns: int) -> Time:
    stamp_ns = int(stamp_ns)
    return Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def from_time(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def to_duration(seconds: float) -> Duration:
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def clock(stamp_ns: int) -> Clock:
    return Clock(clock=to_time(stamp_ns))


# -- named vectors -----------------------------------------------------------------------------
def joint_state(stamp_ns: int, names: Sequence[str], values: Sequence[float] | None, frame_id: str = "") -> JointState:
    """A named vector (state, command, figures); ``values`` None or empty: names with no values
    (a command *release*)."""
    msg = JointState()
    msg.header.stamp = to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [] if values is None else [float(v) for v in values]
    return msg


def named_values(msg: JointState) -> tuple[int, list[str], list[float]]:
    """(stamp_ns, names, positions) of a JointState."""
    return from_time(msg.header.stamp), list(msg.name), list(msg.position)


def figures(stamp_ns: int, values: Mapping[str, float]) -> JointState:
    """Numbers every plotting tool can plot by name (Foxglove, PlotJuggler, rqt_plot read
    JointState positions by joint name): NaN for unknown."""
    return joint_state(stamp_ns, list(values), [float("nan") if v is None else float(v) for v in values.values()])


# -- fields ------------------------------------------------------------------------------------


def field_image(stamp_ns: int, field: np.ndarray, frame_id: str = "field") -> Image:
    """A field (rows, cols) as a one-channel 32-bit float image (``32FC1``, little-endian,
    row-major: height = rows, width = cols), stamped on the sample grid."""
    f = np.ascontiguousarray(field, dtype="<f4")
    if f.ndim != 2:
        raise ValueError(f"a field image needs a (rows, cols) array, got shape {f.shape}")
    msg = Image(height=f.shape[0], width=f.shape[1], encoding=FIELD_ENCODING, is_bigendian=0, step=4 * f.shape[1])
    msg.header.stamp = to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.data = f.tobytes()  # bytes set the uint8[] field in one copy (a list would be 200k objects)
    return msg


def image_field(msg: Image) -> tuple[int, np.ndarray]:
    """(stamp_ns, field (rows, cols) float64) of a 32FC1 image; ValueError naming what is wrong
    (encoding, size, row padding is skipped)."""
    field = image_values(msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian, msg.data)
    return from_time(msg.header.stamp), field


def field_array(field: np.ndarray) -> Float32MultiArray:
    """A field (rows, cols) as Float32MultiArray, dims labelled ``rows`` and ``cols``."""
    f = np.ascontiguousarray(field, dtype=np.float32)
    rows, cols = f.shape
    msg = Float32MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="rows", size=rows, stride=rows * cols),
                      MultiArrayDimension(label="cols", size=cols, stride=cols)]
    msg.data = array.array("f", f.tobytes())
    return msg


def array_field(msg: Float32MultiArray) -> np.ndarray:
    """The field (rows, cols) float64 of a Float32MultiArray (two dims, any labels; one dim: (1, n))."""
    data = np.frombuffer(msg.data, dtype=np.float32)[msg.layout.data_offset:]
    sizes = [int(d.size) for d in msg.layout.dim] or [data.size]
    if len(sizes) == 1:
        sizes = [1, sizes[0]]
    if len(sizes) != 2 or sizes[0] * sizes[1] != data.size:
        raise ValueError(f"field array dims {sizes} do not match its {data.size} values")
    return data.reshape(sizes).astype(float)


# -- the model -----------------------------------------------------------------------------------
def model_array(theta: np.ndarray) -> Float64MultiArray:
    """[A B] (n, n + m) row-major, dims labelled ``state`` (n) and ``regressor`` (n + m)."""
    theta = np.asarray(theta, float)
    n, d = theta.shape
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="state", size=n, stride=n * d),
                      MultiArrayDimension(label="regressor", size=d, stride=d)]
    msg.layout.data_offset = 0
    msg.data = theta.reshape(-1).tolist()
    return msg


def model_matrix(msg: Float64MultiArray) -> np.ndarray:
    dims = {d.label: d.size for d in msg.layout.dim}
    if set(dims) != {"state", "regressor"}:
        raise ValueError(f"model dims must be labelled state and regressor, got {sorted(dims)}")
    return np.asarray(msg.data, float)[msg.layout.data_offset:].reshape(dims["state"], dims["regressor"])


# -- plans ----------------------------------------------------------------------------------------
def trajectory(stamp_ns: int, names: Sequence[str], rows: np.ndarray, dt: float) -> JointTrajectory:
    """rows (k, len(names)) at 0, dt, 2 dt ... after ``stamp_ns`` (the first sample's sim time)."""
    msg = JointTrajectory()
    msg.header.stamp = to_time(stamp_ns)
    msg.joint_names = list(names)
    for i, row in enumerate(np.asarray(rows, float)):
        msg.points.append(JointTrajectoryPoint(positions=row.tolist(), time_from_start=to_duration(i * dt)))
    return msg


def trajectory_rows(msg: JointTrajectory) -> tuple[int, list[str], np.ndarray, np.ndarray]:
    """(stamp_ns, names, times (k,) [s], rows (k, len(names)))."""
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
    rows = np.array([list(p.positions) for p in msg.points], float).reshape(len(msg.points), len(msg.joint_names))
    return from_time(msg.header.stamp), list(msg.joint_names), times, rows


# -- text ----------------------------------------------------------------------------------------
def yaml_string(data: Mapping) -> String:
    return String(data=yaml.safe_dump(dict(data), sort_keys=False))


def parse_yaml_string(msg: String) -> dict:
    data = yaml.safe_load(msg.data)
    if not isinstance(data, dict):
        raise ValueError("expected a YAML mapping")
    return data


# -- diagnostics -----------------------------------------------------------------------------------
OK, WARN, ERROR, STALE = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE


def diagnostics(stamp_ns: int, name: str, level: bytes, message: str, values: Mapping[str, object],
                hardware_id: str = "") -> DiagnosticArray:
    """One status (``name``, e.g. ``input_design: identifier``) with its figures as key/values."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    msg = DiagnosticArray()
    msg.header.stamp = to_time(stamp_ns)
    msg.status = [status]
    return msg


def _text(v: object) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def diagnostic_values(msg: DiagnosticArray, name: str) -> dict[str, str] | None:
    for status in msg.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None


# -- odometry ---------------------------------------------------------------------------------------
def odometry(stamp_ns: int, pose, frame_id: str = "odom", child_frame_id: str = "base_link") -> Odometry:
    """REP-103/105 odometry from a :class:`~input_design_ros.plants.frames.Pose` (ENU position
    [m], FLU body orientation quaternion (x, y, z, w), FLU body velocities [m/s, rad/s])."""
    msg = Odometry()
    msg.header.stamp = to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(v) for v in pose.position_enu)
    qx, qy, qz, qw = (float(v) for v in pose.orientation_flu)
    msg.pose.pose.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (float(v) for v in pose.velocity_flu)
    t.angular.x, t.angular.y, t.angular.z = (float(v) for v in pose.rates_flu)
    return msg
