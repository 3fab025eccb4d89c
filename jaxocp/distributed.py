"""Sweeps on a Dask cluster: tasks in chunks, each result appended to a table as its chunk completes, resumable.

Why Dask (``dask.distributed``): it is pure Python and embeds a local cluster of the machine's cores with no
set-up (:class:`distributed.LocalCluster`), the same client reaches an existing scheduler by its address (``--cluster
tcp://host:8786`` or ``DASK_SCHEDULER_ADDRESS``) and a Slurm or PBS allocation through dask-jobqueue, and its
scheduler already resubmits the work of a lost worker and gives up on a task after ``allowed-failures`` losses.
jaxocp writes no scheduler of its own: it only splits, submits and records.

The table (``results.csv`` in the output folder) has one row per task: its id, inputs, status, t_f, iterations,
verification figures, the worker and the wall time. Rows are written only by the client, once per completed chunk,
and a task id already in the table is never submitted again, so nothing is lost or counted twice: ``resume``
skips the ids already there, and without it an existing table is refused. A chunk whose worker dies is resubmitted
by the scheduler; one that keeps killing workers is split into single tasks, and a task that still kills its worker
is recorded as ``failed: worker lost``. Ctrl-C stops submitting, cancels what runs and leaves a table that
``resume`` continues. Each worker keeps its own compile cache (jaxocp's cache folder on its machine).
"""

from __future__ import annotations

import csv
import functools
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path

from jaxocp.errors import JaxocpInputError

import numpy as np

TABLE = "results.csv"
COLUMNS = (
    "task", "q0", "qf", "load_kg", "status", "tf_s", "iterations", "max_defect", "max_bound_violation",
    "worker", "wall_s",
)  # fmt: skip
LOST = "failed: worker lost"
CHUNK = 8
"""Tasks per chunk (one submission)."""
MAX_TRIES = 3
"""A chunk (then a task) may lose its worker this many times before it is recorded as lost."""
CRASH_ENV = "JAXOCP_SWEEP_CRASH_TASK"
"""Fault injection for the tests: a worker that meets this task id exits at once (as a crash would)."""


# ---- on a worker --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=4)
def _base_problem(record: str):
    from jaxocp.io import rebuild_problem

    return rebuild_problem(json.loads(record))


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def _row(task_id: int, problem, started: float, **result) -> dict:
    return {
        "task": task_id,
        "q0": _vec(problem.q0),
        "qf": _vec(problem.qf),
        "load_kg": f"{problem.load_kg:.17g}",
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "wall_s": f"{time.perf_counter() - started:.4f}",
        **result,
    }


def solve_chunk(spec: dict, chunk: list[tuple[int, dict]]) -> list[dict]:
    """Solve ``chunk`` ((task id, task fields) pairs) on this worker: the base problem of ``spec["problem"]`` (a
    problem record, rebuilt once per worker) with each task's fields; one table row each."""
    from jaxocp.pipeline import solve

    base = _base_problem(json.dumps(spec["problem"], sort_keys=True))
    crash = os.environ.get(CRASH_ENV)
    if spec["solver"] == "ipm":  # the chunk as one batched ipm solve (continuous batching on a GPU worker)
        return _batched_chunk(spec, base, chunk, crash)
    rows = []
    for task_id, task in chunk:
        if crash is not None and int(crash) == task_id:
            os._exit(17)
        t0 = time.perf_counter()
        try:
            problem = base.replace(**task)
        except JaxocpInputError as exc:
            rows.append(_row(task_id, base, t0, status=f"failed: {exc}"))
            continue
        sol = solve(problem, solver=spec["solver"], effort_phase=spec["effort_phase"], open_loop=False)
        if spec.get("solutions"):
            sol.save(Path(spec["solutions"]) / f"task_{task_id:06d}.json")
        rows.append(_solution_row(task_id, sol, t0))
    return rows


def _solution_row(task_id: int, sol, started: float) -> dict:
    return _row(
        task_id, sol.problem, started, status=sol.status, tf_s=f"{sol.tf:.17g}", iterations=sol.iterations,
        max_defect=f"{sol.max_defect:.3e}", max_bound_violation=f"{sol.max_bound_violation:.3e}",
    )  # fmt: skip


