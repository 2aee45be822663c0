"""Plants: anything with ``reset()`` / ``step(u)`` that the epoch loop and the bridge can fly; no ROS.

- ``base``: the :class:`~.base.Plant` protocol; ``factory``: any plant from ``plant.*`` params,
  its stabiliser, ``plant_info`` and the stabilised initial flight;
- ``jsbsim_config``, ``jsbsim_truth``, ``jsbsim_plant``, ``jsbsim_diagnostics``, ``aircraft``: the
  JSBSim aircraft (c172p, f16), their trim, limits and linearised truth;
- ``stabilizer`` (LQR about trim), ``autopilot`` (the reference's waypoint flight), ``frames`` (REP-103 poses);
- ``linear`` (known linear plants, also lifted to a field), ``two_mass`` (the built-in example),
  ``fields`` (states that are an image: names, shape, pixels);
- ``cylinder`` over ``cylinder_lbm``: the rotating-cylinder wake (lbmpy).
"""
