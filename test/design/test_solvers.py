"""The LP and SDP solvers of design/solvers.py: HiGHS and Clarabel kept quiet and single-threaded, their time
limits taken from the deadline, and their cut rounds.

Deadlines and solver failures are reached by replacing the clock or the solver with monkeypatch, never by
timing."""

import dataclasses
import os
import time
import types

import clarabel
import numpy as np
import pytest
from support.design_cases import design_problem, scalar_problem, tr_inv
from threadpoolctl import ThreadpoolController

from input_design_ros.design import solvers, status
from input_design_ros.design.problem import LinearConstraints
from input_design_ros.design.solvers import LinearProgram, SchurSDP, one_blas_thread
from input_design_ros.design.trace_inverse_ipm import TraceInverseIPM

# -- threads and output --------------------------------------------------------------------------------------------

# Found by mutation sample 13 (solvers one_blas_thread__mutmut_3, LinearProgram.__init____mutmut_22).
def test_one_blas_thread_puts_blas_on_one_thread_even_when_more_are_allowed():
    ctl = ThreadpoolController()
    with ctl.limit(limits=2, user_api="blas"):
        outside = [i["num_threads"] for i in ctl.info() if i["user_api"] == "blas"]
        assert outside and max(outside) == 2  # the check below can tell one thread from two
        with one_blas_thread():
            assert [i["num_threads"] for i in ThreadpoolController().info() if i["user_api"] == "blas"] \
                == [1] * len(outside)


# Found by mutation sample 13 (solvers one_blas_thread__mutmut_3, LinearProgram.__init____mutmut_22).
def test_highs_is_kept_single_threaded():
    lp = LinearProgram(scalar_problem().constraints)
    assert lp._h.getOptionValue("threads")[1] == 1


# Found by mutation sample 18 (solvers LinearProgram.__init____mutmut_15).
def test_the_lp_prints_nothing(capfd):
    # As the Clarabel step: HiGHS' log on stdout would corrupt `--json` output.
    cons = scalar_problem(H=3).constraints
    capfd.readouterr()
    assert LinearProgram(cons).solve(np.array([1.0, -2.0, 3.0]))[0] == "optimal"
    assert capfd.readouterr() == ("", "")


# Found by mutation sample 17 (solvers SchurSDP.__init____mutmut_105).
def test_the_clarabel_sdp_step_prints_nothing(capfd):
    # `input-design ... --json` writes one JSON document to stdout; a solver's log there would
    # corrupt it (HiGHS' start-up banner is swallowed for the same reason).
    problem = design_problem(2, H=8)[0]
    v = np.zeros(problem.nv)
    C, L = problem.lmi_affine(problem.z_new(v))
    capfd.readouterr()
    st, v_new = SchurSDP(problem, problem.constraints).solve(C, L)
    assert st == "optimal" and v_new is not None
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_banner_guard_leaves_stdout_and_stderr_as_they_were(capfd):
    solvers._swallow_highs_banner()
    os.write(1, b"out")
    os.write(2, b"err")
    captured = capfd.readouterr()
    assert captured.out == "out" and captured.err == "err"


# -- the LP --------------------------------------------------------------------------------------------------------

# Found by mutation sample 13.
def test_an_integer_cost_vector_is_the_same_cost_as_floats():
    # min sum(c_t u_t) over the scalar box |u| <= 1 (slew 2 never binds): u_t = -sign(c_t).
    cons = scalar_problem(H=3).constraints
    cost = np.array([1, -2, 3])
    st, v = LinearProgram(cons).solve(cost)
    assert st == "optimal"
    np.testing.assert_allclose(v, -np.sign(cost), atol=1e-9)


# -- lazy rows and cut rounds --------------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("solver", ["clarabel", "ipm"])
def test_constraints_without_a_lazy_mask_are_all_active(solver):
    problem = design_problem(0, H=10, tight=1.0)[0]
    cons = dataclasses.replace(problem.constraints, lazy=None)
    v0 = problem.hold_plan()
    C, L = problem.lmi_affine(problem.z_new(v0))
    if solver == "clarabel":
        s = solvers.SchurSDP(problem, cons)
        status, v = s.solve(C, L)
        ref = solvers.SchurSDP(problem, problem.constraints).solve(C, L)[1]
        atol = 1e-4
    else:
        s = TraceInverseIPM(cons)
        status, v = s.solve(C, L, v0)
        ref = TraceInverseIPM(problem.constraints).solve(C, L, v0)[1]
        atol = 1e-6
    assert s.active.shape == cons.b_ub.shape and s.active.all()
    assert status == "optimal" and cons.violation(v) <= 1e-6
    assert tr_inv(C, L, v) == pytest.approx(tr_inv(C, L, ref), rel=atol)


# Found by mutation sample 13 (solvers SchurSDP.solve__mutmut_36).
def test_cut_rounds_that_never_end_are_named_by_every_solver(monkeypatch):
    # A constraint set that reports a violated lazy row after every solve: each solver stops
    # after its MAX_CUT_ROUNDS and says why, with no plan.
    problem = scalar_problem(H=3)
    cons = problem.constraints
    cons = LinearConstraints(cons.A_ub, cons.b_ub, cons.A_eq, cons.b_eq, cons.lb, cons.ub,
                             lazy=np.ones(cons.b_ub.size, bool))
    monkeypatch.setattr(cons, "violated", lambda v, rows, tol=1e-9: np.array([0]))
    v0 = np.zeros(problem.nv)
    C, L = problem.lmi_affine(problem.z_new(v0 + 0.5))
    assert LinearProgram(cons).solve(np.ones(problem.nv)) == ("cut rounds exhausted", None)
    assert SchurSDP(problem, cons).solve(C, L) == ("cut rounds exhausted", None)
    assert TraceInverseIPM(cons).solve(C, L, v0 + 0.5) == ("cut rounds exhausted", None)


# -- deadlines: the time each solver is given ----------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_highs_gets_the_time_that_is_left(monkeypatch):
    problem = design_problem(2, H=10)[0]
    lp = solvers.LinearProgram(problem.constraints)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.5)
    status, v = lp.solve(np.zeros(problem.nv), deadline=123.0)
    assert status == "optimal" and v is not None
    assert lp._h.getOptionValue("time_limit")[1] == 0.5


# Found by mutation sample 12 (the first sampled run of design/).
def test_clarabel_gets_the_time_that_is_left(monkeypatch):
    # Half a second left (the clock is replaced): Clarabel runs with that limit and solves.
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.5)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    status, v = sdp.solve(C, L, deadline=123.0)
    assert status == "optimal" and v is not None
    assert sdp.settings.time_limit == 0.5


# Found by mutation sample 12 (the first sampled run of design/).
def test_no_time_left_means_no_clarabel_solve(monkeypatch):
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)

    def never(*args):
        raise AssertionError("Clarabel was started with no time left")

    monkeypatch.setattr(solvers.clarabel, "DefaultSolver", never)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.0)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    assert sdp.solve(C, L, deadline=123.0) == (status.DEADLINE, None)


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_clarabel_time_limit_is_reported_as_the_deadline(monkeypatch):
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)

    class OutOfTime:
        def __init__(self, *args):
            pass

        def solve(self):
            return types.SimpleNamespace(status=clarabel.SolverStatus.MaxTime, x=np.zeros(1000))

    monkeypatch.setattr(solvers.clarabel, "DefaultSolver", OutOfTime)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    assert sdp.solve(C, L, deadline=time.perf_counter() + 3600.0) == (status.DEADLINE, None)
