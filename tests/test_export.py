"""The exported trajectory: bound-preserving between the nodes, through every node, CSV at a controller's rate,
solution.json round trips and warm starts."""

from __future__ import annotations

import json
import subprocess
import sys

import jaxocp
from jaxocp.io import csv_columns, read_csv
from jaxocp.sweep import random_tasks
from jaxocp.trajectory import between_nodes_check, hermite, sample_times

import numpy as np
import pytest


@pytest.fixture(scope="module")
def table1():
    return jaxocp.solve(jaxocp.preset("r3m2", dynamics="ref", nodes=20))


@pytest.fixture(scope="module")
def random_task():
    problem = random_tasks(jaxocp.preset("r3m2", dynamics="ref", nodes=20), 2, seed=3, spread=0.9)[1]
    return jaxocp.solve(problem, open_loop=False)


def _inside(sol, s, tol=0.0):
    p = sol.problem
    for key, b in (("q", p.q_bounds), ("qd", p.qd_bounds), ("u", p.u_bounds)):
        assert np.all(s[key] >= b[:, 0] - tol) and np.all(s[key] <= b[:, 1] + tol), key


def test_hermite_reproduces_a_cubic():
    t_nodes = np.array([0.0, 0.3, 0.5, 1.1])
    f, df = (lambda t: 2 * t**3 - t**2 + 0.5), (lambda t: 6 * t**2 - 2 * t)
    t = np.linspace(0, 1.1, 57)
    pos, vel = hermite(t_nodes, f(t_nodes)[:, None], df(t_nodes)[:, None], t)
    np.testing.assert_allclose(pos[:, 0], f(t), atol=1e-13)
    np.testing.assert_allclose(vel[:, 0], df(t), atol=1e-12)


@pytest.mark.parametrize("which", ["table1", "random_task"])
def test_samples_pass_through_the_nodes_and_stay_inside(which, request):
    sol = request.getfixturevalue(which)
    assert sol.converged
    at_nodes = sol.sample(sol.t)
    for key in ("q", "qd", "u", "tau"):
        np.testing.assert_allclose(
            at_nodes[key], getattr(sol, key), rtol=0, atol=1e-12 * (1 + np.abs(getattr(sol, key)).max())
        )
    dense = sol.sample(np.linspace(0, sol.tf, 4001))
    _inside(sol, dense)
    # the collocation polynomial does leave them on this task (bang-bang controls): that is what is avoided
    lgl = sol.sample(np.linspace(0, sol.tf, 4001), interp="lgl")
    assert np.max(np.abs(lgl["u"])) > 7.5 * 1.05
    # qdd is the model's acceleration under the sampled state and control
    x = np.concatenate([dense["q"], dense["qd"]], axis=1)[::400]
    np.testing.assert_allclose(
        dense["qdd"][::400], sol.problem.dynamics.evaluate(x, dense["u"][::400], sol.problem.load_kg)[:, 3:], rtol=1e-12
    )


def test_between_node_figures_of_table1(table1):
    bn = table1.between_nodes
    assert bn["hermite"]["max_u_violation"] == 0 and bn["hermite"]["max_qd_violation"] == 0
    assert bn["hermite"]["max_q_violation"] == 0
    # measured: the LGL polynomial's controls reach 1.36x and its velocities 1.08x their bounds at 20 nodes
    assert bn["lgl"]["max_u_ratio"] == pytest.approx(1.3625, abs=2e-3)
    assert bn["lgl"]["max_qd_ratio"] == pytest.approx(1.085, abs=2e-3)
    assert between_nodes_check(table1, per_interval=5)["samples"] == 19 * 5
    # the open loop runs the exported (bounded) controls
    assert table1.open_loop["controls"].startswith("exported")
    assert 1e-3 < table1.open_loop["max_terminal_q_error_rad"] < 0.1


def test_csv_columns_rate_and_values(table1, tmp_path):
    path = table1.to_csv(tmp_path / "trajectory.csv", rate_hz=500.0)
    header, rows = read_csv(path)
    assert header == csv_columns(table1)
    assert header[:4] == ["t", "q_q1", "q_q2", "q_q3"] and header[-3:] == ["tau_q1", "tau_q2", "tau_q3"]
    t = rows[:, 0]
    np.testing.assert_array_equal(t, sample_times(table1.tf, 500.0))
    np.testing.assert_allclose(np.diff(t[:-1]), 1 / 500.0, rtol=1e-9)
    assert t[-1] == table1.tf and t[-2] < table1.tf
    s = table1.sample(t)
    np.testing.assert_allclose(
        rows[:, 1:], np.concatenate([s[k] for k in ("q", "qd", "qdd", "u", "tau")], 1), rtol=1e-15
    )
    p = table1.problem
    np.testing.assert_array_equal(rows[0, 1:7], p.x0)
    np.testing.assert_allclose(rows[-1, 1:7], p.xf, atol=1e-15)
    _inside(table1, {"q": rows[:, 1:4], "qd": rows[:, 4:7], "u": rows[:, 10:13]})


def test_solution_json_round_trip_and_warm_start(table1, tmp_path):
    path = table1.save(tmp_path / "solution.json")
    rec = json.loads(path.read_text())
    assert rec["format"] == "jaxocp.solution/1" and rec["problem"]["source"] == {"preset": "r3m2", "dynamics": "ref"}
    assert rec["versions"]["jax"] and rec["solver_options"]["type"] == "IpoptOptions"
    back = jaxocp.load_solution(path)
    for key in ("t", "q", "qd", "u", "tau", "z", "multipliers"):
        np.testing.assert_array_equal(getattr(back, key), getattr(table1, key))
    assert back.tf == table1.tf and back.status == table1.status
    np.testing.assert_array_equal(back.problem.q_bounds, table1.problem.q_bounds)
    warm = jaxocp.solve(back.problem.replace(load_kg=2.0), warm_start=back, open_loop=False)
    cold = jaxocp.solve(back.problem.replace(load_kg=2.0), open_loop=False)
    assert warm.converged and cold.converged and warm.iterations < cold.iterations
    assert warm.tf == pytest.approx(cold.tf, rel=1e-8)


def test_load_solution_rejects_other_files(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text('{"a": 1}')
    with pytest.raises(jaxocp.JaxocpInputError, match="is not a jaxocp solution file"):
        jaxocp.load_solution(bad)


def test_cli_out_folder_and_lgl_warning(tmp_path):
    cmd = [sys.executable, "-m", "jaxocp.cli", "solve", "r3m2", "--dynamics", "ref", "--nodes", "12"]
    res = subprocess.run([*cmd, "--out", str(tmp_path), "--rate", "250", "--interp", "lgl"], capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "the LGL polynomial leaves the bounds between the nodes" in res.stderr
    assert {p.name for p in tmp_path.iterdir()} == {"solution.json", "trajectory.csv", "trajectory.yaml", "plot.png"}
    _, rows = read_csv(tmp_path / "trajectory.csv")
    assert np.allclose(np.diff(rows[:-1, 0]), 1 / 250)
    res = subprocess.run([*cmd, "--warm-start", str(tmp_path / "solution.json"), "--json"], capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["status"] == "converged" and "leaves the bounds" not in res.stderr
