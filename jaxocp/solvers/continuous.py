"""Continuous batching of the JAX interior point, driven from the host in rounds.

A fixed number of vmapped slots each run one task. The device advances every slot by up to ``round_iters``
iterations of its own solve (a member that stops inside a round stays as it is); between rounds the host
writes the results of the slots that stopped, at their tasks' indices, and starts the next queued tasks in
those slots. When the queue is empty and at most ``tail_slots`` tasks are still running, they move to a
smaller compiled batch, so the last slow members do not pay for a full batch of idle slots. The small batch runs
without the per-call budgets (``IPMOptions.batch_factorizations`` / ``batch_trials``): they cut a full batch's
calls to its typical member's work, while a tail of a few members, often stalled ones with long failing line
searches, pays a call's fixed cost per trial under them; iterates do not depend on budgets. Each task follows
the iterations of its own solve (up to round-off of the batched linear algebra: on the CPU, R3M2 MJX at 20 nodes,
t_f agreed with ``lax.map`` solves to 1e-8 relative and the largest iteration count moved from 53 to 55), and
results come back in input order. On the CPU ``lax.map`` is faster (64 R3M2 tasks: 9.6 s against 25 s with 8
slots); this mode is for accelerators. There a round is up to ``round_iters`` calls of the step, each two
executables (the model's pass, then the rest of the step) dispatched from the host, which stops a round early
once no slot runs; on a CPU a round is one executable (see :func:`_pieces`).

Why rounds on the host rather than one ``lax.while_loop`` over slots: refilling after every iteration ran the
finish and start-up passes of every slot at almost every iteration, and on an H200 it cost ~350 us per
member-iteration against 47 us for a lock-step batch of 1024 (NOTES.md).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from jaxocp._cache.solves import executable
from jaxocp._cache.traces import register_types
from jaxocp.solvers.ipm import IPMOptions, IPMResult, IPMState, ipm_key, make_ipm
from jaxocp.transcription import Task, Transcription

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

ROUND_ITERS = 6
"""Iterations per round: a slot whose task stops inside a round idles for the rest of it (on average half a
round per task); each round costs one finish and one start-up pass (cheap next to an iteration's KKT solve)."""

register_types(IPMState)


def default_tail_slots(slots: int) -> int:
    """Size of the batch the last running tasks move to (0: no tail batch): an eighth, from 64 slots on."""
    return slots // 8 if slots >= 64 else 0


def _select(mask: Array, new, old):
    """Rows of ``new`` where ``mask`` (slots,) holds, else of ``old``."""
    return jax.tree.map(lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b), new, old)


def _pieces(tr: Transcription, o: IPMOptions):
    """The vmapped functions one slot count compiles: the model's pass of a step and the rest of the step (a
    split step, ``update(state, tasks, model(state, tasks))``), or a round of whole steps in one ``while_loop``
    (``advance``); finish, start, merge. The model's pass (its derivatives) is most of a step's graph, so split
    it compiles beside the rest instead of after (see :func:`_compile_side_by_side`): on one H100 host R3M1's
    first call compiled in 43.7 s instead of 66.7 s and ran 1.5 % longer. XLA:CPU runs a round of standalone
    calls slower than the same steps inside its ``while_loop`` (R3M1 MJX, 4 slots: 1.01 s against 0.84 s a
    round) and a 2-core CPU has no spare core to compile on, so the CPU takes ``advance``."""
    solve = make_ipm(tr, o)

    def model(state, task):
        return jax.vmap(solve.model_pass)(state, task)

    def update_one(state: IPMState, task: Task, nodes) -> IPMState:
        # a stopped member stays as it is (as in a vmapped while_loop, whose stopped members idle)
        on = solve.running(state)
        return jax.tree.map(lambda new, old: jnp.where(on, new, old), solve.step(state, task, nodes), state)

    def update(state, task, nodes):
        state = jax.vmap(update_one)(state, task, nodes)
        return state, jax.vmap(solve.running)(state)

    def advance_one(state: IPMState, task: Task, k: Array) -> IPMState:
        def cond(c):
            return solve.running(c[0]) & (c[1] < k)

        return jax.lax.while_loop(cond, lambda c: (solve.step(c[0], task), c[1] + 1), (state, 0))[0]

    def advance(state, task, k):
        state = jax.vmap(advance_one, in_axes=(0, 0, None))(state, task, k)
        return state, jax.vmap(solve.running)(state)

    def merge(state, fresh, mask):
        return _select(mask, fresh, state)

    return {
        "model": lambda: model,
        "update": lambda: update,
        "advance": lambda: advance,
        "finish": lambda: jax.vmap(solve.finish),
        "init": lambda: jax.vmap(solve.init),
        "merge": lambda: merge,
    }


