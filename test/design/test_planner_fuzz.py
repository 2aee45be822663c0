"""The planner (design/planner.py) under fuzzing: a seeded subset of bench/fuzz_design.py (which runs the full
10,000).

Every draw must return, keep every command within its box and slew limits, claim ``feasible``
only when the recomputed trajectory keeps the tightened state bounds, and return near its
deadline.  The deadline margin here is generous (CI machines are shared and noisy); the full
run reports the measured distribution.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "fuzz_design", Path(__file__).resolve().parents[2] / "bench" / "fuzz_design.py")
fuzz = importlib.util.module_from_spec(_spec)
sys.modules["fuzz_design"] = fuzz  # its dataclass looks itself up there
_spec.loader.exec_module(fuzz)

pytestmark = pytest.mark.slow  # 600 draws and a warm-up: ~15 s

CI_DRAWS = 600
CI_MARGIN_S = 2.0
# Draws that once failed (seed: what broke), replayed on every run.
REGRESSIONS = {
    1037: "multisine phase optimisation ran 0.55 s past a 28 ms deadline",
    1285: "multisine phase optimisation ran 0.45 s past a 12 ms deadline",
    5848: "sdp said optimal on a plan that was not feasible: Clarabel broke a slew row by 1.3e-5 "
          "(tiny slew limit, pinned input, scales 1e-4..1e3) and the final limiter spread it",
    918: "non-finite sigma2 (-inf) was floored silently and the plan claimed feasible",
    4: "auto with a 2 ms deadline spent 0.4 s building HiGHS models it never solved",
}


@pytest.fixture(scope="module", autouse=True)
def _warm():
    fuzz.warm()


@pytest.mark.parametrize("block", range(4))
def test_fuzzed_problems_keep_every_invariant(block):
    per = CI_DRAWS // 4
    failures = []
    for seed in range(block * per, (block + 1) * per):
        dr = fuzz.draw(seed)
        plan, elapsed, error = fuzz.run(dr)
        bad = fuzz.check(dr, plan, elapsed, error, CI_MARGIN_S)
        if bad:
            failures.append((seed, dr.method, dr.tags, bad))
    assert not failures, failures


@pytest.mark.parametrize("seed", sorted(REGRESSIONS))
def test_fuzz_regressions(seed):
    dr = fuzz.draw(seed)
    plan, elapsed, error = fuzz.run(dr)
    assert not fuzz.check(dr, plan, elapsed, error, CI_MARGIN_S), REGRESSIONS[seed]


def test_every_method_and_hostile_case_is_drawn():
    """The CI subset covers what the issue lists (a fuzz that never draws a case tests nothing)."""
    methods, tags = set(), set()
    for seed in range(CI_DRAWS):
        dr = fuzz.draw(seed)
        methods.add(dr.method)
        tags.update(t.split("_")[0] if t.startswith("nonfinite") else t for t in dr.tags)
    assert methods == set(fuzz.METHODS)
    for tag in ("rank_deficient", "relative_box", "narrow_box", "inverted_box", "pinned", "u_prev_outside",
                "state_box", "x0_violates", "trim_return", "terminal_hold", "deadline_tiny", "wide_scales",
                "nonfinite"):
        assert tag in tags, tag


def test_pinned_input_plans_need_no_limiter():
    """Fuzz seed 3608 (pinned input, rank-deficient data): Clarabel's steps drifted along the
    pinned input's chain of zero-width slew rows and the final limiter moved the plan by 1.5e-5;
    solutions are now put back onto the equality rows."""
    dr = fuzz.draw(3608)
    plan, elapsed, error = fuzz.run(dr)
    lo, hi = dr.settings.input_box()
    assert not fuzz.check(dr, plan, elapsed, error, CI_MARGIN_S)
    assert plan.limiter_change <= fuzz.LIMITER_TOL * (1.0 + float(max(abs(hi - lo))))
