"""Batched sweeps: one compiled, vmapped interior-point solve over payloads and/or start and goal batches."""

from __future__ import annotations

import time
from collections.abc import Sequence

from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solution import Solution

import numpy as np


def sweep_problems(
    problem: TimeOptimalProblem, loads: Sequence[float] | None = None, q0=None, qf=None
) -> list[TimeOptimalProblem]:
    """The batch of tasks a sweep solves: ``loads`` (kg) and/or rows of ``q0``/``qf`` (B, nq) in rad.

    Given both loads and position batches, their lengths must agree (member i uses loads[i], q0[i], qf[i]);
    a single one broadcasts. Every member is validated like a single problem.
    """
    columns = {}
    if loads is not None:
        columns["load_kg"] = [float(v) for v in np.atleast_1d(np.asarray(loads, dtype=np.float64))]
    for key, value in (("q0", q0), ("qf", qf)):
        if value is not None:
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != problem.dynamics.nq:
                raise JaxocpInputError(f"{key} batch must have shape (B, {problem.dynamics.nq}), got {arr.shape}")
            columns[key] = list(arr)
    if not columns:
        raise JaxocpInputError("a sweep needs loads and/or q0/qf batches")
    sizes = {len(v) for v in columns.values()}
    size = max(sizes)
    if sizes - {1, size} or size == 0:
        raise JaxocpInputError(f"sweep lengths must agree (or be 1), got { {k: len(v) for k, v in columns.items()} }")
    return [problem.replace(**{k: v[i if len(v) > 1 else 0] for k, v in columns.items()}) for i in range(size)]


def sweep(
    problem: TimeOptimalProblem,
    loads: Sequence[float] | None = None,
    q0=None,
    qf=None,
    options=None,
    open_loop: bool = False,
) -> list[Solution]:
    """Solve a batch of variants of ``problem`` in one vmapped ipm call (see :func:`sweep_problems`).

    Loads, starts and goals are traced: a sweep of the same batch size reuses the compiled solve. Each
    solution reports the batch's wall time (``wall_s``) and its own verification.
    """
    from jaxocp.solvers.ipm import solve_ipm_batch

    problems = sweep_problems(problem, loads=loads, q0=q0, qf=qf)
    t0 = time.perf_counter()
    sols = solve_ipm_batch(problems, options=options, open_loop=open_loop)
    for s in sols:
        s.timings["sweep_total_s"] = time.perf_counter() - t0
    return sols
