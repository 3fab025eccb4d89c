"""The compiled executables this process keeps loaded, and releasing the least recently used of them before the
process runs out of memory mappings.

XLA:CPU links each compiled kernel into memory of its own: three mappings (code, constants, data) per object. One
R3M2 interior-point solve at 20 nodes adds about 2,500 mappings to the process, and Linux refuses a process more
than ``vm.max_map_count`` of them (65,530 by default). Past that, every ``mmap`` fails, and XLA, LLVM or malloc
end the process with a segmentation fault wherever they were: compiling, serialising or running. A process that
keeps every executable it ever used (solves at many node counts, a long sweep, a test session) gets there.

So every executable jaxocp keeps goes into an :class:`ExecutableTable`, and each use stamps it. Before a new one
is compiled or loaded (:meth:`ExecutableTable.put`), :func:`make_room` counts the process's mappings. Above
:data:`HIGH_WATER` of the limit it drops the least recently used executables from every table (they reload from
jaxocp's store when used again, or compile again without one) until the count is below :data:`LOW_WATER`, and
clears jax's own jit caches as well if that is not enough. A dropped executable that a caller still holds stays
valid: the caller's reference keeps it loaded. Counts go to :data:`jaxocp._cache.stats.STATS`
(``executables_released``, ``map_count_peak``)."""

from __future__ import annotations

import gc
import itertools
import threading
import weakref
from collections.abc import Hashable
from pathlib import Path

from jaxocp._cache.stats import STATS

import jax

HIGH_WATER = 0.5
"""Fraction of ``vm.max_map_count`` above which :func:`make_room` releases executables."""
LOW_WATER = 0.3
"""Fraction it releases down to (the least recently used first)."""

_LOCK = threading.RLock()
_CLOCK = itertools.count()
_TABLES: weakref.WeakSet[ExecutableTable] = weakref.WeakSet()


def map_count() -> int | None:
    """The number of memory mappings of this process (``/proc/self/maps``), or None where the system has none."""
    try:
        with open("/proc/self/maps", "rb") as f:
            return f.read().count(b"\n")
    except OSError:
        return None


def map_limit() -> int | None:
    """The kernel's limit on a process's memory mappings (``vm.max_map_count``), or None where unknown."""
    try:
        return int(Path("/proc/sys/vm/max_map_count").read_text())
    except (OSError, ValueError):
        return None


class ExecutableTable:
    """Compiled executables of one owner, by key; a dict whose entries :func:`make_room` may release."""

    def __init__(self) -> None:
        self._items: dict[Hashable, list] = {}  # key -> [executable, stamp of its last use]
        with _LOCK:
            _TABLES.add(self)

    def get(self, key: Hashable):
        """The executable under ``key`` (its use stamped), or None."""
        item = self._items.get(key)
        if item is None:
            return None
        item[1] = next(_CLOCK)
        return item[0]

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)

    def put(self, key: Hashable, exe) -> None:
        """Keep ``exe`` under ``key``. Call :func:`make_room` before compiling or loading it."""
        with _LOCK:
            self._items[key] = [exe, next(_CLOCK)]

    def _release(self, key: Hashable, stamp: int) -> bool:
        """Drop ``key`` unless it was used since ``stamp``."""
        item = self._items.get(key)
        if item is None or item[1] != stamp:
            return False
        del self._items[key]
        return True


def _by_last_use() -> list[tuple[int, ExecutableTable, Hashable]]:
    return sorted(
        ((item[1], table, key) for table in list(_TABLES) for key, item in list(table._items.items())),
        key=lambda entry: entry[0],
    )


def make_room() -> int:
    """Release the least recently used executables while this process holds more than :data:`HIGH_WATER` of
    its mapping limit, down to :data:`LOW_WATER`; returns how many were released (0 on systems without the
    count)."""
    count, limit = map_count(), map_limit()
    if count is None or limit is None:
        return 0
    STATS["map_count_peak"] = max(STATS["map_count_peak"], count)
    if count <= HIGH_WATER * limit:
        return 0
    released = 0
    with _LOCK:
        entries = _by_last_use()
        while entries and count > LOW_WATER * limit:
            cut = max(1, len(entries) // 4)
            batch, entries = entries[:cut], entries[cut:]
            released += sum(table._release(key, stamp) for stamp, table, key in batch)
            gc.collect()
            count = map_count() or 0
        if count > LOW_WATER * limit:  # executables only jax's jit caches hold (traced or uncached calls)
            jax.clear_caches()
            gc.collect()
    STATS["executables_released"] += released
    return released
