"""The paper's batch comparisons: planners against baselines on simulated plants.

- ``scenarios``: single-plan and epoch experiments on any plant a scenario params file names;
- ``cylinder``: the cylinder wake by DMDc and designed rotations (the paper's Fig. 3);
- ``cluster``: the same runs on a Dask cluster.
"""
