"""How one compiled per-problem solve runs over a batch: vmap or lax.map, optionally sharded over devices.

* ``"vmap"``: every member advances in lock-step (a ``while_loop`` runs until the slowest member stops);
  right for GPUs, where the batch dimension is what fills the device.
* ``"map"``: ``lax.map``, one member after the other, each with its own iteration count; right for CPUs,
  where vmapping makes the dense per-member work no cheaper. It also avoids a hang of jaxlib 0.10's CPU LAPACK
  kernels: with vmapped batches of >= 128 members the batched Cholesky/triangular-solve kernels split their
  batch over the 2-thread intra-op pool while both threads are already inside such a kernel (seen with
  ``gdb``: both workers wait in ``jax::ParallelBatchMap``), and the solve never returns.
* ``"continuous"``: a fixed number of vmapped slots, each running one task; a slot whose task stops takes the
  next one from the queue between rounds of a few iterations (:mod:`jaxocp.solvers.continuous`), so the
  batch never waits for its slowest member. One device.
* ``"auto"``: ``"map"`` on CPUs; ``"continuous"`` (:data:`CONTINUOUS_SLOTS` slots) on one accelerator, whatever
  the batch size; ``"vmap"`` sharded over several.

``devices`` shards the batch axis over a 1-D mesh with ``jax.shard_map``: each device runs the batched solve
on its slice; the batch is padded to a multiple of the device count (by repeating its last member) and the
padding is dropped from the results, which come back in input order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from jaxocp.errors import JaxocpInputError

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_MODES = ("auto", "vmap", "map", "continuous")
BATCH_AXIS = "batch"
CONTINUOUS_SLOTS = 1024
"""Slots of a continuous batch on an accelerator unless given. On one H100, 8192 random R3M1 tasks (effort weight
1e-3 s): 10,728 verified solves a minute with 1024 slots, 9,714 with 2048 (each round twice as long). A batch of
at most this many tasks runs on as many slots, its last running tasks moved to a tail batch: 1024 R3M1 tasks on
one H100 compiled in 35.1 s and ran in 8.0 s that way, against 44.0 s and 19.7 s as one lock-step vmap (which
runs until its slowest member stops)."""
CPU_SLOTS = 64
"""Slots of a continuous batch on a CPU unless given."""


def resolve_devices(devices: str | int | Sequence | None) -> list:
    """``None`` -> [default device]; ``"all"`` -> every local device; an int n -> the first n; or a list."""
    local = jax.local_devices()
    if devices is None:
        return [local[0]]
    if isinstance(devices, str):
        if devices != "all":
            raise JaxocpInputError(f"devices must be 'all', a count or a list of devices, got {devices!r}")
        return list(local)
    if isinstance(devices, (int, np.integer)):
        if not 1 <= int(devices) <= len(local):
            raise JaxocpInputError(f"devices must be between 1 and {len(local)} (local devices), got {devices}")
        return list(local[: int(devices)])
    out = list(devices)
    if not out or not all(isinstance(d, jax.Device) for d in out):
        raise JaxocpInputError("devices must be a non-empty list of jax.Device objects")
    return out


def resolve_mode(mode: str, devices: Sequence) -> str:
    """The concrete batch mode ("vmap", "map" or "continuous") for ``mode`` on ``devices``."""
    if mode not in BATCH_MODES:
        raise JaxocpInputError(f"batch_mode must be one of {list(BATCH_MODES)}, got {mode!r}")
    if mode == "auto":
        if devices[0].platform == "cpu":
            return "map"
        return "continuous" if len(devices) == 1 else "vmap"
    return mode


def default_slots(devices: Sequence) -> int:
    """Slots of a continuous batch on ``devices`` when none are given."""
    return CPU_SLOTS if devices[0].platform == "cpu" else CONTINUOUS_SLOTS


def batched(fn: Callable, mode: str) -> Callable:
    """``fn`` (one problem) lifted to arrays with a leading batch axis, by ``jax.vmap`` or ``lax.map``."""
    if mode == "vmap":
        return jax.vmap(fn)
    if mode == "map":
        return lambda *args: jax.lax.map(lambda a: fn(*a), args)
    raise JaxocpInputError(f"batch mode must be 'vmap' or 'map', got {mode!r}")


def sharded(fn_batched: Callable, devices: Sequence) -> Callable:
    """``fn_batched`` with its leading batch axis split over ``devices`` (one slice per device)."""
    if len(devices) == 1:
        return fn_batched
    mesh = Mesh(np.asarray(devices), (BATCH_AXIS,))
    spec = PartitionSpec(BATCH_AXIS)
    return jax.shard_map(fn_batched, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)


def place(args: tuple, devices: Sequence) -> tuple:
    """Put the batch on ``devices``: split along the batch axis over several, committed to the one otherwise."""
    if len(devices) == 1:
        return jax.device_put(args, devices[0])
    sharding = NamedSharding(Mesh(np.asarray(devices), (BATCH_AXIS,)), PartitionSpec(BATCH_AXIS))
    return jax.device_put(args, sharding)
