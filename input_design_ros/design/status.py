"""Status values, as named constants: what a plan (and each solver step under it) says it is.

Every planner and baseline returns a plan with one of the plan statuses; the groups say what a
caller may do with it.  Compare against these names, never against the strings.
"""

# -- plan statuses (``Plan.status``, ``PlanResult.status``)
OPTIMAL = "optimal"  # converged
MAX_ITERS = "max_iters"  # iteration cap reached; the plan is the best feasible iterate
DEADLINE = "deadline"  # stopped on the deadline; the plan is the best feasible iterate so far
INFEASIBLE = "infeasible"  # no plan satisfies the constraints: the fallback plan
SOLVER_ERROR = "solver_error"  # a solver failed before any iterate: the fallback (or the start)
INVALID = "invalid"  # NaN/inf or wrong sizes in the data or settings: a safe hold, no model

PLAN_STATUSES = (OPTIMAL, MAX_ITERS, DEADLINE, INFEASIBLE, SOLVER_ERROR, INVALID)
# A plan the method itself produced (the best feasible iterate), to fly as designed.
USABLE = (OPTIMAL, MAX_ITERS, DEADLINE)
# The safe plan instead of a design: hold the last input, moved into the box at the slew limit.
FALLBACK = (INFEASIBLE, SOLVER_ERROR, INVALID)

# -- what one solver step returns with its point (LP, SDP, the trace-inverse IPM): OPTIMAL,
# MAX_ITERS, DEADLINE, INFEASIBLE as above, or the IPM's own failures, after which the step goes
# to Clarabel.
NUMERICAL = "numerical_error"
NOT_PD = "not_positive_definite"
