"""Aircraft pose in the frames ROS viewers expect (REP-103 / REP-105).

Flight dynamics use NED (north, east, down) for the world and FRD (forward, right, down) for
the body, with Euler angles roll phi, pitch theta, yaw psi (Z-Y-X).  ROS uses ENU (east,
north, up) and FLU (forward, left, up).  The two are related by fixed rotations:
``R_enu_flu = T * R_ned_frd(phi, theta, psi) * T`` with ``T = [[0,1,0],[1,0,0],[0,0,-1]]``
(NED <-> ENU) on the left and ``diag(1,-1,-1)`` (FRD <-> FLU) on the right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FRD_TO_FLU = np.diag([1.0, -1.0, -1.0])
EARTH_RADIUS_M = 6_371_000.0  # a local tangent plane over a few km: a sphere is enough for viewing


@dataclass(frozen=True)
class Pose:
    """position_enu (3,) [m] from the start; orientation_flu (x, y, z, w) of the FLU body in
    ENU; velocity_flu (3,) [m/s] and rates_flu (3,) [rad/s] in the body frame."""

    position_enu: np.ndarray
    orientation_flu: np.ndarray
    velocity_flu: np.ndarray
    rates_flu: np.ndarray


def rotation_ned_frd(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body FRD -> world NED rotation for Z-Y-X Euler angles [rad]."""
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), \
        math.sin(psi)
    return np.array([
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ])


def quaternion(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix, w >= 0."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat()
    return -q if q[3] < 0 else q


def pose_from_ned(north_east_down: np.ndarray, phi: float, theta: float, psi: float, uvw_frd: np.ndarray,
                  pqr_frd: np.ndarray) -> Pose:
    """A :class:`Pose` from NED position [m], Euler angles [rad], FRD velocities [m/s] and rates [rad/s]."""
    R = NED_TO_ENU @ rotation_ned_frd(phi, theta, psi) @ FRD_TO_FLU
    return Pose(NED_TO_ENU @ np.asarray(north_east_down, float), quaternion(R),
                FRD_TO_FLU @ np.asarray(uvw_frd, float), FRD_TO_FLU @ np.asarray(pqr_frd, float))


def local_ned(lat: float, lon: float, h: float, lat0: float, lon0: float, h0: float) -> np.ndarray:
    """North, east, down [m] of a geodetic point (rad, rad, m) from a reference point."""
    return np.array([(lat - lat0) * EARTH_RADIUS_M, (lon - lon0) * EARTH_RADIUS_M * math.cos(lat0), -(h - h0)])
