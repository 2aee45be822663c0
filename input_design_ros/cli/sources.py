"""Identification data from a file or a bag, as one session - what `identify`, `plan`,
`export` and `report` read.

A bag (its folder or a bare ``.mcap``) goes through the identifier's own pairing and session
(:func:`input_design_ros.bag.samples.read_samples`); an NPZ or CSV through the batch session
(scaling from all of it).  Either way the result is a session plus where a plan after the data
starts: the newest state (n,) and the input applied before it (m,), data units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from input_design_ros.bag.samples import INPUT_TOPIC, STATE_TOPIC, read_samples
from input_design_ros.config import session_settings, with_plant_info
from input_design_ros.identification.checks import DataError
from input_design_ros.identification.data_files import load_dataset
from input_design_ros.loop.session import IdentificationSession


def split_names(text: str | None) -> list[str] | None:
    """``"a, b"`` -> ``["a", "b"]`` (None for no text): the CLI's --states/--controls."""
    return [s.strip() for s in text.split(",") if s.strip()] if text else None


def is_bag(path: str | Path) -> bool:
    """A bag folder (metadata.yaml or .mcap files inside) or a bare .mcap file."""
    p = Path(path)
    return p.suffix == ".mcap" or (p.is_dir() and (any(p.glob("*.mcap")) or (p / "metadata.yaml").exists()))


@dataclass
class Loaded:
    """A data file or bag as one session, plus where a plan after it starts (data units);
    ``params`` the flat parameters with what the data told (names, dt, recorded plant_info);
    ``counts`` the pairing counters (bags only)."""

    session: IdentificationSession
    last_state: np.ndarray
    last_input: np.ndarray
    params: dict
    counts: dict | None = None


def load_source(path: str | Path, params: dict, states: Sequence[str] | None = None,
                controls: Sequence[str] | None = None, state_topic: str = STATE_TOPIC,
                input_topic: str = INPUT_TOPIC) -> Loaded:
    """``path`` (NPZ, CSV or bag) through the one session; ``params`` (flat, e.g. a params
    file's section) say how to identify; ``states``/``controls`` pick CSV columns or bag names."""
    params = dict(params)
    if is_bag(path):
        got = read_samples(path, params, state_topic, input_topic, states, controls)
        if got.last_state is None or got.last_input is None:
            raise DataError(f"{path}: no complete sample on {state_topic} / {input_topic}")
        merged = with_plant_info(params, got.plant_info)
        s = got.session.settings
        merged.update(state_names=list(s.state_names), control_names=list(s.control_names), dt=s.dt)
        return Loaded(got.session, got.last_state, got.last_input, merged, got.counts)
    data = load_dataset(path, states, controls)
    params.update(state_names=data.state_names, control_names=data.control_names,
                  dt=data.dt if data.dt is not None else params.get("dt") or 1.0)
    session = IdentificationSession.from_data(data.X, data.U, session_settings(params), Xnext=data.Xnext)
    return Loaded(session, data.last_state, data.U[:, -1], params)
