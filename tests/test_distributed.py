"""Sweeps on a real local Dask cluster of two worker processes (not a mock): the same t_f per task as in-process
solves, a worker killed mid-sweep losing and duplicating nothing, an interrupted sweep resumed to every task
exactly once, and an existing table never overwritten."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections import Counter

import jaxocp
from jaxocp.distributed import ResultTable, run_sweep
from jaxocp.errors import JaxocpInputError
from jaxocp.sweep import random_tasks

import pytest

distributed = pytest.importorskip("distributed")
NODES = 20
CLUSTER = pytest.mark.skipif(
    os.environ.get("JAXOCP_CLUSTER_TESTS") != "1",
    reason="local Dask clusters whose workers compile R3M2 (minutes on 2 cores): set JAXOCP_CLUSTER_TESTS=1",
)


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes, one thread each; they keep their compiled R3M2 executables between the sweeps."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as local:
        yield local


def _tasks(count: int, seed: int) -> tuple[jaxocp.TimeOptimalProblem, list[dict]]:
    base = jaxocp.preset("r3m2", nodes=NODES)
    tasks = [{"q0": p.q0.tolist(), "qf": p.qf.tolist(), "load_kg": p.load_kg} for p in random_tasks(base, count, seed)]
    return base, tasks


@pytest.mark.slow
@CLUSTER
def test_forty_tasks_match_in_process_solves(cluster, tmp_path):
    base, tasks = _tasks(40, seed=3)
    summary = run_sweep(base, tasks, tmp_path, cluster=cluster.scheduler_address, chunk_size=6, progress=False)
    rows = ResultTable(tmp_path, resume=True).rows()
    assert summary["recorded"] == 40 and sorted(int(r["task"]) for r in rows) == list(range(40))
    workers = {r["worker"] for r in rows}
    assert len(workers) == 2  # both worker processes solved
    for r in rows:
        here = jaxocp.solve(base.replace(**tasks[int(r["task"])]), open_loop=False)
        assert r["status"] == here.status
        assert abs(float(r["tf_s"]) - here.tf) <= 1e-12 * here.tf


@pytest.mark.slow
@CLUSTER
def test_a_killed_worker_loses_and_repeats_nothing(cluster, tmp_path):
    base, tasks = _tasks(16, seed=5)

    def kill_one_when_running(client):
        def kill():
            while not (tmp_path / "results.csv").is_file() or len(ResultTable(tmp_path, True).rows()) < 2:
                time.sleep(0.05)
            pid = next(iter(client.run(os.getpid).values()))
            os.kill(pid, signal.SIGKILL)  # a worker dies mid-sweep; its nanny starts a new one

        threading.Thread(target=kill, daemon=True).start()

    run_sweep(base, tasks, tmp_path, cluster=cluster.scheduler_address, chunk_size=2, progress=False,
              on_client=kill_one_when_running)  # fmt: skip
    rows = ResultTable(tmp_path, resume=True).rows()
    assert Counter(int(r["task"]) for r in rows) == Counter(range(16))  # each exactly once
    assert all(r["status"] == "converged" for r in rows)
    assert len({r["worker"] for r in rows}) >= 2


@pytest.mark.slow
@CLUSTER
def test_an_interrupted_sweep_resumes_to_every_task_once(cluster, tmp_path):
    base, tasks = _tasks(12, seed=7)

    def interrupt(rows):
        raise KeyboardInterrupt  # Ctrl-C after the first chunk is in the table

    first = run_sweep(base, tasks, tmp_path, cluster=cluster.scheduler_address, chunk_size=3, progress=False,
                      on_rows=interrupt)  # fmt: skip
    assert first["interrupted"] and 3 <= first["recorded"] < 12
    with pytest.raises(JaxocpInputError, match="exists: pass --resume"):
        run_sweep(base, tasks, tmp_path, cluster=cluster.scheduler_address, progress=False)
    done = run_sweep(base, tasks, tmp_path, cluster=cluster.scheduler_address, chunk_size=3, progress=False,
                     resume=True)  # fmt: skip
    rows = ResultTable(tmp_path, resume=True).rows()
    assert not done["interrupted"] and Counter(int(r["task"]) for r in rows) == Counter(range(12))
    assert done["counts"] == {"converged": 12}


@pytest.mark.slow
@CLUSTER
def test_a_task_that_kills_its_worker_is_recorded_lost(tmp_path):
    """Fault injection: task 1 ends its worker process each time it starts; once the scheduler gives up on it (here
    after 2 losses) it is recorded as "failed: worker lost" and every other task of its chunk and of the sweep is
    solved."""
    from jaxocp.distributed import CRASH_ENV, LOST

    import dask

    base, tasks = _tasks(5, seed=9)
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50,
        env={CRASH_ENV: "1"},
    ) as local:  # fmt: skip
        summary = run_sweep(base, tasks, tmp_path, cluster=local.scheduler_address, chunk_size=3, progress=False)
    rows = {int(r["task"]): r for r in ResultTable(tmp_path, resume=True).rows()}
    assert sorted(rows) == list(range(5)) and summary["recorded"] == 5
    assert rows[1]["status"] == LOST
    assert all(rows[i]["status"] == "converged" for i in (0, 2, 3, 4))


def test_the_table_refuses_to_overwrite_and_resumes(tmp_path):
    """The table alone (no cluster): rows appended stay, a second table in the folder is refused without resume,
    and resume reads the task ids already done."""
    from jaxocp.distributed import COLUMNS, summary

    table = ResultTable(tmp_path, resume=False)
    done = ((0, "converged", "0.5"), (3, "max_iterations", "0.9"), (1, "converged", "0.7"))
    rows = [{c: "" for c in COLUMNS} | {"task": i, "status": s, "tf_s": tf, "wall_s": "0.5"} for i, s, tf in done]
    table.append(rows[:2])
    table.append(rows[2:])
    with pytest.raises(JaxocpInputError, match="exists: pass --resume"):
        ResultTable(tmp_path, resume=False)
    again = ResultTable(tmp_path, resume=True)
    assert again.done() == {0, 1, 3} and [r["task"] for r in again.rows()] == ["0", "3", "1"]
    s = summary(again.rows(), 2.0, total=4)
    assert s["counts"] == {"converged": 2, "max_iterations": 1} and s["tf_s"]["p50"] == pytest.approx(0.6)
    assert s["recorded"] == 3 and s["tasks"] == 4 and s["task_s_mean"] == 0.5
