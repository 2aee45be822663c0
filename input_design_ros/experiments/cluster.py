"""Experiment runs on an existing Dask distributed cluster (``experiment ... --scheduler``).

Each run is one task: the same ``(scenario, run, seed + run, ...)`` tuple the local process
pool gets, so a run's result does not depend on where it ran.  Results are gathered as they
arrive (``as_completed``), each advancing the progress bar.  A run whose task raised is tried
again (``retries``); a run on a worker that died is rescheduled by the scheduler itself (up to
its ``distributed.scheduler.allowed-failures``, 3 by default; tested with a worker process
killed mid-run), so a lost worker costs the runs it held, not the experiment.

Start a cluster (the workers need this package and requirements.lock installed)::

    dask scheduler                      # prints tcp://HOST:8786
    dask worker tcp://HOST:8786 --nworkers 2 --nthreads 1
    input-design experiment f16 --scheduler tcp://HOST:8786
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

RETRIES = 2


def run_on_cluster(scheduler: Any, task: Callable[[Any], list[dict]], tasks: Sequence[Any], bar=None,
                   connect_timeout_s: float = 10.0) -> list[dict]:
    """``task(t)`` for every t on the cluster; the rows of all runs, in completion order.

    scheduler: an address (``tcp://host:8786``), a ``distributed.Client`` or a cluster object
    (``LocalCluster``).  A client made here is closed here; one passed in stays open.
    """
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - in requirements.lock
        raise RuntimeError(f"--scheduler needs dask.distributed ({exc}); install requirements.lock") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=connect_timeout_s) if own else scheduler
    except OSError as exc:
        raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers there ({exc}); start one with "
                         f"`dask scheduler` and workers with `dask worker ADDRESS`") from None
    try:
        # pure=False: a rerun of the same experiment on this cluster must run again, not reuse results
        futures = [client.submit(task, t, pure=False, retries=RETRIES)
                   for t in tasks]
        rows: list[dict] = []
        for future in as_completed(futures):
            rows += future.result()
            future.release()
            if bar is not None:
                bar.update()
        return rows
    finally:
        if own:
            client.close()
