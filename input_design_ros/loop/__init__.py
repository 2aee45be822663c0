"""The identify -> plan -> fly loop over the core, without ROS.

- ``session``: ONE :class:`~.session.IdentificationSession` (scaling, online statistics, fit,
  plan) that every path runs: the nodes, the batch loop, the CLI on files and on bags;
- ``epochs``: Algorithm 1 in batch, over any plant (the experiments);
- ``streaming``: Algorithm 1 in real time, one command per sample (the planner node's logic);
- ``command_gate``: what a vehicle does with the commands it receives (the bridge's logic).
"""
