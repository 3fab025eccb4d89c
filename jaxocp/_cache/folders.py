"""The on-disk caches: where they are, what they hold and how to clear them (``jaxocp cache``).

Two folders: XLA's persistent compile cache (``$JAXOCP_CACHE_DIR``, default ``~/.cache/jaxocp/xla``; ``off`` turns
both off) and, beside it with the suffix ``-export``, jaxocp's own store: traced functions
(:mod:`jaxocp._cache.traces`), compiled executables and CLI manifests (:mod:`jaxocp._cache.executables`), probed
sparsity patterns (:mod:`jaxocp.transcription`) and the code hashes of :mod:`jaxocp._cache.keys`. Entries of an
older jaxocp, jax or MuJoCo, or of a model file since edited, are never used again (their keys differ) and are never
removed on their own: clearing is how to reclaim that space. Only files whose names follow these kinds are counted
or removed, so a cache folder pointed at a folder shared with other files leaves those files alone.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


def _xla_dir() -> str | None:
    value = os.environ.get("JAXOCP_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "jaxocp", "xla"))
    return None if not value or value.lower() == "off" else value.rstrip("/")


XLA_DIR: str | None = _xla_dir()
"""XLA's persistent compile cache folder of this process (None: caching is off)."""


def store_folder(cache_dir: str) -> Path:
    """jaxocp's store (traces, executables, manifests, sparsity patterns) beside XLA's cache folder ``cache_dir``."""
    return Path(cache_dir.rstrip("/") + "-export")


def store_dir() -> Path | None:
    """This process's store folder, or None when caching is off."""
    return None if XLA_DIR is None else store_folder(XLA_DIR)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file: a concurrent reader sees a whole file or none."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{time.monotonic_ns()}")
    tmp.write_bytes(data)
    tmp.replace(path)


XLA_KINDS = {"compiled executables": ("*-cache",), "access times": ("*-atime",)}
"""File kinds jax writes into its persistent compilation cache (name patterns)."""

STORE_KINDS = {
    "traced functions": ("*.jaxexport",),
    "executables": ("*.xlaexe",),
    "sparsity patterns": ("pattern-*.npz",),
    "CLI manifests": ("manifest-*.json",),
    "code hashes": ("code-hashes.json",),
    "unfinished writes": ("*.tmp*",),
}
"""File kinds of jaxocp's store beside XLA's cache (name patterns)."""


def _files(folder: Path, patterns: tuple[str, ...]) -> list[Path]:
    return sorted({p for pattern in patterns for p in folder.glob(pattern) if p.is_file() and not p.is_symlink()})


def folder_usage(folder: Path, kinds: dict[str, tuple[str, ...]]) -> dict:
    """Files and bytes per kind in ``folder`` (top level only), plus the other files, which are left alone."""
    report = {"path": str(folder), "exists": folder.is_dir(), "files": 0, "bytes": 0, "kinds": {}, "other_files": 0}
    if not folder.is_dir():
        return report
    known: set[Path] = set()
    for kind, patterns in kinds.items():
        files = [p for p in _files(folder, patterns) if p not in known]
        known.update(files)
        size = sum(p.stat().st_size for p in files)
        report["kinds"][kind] = {"files": len(files), "bytes": size}
        report["files"] += len(files)
        report["bytes"] += size
    report["other_files"] = sum(1 for p in folder.iterdir() if p not in known)
    return report


def clear_folder(folder: Path, kinds: dict[str, tuple[str, ...]]) -> dict:
    """Remove the files of ``kinds`` from ``folder``; returns the files and bytes removed."""
    removed, freed = 0, 0
    if folder.is_dir():
        for patterns in kinds.values():
            for path in _files(folder, patterns):
                try:
                    size = path.stat().st_size
                    path.unlink()
                except FileNotFoundError:  # another process removed or replaced it meanwhile
                    continue
                removed += 1
                freed += size
    return {"path": str(folder), "files_removed": removed, "bytes_freed": freed}


def cache_folders(cache_dir: str | None) -> list[tuple[str, Path, dict[str, tuple[str, ...]]]]:
    """(label, folder, kinds) of the two caches for XLA's cache folder ``cache_dir`` (None: caching is off)."""
    if cache_dir is None:
        return []
    return [
        ("XLA compile cache", Path(cache_dir), XLA_KINDS),
        ("jaxocp traces and executables", store_folder(cache_dir), STORE_KINDS),
    ]
