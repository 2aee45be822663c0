"""bag/samples.py: a recorded flight back into identification samples, paired on the stamps the
bridge put in the headers (the identifier's path, offline)."""

from __future__ import annotations

import numpy as np
from support.flights import DT_NS, MIN_SAMPLES, fly

from input_design_ros.bag.samples import read_samples
from input_design_ros.plants.two_mass import DT


def test_samples_pair_by_header_stamp_not_by_receive_time(tmp_path):
    """Receive times jittered by up to 0.6 sample (beyond the pairing tolerance) must not
    matter: samples are paired on the stamps the bridge put in the headers."""
    made = fly(tmp_path / "bag", noise=0.0, latency_s=0.6 * DT)
    A, B = made["truth"]
    got = read_samples(tmp_path / "bag", {"min_samples": MIN_SAMPLES})
    assert got.counts["samples"] == made["U"].shape[1]
    assert got.stamps_ns == [k * DT_NS for k in range(made["X"].shape[1])]
    est = got.session.estimate()
    assert np.allclose(est.A, A, atol=1e-8) and np.allclose(est.B, B, atol=1e-8)
