"""Compiled solver executables, cached per process and (through :mod:`jaxocp._cache.traces`) on disk, keyed by
the problem's content: model hash, node count, bounds, options and batch shape (tasks are traced)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from jaxocp._cache.keys import is_content
from jaxocp._cache.loaded import ExecutableTable, make_room
from jaxocp._cache.traces import CachedFunction

import jax

_EXECUTABLES = ExecutableTable()


def executable(
    key: tuple, make: Callable[[], Callable], *args, traced: threading.Event | None = None
) -> tuple[Callable, float]:
    """Compiled ``jax.jit(make())`` for ``args``' shapes; returns (executable, compile seconds, 0 on a hit).
    ``traced``, if given, is set as soon as the trace is done (XLA's compile, which runs outside Python's lock,
    may still be under way), or the executable is at hand."""
    shapes = tuple((a.shape, str(a.dtype)) for a in jax.tree.leaves(args))
    full = (key, shapes)
    exe = _EXECUTABLES.get(full)
    if exe is not None:
        if traced is not None:
            traced.set()
        return exe, 0.0
    t0 = time.perf_counter()
    make_room()
    fn = CachedFunction(repr(key) if is_content(key) else None, make)
    exe = fn.compile(*args, traced=traced)
    _EXECUTABLES.put(full, exe)
    return exe, time.perf_counter() - t0


def compile_and_run(key: tuple, make: Callable[[], Callable], *args):
    """Run the cached executable for ``args``; returns (result, compile seconds, run wall seconds)."""
    exe, compile_s = executable(key, make, *args)
    t0 = time.perf_counter()
    result = jax.block_until_ready(exe(*args))
    return result, compile_s, time.perf_counter() - t0
