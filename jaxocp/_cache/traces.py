"""Keep what was traced: jit-compiled functions whose traced and lowered form (StableHLO, through ``jax.export``)
is stored on disk under a content key, so a new process neither re-traces MJX nor recompiles (the compiled
executable is stored too, :mod:`jaxocp._cache.executables`).

A key names everything the function depends on: the caller's content key (for a model, a hash of the compiled
MjModel; for a solve, the model's key, node count, bounds and options), the argument shapes and dtypes, and
:func:`~jaxocp._cache.keys.code_key` (jaxocp's code and the jax, jaxlib and MuJoCo versions), so a changed model,
option or jaxocp never reuses a stale executable. The first call always runs the deserialised (or freshly
exported) function, so cold and warm runs give bit-identical results.

Under a JAX transformation (an argument is a tracer, e.g. inside a vmapped batch solve) the function is traced
as usual: ``jax.export`` has no batching rule. Times and counts go to :data:`jaxocp._cache.stats.STATS`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from jaxocp._cache import executables
from jaxocp._cache.folders import store_dir, write_atomic
from jaxocp._cache.keys import digest
from jaxocp._cache.loaded import ExecutableTable, make_room
from jaxocp._cache.stats import STATS

import jax
import numpy as np


def register_types(*types) -> None:
    """Make NamedTuple argument/result types serialisable in exports (idempotent)."""
    for t in types:
        try:
            jax.export.register_namedtuple_serialization(t, serialized_name=f"{t.__module__}.{t.__qualname__}")
        except ValueError:  # registered already
            pass


_NAMES: dict = {}
"""str() of tree structures and dtypes seen (each costs ~8 us, and a 100-node IPOPT solve makes ~500 calls)."""


def _name(x) -> str:
    if x not in _NAMES:
        _NAMES[x] = str(x)
    return _NAMES[x]


def _signature(args) -> tuple:
    """The tree structure, shapes and dtypes of ``args`` (the executable's key, in the stored digest too)."""
    leaves, tree = jax.tree.flatten(args)
    return (_name(tree),) + tuple((tuple(np.shape(x)), _dtype_name(x)) for x in leaves)


def _dtype_name(x) -> str:
    """``str(jnp.result_type(x))``, from the dtype itself for arrays (the same name, a dict lookup)."""
    return _name(x.dtype) if isinstance(x, (np.ndarray, jax.Array)) else str(jax.numpy.result_type(x))


def _is_traced(args) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(args))


class CachedFunction:
    """``jax.jit(make())`` whose traced form is stored on disk under ``key`` (plus shapes and code)."""

    def __init__(self, key: str | None, make: Callable[[], Callable]):
        self.key, self.make = key, make
        self._jit: Callable | None = None
        self._calls = ExecutableTable()  # signature -> executable
        self._lock = threading.Lock()  # one compile per signature, also with a background warm-up under way

    def _plain(self) -> Callable:
        if self._jit is None:
            self._jit = jax.jit(self.make())
        return self._jit

    def __call__(self, *args):
        if self.key is None:
            return self._plain()(*args)
        if _is_traced(args):
            STATS["traced_under_transform"] += 1
            return self._plain()(*args)
        sig = _signature(args)
        call = self._calls.get(sig)
        if call is None:
            t0 = time.perf_counter()
            out = jax.block_until_ready(self._executable(args, sig)(*args))
            STATS["compile_s"] += time.perf_counter() - t0
            return out
        return call(*args)

    def warm(self, *args, traced: threading.Event | None = None) -> None:
        """Compile (or load) the executable for these arguments without running it, e.g. in a background thread
        ahead of the first call (which then waits for it rather than compiling it twice). ``traced`` is set as
        soon as the trace is done (before the compile), or the executable is ready."""
        try:
            if self.key is not None:
                self._executable(args, _signature(args), traced)
        finally:
            if traced is not None:
                traced.set()

    def ready(self, *args) -> bool:
        """Whether a call with these arguments runs without a compile: compiled in this process, or its
        executable stored (nothing is loaded here)."""
        sig = _signature(args)
        if sig in self._calls:
            return True
        return self.key is not None and executables.stored(digest(jax.default_backend(), self.key, sig))

    def _executable(self, args, sig: tuple, traced: threading.Event | None = None) -> Callable:
        with self._lock:
            call = self._calls.get(sig)
            if call is None:
                make_room()
                call = self._compiled(args, sig, traced)
                self._calls.put(sig, call)
        return call

    def compile(self, *args, traced: threading.Event | None = None) -> Callable:
        """Ahead-of-time compiled executable for these (concrete, strongly typed) arguments. ``traced``, if
        given, is set once the trace is done (before XLA's compile) or the call failed."""
        t0 = time.perf_counter()
        try:
            if self.key is None:
                lowered = self._plain().lower(*args)
                if traced is not None:
                    traced.set()
                exe = lowered.compile()
            else:
                exe = self._compiled(args, _signature(args), traced)
        finally:
            if traced is not None:
                traced.set()
        STATS["compile_s"] += time.perf_counter() - t0
        return exe

    def _compiled(self, args, sig: tuple, traced: threading.Event | None = None):
        """The executable: from the store (prefetched by the CLI, or read now), else compiled from the stored
        (or a new) trace and stored (``traced`` set between the two)."""
        key = digest(jax.default_backend(), self.key, sig)
        exe = executables.load(key)
        if exe is None:
            exported = self._exported(args, key)
            if traced is not None:
                traced.set()
            exe = executables.compile_and_save(key, exported.call, args)
        return exe

    def _exported(self, args, key: str):
        folder = store_dir()
        path = None if folder is None else folder / f"{key}.jaxexport"
        if path is not None and path.is_file():
            t0 = time.perf_counter()
            try:
                exp = jax.export.deserialize(bytearray(path.read_bytes()))
                STATS["load_s"] += time.perf_counter() - t0
                STATS["loaded"] += 1
                return exp
            except Exception:  # noqa: BLE001  (a truncated or foreign file: export again)
                path.unlink(missing_ok=True)
        t0 = time.perf_counter()
        structs = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), jax.numpy.result_type(x)), args)
        exp = jax.export.export(self._plain())(*structs)
        STATS["trace_s"] += time.perf_counter() - t0
        STATS["exported"] += 1
        if path is not None:
            write_atomic(path, exp.serialize())
        return exp
