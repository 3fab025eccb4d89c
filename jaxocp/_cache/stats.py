"""One record of what the caches did in this process: seconds and counts, summed over every cached function."""

from __future__ import annotations

STATS = {
    "trace_s": 0.0,
    "load_s": 0.0,
    "compile_s": 0.0,
    "exported": 0,
    "loaded": 0,
    "traced_under_transform": 0,
    "stored_loaded": 0,
    "prefetched": 0,
    "prefetch_used": 0,
    "prefetch_wait_s": 0.0,
    "executables_released": 0,
    "map_count_peak": 0,
}
"""Seconds spent exporting traces (trace + lower), loading stored traces and compiling (first call of each
executable, XLA's persistent-cache lookup included; summed over executables, so loads side by side count each);
counts of traces exported and loaded, of calls traced under a transformation (not stored: ``jax.export`` has no
batching rule), of stored executables loaded (prefetched ones included), of loads a prefetch queued and of those a
function used, the seconds spent waiting for a prefetch to finish, and the executables released before the process ran
out of memory mappings, with the highest mapping count seen before a compile or load
(:mod:`jaxocp._cache.loaded`)."""

STARTUP = {
    "traced_s": "trace_s",
    "export_loaded_s": "load_s",
    "compiled_s": "compile_s",
    "executables_loaded": "stored_loaded",
    "prefetched_used": "prefetch_used",
    "prefetch_wait_s": "prefetch_wait_s",
    "executables_released": "executables_released",
}
"""The start-up entries of ``Solution.timings`` and the counters they are differences of."""


def snapshot() -> dict:
    return dict(STATS)


def startup_since(before: dict) -> dict:
    """The start-up work since ``before`` (a :func:`snapshot`), under its ``Solution.timings`` names."""
    return {name: STATS[key] - before[key] for name, key in STARTUP.items()}
