"""input_design_ros.parameters is the one table of defaults: the settings objects, the code's
named choices and the documentation all agree with it."""

import dataclasses
from pathlib import Path

import pytest

from input_design_ros.cli.main import parameters_markdown
from input_design_ros.design.ccp import SDP_SOLVERS
from input_design_ros.design.planner import METHODS, PlanSettings
from input_design_ros.loop.command_gate import CommandGate
from input_design_ros.loop.session import AUTO, LEAST_SQUARES, MODELS, OFFSETS, SessionSettings, resolve_model
from input_design_ros.parameters import BY_NAME, CCP_MAX_ITERS, DEADLINE_SHARE, PARAMETERS, WATCHDOG_SAMPLES, default

ROOT = Path(__file__).resolve().parents[1]

# Each settings field with a default -> (its row, the row's default as that field holds it).
PLAN_FIELDS = {
    "u_trim": ("u_trim", None), "x_min": ("x_min", None), "x_max": ("x_max", None), "x_trim": ("x_trim", None),
    "u_bounds_relative": ("u_bounds", lambda v: v == "relative_to_trim"),
    "x_bounds_from_start": ("x_bounds", lambda v: v == "relative_to_last"),
    "beta": ("beta", None), "trim_return": ("trim_return", tuple), "trim_return_tol": ("trim_return_tol", min),
    "terminal_input_hold": ("terminal_input_hold", None), "ccp_max_iters": ("ccp_max_iters", None),
    "ccp_tol": ("ccp_tol", None), "sdp_init": ("sdp_init", None), "starts": ("starts", tuple),
    "f_min": ("f_min_hz", None), "f_max": ("f_max_hz", None), "seed": ("seed", None),
    "standard_inputs_multi": ("standard_inputs.multi", None), "standard_inputs_fade": ("standard_inputs.fade", None),
    "x_envelope": ("x_envelope", None), "u_amplitude": ("u_amplitude", None), "deadline_s": ("deadline_s", None),
    "sdp_solver": ("sdp_solver", None), "validity_model": ("validity_model", None),
    "validity_amplitudes": ("validity_amplitudes", tuple), "validity_buildup": ("validity_buildup", None),
    "validity_significance": ("validity_significance", None), "feedback_gain": ("feedback_gain", None),
    "validity_delta_max": ("validity_delta_max", None),
}
SESSION_FIELDS = {
    "x_trim": ("x_trim", None), "u_trim": ("u_trim", None), "offset": ("scaling.offset", None),
    "min_samples": ("min_samples", None), "forgetting": ("forgetting", None), "max_kept": ("max_kept_samples", None),
    "model": ("model", None), "dmdc_energy": ("dmdc.energy", None), "dmdc_max_rank": ("dmdc.max_rank", None),
    "dmdc_grow_tol": ("dmdc.grow_tol", None), "quadratic_stats": ("validity_model", lambda v: v != "off"),
}
GATE_FIELDS = {"watchdog_s": ("watchdog_s", None), "max_future_s": ("max_future_s", None),
               "additive": ("excitation", lambda v: v == "additive")}
GATE_STATE = {"counts"}  # not a setting: the gate's counters


def _defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


@pytest.mark.parametrize("cls, fields, state", [(PlanSettings, PLAN_FIELDS, set()),
                                                (SessionSettings, SESSION_FIELDS, set()),
                                                (CommandGate, GATE_FIELDS, GATE_STATE)])
def test_every_settings_default_is_the_tables(cls, fields, state):
    """A settings object built in code plans, identifies and gates as a params file without the
    key would (SessionSettings' model defaulted to least_squares while the table said auto)."""
    defaults = _defaults(cls)
    assert set(defaults) - state == set(fields), "map each new settings field with a default to its row"
    for name, (row, convert) in fields.items():
        want = default(row) if convert is None else convert(default(row))
        assert defaults[name] == want, (cls.__name__, name, defaults[name], want)


def test_the_session_resolves_model_auto_by_size():
    small = SessionSettings(("x",), ("u",), 0.1)
    big = SessionSettings(tuple(f"p{i}" for i in range(1001)), ("u",), 0.1)
    assert small.model == LEAST_SQUARES == resolve_model(AUTO, 1)
    assert big.model == resolve_model(AUTO, 1001) != LEAST_SQUARES


def test_the_tables_choices_are_the_codes():
    assert BY_NAME["method"].choices == METHODS
    assert BY_NAME["sdp_solver"].choices == SDP_SOLVERS
    assert BY_NAME["model"].choices == (AUTO, *MODELS)
    assert BY_NAME["scaling.offset"].choices == OFFSETS


def test_the_rows_quote_the_derived_defaults_the_code_uses():
    """The real-time deadline, the CCP iteration caps and the watchdog are numbers beside the table;
    the rows say them (test/loop/test_streaming.py checks the streamer applies DEADLINE_SHARE)."""
    assert f"{DEADLINE_SHARE * 100:g} % of an epoch" in BY_NAME["deadline_s"].description
    assert all(f"{CCP_MAX_ITERS[m]} {m}" in BY_NAME["ccp_max_iters"].description for m in ("sdp", "lp", "fw"))
    assert CCP_MAX_ITERS["dopt"] == CCP_MAX_ITERS["fw"] and "fw/dopt" in BY_NAME["ccp_max_iters"].description
    assert f"0: {WATCHDOG_SAMPLES} samples" in BY_NAME["watchdog_s"].description


def test_every_row_is_documented_once():
    assert len(BY_NAME) == len(PARAMETERS)
    assert all(p.description and p.nodes for p in PARAMETERS)


def test_docs_parameter_table_is_the_table():
    """docs/parameters.md shows exactly what `input-design params` prints (formerly checked in the
    README, which links to that page now)."""
    page = (ROOT / "docs" / "parameters.md").read_text()
    assert parameters_markdown() in page, "regenerate docs/parameters.md's table with `input-design params`"