def _batched_chunk(spec: dict, base, chunk: list[tuple[int, dict]], crash: str | None) -> list[dict]:
    from jaxocp.pipeline import solve_batch

    if crash is not None and any(int(crash) == i for i, _ in chunk):
        os._exit(17)
    t0 = time.perf_counter()
    problems = [base.replace(**task) for _, task in chunk]
    sols = solve_batch(problems, batch_mode=spec.get("batch_mode", "auto"), effort_phase=spec["effort_phase"])
    if spec.get("solutions"):
        for (i, _), sol in zip(chunk, sols, strict=True):
            sol.save(Path(spec["solutions"]) / f"task_{i:06d}.json")
    return [_solution_row(i, sol, t0) for (i, _), sol in zip(chunk, sols, strict=True)]


# ---- the table ----------------------------------------------------------------------------------------------
class ResultTable:
    """``results.csv`` in ``folder``: append-only, one row per task, written by the client alone."""

    def __init__(self, folder: Path, resume: bool):
        self.path = Path(folder) / TABLE
        if self.path.exists() and not resume:
            raise JaxocpInputError(
                f"{self.path} exists: pass --resume to continue that sweep, or choose another --out folder"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists():
            with self.path.open("w", newline="") as f:
                csv.DictWriter(f, COLUMNS).writeheader()

    def rows(self) -> list[dict]:
        with self.path.open(newline="") as f:
            return list(csv.DictReader(f))

    def done(self) -> set[int]:
        return {int(r["task"]) for r in self.rows()}

    def append(self, rows: list[dict]) -> None:
        with self.path.open("a", newline="") as f:
            w = csv.DictWriter(f, COLUMNS, extrasaction="ignore")
            for r in rows:
                w.writerow(r)
            f.flush()
            os.fsync(f.fileno())


# ---- progress -----------------------------------------------------------------------------------------------
class Progress:
    """One line on stderr: tasks done, converged so far, tasks/s and the time left."""

    def __init__(self, total: int, done: int, stream=sys.stderr, enabled: bool = True):
        self.total, self.done, self.converged, self.new = total, done, 0, 0
        self.t0, self.stream, self.enabled = time.perf_counter(), stream, enabled

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.new += len(rows)
        self.converged += sum(r["status"] == "converged" for r in rows)
        if not self.enabled:
            return
        rate = self.new / max(time.perf_counter() - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 30
        bar = "#" * int(width * self.done / max(self.total, 1))
        self.stream.write(
            f"\rjaxocp: [{bar:<{width}}] {self.done}/{self.total} tasks, {self.converged} converged, "
            f"{rate:.2f} tasks/s, ETA {eta:.0f} s "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


# ---- the client ---------------------------------------------------------------------------------------------
def _chunks(todo: list, size: int) -> list[list]:
    return [todo[i : i + size] for i in range(0, len(todo), size)]


def _lost_rows(problem, chunk) -> list[dict]:
    now = time.perf_counter()
    return [_row(i, problem.replace(**task), now, status=LOST) for i, task in chunk]


def _client(cluster: str | None, workers: int | None):
    """A client of the scheduler at ``cluster`` (or ``DASK_SCHEDULER_ADDRESS``), else of a local cluster of
    ``workers`` processes (default: one per core), one thread each."""
    import logging

    from distributed import Client, LocalCluster

    address = cluster or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        logging.getLogger("distributed").setLevel(logging.ERROR)
        return Client(address), None
    local = LocalCluster(
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(local), local


def run_sweep(
    problem,
    tasks: list[dict],
    out: str | Path,
    cluster: str | None = None,
    workers: int | None = None,
    chunk_size: int = CHUNK,
    resume: bool = False,
    solver: str = "ipopt",
    effort_phase: str = "auto",
    batch_mode: str = "auto",
    solutions: bool = False,
    max_tries: int = MAX_TRIES,
    progress: bool = True,
    on_client: Callable | None = None,
    on_rows: Callable | None = None,
) -> dict:
    """Solve ``problem`` with each task's fields (``[{"q0": ..., "qf": ..., "load_kg": ...}, ...]``, task id =
    position) on a Dask cluster, appending to ``out/results.csv`` (see the module docstring); returns the summary
    (:func:`summary`). ``solver`` "ipopt" or "al" solves a chunk's tasks one by one; "ipm" solves each chunk as
    one batch (:func:`jaxocp.solve_batch`, ``batch_mode``; give a GPU worker large chunks and "continuous").
    ``solutions`` also writes each task's solution.json under ``out/solutions/``.
    ``on_client(client)`` is called once the cluster is up and ``on_rows(rows)`` after each chunk's rows are in the
    table (what a caller watches, or a test interrupts, with)."""
    from jaxocp.io import problem_record

    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise JaxocpInputError(f"chunk size must be an integer >= 1, got {chunk_size!r}")
    if not isinstance(max_tries, int) or max_tries < 1:
        raise JaxocpInputError(f"max_tries must be an integer >= 1, got {max_tries!r}")
    for task in tasks:  # every task validated before anything is submitted
        problem.replace(**task)
    out = Path(out)
    table = ResultTable(out, resume)
    done = table.done()
    todo = [(i, t) for i, t in enumerate(tasks) if i not in done]
    spec = {
        "problem": problem_record(problem),
        "solver": solver,
        "effort_phase": effort_phase,
        "batch_mode": batch_mode,
    }
    if solutions:
        spec["solutions"] = str((out / "solutions").resolve())
        Path(spec["solutions"]).mkdir(parents=True, exist_ok=True)
    bar = Progress(len(tasks), len(done), enabled=progress)
    t0 = time.perf_counter()
    interrupted = False
    import dask
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    with dask.config.set({"distributed.scheduler.allowed-failures": max_tries - 1}):
        client, local = _client(cluster, workers)
        try:
            if on_client is not None:
                on_client(client)
            pending = {}
            for chunk in _chunks(todo, chunk_size):
                pending[client.submit(solve_chunk, spec, chunk, pure=False)] = chunk
            queue = as_completed(list(pending))
            for fut in queue:
                chunk = pending.pop(fut)
                try:
                    rows = fut.result()
                except KilledWorker:
                    if len(chunk) > 1:  # find the task that kills its worker: each on its own
                        for single in _chunks(chunk, 1):
                            new = client.submit(solve_chunk, spec, single, pure=False)
                            pending[new] = single
                            queue.add(new)
                        continue
                    rows = _lost_rows(problem, chunk)
                table.append(rows)
                bar.update(rows)
                if on_rows is not None:
                    on_rows(rows)
        except KeyboardInterrupt:
            interrupted = True
            client.cancel(list(pending))
        finally:
            bar.close()
            client.close()
            if local is not None:
                local.close()
    return summary(table.rows(), time.perf_counter() - t0, interrupted=interrupted, total=len(tasks))


def summary(rows: list[dict], wall_s: float, interrupted: bool = False, total: int | None = None) -> dict:
    """Counts per status, t_f percentiles (s) of the converged tasks, wall time and time per task (s)."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    tf = np.array([float(r["tf_s"]) for r in rows if r["status"] == "converged"])
    pct = {f"p{p}": float(np.percentile(tf, p)) for p in (0, 5, 50, 95, 100)} if tf.size else {}
    task_s = np.array([float(r["wall_s"]) for r in rows if r.get("wall_s")])
    return {
        "tasks": total if total is not None else len(rows),
        "recorded": len(rows),
        "counts": counts,
        "tf_s": pct,
        "wall_s": wall_s,
        "task_s_mean": float(task_s.mean()) if task_s.size else None,
        "interrupted": interrupted,
    }


def read_table(folder: str | Path) -> list[dict]:
    """The rows of a sweep folder's table."""
    path = Path(folder) / TABLE
    if not path.is_file():
        raise JaxocpInputError(f"{folder} holds no sweep table ({TABLE})")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
