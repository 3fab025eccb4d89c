"""Ahead-of-time compiled solver executables, cached per process by problem structure and batch shape."""

from __future__ import annotations

import time
from collections.abc import Callable

import jax

_EXECUTABLES: dict = {}


def structure_key(problem) -> tuple:
    """What a compiled solve depends on: the model object, node count and bounds (tasks are traced)."""
    return (id(problem.dynamics), problem.nodes, problem.bounds_key)


def executable(key: tuple, make: Callable[[], Callable], *args) -> tuple[Callable, float]:
    """Compiled ``jax.jit(make())`` for ``args``' shapes; returns (executable, compile seconds, 0 on a hit)."""
    shapes = tuple((a.shape, a.dtype) for a in jax.tree.leaves(args))
    full = (key, shapes)
    if full in _EXECUTABLES:
        return _EXECUTABLES[full], 0.0
    t0 = time.perf_counter()
    exe = jax.jit(make()).lower(*args).compile()
    _EXECUTABLES[full] = exe
    return exe, time.perf_counter() - t0


def compile_and_run(key: tuple, make: Callable[[], Callable], *args):
    """Run the cached executable for ``args``; returns (result, compile seconds, run wall seconds)."""
    exe, compile_s = executable(key, make, *args)
    t0 = time.perf_counter()
    result = jax.block_until_ready(exe(*args))
    return result, compile_s, time.perf_counter() - t0
