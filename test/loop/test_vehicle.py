"""loop/vehicle.py: the vehicle decides what flies - the command, the sum with its controller,
or its controller alone while outside its own envelope (issue 20)."""

import numpy as np

from input_design_ros.loop.command_gate import COMMANDED, STABILISER, CommandGate
from input_design_ros.loop.envelope import FlightEnvelope
from input_design_ros.loop.vehicle import ENVELOPE, VehicleSide

DT = 0.1
NAMES = ("f1", "f2")


def gate(additive=False):
    return CommandGate(NAMES, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.3, 0.3]), DT,
                       additive=additive)


def controller(k, x):
    return -0.5 * np.asarray(x[:2], float)


def test_additive_adds_and_limits_the_sum():
    g = gate(additive=True)
    v = VehicleSide(g, controller, None, DT)
    g.offer(0, NAMES, [0.2, -0.1], 0)
    u, who = v.input_for(0, 0, np.array([0.4, 0.0]), None, np.array([-0.2, 0.0]))
    assert who == COMMANDED
    np.testing.assert_allclose(u, [0.0, -0.1])  # -0.2 + 0.2, 0 - 0.1: within limits, as is
    g.offer(int(DT * 1e9), NAMES, [0.9, 0.0], int(DT * 1e9))
    u, _ = v.input_for(1, int(DT * 1e9), np.array([-1.0, 0.0]), None, np.array([0.0, -0.1]))
    np.testing.assert_allclose(u, [0.3, 0.0])  # 0.5 + 0.9 = 1.4 -> slew 0.3 from 0.0; 0 + 0 within
    assert g.counts["limited_sums"] == 1 and g.counts["outside_limits"] == 0


def test_release_flies_the_controller():
    g = gate()
    v = VehicleSide(g, controller, None, DT)
    g.offer(0, NAMES, [], 0)
    u, who = v.input_for(0, 0, np.array([0.4, 0.2]), None, None)
    assert who == STABILISER
    np.testing.assert_allclose(u, [-0.2, -0.1])


def test_own_envelope_overrides_commands_until_back_in_the_band():
    env = FlightEnvelope.build(("a", "b"), lo=[-1, -1], hi=[1, 1], x_trim=[0, 0], band=0.5)
    g = gate()
    v = VehicleSide(g, controller, env, DT)
    states = [[0.0, 0], [1.2, 0], [0.8, 0], [0.4, 0]]  # out, then 0.8 is inside but not in the band
    whos = []
    for k, x in enumerate(states):
        stamp = int(k * DT * 1e9)
        g.offer(stamp, NAMES, [0.1, 0.1], stamp)
        whos.append(v.input_for(k, stamp, np.array(x, float), None, np.array([0.1, 0.1]))[1])
    assert whos == [COMMANDED, ENVELOPE, ENVELOPE, COMMANDED]
    assert v.counts == {"envelope_overrides": 2, "envelope_protections": 1}