def _compile_side_by_side(pool: ThreadPoolExecutor, jobs: list[tuple]) -> list[Callable]:
    """The executables of ``jobs`` ((key, make, args) each, see :func:`~jaxocp._cache.solves.executable`), in
    order: each is traced once the one before it is (a trace holds Python's lock) and compiled in ``pool`` while
    the next ones trace and compile (XLA compiles outside the lock)."""

    def build(key, make, args, traced: threading.Event):
        try:
            return executable(key, make, *args, traced=traced)[0]
        finally:
            traced.set()  # also when it failed (its future raises below), so this thread never waits forever

    futures = []
    for key, make, args in jobs:
        traced = threading.Event()
        futures.append(pool.submit(build, key, make, args, traced))
        traced.wait()
    return [f.result() for f in futures]


class _Batch:
    """Compiled pieces for one slot count. ``state`` is a state of its slots (the first tasks' for the main
    batch, which also starts tasks: ``init`` and ``merge``; an example for the tail batch, which only finishes
    what runs)."""

    def __init__(self, key: tuple, pieces: dict, tasks: Task, state, nlp_shapes: tuple, starts: bool, split: bool):
        self.starts, self.split = starts, split
        slots = tasks.load_kg.shape[0]
        if split:
            nodes = tuple(jax.ShapeDtypeStruct((slots,) + a.shape, a.dtype) for a in nlp_shapes)
            step = [
                (key + ("model",), pieces["model"], (state, tasks)),
                (key + ("update",), pieces["update"], (state, tasks, nodes)),
            ]
        else:
            step = [(key + ("advance",), pieces["advance"], (state, tasks, jnp.asarray(0, jnp.int32)))]
        self.jobs = step + [(key + ("finish",), pieces["finish"], (state, tasks))]
        if starts:
            self.jobs.append((key + ("merge",), pieces["merge"], (state, state, jnp.zeros(slots, bool))))

    def take(self, exes: list[Callable]) -> None:
        """Keep the compiled ``jobs``, in their order."""
        exes = list(exes)
        if self.split:
            self.model, self.update = exes.pop(0), exes.pop(0)
        else:
            self.whole = exes.pop(0)
        self.finish = exes.pop(0)
        if self.starts:
            self.merge = exes.pop(0)

    def advance(self, state: IPMState, tasks: Task, k: int) -> tuple[IPMState, Array]:
        """Up to ``k`` calls of the step for every running slot (fewer once none runs); (state, running)."""
        if not self.split:
            return self.whole(state, tasks, jnp.asarray(k, jnp.int32))
        running = None
        for _ in range(k):
            state, running = self.update(state, tasks, self.model(state, tasks))
            if not np.any(np.asarray(running)):
                break
        return state, running


