"""The keys every cached item is stored under: what the code, the host and a function depend on.

* :func:`code_key`: jaxocp's code and the jax, jaxlib and MuJoCo versions. The code part hashes each source
  file's syntax tree with its docstrings removed (comments never reach the tree), so editing a comment or a
  docstring keeps every stored trace and executable, while any change to what runs gives new keys. Parsing
  the ~40 files costs ~0.25 s, so each file's hash is remembered beside the store under its size and
  modification time; a warm process only reads that small file, and only once it stores or looks up something.
* :data:`HOST_KEY`: the CPU's model and instruction-set flags (XLA:CPU compiles for the host's instruction set).
* :func:`digest`: a function's key from its content key and argument signature; :func:`structure_key` what a
  compiled solve depends on besides the task.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import platform
import sys
import threading
from importlib import metadata
from pathlib import Path

from jaxocp._cache.folders import store_dir, write_atomic

PACKAGE = Path(__file__).resolve().parent.parent
VERSIONED = ("jax", "jaxlib", "mujoco", "mujoco-mjx")


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant):
                if isinstance(body[0].value.value, str):
                    body[0].value.value = ""
    return tree


def source_hash(text: str | bytes) -> str:
    """Hash of what a Python source runs: its syntax tree without docstrings (comments are not in the tree)."""
    return hashlib.sha256(ast.dump(_strip_docstrings(ast.parse(text))).encode()).hexdigest()


def _file_hashes(files: list[Path]) -> dict[str, str]:
    """Each file's :func:`source_hash`, reusing the hashes remembered under the files' sizes and mtimes."""
    memo_path = None if store_dir() is None else store_dir() / "code-hashes.json"
    try:
        memo = json.loads(memo_path.read_text()) if memo_path is not None else {}
    except (OSError, ValueError):
        memo = {}
    out, changed = {}, False
    for path in files:
        rel = path.relative_to(PACKAGE).as_posix()
        st = path.stat()
        stamp = f"{st.st_size}:{st.st_mtime_ns}"
        known = memo.get(rel)
        if known is not None and known[0] == stamp:
            out[rel] = known[1]
        else:
            out[rel] = source_hash(path.read_bytes())
            memo[rel] = [stamp, out[rel]]
            changed = True
    if changed and memo_path is not None:
        try:
            write_atomic(memo_path, json.dumps(memo).encode())
        except OSError:  # a read-only store still works, at the parse's cost
            pass
    return out


_CODE_KEY_LOCK = threading.Lock()


def code_key() -> str:
    """The key of jaxocp's code and of the versions it runs on (computed on first use, then kept; one thread
    computes it: ``ast.parse`` in two threads at once fails on CPython 3.11)."""
    with _CODE_KEY_LOCK:
        return _code_key()


@functools.cache
def _code_key() -> str:
    h = hashlib.sha256()
    for rel, digest_ in sorted(_file_hashes(sorted(PACKAGE.rglob("*.py"))).items()):
        h.update(f"{rel}={digest_}".encode())
    for dist in VERSIONED:
        try:
            h.update(f"{dist}={metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{dist}=none".encode())
    h.update(b"x64")  # float64 is on in every jaxocp process (jaxocp._setup)
    return h.hexdigest()[:16]


def _host_key() -> str:
    """The CPU's model and instruction-set flags (Linux), else the machine type: executables are not portable."""
    text = platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags")):
                text += line
            if line.startswith("flags"):
                break
    except OSError:
        pass
    return hashlib.sha256(text.encode()).hexdigest()[:8]


HOST_KEY = _host_key()


def digest(*parts) -> str:
    """A 32-hex-digit key of the code and ``parts`` (joined by ``|``)."""
    return hashlib.sha256("|".join(str(p) for p in (code_key(), *parts)).encode()).hexdigest()[:32]


def structure_key(problem) -> tuple:
    """What a compiled solve depends on besides the task: the model's content key (the model object itself
    where it has none, which keeps it alive so its id is never reused), node count, bounds and effort weight."""
    dyn = problem.dynamics
    return (dyn.cache_key or dyn, problem.nodes, problem.bounds_key)


def is_content(key) -> bool:
    """Whether a key names contents only (no live objects), so it can key files on disk."""
    if isinstance(key, tuple | list):
        return all(is_content(k) for k in key)
    return isinstance(key, str | int | float | bool | type(None)) or hasattr(key, "_asdict")


def command_key(argv: list[str]) -> str | None:
    """A key for a CLI invocation (its arguments), or None when ``argv`` is not the jaxocp CLI: the console
    script, ``.../jaxocp/cli.py``, or (``argv[0]`` is ``"-m"`` while ``python -m jaxocp.cli`` imports jaxocp)
    that module in ``sys.orig_argv``."""
    if not argv:
        return None
    prog = Path(argv[0]).parts[-2:]
    if argv[0] == "-m":
        orig = getattr(sys, "orig_argv", [])
        cli = any(a == "-m" and b == "jaxocp.cli" for a, b in zip(orig, orig[1:], strict=False))
    else:
        cli = prog[-1:] == ("jaxocp",) or prog == ("jaxocp", "cli.py")
    return hashlib.sha256("\0".join(argv[1:]).encode()).hexdigest()[:20] if cli else None
