"""Small arrays computed once per model and kept in the store (the probed sparsity patterns), under a key of the
code, the model's content key and the arrays the computation read."""

from __future__ import annotations

import hashlib
import io

from jaxocp._cache.folders import store_dir, write_atomic
from jaxocp._cache.keys import code_key

import numpy as np


def _path(kind: str, key: str | None, inputs: tuple):
    folder = store_dir()
    if folder is None or key is None:
        return None
    h = hashlib.sha256(f"{code_key()}|{key}".encode())
    for arr in inputs:
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return folder / f"{kind}-{h.hexdigest()[:32]}.npz"


def load(kind: str, key: str | None, inputs: tuple) -> dict[str, np.ndarray] | None:
    """The arrays stored for (``kind``, ``key``, ``inputs``), or None (none stored, or caching off)."""
    path = _path(kind, key, inputs)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path) as f:
            return {name: f[name] for name in f.files}
    except (OSError, ValueError):  # a damaged file: compute again
        path.unlink(missing_ok=True)
        return None


def save(kind: str, key: str | None, inputs: tuple, arrays: dict[str, np.ndarray]) -> None:
    """Keep ``arrays`` for (``kind``, ``key``, ``inputs``) (atomically; nothing when caching is off)."""
    path = _path(kind, key, inputs)
    if path is None:
        return
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())