def _compile(tr: Transcription, options: IPMOptions, first: tuple, tail: int, split: bool) -> tuple:
    """The main batch, started on ``first`` (tasks, z0, lam0, mu0 of its slots), and the tail batch of ``tail``
    slots (None unless 0 < tail < slots), which runs without the per-call budgets. Their step pieces are traced
    one after another and compiled side by side (:func:`_compile_side_by_side`), the largest first (two traces
    side by side would only take turns at Python's lock: on an H100 host, R3M2, each took 17 s instead of 10 s)."""
    pieces = _pieces(tr, options)
    key = ipm_key("ipm-continuous", tr, options)
    init = executable(key + ("init",), pieces["init"], *first)[0]
    state = init(*first)
    shapes = tr.node_derivative_shapes()
    main = _Batch(key, pieces, first[0], state, shapes, starts=True, split=split)
    main.init, main.first_state = init, state
    batches = [main]
    if 0 < tail < first[1].shape[0]:
        example = _rows((state, first[0]), np.arange(tail))
        tail_options = options._replace(batch_factorizations=0, batch_trials=0)
        tail_pieces = _pieces(tr, tail_options) if tail_options != options else pieces
        tail_key = ipm_key("ipm-continuous", tr, tail_options)
        batches.append(_Batch(tail_key, tail_pieces, example[1], example[0], shapes, starts=False, split=split))
    # by piece: both batches' step pieces first (the longest compiles, the model's pass first), then the small ones
    order = [(b, i) for i in range(len(main.jobs)) for b in batches if i < len(b.jobs)]
    with ThreadPoolExecutor(len(order), thread_name_prefix="jaxocp-compile") as pool:
        exes = _compile_side_by_side(pool, [b.jobs[i] for b, i in order])
    for b in batches:
        b.take([exe for (owner, _), exe in zip(order, exes, strict=True) if owner is b])
    return main, (batches[1] if len(batches) > 1 else None)


def _to_tail(state: IPMState, slot_task: np.ndarray, live: np.ndarray, tail: int, put: Callable):
    """The state and slot tasks of the ``tail`` slots the ``live`` slots move to once the queue is empty: idle
    rows repeat a live one, stopped (code 0) so that they do nothing and are never read."""
    keep = np.concatenate([live, np.full(tail - live.size, live[0])])
    idle = np.arange(tail) >= live.size
    state = _rows(state, put(keep))
    return state._replace(code=jnp.where(put(idle), 0, state.code)), np.where(idle, -1, slot_task[keep])


def _rows(tree, idx: np.ndarray):
    return jax.tree.map(lambda a: a[idx], tree)


