"""The pairing rule: every accepted state settles once, samples never span a gap or borrow a
neighbour's input, and the order in which the two topics interleave does not matter."""

import itertools

import numpy as np
import pytest

from input_design_ros.identification.pairing import (
    DUPLICATE,
    FUTURE,
    MALFORMED,
    OFF_GRID,
    OUT_OF_ORDER,
    SamplePairer,
    SignalMismatch,
    select,
)
from input_design_ros.plants.fields import field_names

DT = 0.1
NS = int(DT * 1e9)


def stream(k, n=2, m=1, start=0):
    """States x_t = [t, -t], inputs u_t = [10 t] stamped on the grid."""
    for t in range(start, start + k):
        yield ("x", t * NS, np.array([t, -t], float)[:n])
        yield ("u", t * NS, np.array([10.0 * t])[:m])


def feed(pairer, events):
    settled = []
    for kind, stamp, value in events:
        out = (pairer.add_state if kind == "x" else pairer.add_input)(stamp, value)
        assert not isinstance(out, str), f"{kind}@{stamp} rejected: {out}"
        settled += out
    return settled


def samples(settled):
    return [(s.sample.stamp_ns // NS, s.sample.u[0]) for s in settled if s.sample is not None]


def test_consecutive_stream_pairs_each_state_with_its_own_input():
    p = SamplePairer(DT, 2, 1)
    settled = feed(p, stream(6))
    # x_t, u_t -> x_{t+1} for t = 0..4; x_5's input would pair with x_6, not yet here.
    assert samples(settled) == [(t, 10.0 * t) for t in range(5)]
    assert [s.stamp_ns // NS for s in settled] == list(range(6))  # every state once, in order
    for s in settled[1:]:
        np.testing.assert_array_equal(s.sample.x_next, s.x)
        np.testing.assert_array_equal(s.u_prev, s.sample.u)
    assert settled[0].u_prev is None and settled[0].sample is None  # the chain start
    assert p.counts["samples"] == 5 and p.rejected() == 0


@pytest.mark.parametrize("order", ["states_first", "inputs_first", "interleaved_late_inputs"])
def test_interleaving_of_the_two_topics_does_not_change_the_samples(order):
    events = list(stream(8))
    xs = [e for e in events if e[0] == "x"]
    us = [e for e in events if e[0] == "u"]
    if order == "states_first":
        events = xs + us
    elif order == "inputs_first":
        events = us + xs
    else:  # each input arrives two states late
        events = [e for pair in itertools.zip_longest(xs, [None, None] + us) for e in pair if e is not None]
    p = SamplePairer(DT, 2, 1, max_pending=20)
    assert samples(feed(p, events)) == [(t, 10.0 * t) for t in range(7)]


def test_a_gap_restarts_the_chain_and_no_sample_spans_it():
    p = SamplePairer(DT, 2, 1)
    events = list(stream(3)) + list(stream(3, start=5))  # states 3 and 4 lost
    got = samples(feed(p, events))
    assert got == [(0, 0.0), (1, 10.0), (5, 50.0), (6, 60.0)]
    assert p.counts["gaps"] == 1


def test_a_missing_input_drops_that_sample_only():
    p = SamplePairer(DT, 2, 1)
    events = [e for e in stream(6) if not (e[0] == "u" and e[1] == 2 * NS)]
    settled = feed(p, events)
    assert samples(settled) == [(0, 0.0), (1, 10.0), (3, 30.0), (4, 40.0)]
    assert p.counts["no_input"] == 1
    # x_3 still settles (the planner acts on it) but without a known previous input.
    s3 = [s for s in settled if s.stamp_ns == 3 * NS][0]
    assert s3.u_prev is None and s3.sample is None


def test_inputs_that_never_come_are_dropped_after_max_pending_states():
    p = SamplePairer(DT, 2, 1, max_pending=3)
    settled = feed(p, [e for e in stream(10) if e[0] == "x"])
    assert [s.stamp_ns // NS for s in settled] == list(range(7))  # the newest 3 still wait
    assert p.counts["no_input"] == 6 and p.counts["samples"] == 0


def test_jittered_stamps_within_the_tolerance_pair():
    rng = np.random.default_rng(0)
    p = SamplePairer(DT, 2, 1, tolerance=0.25)
    events = []
    for t in range(20):
        jitter = int(rng.uniform(-0.1, 0.1) * NS)
        events += [("x", t * NS + jitter, np.array([t, -t], float)),
                   ("u", t * NS + int(rng.uniform(-0.1, 0.1) * NS), np.array([10.0 * t]))]
    assert [u for _, u in samples(feed(p, events))] == [10.0 * t for t in range(19)]


def test_rejections_are_counted_by_reason():
    p2 = SamplePairer(DT, 2, 1, max_future_s=0.5)
    assert len(p2.add_state(10 * NS, [1.0, 1.0])) == 1  # a chain start settles at once
    assert p2.add_state(10 * NS, [1.0, 1.0]) == DUPLICATE
    assert p2.add_state(9 * NS, [1.0, 1.0]) == OUT_OF_ORDER
    assert p2.add_state(10 * NS + NS // 2, [1.0, 1.0]) == OFF_GRID
    assert p2.add_state(11 * NS, [np.nan, 1.0]) == MALFORMED
    assert p2.add_state(11 * NS, [1.0]) == MALFORMED
    assert p2.add_state(11 * NS, [1.0, 1.0], now_ns=0) == FUTURE
    assert p2.add_input(10 * NS, [1.0, 2.0]) == MALFORMED
    assert p2.add_input(10 * NS, [1.0]) == []
    assert p2.add_input(10 * NS + NS // 10, [2.0]) == DUPLICATE  # a second input for one grid point
    assert p2.add_input(9 * NS, [1.0]) == OUT_OF_ORDER
    c = p2.counts
    assert (c[DUPLICATE], c[OUT_OF_ORDER], c[OFF_GRID], c[MALFORMED], c[FUTURE]) == (2, 2, 1, 3, 1)
    assert p2.rejected() == 9


def test_a_time_jump_back_starts_a_new_stream():
    p = SamplePairer(DT, 2, 1, reset_after_s=1.0)
    feed(p, stream(30, start=100))
    settled = feed(p, stream(4))  # a restarted simulator: sim time from 0 again
    assert p.counts["time_jumps"] == 1
    assert samples(settled) == [(0, 0.0), (1, 10.0), (2, 20.0)]


def test_select_picks_named_values_in_the_configured_order():
    np.testing.assert_array_equal(select(["b", "a", "c"], [2.0, 1.0, 3.0], ["a", "b"]), [1.0, 2.0])
    # The configured order, not the message's and not sorted (["a", "b"] alone cannot tell).
    np.testing.assert_array_equal(select(["b", "a", "c"], [2.0, 1.0, 3.0], ["c", "a"]), [3.0, 1.0])
    with pytest.raises(SignalMismatch, match="missing z"):
        select(["a", "b"], [1.0, 2.0], ["a", "z"])
    with pytest.raises(SignalMismatch, match="twice"):
        select(["a", "a"], [1.0, 2.0], ["a"])
    with pytest.raises(SignalMismatch, match="2 names but 1 values"):
        select(["a", "b"], [1.0], ["a"])


def test_an_unnamed_field_is_taken_by_size():
    np.testing.assert_array_equal(select(None, np.arange(6.0), field_names((2, 3))), np.arange(6.0))
    with pytest.raises(SignalMismatch, match="5 values for 6"):
        select(None, np.arange(5.0), field_names((2, 3)))


def test_a_foreign_message_is_rejected_in_one_line():
    with pytest.raises(SignalMismatch) as err:
        select(["x1", "x2"], [1.0, 2.0], field_names((160, 320)))
    assert len(str(err.value)) < 200 and "51200 names" in str(err.value)


def test_the_feed_selects_pairs_and_adds_what_completes():
    from input_design_ros.loop.session import IdentificationSession, SessionSettings

    session = IdentificationSession(SessionSettings(("a", "b"), ("f",), DT, min_samples=3))
    from input_design_ros.identification.pairing import NAME_MISMATCH, SampleFeed

    feed = SampleFeed(session, SamplePairer(DT, 2, 1))
    for t in range(6):
        feed.input(t * NS, ["f", "extra"], [float(t) ** 2, 9.0])
        feed.state(t * NS, ["b", "a"], [-t * 1.5, t + 0.5 * (t % 2)])
    assert feed.state(7 * NS, ["a"], [1.0]) == NAME_MISMATCH and feed.rejected() == 1
    kept = session.data()
    np.testing.assert_array_equal(kept["U"][0], [0.0, 1.0, 4.0, 9.0, 16.0])
    np.testing.assert_array_equal(kept["X"][1], [0.0, -1.5, -3.0, -4.5, -6.0])  # by name, not position
    assert session.samples == 5
