"""The JAX interior point over many tasks at once: lock-step batches (vmap or lax.map, sharded over devices)
and continuous batching (:mod:`jaxocp.solvers.continuous`), one raw result per task."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from jaxocp._cache.solves import compile_and_run
from jaxocp.dynamics.base import pad_to_multiple
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solvers import batching
from jaxocp.solvers.continuous import run_continuous
from jaxocp.solvers.ipm import (
    IPMOptions,
    IPMResult,
    chosen_jacobian,
    ipm_key,
    make_ipm,
    per_call_budgets,
    raw_result,
)
from jaxocp.solvers.result import RawResult
from jaxocp.transcription import Task, Transcription, build, task_of, tasks_of
from jaxocp.transcription.clearance import build_clearance_rows, sample_list

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


def same_structure(a: TimeOptimalProblem, b: TimeOptimalProblem) -> bool:
    """Whether two problems share one compiled solve (same model, nodes and bounds, the same kept geom pairs
    and stand-ins where they avoid collisions; tasks, margins and clearance samples may differ)."""
    return (
        a.dynamics is b.dynamics
        and a.nodes == b.nodes
        and a.bounds_key == b.bounds_key
        and _clearance_key(a) == _clearance_key(b)
    )


def _clearance_key(p: TimeOptimalProblem):
    col = p.collision
    if col is None or not col.active:
        return None
    return col.kept, col.settings()["stand_ins"]


def member_tasks(tr: Transcription, problems: list[TimeOptimalProblem]) -> tuple[Transcription, Task]:
    """The stacked tasks of ``problems`` on ``tr``; with clearance rows each member's own samples, all padded to
    one sample count (members with the same samples and margins share one build). Returns the transcription
    with that count and the tasks."""
    if tr.clearance is None:
        return tr, tasks_of(problems)

    def sample_key(p):
        return p.collision.extra, tuple(p.collision.margin_of(p.collision.scene.pairs[i]) for i in p.collision.kept)

    distinct = {sample_key(p): p for p in problems}
    count = max(len(sample_list(dataclasses.replace(tr, problem=p))) for p in distinct.values())
    data = {
        k: build_clearance_rows(dataclasses.replace(tr, problem=p), samples_at_least=count).data()
        for k, p in distinct.items()
    }
    tr = dataclasses.replace(tr, clearance=build_clearance_rows(tr, samples_at_least=count))
    tasks = [task_of(p)._replace(clearance=data[sample_key(p)]) for p in problems]
    return tr, jax.tree.map(lambda *xs: jnp.stack(xs), *tasks)


def run_ipm_batch(
    tr: Transcription,
    tasks: Task,
    z0: Array,
    options: IPMOptions | None = None,
    devices=None,
    batch_mode: str = "auto",
    lam0: Array | None = None,
    slots: int | None = None,
    tail_slots: int | None = None,
    progress: Callable[[str], None] | None = None,
    split_step: bool | None = None,
    pad_slots: bool = False,
) -> tuple[IPMResult, float, float, dict]:
    """Run the compiled batched ipm on stacked ``tasks`` (leading axis B) from ``z0`` (B, nz): cold starts, or
    warm starts with multipliers ``lam0`` (B, ncon) (barrier from ``options.warm_mu``).

    ``devices`` (None, "all", a count or a list) shards the batch with ``jax.shard_map``; ``batch_mode``
    ("auto", "vmap", "map", "continuous" with ``slots`` members in flight, by default 1024 on an accelerator and
    64 on a CPU, the last ``tail_slots`` running ones moved to a smaller batch; see
    :mod:`jaxocp.solvers.continuous`) is how each device runs its slice
    (see :mod:`jaxocp.solvers.batching`). ``progress`` (continuous only) gets a line of text per round;
    ``split_step`` and ``pad_slots`` (continuous only) as :func:`~jaxocp.solvers.continuous.run_continuous`
    takes them.
    Returns (result with the padding dropped, compile s, wall s, {"devices", "batch_mode", "jacobian"}), the
    last the Jacobian mode taken (:func:`jaxocp.solvers.ipm.chosen_jacobian`).
    """
    devs = batching.resolve_devices(devices)
    size = z0.shape[0]
    mode = batching.resolve_mode(batch_mode, devs)
    options = chosen_jacobian(per_call_budgets(options or IPMOptions(), lockstep=mode != "map"), devs[0].platform)
    slots = batching.default_slots(devs) if slots is None else slots
    if lam0 is None:
        args = (tasks, z0, jnp.zeros((size, tr.ncon)), jnp.full(size, options.mu_init))
    else:
        args = (tasks, z0, jnp.asarray(lam0), jnp.full(size, options.warm_mu))
    if mode == "continuous":
        if len(devs) > 1:
            raise JaxocpInputError("batch_mode 'continuous' runs on one device; shard with 'vmap' or 'map'")
        if not isinstance(slots, int) or slots < 1:
            raise JaxocpInputError(f"slots must be a positive integer, got {slots!r}")
        if tail_slots is not None and (not isinstance(tail_slots, int) or not 0 <= tail_slots < slots):
            raise JaxocpInputError(f"tail_slots must be an integer in [0, slots), got {tail_slots!r}")
        res, compile_s, wall_s, info = run_continuous(
            tr,
            *args,
            options,
            slots,
            tail_slots,
            device=devs[0],
            progress=progress,
            split_step=split_step,
            pad_slots=pad_slots,
        )
        return res, compile_s, wall_s, {"devices": 1, "batch_mode": mode, "jacobian": options.jacobian, **info}
    args, size = pad_to_multiple(args, len(devs))
    args = batching.place(args, devs)
    key = ipm_key("ipm-batch", tr, options, mode, tuple(d.id for d in devs))
    res, compile_s, wall_s = compile_and_run(
        key, lambda: batching.sharded(batching.batched(make_ipm(tr, options).solve, mode), devs), *args
    )
    res = jax.tree.map(lambda a: a[:size], res)
    return res, compile_s, wall_s, {"devices": len(devs), "batch_mode": mode, "jacobian": options.jacobian}


def run_ipm_members(
    problems: list[TimeOptimalProblem],
    options: IPMOptions | None = None,
    z0: np.ndarray | None = None,
    devices=None,
    batch_mode: str = "auto",
    lam0: np.ndarray | None = None,
    slots: int | None = None,
    progress: Callable[[str], None] | None = None,
    pad_slots: bool = False,
) -> list[RawResult]:
    """Solve tasks of one structure (start, goal, load, t_f bounds and effort weight may differ) in one
    compiled, batched call; one raw result per task, in input order.

    ``devices``/``batch_mode``/``lam0``/``slots``/``progress``/``pad_slots`` as in :func:`run_ipm_batch`.
    ``wall_s`` of each result is the wall time of the whole batch; ``compile_s`` likewise.
    """
    if not problems:
        raise JaxocpInputError("problems must be a non-empty list")
    first = problems[0]
    for i, p in enumerate(problems):
        if not same_structure(first, p):
            raise JaxocpInputError(
                f"problems[{i}] differs from problems[0] in model, nodes, bounds or kept geom pairs; a batch "
                "shares them (only q0, qf, qd0, qdf, load_kg, tf_guess, tf_bounds, effort_weight and collision "
                "margins may vary)"
            )
    tr, tasks = member_tasks(build(first, jacobian="values"), problems)  # the ipm compiles no node Jacobians
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in problems]) if z0 is None else z0)
    res, compile_s, wall_s, how = run_ipm_batch(
        tr,
        tasks,
        z0,
        options,
        devices,
        batch_mode,
        lam0,
        slots,
        progress=progress,
        pad_slots=pad_slots,
    )
    res = jax.device_get(res)
    counters = {"batch_size": len(problems), **how}
    return [
        raw_result(tr if i == 0 else dataclasses.replace(tr, problem=p), res, i, wall_s, compile_s, counters)
        for i, p in enumerate(problems)
    ]
