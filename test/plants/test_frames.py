"""Aircraft attitude in ROS frames (REP-103: ENU world, FLU body)."""

import math

import numpy as np
from scipy.spatial.transform import Rotation

from input_design_ros.plants.frames import pose_from_ned


def axes(pose):
    return Rotation.from_quat(pose.orientation_flu).as_matrix()  # columns: body x, y, z in ENU


def test_level_flight_north_points_the_nose_along_enu_y():
    pose = pose_from_ned([100.0, 0.0, -50.0], 0.0, 0.0, 0.0, [50.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    R = axes(pose)
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-12)  # forward = north = +y
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-12)  # body up = world up
    np.testing.assert_allclose(pose.position_enu, [0.0, 100.0, 50.0])  # 100 m north, 50 m up


def test_heading_east_pitch_up_roll_right():
    pose = pose_from_ned([0, 0, 0], 0.0, 0.0, math.pi / 2, [1, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(axes(pose)[:, 0], [1, 0, 0], atol=1e-12)  # east = +x
    nose = axes(pose_from_ned([0, 0, 0], 0.0, 0.2, 0.0, [1, 0, 0], [0, 0, 0]))[:, 0]
    assert nose[2] > 0 and math.isclose(math.asin(nose[2]), 0.2)  # pitch up: nose rises
    left_wing = axes(pose_from_ned([0, 0, 0], 0.3, 0.0, 0.0, [1, 0, 0], [0, 0, 0]))[:, 1]
    assert left_wing[2] > 0  # roll right: the left wing goes up


def test_body_rates_and_velocities_change_sign_on_y_and_z():
    pose = pose_from_ned([0, 0, 0], 0, 0, 0, [50.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(pose.velocity_flu, [50.0, -2.0, -3.0])
    np.testing.assert_allclose(pose.rates_flu, [0.1, -0.2, -0.3])
