"""End-to-end minimum-time solves with IPOPT against the paper's Table 1 (and the finer reference values)."""

from __future__ import annotations

from jaxocp import preset, solve

import numpy as np
import pytest

# 20 LGL points: t_f = 0.49806 s (paper Table 1: 0.498); 100 points: 0.49529.
TF_20 = 0.49806


@pytest.fixture(scope="module")
def sol_ref():
    return solve(preset("r3m2", nodes=20, dynamics="ref"))


@pytest.fixture(scope="module")
def sol_mjx():
    return solve(preset("r3m2", nodes=20, dynamics="mjx"))


@pytest.mark.parametrize("which", ["sol_ref", "sol_mjx"])
def test_table1_20_nodes(which, request):
    sol = request.getfixturevalue(which)
    assert sol.converged, sol.status
    assert abs(sol.tf - TF_20) <= 1e-5
    assert round(sol.tf, 3) == 0.498  # as printed in Table 1
    assert sol.max_defect <= 1e-8
    assert sol.max_bound_violation <= 1e-9
    assert 5 <= sol.iterations <= 200
    # all three velocity bounds become active on the optimum (reference notes)
    qd_peak = np.max(np.abs(sol.qd), axis=0)
    np.testing.assert_allclose(qd_peak, [3.0, 1.5, 5.2], rtol=1e-6)
    assert np.max(np.abs(sol.u)) == pytest.approx(7.5, rel=1e-6)  # bang-bang controls touch their limit


def test_mjx_and_reference_rows_agree(sol_ref, sol_mjx):
    assert abs(sol_ref.tf - sol_mjx.tf) <= 1e-9
    np.testing.assert_allclose(sol_mjx.q, sol_ref.q, atol=1e-6)


def test_solution_carries_its_verification(sol_mjx):
    sol = sol_mjx
    np.testing.assert_allclose(sol.q[0], [0, -1.5, 0])
    np.testing.assert_allclose(sol.q[-1], [1, -1.95, 1])
    assert sol.t[0] == 0.0 and sol.t[-1] == pytest.approx(sol.tf)
    np.testing.assert_allclose(sol.tau, sol.u * np.array([-126.0, 252.0, 72.0]), rtol=1e-12)
    mid = sol.interpolate([0.0, sol.t[7], sol.tf])
    np.testing.assert_allclose(mid["q"][1], sol.q[7], atol=1e-12)
    # open loop in MuJoCo's RK4 under the exported controls (piecewise linear, inside the bounds): they are not
    # the bang-bang switching the LGL polynomial's controls represent, so the run ends 2.4e-2 rad from the goal
    # (measured; the unbounded LGL controls gave 2e-5 rad but leave the voltage bound by 36 %)
    assert sol.open_loop["controls"].startswith("exported")
    assert 5e-3 < sol.open_loop["max_terminal_q_error_rad"] < 5e-2
    d = sol.to_dict()
    for key in (
        "robot",
        "nodes",
        "load",
        "tf",
        "status",
        "max_defect",
        "max_bound_violation",
        "iterations",
        "wall_s",
        "compile_s",
        "t",
        "q",
        "qd",
        "u",
    ):
        assert key in d
    assert d["timings"]["derivative_eval_s"] > 0


def test_load_increases_tf_and_other_tasks_solve(sol_ref):
    heavy = solve(preset("r3m2", nodes=20, dynamics="ref", load_kg=15.0), warm_start=sol_ref)
    assert heavy.converged and heavy.tf > sol_ref.tf + 1e-3
    rng = np.random.default_rng(11)
    q_max = np.array([2.97, 2.01, 2.86])
    for _ in range(3):
        q0, qf = (rng.uniform(-0.8, 0.8, 3) * q_max for _ in range(2))
        p = preset("r3m2", nodes=12, dynamics="ref", load_kg=float(rng.uniform(0, 15)), q0=q0, qf=qf)
        sol = solve(p, open_loop=False)
        assert sol.converged, (q0, qf, sol.status)
        assert sol.max_defect <= 1e-8 and sol.max_bound_violation <= 1e-9
        assert sol.tf >= p.tf_speed_bound - 1e-9  # no motion beats the speed limits


def test_warm_start_from_a_coarser_solution(sol_ref):
    p = preset("r3m2", nodes=30, dynamics="ref")
    cold = solve(p, open_loop=False)
    warm = solve(p, warm_start=sol_ref, open_loop=False)
    assert cold.converged and warm.converged
    assert abs(cold.tf - warm.tf) <= 1e-8
    assert warm.iterations <= cold.iterations


def test_iteration_limit_is_reported_honestly():
    from jaxocp.solvers.ipopt import IpoptOptions

    sol = solve(preset("r3m2", nodes=20, dynamics="ref"), options=IpoptOptions(max_iter=3), open_loop=False)
    assert not sol.converged and sol.status == "max_iterations"
