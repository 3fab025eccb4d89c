"""`jaxocp cache`: what the cache folders hold, and clearing only the files jaxocp and jax wrote there."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from jaxocp._cache.folders import STORE_KINDS, XLA_KINDS, cache_folders, clear_folder, folder_usage


def test_usage_and_clear_count_only_known_kinds(tmp_path):
    xla, store = (folder for _, folder, _ in cache_folders(str(tmp_path / "xla")))
    assert store == tmp_path / "xla-export"
    xla.mkdir()
    store.mkdir()
    (xla / "jit_f-0123-cache").write_bytes(b"x" * 100)
    (xla / "notes.txt").write_text("the user's own file")
    for name, size in [("a.jaxexport", 10), ("a-host.xlaexe", 20), ("pattern-1.npz", 3), ("manifest-1-h.json", 4)]:
        (store / name).write_bytes(b"y" * size)
    (store / "b-host.tmp123").write_bytes(b"z" * 5)
    (store / "keep.npz").write_bytes(b"k")  # not a pattern file: left alone

    xla_use, store_use = folder_usage(xla, XLA_KINDS), folder_usage(store, STORE_KINDS)
    assert (xla_use["files"], xla_use["bytes"], xla_use["other_files"]) == (1, 100, 1)
    assert (store_use["files"], store_use["bytes"], store_use["other_files"]) == (5, 42, 1)
    assert store_use["kinds"]["executables"] == {"files": 1, "bytes": 20}
    assert store_use["kinds"]["unfinished writes"] == {"files": 1, "bytes": 5}

    assert clear_folder(store, STORE_KINDS) == {"path": str(store), "files_removed": 5, "bytes_freed": 42}
    assert clear_folder(xla, XLA_KINDS)["files_removed"] == 1
    assert sorted(p.name for p in store.iterdir()) == ["keep.npz"]
    assert sorted(p.name for p in xla.iterdir()) == ["notes.txt"]
    assert cache_folders(None) == []
    assert folder_usage(tmp_path / "absent", XLA_KINDS)["exists"] is False


def _cli(*args: str, cache: str) -> subprocess.CompletedProcess:
    env = os.environ | {"JAXOCP_CACHE_DIR": cache}
    res = subprocess.run(
        [sys.executable, "-m", "jaxocp.cli", *args], capture_output=True, text=True, timeout=600, env=env
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return res


def test_cli_reports_and_clears_a_real_cache(tmp_path):
    cache = str(tmp_path / "xla")
    solve = ("solve", "r3m2", "--dynamics", "ref", "--nodes", "8", "--json")
    first = json.loads(_cli(*solve, cache=cache).stdout)
    report = json.loads(_cli("cache", "--json", cache=cache).stdout)
    xla, store = report["folders"]
    assert report["enabled"] and xla["path"] == cache and store["path"] == cache + "-export"
    assert xla["kinds"]["compiled executables"]["files"] > 0
    assert store["kinds"]["traced functions"]["files"] > 0 and store["kinds"]["executables"]["files"] > 0
    assert store["kinds"]["CLI manifests"]["files"] == 1  # the solve command's

    cleared = json.loads(_cli("cache", "--clear", "--json", cache=cache).stdout)
    assert [f["cleared"]["files_removed"] for f in cleared["folders"]] == [xla["files"], store["files"]]
    after = json.loads(_cli("cache", "--json", cache=cache).stdout)
    assert [f["files"] for f in after["folders"]] == [0, 0]

    again = json.loads(_cli(*solve, cache=cache).stdout)  # compiles anew from an empty cache
    assert again["status"] == "converged" and again["tf"] == first["tf"]
    text = _cli("cache", cache="off").stdout
    assert "compile caches are off" in text
