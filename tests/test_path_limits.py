"""Jerk and control-rate limits: enforced between the nodes, judged on the densely resampled export."""

from __future__ import annotations

import jaxocp
import jaxocp.transcription.paths as path_limits
from jaxocp.errors import JaxocpInputError
from jaxocp.trajectory import sample_states

import numpy as np
import pytest

JERK = 100.0  # rad/s^3
RATE = 100.0  # V/s


@pytest.fixture(scope="module")
def unlimited():
    sol = jaxocp.solve(jaxocp.preset("r3m2", nodes=20))
    assert sol.converged
    return sol


@pytest.fixture(scope="module")
def jerk_limited(unlimited):
    sol = jaxocp.solve(unlimited.problem.replace(jerk_max=JERK))
    return sol


def _resampled(sol, rate_hz=1e4):
    t = np.arange(int(sol.tf * rate_hz) + 1) / rate_hz
    return t, sample_states(sol, t)


def test_jerk_limit_holds_on_the_resampled_trajectory(unlimited, jerk_limited):
    sol = jerk_limited
    assert sol.converged, sol.status
    assert sol.between_nodes["path"]["within_limits"]
    # the unlimited plan's jerk at its nodes alone is ~80x the limit (bang-bang); the limit costs time
    assert unlimited.tf * 1.02 < sol.tf < unlimited.tf * 1.1
    # second differences of the exported velocity reference at 10 kHz: independent of the LGL matrices
    t, s = _resampled(sol)
    dt = t[1] - t[0]
    jerk = (s["qd"][2:] - 2 * s["qd"][1:-1] + s["qd"][:-2]) / dt**2
    assert np.max(np.abs(jerk)) <= JERK * (1 + path_limits.PATH_TOL)
    assert np.max(np.abs(jerk)) >= 0.99 * JERK  # the limit is active: the plan is jerk-limited, not loose
    p = sol.problem
    for key, b in (("q", p.q_bounds), ("qd", p.qd_bounds), ("u", p.u_bounds)):  # to PATH_TOL of a half range
        slack = path_limits.PATH_TOL * 0.5 * (b[:, 1] - b[:, 0])
        assert np.all(s[key] >= b[:, 0] - slack) and np.all(s[key] <= b[:, 1] + slack), key
    # smooth controls integrate well: open loop under the exported controls ends close to the goal
    assert sol.open_loop["max_terminal_q_error_rad"] < 1e-4


def test_limit_only_at_the_nodes_is_caught(unlimited, monkeypatch):
    """With no constraint points between the nodes, the polynomial's jerk peaks between them: the dense check
    sees it and the status is not "converged"."""
    monkeypatch.setattr(path_limits, "SAMPLES_PER_INTERVAL", 0)
    sol = jaxocp.solve(unlimited.problem.replace(jerk_max=JERK), open_loop=False)
    assert sol.between_nodes["path"]["max_jerk_ratio"] > 1 + path_limits.PATH_TOL
    assert sol.status == "tolerance_not_met"
    t, s = _resampled(sol)
    dt = t[1] - t[0]
    jerk = (s["qd"][2:] - 2 * s["qd"][1:-1] + s["qd"][:-2]) / dt**2
    assert np.max(np.abs(jerk)) > JERK * (1 + path_limits.PATH_TOL)


def test_control_rate_limit_on_both_exports(unlimited):
    sol = jaxocp.solve(unlimited.problem.replace(udot_max=RATE), open_loop=False, warm_start=unlimited)
    assert sol.converged, sol.status
    assert unlimited.tf < sol.tf
    path = sol.between_nodes["path"]
    assert path["max_udot_ratio"] <= 1 + path_limits.PATH_TOL
    assert path["max_udot_ratio_linear_export"] <= 1 + path_limits.PATH_TOL
    t, s = _resampled(sol)
    rate = np.diff(s["u"], axis=0) / np.diff(t)[:, None]
    assert np.max(np.abs(rate)) <= RATE * (1 + path_limits.PATH_TOL)
    h = sample_states(sol, t, interp="hermite")  # the piecewise-linear export too
    assert np.max(np.abs(np.diff(h["u"], axis=0) / np.diff(t)[:, None])) <= RATE * (1 + path_limits.PATH_TOL)


def test_path_limits_round_trip_and_bad_input(jerk_limited, tmp_path):
    sol = jerk_limited
    back = jaxocp.load_solution(sol.save(tmp_path / "s.json"))
    np.testing.assert_array_equal(back.problem.jerk_max, sol.problem.jerk_max)
    prob = sol.problem
    with pytest.raises(JaxocpInputError, match="jerk_max must be > 0"):
        prob.replace(jerk_max=[1.0, -1.0, 1.0])
    with pytest.raises(JaxocpInputError, match="udot_max must have 3 entries"):
        prob.replace(udot_max=[1.0, 2.0])
    with pytest.raises(JaxocpInputError, match="udot_max must be finite"):
        prob.replace(udot_max=np.inf)
    with pytest.raises(JaxocpInputError, match="need solver 'ipopt'"):
        jaxocp.solve(prob, solver="ipm")
    from jaxocp.cli import main

    assert main(["solve", "r3m2", "--jerk-max", "0"]) == 1


def test_continuous_time_error_between_the_nodes(unlimited, jerk_limited):
    """Each node interval integrated under the exported controls: large where the unlimited plan switches
    bang-bang (piecewise-linear controls cannot follow), tiny for the smooth jerk-limited plan."""
    from jaxocp.simulate import interval_check

    rough, smooth = unlimited.between_nodes["integrated"], jerk_limited.between_nodes["integrated"]
    assert rough["max_rel_error"] > 1e-2 and rough["max_qd_violation"] > 0
    assert smooth["max_rel_error"] < 1e-4 and smooth["controls"] == "exported (lgl)"
    assert len(rough["rel_error"]) == unlimited.problem.nodes - 1
    fine = interval_check(unlimited, substeps=64)  # the RK4 itself has converged
    assert abs(fine["max_rel_error"] - rough["max_rel_error"]) < 1e-3 * rough["max_rel_error"]
