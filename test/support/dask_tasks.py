"""Tasks that dask worker processes run in the cluster tests.

A worker unpickles a task function by importing its module, so the functions live here, in a
module a worker can import: worker processes start with the test process's ``sys.path``
(multiprocessing's spawn hands it over), which holds ``test/`` (pytest.ini's ``pythonpath``).
"""

from __future__ import annotations

import os
from pathlib import Path


def dies_once(task):
    """Kills the worker process running it, on the first attempt of run 1 only: the marker
    file is the memory that survives the process."""
    run, folder = task
    marker = Path(folder) / f"attempted-{run}"
    first = not marker.exists()
    marker.touch()
    if run == 1 and first:
        os._exit(1)  # no exception, no cleanup: the worker is gone mid-task
    return [{"run": run, "pid": os.getpid(), "first_attempt": first}]
