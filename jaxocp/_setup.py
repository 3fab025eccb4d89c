"""Process-wide JAX set-up, applied once before anything is traced.

* float64 everywhere (collocation defects need it);
* the XLA CPU flag ``--xla_cpu_use_fusion_emitters=false`` on jaxlib 0.10.x only: it removes a ~3x-per-link
  slowdown of MJX kinematics on the CPU, and it is an unknown (fatal) flag on jaxlib >= 0.11;
* a persistent compilation cache (``$JAXOCP_CACHE_DIR``, default ``~/.cache/jaxocp/xla``; ``off`` disables it
  and the store of traced functions and executables beside it, see :mod:`jaxocp._cache`);
* for a CLI command, the background load of the executables its last run used
  (:func:`jaxocp._cache.executables.prefetch`);
* MJX's optional-Warp import message is kept off stdout (jaxopt, and its unmaintained-package warning, wait
  for the first AL solve: :func:`jaxocp.solvers.al._jaxopt`).
"""

from __future__ import annotations

import contextlib
import io
import os
from importlib import metadata

CPU_FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"


def _jaxlib_version() -> tuple[int, int]:
    try:
        major, minor = metadata.version("jaxlib").split(".")[:2]
        return int(major), int(minor)
    except (metadata.PackageNotFoundError, ValueError):
        return (0, 0)


def _set_xla_flags() -> None:
    """Add the CPU fusion flag where the installed jaxlib knows it (0.10.x), unless jax is already imported."""
    import sys

    if "jax" in sys.modules or os.environ.get("JAXOCP_NO_XLA_FLAG"):
        return
    if _jaxlib_version()[:2] != (0, 10):
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + CPU_FUSION_FLAG).strip()


_set_xla_flags()

from jaxocp._cache.folders import XLA_DIR  # noqa: E402

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
if XLA_DIR is not None:
    jax.config.update("jax_compilation_cache_dir", XLA_DIR)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # the ~45 small jits too: -0.7 s warm
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

    from jaxocp._cache import executables  # noqa: E402

    executables.prefetch()  # a CLI command: its executables load in threads while MJX imports below

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: E402,F401  (MJX prints a note when the optional Warp backend is absent)
