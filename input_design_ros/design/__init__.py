"""Informative input design: the next inputs that make tr Gamma smallest, within every limit; no ROS.

- ``planner``: :func:`~.planner.plan_inputs` and :class:`~.planner.PlanSettings`, the entry point in
  data units (scaling, the problem, the method, the final slew limiter, the safe hold);
- ``problem``: the condensed design problem (states eliminated) and its linear constraints;
- ``ccp``: the convex-concave loops (SDP, LP, Frank-Wolfe, D-optimal) and their fallbacks;
- ``trace_inverse_ipm``: the SDP step's interior-point method; ``solvers``: HiGHS and Clarabel;
- ``baselines``: multisine, random and PRBS signals; ``flight_inputs``: the inputs flight-test
  engineers fly (linear and logarithmic chirps, 3-2-1-1s, doublets); ``slew``: the slew rule and
  the one-command limit check every path uses; ``arguments``: their argument checks;
- ``bounds``: bounds from the data's envelope and about a plan's start; ``validity``: the sigma^2 a
  plan will cost (``validity_model``); ``holding``: no plan predicted worse than holding still;
- ``status``: the plan statuses as named constants, and their groups.
"""