def run_continuous(
    tr: Transcription,
    tasks: Task,
    z0: Array,
    lam0: Array,
    mu0: Array,
    options: IPMOptions,
    slots: int,
    tail_slots: int | None = None,
    round_iters: int = ROUND_ITERS,
    device=None,
    progress: Callable[[str], None] | None = None,
    split_step: bool | None = None,
    pad_slots: bool = False,
) -> tuple[IPMResult, float, float, dict]:
    """Solve N queued tasks (leading axis N of ``tasks``, ``z0`` (N, nz), ``lam0`` (N, ncon), ``mu0`` (N,))
    with ``slots`` members in flight (``min(slots, N)``, or all ``slots`` with ``pad_slots``: the slots past N
    idle, so a smaller batch, such as a second phase of fewer members, reuses the executables of an earlier
    batch of ``slots`` tasks instead of compiling its own).

    ``split_step``: each step as two executables (the model's pass and the rest, compiled side by side), or a
    round in one; None: split on an accelerator, whole on a CPU (see :func:`_pieces`).

    ``progress``, if given, gets a line of text once the pieces are compiled and after each round (tasks done,
    running, queued, seconds), so a long batch that is cut short still tells how far it came.
    Returns (result in input order, compile s, wall s of the run, {"slots", "tail_slots", "rounds",
    "tail_rounds", "split_step", "round_s", "round_live", "round_max_factorizations", "round_max_trials"}: the
    last four per round: wall s, tasks running at its start, and the most Cholesky attempts and trial points one
    slot made).
    """
    host = jax.device_get((tasks, z0, lam0, mu0))
    n = int(host[1].shape[0])
    b = slots if pad_slots else min(slots, n)
    tail = default_tail_slots(b) if tail_slots is None else min(tail_slots, b)
    k = int(round_iters)

    def put(x):
        return jax.device_put(x, device)

    def upload(idx: np.ndarray) -> tuple:
        return put(_rows(host, idx))

    t0 = time.perf_counter()
    platform = (device if device is not None else jax.devices()[0]).platform
    split = platform != "cpu" if split_step is None else bool(split_step)
    first = np.minimum(np.arange(b), n - 1)  # idle slots (past N) repeat the last task, stopped from the start
    main, small = _compile(tr, options, upload(first), tail, split)
    compile_s = time.perf_counter() - t0
    if progress is not None:
        progress(f"continuous: {n} tasks, {b} slots (tail {tail}), compiled in {compile_s:.1f} s")

    out = {
        "z": np.zeros((n,) + main.first_state.z.shape[1:]),  # with the slacks of inequality rows
        "lam": np.zeros((n,) + main.first_state.lam.shape[1:]),
        "iterations": np.zeros(n, np.int32),
        "code": np.zeros(n, np.int32),
        "kkt_error": np.zeros(n),
        "mu": np.zeros(n),
        "factorizations": np.zeros(n, np.int64),
        "trials": np.zeros(n, np.int64),
    }
    t0 = time.perf_counter()
    batch = main
    slot_task = np.where(np.arange(b) < n, np.arange(b), -1)  # the task each slot runs; -1: idle
    state = main.first_state  # its tasks: the first b, started while compiling
    if b > n:
        state = state._replace(code=jnp.where(put(slot_task < 0), 0, state.code))
    slot_tasks = put(_rows(host[0], first))
    next_task, rounds, tail_rounds = min(b, n), 0, 0
    profile = {"round_s": [], "round_live": [], "round_max_factorizations": [], "round_max_trials": []}
    while np.any(slot_task >= 0):
        t_round = time.perf_counter()
        counts = jax.device_get((state.factorizations, state.trials))
        state, running = batch.advance(state, slot_tasks, k)
        rounds += 1
        tail_rounds += batch is small
        after = jax.device_get((state.factorizations, state.trials))
        profile["round_live"].append(int(np.sum(slot_task >= 0)))
        profile["round_max_factorizations"].append(int(np.max(after[0] - counts[0])))
        profile["round_max_trials"].append(int(np.max(after[1] - counts[1])))
        stopped = (slot_task >= 0) & ~np.asarray(running)
        if np.any(stopped):
            res = jax.device_get(batch.finish(state, slot_tasks))
            rows = np.nonzero(stopped)[0]
            for name in out:
                out[name][slot_task[rows]] = getattr(res, name)[rows]
            take = rows[: max(0, n - next_task)]  # refill in slot order from the queue
            slot_task[rows] = -1
            if take.size:
                slot_task[take] = np.arange(next_task, next_task + take.size)
                next_task += take.size
                idx = np.where(slot_task >= 0, slot_task, 0)
                fresh = batch.init(*upload(idx))
                mask = np.zeros(slot_task.size, bool)
                mask[take] = True
                state = batch.merge(state, fresh, put(mask))
                slot_tasks = put(_rows(host[0], idx))
        live = np.nonzero(slot_task >= 0)[0]
        if small is not None and batch is main and next_task >= n and 0 < live.size <= tail:
            state, slot_task = _to_tail(state, slot_task, live, tail, put)
            slot_tasks = put(_rows(host[0], np.maximum(slot_task, 0)))
            batch = small
        profile["round_s"].append(time.perf_counter() - t_round)
        if progress is not None:
            done = next_task - int(np.sum(slot_task >= 0))
            elapsed = time.perf_counter() - t0
            progress(f"round {rounds}: {done} done, {live.size} running, {n - next_task} queued, {elapsed:.1f} s")
    wall_s = time.perf_counter() - t0
    result = IPMResult(**{name: jnp.asarray(a) for name, a in out.items()})
    info = {
        "slots": b,
        "tail_slots": tail if small is not None else 0,
        "split_step": split,
        "rounds": rounds,
        "tail_rounds": tail_rounds,
        **profile,
    }
    return result, compile_s, wall_s, info
