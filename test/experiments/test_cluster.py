"""Experiment runs on a Dask cluster (a LocalCluster here): same seeds, same rows as locally."""

from __future__ import annotations

import threading

import pytest
from support.dask_tasks import dies_once

from input_design_ros.experiments.cluster import RETRIES, run_on_cluster
from input_design_ros.experiments.scenarios import execute

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow  # a LocalCluster each

TIMED = ("solve_time_s",)  # wall-clock figures differ between any two runs


@pytest.fixture(scope="module")
def cluster():
    # threads, not processes: cheap to start in CI; the tasks are the same either way
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as c:
        yield c


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIMED} for r in rows]


@pytest.mark.timeout(240)
def test_cluster_runs_give_the_local_rows(cluster):
    methods = ("lp", "random")
    local, _ = execute("example", 3, methods, seed=5, jobs=1, progress=False)
    with distributed.Client(cluster) as client:
        remote, _ = execute("example", 3, methods, seed=5, jobs=1, progress=False, scheduler=client)
    assert [(r["run"], r["seed"], r["method"]) for r in remote] == [(r, 5 + r, m) for r in range(3) for m in methods]
    assert _strip(remote) == _strip(local)


_calls: dict[int, int] = {}
_lock = threading.Lock()


def _flaky(task):
    """Fails the first attempt of every run, as a run on a lost worker would."""
    with _lock:
        _calls[task] = _calls.get(task, 0) + 1
        attempt = _calls[task]
    if attempt == 1:
        raise ConnectionError(f"run {task}: worker went away")
    return [{"run": task, "attempt": attempt}]


def test_a_failed_run_is_retried_and_results_arrive_as_completed(cluster):
    class Bar:
        n = 0

        def update(self):
            self.n += 1

    bar = Bar()
    with distributed.Client(cluster) as client:
        rows = run_on_cluster(client, _flaky, [0, 1, 2], bar)
    assert sorted(r["run"] for r in rows) == [0, 1, 2]
    assert all(r["attempt"] == 2 for r in rows) and RETRIES >= 1
    assert bar.n == 3


def test_no_scheduler_there_is_one_clear_error():
    with pytest.raises(ValueError, match="dask scheduler"):
        run_on_cluster("tcp://127.0.0.1:9", _flaky, [0], None, connect_timeout_s=1.0)


@pytest.mark.ros  # worker processes
@pytest.mark.timeout(240)
def test_a_run_on_a_worker_that_dies_is_rerun_elsewhere(tmp_path):
    """Real worker processes (nanny-managed): the one that runs run 1 dies mid-task; the
    scheduler must hand run 1 to a live worker and every run's rows must arrive once."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as procs, distributed.Client(procs) as client:
        rows = run_on_cluster(client, dies_once, [(r, str(tmp_path)) for r in range(4)])
    assert sorted(r["run"] for r in rows) == [0, 1, 2, 3]
    rerun = next(r for r in rows if r["run"] == 1)
    assert not rerun["first_attempt"]  # it ran again, after the death
    assert all(r["first_attempt"] for r in rows if r["run"] != 1)
