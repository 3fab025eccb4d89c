"""A batch's node values in a few calls: the model at every member's nodes, for judging and assembling a batch.

Judging a result and assembling its :class:`~jaxocp.solution.Solution` each evaluate the model at the result's
nodes (f for the defects, the joint torques for the export). One call per member costs an accelerator two
transfers and a synchronisation each (measured on an NVIDIA H200 host, R3M1 at 20 nodes: 3.6 ms to judge and
1.5 ms to assemble a member, about 60 % of it those calls). Here the members' nodes are stacked and evaluated
:data:`MEMBER_CHUNK` members a call (the last chunk padded), with one transfer back at the end.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import jax
import numpy as np

MEMBER_CHUNK = 256
"""Members per call: one executable per model and node count serves every batch size."""

MIN_MEMBERS = 16
"""Below this many members a batch evaluates them one by one (the per-member executable, no new compile)."""


def batched_by_default(count: int) -> bool:
    """Whether ``count`` members are evaluated together: on an accelerator, from :data:`MIN_MEMBERS` members on.
    On the CPU a call per member costs ~0.3 ms, less than the batched executable's compile would save."""
    return count >= MIN_MEMBERS and jax.default_backend() != "cpu"


def over_members(
    fn: Callable, X: Sequence[np.ndarray], U: Sequence[np.ndarray], load_kg: Sequence, chunk: int = MEMBER_CHUNK
) -> list[np.ndarray]:
    """``fn(X, U, load)`` of a members function (:meth:`~jaxocp.dynamics.base.Dynamics.members_rhs`, ...) for B
    members: X[i] (n, nx), U[i] (n, nu), load_kg[i] (kg), all members with the same n; one (n, ...) array each."""
    count = len(X)
    if count == 0:
        return []
    pad = (-count) % chunk
    stacked = [np.stack(list(a) + [a[-1]] * pad) for a in (X, U)]
    loads = np.asarray([float(x) for x in load_kg] + [float(load_kg[-1])] * pad, dtype=np.float64)
    rows = [slice(i, i + chunk) for i in range(0, count + pad, chunk)]
    parts = [fn(stacked[0][r], stacked[1][r], loads[r]) for r in rows]  # dispatched before any result is read
    values = np.concatenate(jax.device_get(parts))
    return list(values[:count])


def per_member(items: Sequence, args_of: Callable, fn_of: Callable, chunk: int = MEMBER_CHUNK) -> list[tuple]:
    """(value, seconds) per item: ``fn_of(item)`` (a members function) at ``args_of(item)`` (X, U, load), the
    items of one members function and node count evaluated together (:func:`over_members`); seconds are each
    item's share of its group's calls."""
    out: list = [None] * len(items)
    groups: dict = {}
    for i, item in enumerate(items):
        args = args_of(item)
        groups.setdefault((fn_of(item), args[0].shape), []).append((i, args))
    for (fn, _), rows in groups.items():
        t0 = time.perf_counter()
        X, U, load = zip(*(a for _, a in rows), strict=True)
        values = over_members(fn, X, U, load, chunk)
        share = (time.perf_counter() - t0) / len(rows)
        for (i, _), v in zip(rows, values, strict=True):
            out[i] = (v, share)
    return out
