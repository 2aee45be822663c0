"""Fixtures shared by the ROS tests (real rclpy, real DDS; no ROS import here)."""

from __future__ import annotations

import random

import pytest


@pytest.fixture
def ros_env(monkeypatch, tmp_path):
    """A private DDS world for one test: returns the variables it set (also for subprocesses).

    A random ROS_DOMAIN_ID (1..101, the range whose ports cannot clash with Linux's ephemeral
    ports) and localhost-only discovery keep concurrent test runs on one machine, and any
    other DDS traffic, apart; use a unique topic name too, since two runs can still draw the
    same domain. Fast DDS is the rmw this project is tested with; logs go to tmp_path.
    Set before rclpy.init(): the domain and discovery range are read there.
    """
    env = {
        "ROS_DOMAIN_ID": str(random.SystemRandom().randint(1, 101)),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_LOG_DIR": str(tmp_path / "ros_log"),
    }
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)  # deprecated in Jazzy; would warn
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    return env
