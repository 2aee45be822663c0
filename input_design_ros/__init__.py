"""Informative input design for DMDc system identification (Ott, Kochenderfer, Boyd), with ROS 2 nodes.

The map, one layer per line from the top; a module imports only from the layers below it
(test/packaging/test_layering.py checks it):

- ``cli/``             ``input-design``: demo, experiment, identify / plan / export / replay / report
- ``reports/``         figures and summaries of experiments (``experiments``, ``comparison``, ``cylinder``)
                       and of a bag (``bag/``)
- ``experiments/``     the paper's batch comparisons: ``scenarios``, ``validation_flight``, ``cylinder`` (the wake),
                       ``cluster`` (Dask);
                       ``flight_test`` (a supervised lockstep flight in one process, the graph's rules)
- ``nodes/``           thin rclpy adapters: sim_bridge, identifier, planner, recorder, replay; ``demo_graph``
- ``bag/``             rosbag2 bags on MCAP, written and read without rosbag2; ``samples``: a bag into a session
- ``config``           params files -> typed settings, validated against the table
- ``loop/``            ``session`` (one for every path), ``epochs`` (Algorithm 1, batch), ``streaming``
                       (Algorithm 1, one command per sample), ``supervisor`` (flight test: aborts, re-arm,
                       stop rules, fades, additive excitation) with ``envelope`` (measured-state limits) and
                       ``stop_rules``; ``command_gate`` and ``vehicle`` (a vehicle's side)
- ``design/``          the plan: ``problem``, ``planner`` (entry point), ``ccp``, ``trace_inverse_ipm``,
                       ``solvers``, ``baselines``, ``flight_inputs`` (chirps, 3-2-1-1, doublets), ``slew`` (the
                       slew rule), ``bounds``, ``validity``, ``holding`` (never worse than holding still), ``status``,
                       ``feedback`` (a plan as a perturbation on top of the vehicle's controller)
- ``identification/``  least squares, online statistics, scaling, DMDc, streaming DMDc, the pairing rule, data
                       files, frequency responses (H1, coherence), held-out validation (fit, whiteness)
  ``plants/``          JSBSim aircraft, linear and field plants, the two-mass example, the cylinder wake; factory
- ``parameters``       the one table of parameters and defaults (and where the shipped params files are)

Data flow: a plant's stamped states and applied inputs -> the pairing rule -> one
``IdentificationSession`` (scaling, statistics, fit) -> the planner, supervised (envelope,
aborts, stop rules) -> commands through the slew rule -> the vehicle's command gate (its own
envelope; in additive mode the sum with its controller) -> the plant; every message -> a bag -> the same session
offline.  Everything below ``nodes/`` imports no ROS (``bag/`` only inside the functions that
decode messages).
"""

__version__ = "0.1.0"
