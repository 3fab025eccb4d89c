"""Batched sweeps: one vmapped solve equals separate solves, and sweeping loads reuses the compiled solve."""

from __future__ import annotations

import json
import subprocess
import sys

from jaxocp import preset, solve, sweep
from jaxocp._cache import solves as _compile
from jaxocp.errors import JaxocpInputError

import numpy as np
import pytest


def test_load_sweep_equals_separate_solves_and_does_not_recompile():
    p = preset("r3m2", nodes=20, dynamics="ref")
    first = sweep(p, loads=[0.0, 7.0, 15.0])
    n_exe = len(_compile._EXECUTABLES)
    again = sweep(p, loads=[2.0, 9.0, 13.0])
    assert len(_compile._EXECUTABLES) == n_exe and again[0].compile_s == 0.0  # same shapes: no recompile
    for sol in first + again:
        single = solve(sol.problem, solver="ipopt", open_loop=False)
        assert sol.converged and abs(sol.tf - single.tf) <= 1e-6 * single.tf
    tfs = [s.tf for s in first]
    assert tfs[0] < tfs[1] < tfs[2]


def test_sweep_over_start_and_goal_batches():
    p = preset("r3m2", nodes=12, dynamics="ref")
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-0.5, 0.5, (3, 3)) * p.q_max
    qf = rng.uniform(-0.5, 0.5, (3, 3)) * p.q_max
    sols = sweep(p, loads=[5.0], q0=q0, qf=qf)
    for i, s in enumerate(sols):
        np.testing.assert_allclose(s.q[0], q0[i])
        np.testing.assert_allclose(s.q[-1], qf[i])
        assert s.converged and s.problem.load_kg == 5.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({}, "needs loads"),
        ({"loads": [0.0, 1.0], "q0": np.zeros((3, 3))}, "lengths must agree"),
        ({"q0": np.zeros((2, 2))}, r"shape \(B, 3\)"),
        ({"loads": [0.0, -1.0]}, "load_kg must be a finite number >= 0"),
    ],
)
def test_bad_sweeps(kwargs, match):
    with pytest.raises(JaxocpInputError, match=match):
        sweep(preset("r3m2", dynamics="ref"), **kwargs)


def test_sweep_cli_json():
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxocp.cli",
            "sweep",
            "r3m2",
            "--dynamics",
            "ref",
            "--loads",
            "0,15",
            "--nodes",
            "10",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert [r["load"] for r in out["results"]] == [0.0, 15.0]
    assert out["results"][0]["tf"] < out["results"][1]["tf"] and out["wall_s"] > 0


def test_random_sweep_cli_json():
    res = subprocess.run(
        [sys.executable, "-m", "jaxocp.cli", "sweep", "r3m2", "--dynamics", "ref", "--nodes", "10"]
        + ["--random", "3", "--seed", "4", "--devices", "1", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert len(out["results"]) == 3 and out["devices"] == 1 and out["batch_mode"] == "map"
    first = preset("r3m2", nodes=10, dynamics="ref")
    assert out["results"][0]["q0"] == list(first.q0) and out["results"][1]["q0"] != list(first.q0)
    assert all(r["status"] == "converged" for r in out["results"])
