"""Batched sweeps: one compiled interior-point solve over payloads, starts and goals, on one or more devices."""

from __future__ import annotations

from collections.abc import Sequence

from jaxocp.errors import JaxocpInputError
from jaxocp.pipeline import solve_batch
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


def random_tasks(
    problem: TimeOptimalProblem,
    count: int,
    seed: int = 0,
    spread: float = 0.7,
    load_range_kg: tuple[float, float] = (0.0, 15.0),
    keep_first: bool = True,
) -> list[TimeOptimalProblem]:
    """``count`` seeded random variants of ``problem``: start and goal uniform within ``spread`` of each joint's
    range about its midpoint (rad), load uniform in ``load_range_kg`` (models with a payload body). With
    ``keep_first`` member 0 is ``problem``.
    """
    if count < 1:
        raise JaxocpInputError(f"count must be >= 1, got {count}")
    if not 0.0 < spread <= 1.0:
        raise JaxocpInputError(f"spread must be in (0, 1], got {spread}")
    rng = np.random.default_rng(seed)
    center, half = problem.q_bounds.mean(axis=1), 0.5 * np.diff(problem.q_bounds, axis=1)[:, 0]
    out = [problem] if keep_first else []
    while len(out) < count:
        q0, qf = (center + rng.uniform(-spread, spread, center.size) * half for _ in range(2))
        load = float(rng.uniform(*load_range_kg)) if problem.dynamics.has_payload else problem.load_kg
        out.append(problem.replace(q0=q0, qf=qf, load_kg=load))
    return out


def sweep(
    problem: TimeOptimalProblem,
    loads: Sequence[float] | None = None,
    q0=None,
    qf=None,
    options=None,
    open_loop: bool = False,
    devices=None,
    batch_mode: str = "auto",
    effort_phase: str = "auto",
) -> list[Solution]:
    """Solve a batch of variants of ``problem`` in one compiled ipm call (see :func:`sweep_problems`).

    Loads, starts and goals are traced: a sweep of the same batch size reuses the compiled solve. Each
    solution reports the batch's wall time (``wall_s``) and its own verification; results are in input order.

    Args:
      devices: None (the default device), "all" (every local device), a count, or a list of devices: the
        batch is sharded over them with ``jax.shard_map``.
      batch_mode: "auto" (lax.map on CPUs, continuous batching on one accelerator, vmap sharded over
        several), "vmap", "map" or "continuous" (see :mod:`jaxocp.solvers.batching`).
      effort_phase: "auto" (on for six or more joints), "on" or "off": see :func:`jaxocp.solve`.
    """
    problems = sweep_problems(problem, loads=loads, q0=q0, qf=qf)
    return solve_batch(
        problems,
        options=options,
        devices=devices,
        batch_mode=batch_mode,
        effort_phase=effort_phase,
        open_loop=open_loop,
    )
