"""loop/command_gate.py on its own: what a vehicle does with the commands it receives - validate
and reject by reason, hold, hand over to the stabiliser on silence, limit and count."""

import numpy as np

from input_design_ros.loop import command_gate as cg

NS = 100_000_000


def gate():
    return cg.CommandGate(("a", "b"), np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.5, 0.5]), 0.1)


def test_gate_rejects_bad_commands_by_reason():
    g = gate()
    now = 10 * NS
    assert g.offer(now, ["a", "c"], [0.0, 0.0], now) == cg.UNKNOWN_NAMES
    assert g.offer(now, ["a"], [0.0], now) == cg.WRONG_SIZE
    assert g.offer(now, ["a", "a"], [0.0, 0.0], now) == cg.WRONG_SIZE
    assert g.offer(now, ["a", "b"], [np.nan, 0.0], now) == cg.NOT_FINITE
    assert g.offer(now + 10 * NS, ["a", "b"], [0.0, 0.0], now) == cg.FUTURE
    assert g.offer(now - 5 * NS, ["a", "b"], [0.0, 0.0], now) == cg.STALE
    assert g.offer(now, ["b", "a"], [0.2, 0.1], now) == cg.ACCEPTED
    assert g.offer(now - NS, ["a", "b"], [0.0, 0.0], now) == cg.OUT_OF_ORDER
    assert g.rejected == 7
    u, source = g.select(now, np.zeros(2))
    assert source == cg.COMMANDED and list(u) == [0.1, 0.2]  # by name, not position


def test_gate_counts_and_limits_commands_outside_the_box_or_slew():
    g = gate()
    g.offer(0, ["a", "b"], [0.9, 0.0], 0)
    u, _ = g.select(0, np.zeros(2))
    assert g.counts["outside_limits"] == 1
    np.testing.assert_allclose(u, [0.5, 0.0])  # slew-limited from the previous input
    g.offer(NS, ["a", "b"], [0.9, 0.0], NS)
    u, _ = g.select(NS, u)
    assert g.counts["outside_limits"] == 1 and u[0] == 0.9


def test_gate_watchdog_hands_over_once_and_a_release_is_not_a_takeover():
    g = gate()
    g.offer(0, ["a", "b"], [0.1, 0.1], 0)
    assert g.select(0, np.zeros(2))[1] == cg.COMMANDED
    assert g.select(NS, np.zeros(2))[1] == cg.COMMANDED  # held (zero-order hold)
    assert g.select(2 * NS, np.zeros(2))[1] == cg.COMMANDED  # watchdog is two samples
    assert g.select(3 * NS, np.zeros(2))[1] == cg.STABILISER
    assert g.select(4 * NS, np.zeros(2))[1] == cg.STABILISER
    assert g.counts["watchdog_takeovers"] == 1
    g.offer(5 * NS, ["a", "b"], [0.1, 0.1], 5 * NS)
    g.select(5 * NS, np.zeros(2))
    g.offer(6 * NS, [], [], 6 * NS)
    assert g.select(6 * NS, np.zeros(2))[1] == cg.STABILISER
    assert g.counts["watchdog_takeovers"] == 1 and g.counts["releases"] == 1
    assert g.has_reply_for(6 * NS) and not g.has_reply_for(7 * NS)
