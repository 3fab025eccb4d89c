"""Tasks as a robot cell runs them: via points (pass, stop, given velocity), moving boundary states, a bound on or
a fixed total time, and the ROS 2 JointTrajectory export."""

from __future__ import annotations

import json
from pathlib import Path

import jaxocp
from jaxocp import JaxocpInputError
from jaxocp.io import read_csv, read_ros2_trajectory
from jaxocp.problem import Waypoint
from jaxocp.solvers.phases import control_effort
from jaxocp.trajectory import sample_states

import numpy as np
import pytest

VIA = [[0.3, -1.6, 0.3], Waypoint(np.array([0.6, -1.9, 0.6]), stop=True), [0.8, -1.7, 0.9]]


@pytest.fixture(scope="module")
def base():
    return jaxocp.preset("r3m2", nodes=10, dynamics="ref")


@pytest.fixture(scope="module")
def cycle(base):
    return jaxocp.solve(base.replace(via=VIA))


def test_cycle_passes_each_waypoint_at_its_time_and_verifies(cycle):
    assert cycle.converged and cycle.max_defect <= 1e-8 and cycle.max_bound_violation <= 1e-9
    legs = cycle.legs
    assert [g["mode"] for g in legs] == ["pass", "stop", "pass", "goal"]
    assert legs[0]["start_s"] == 0.0 and legs[-1]["end_s"] == pytest.approx(cycle.tf, abs=1e-12)
    assert all(a["end_s"] == b["start_s"] for a, b in zip(legs, legs[1:], strict=False))
    q, qd = cycle.problem.knots()
    at = sample_states(cycle, np.array([g["end_s"] for g in legs]))  # the exported trajectory
    assert np.abs(at["q"] - q[1:]).max() <= 1e-9
    assert np.abs(at["qd"][1]).max() <= 1e-9  # held at rest at the second waypoint
    assert max(g["q_error_rad"] for g in legs) <= 1e-9
    # re-verified between the nodes like a single move
    assert cycle.between_nodes["hermite"]["max_u_violation"] == 0.0
    assert 0.0 < cycle.between_nodes["integrated"]["max_rel_error"] < 0.2  # a single move at 20 nodes: 0.135
    assert cycle.open_loop is not None


def test_cycle_is_faster_than_separate_rest_to_rest_moves(base, cycle):
    q, _ = cycle.problem.knots()
    separate = [jaxocp.solve(base.replace(q0=a, qf=b), open_loop=False) for a, b in zip(q[:-1], q[1:], strict=True)]
    assert all(s.converged for s in separate)
    total = sum(s.tf for s in separate)
    assert cycle.tf < total - 0.05  # the passed waypoints are not stopped at


def test_cycle_exports_pass_the_waypoints_and_round_trip(cycle, tmp_path):
    csv = cycle.to_csv(tmp_path / "trajectory.csv", rate_hz=200.0)
    yml = cycle.to_ros2(tmp_path / "trajectory.yaml", rate_hz=200.0)
    header, rows = read_csv(csv)
    ends = [g["end_s"] for g in cycle.legs]
    t = rows[:, 0]
    q, _ = cycle.problem.knots()
    for end, target in zip(ends, q[1:], strict=True):  # every waypoint is a sample
        k = int(np.argmin(np.abs(t - end)))
        assert t[k] == end and np.abs(rows[k, 1:4] - target).max() <= 1e-9
    msg = read_ros2_trajectory(yml)
    assert set(msg) == {"header", "joint_names", "points"} and msg["joint_names"] == ["q1", "q2", "q3"]
    assert set(msg["header"]) == {"stamp", "frame_id"} and isinstance(msg["header"]["frame_id"], str)
    fields = {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert len(msg["points"]) == len(rows)
    for point, row in zip(msg["points"], rows, strict=True):
        assert set(point) == fields
        stamp = point["time_from_start"]
        assert set(stamp) == {"sec", "nanosec"} and all(isinstance(v, int) for v in stamp.values())
        assert 0 <= stamp["nanosec"] < 10**9
        assert abs(stamp["sec"] + 1e-9 * stamp["nanosec"] - row[0]) <= 1e-9
        for key in ("positions", "velocities", "accelerations", "effort"):
            assert len(point[key]) == 3 and all(isinstance(v, float) for v in point[key])
        np.testing.assert_array_equal(point["positions"], row[1:4])
        np.testing.assert_array_equal(point["velocities"], row[4:7])
        np.testing.assert_array_equal(point["accelerations"], row[7:10])
        np.testing.assert_array_equal(point["effort"], row[13:16])
    saved = jaxocp.load_solution(cycle.save(tmp_path / "solution.json"))
    assert [w.mode for w in saved.problem.via] == ["pass", "stop", "pass"] and saved.legs == cycle.legs


def test_given_waypoint_velocity_and_moving_boundary_states(base):
    p = base.replace(via=[{"q": [0.5, -1.7, 0.5], "qd": [1.0, 0.0, 2.0]}], qd0=[0.5, -0.3, 1.0], qdf=[0.0, 0.2, -0.5])
    s = jaxocp.solve(p, open_loop=False)
    assert s.converged
    assert np.array_equal(s.qd[0], p.qd0) and np.array_equal(s.qd[-1], p.qdf)
    at = sample_states(s, np.array([s.legs[0]["end_s"]]))
    assert np.abs(at["qd"][0] - [1.0, 0.0, 2.0]).max() <= 1e-9 and s.legs[0]["mode"] == "velocity"


def test_fixed_duration_takes_exactly_that_long_with_less_effort(base):
    fastest = jaxocp.solve(base, open_loop=False)
    duration = 1.2 * fastest.tf
    gentle = jaxocp.solve(base.replace(tf_bounds=(duration, duration), effort_weight=1.0), open_loop=False)
    assert gentle.converged and gentle.tf == duration
    assert control_effort(gentle) < 0.5 * control_effort(fastest)
    bounded = jaxocp.solve(base.replace(tf_bounds=(1e-3, duration)), open_loop=False)
    assert bounded.converged and bounded.tf == pytest.approx(fastest.tf, rel=1e-9)


def test_infeasible_duration_says_so_and_names_the_minimum_time(base):
    fastest = jaxocp.solve(base, open_loop=False)
    short = max(base.tf_speed_bound * 1.01, 0.9 * fastest.tf)
    assert short < fastest.tf
    s = jaxocp.solve(base.replace(tf_bounds=(short, short), effort_weight=1.0), open_loop=False)
    assert s.status == "infeasible" and not s.converged
    said = [h for h in s.hints if h.startswith("the minimum time of this task is ")]
    assert said, s.hints
    named = float(said[0].split(" is ")[1].split(" s")[0])
    assert fastest.tf <= named <= fastest.tf + 1e-4  # solved with an effort weight of 1e-4 s


def test_bad_waypoints_and_durations_get_one_clear_line(base):
    with pytest.raises(JaxocpInputError, match=r"via\[0\].q\[1\] \(q2\) = -2.5 is outside"):
        base.replace(via=[[0.3, -2.5, 0.3]])
    with pytest.raises(JaxocpInputError, match=r"via\[0\].qd\[0\] \(q1\) = 9 is outside"):
        base.replace(via=[{"q": [0.3, -1.6, 0.3], "qd": [9.0, 0.0, 0.0]}])
    with pytest.raises(JaxocpInputError, match=r"qd0\[2\] \(q3\) = 7 is outside"):
        base.replace(qd0=[0.0, 0.0, 7.0])
    with pytest.raises(JaxocpInputError, match="give stop or a velocity qd, not both"):
        base.replace(via=[{"q": [0.3, -1.6, 0.3], "qd": [0.0, 0.0, 0.0], "stop": True}])
    with pytest.raises(JaxocpInputError, match="needs the effort objective"):
        base.replace(tf_bounds=(0.6, 0.6))
    with pytest.raises(JaxocpInputError, match="a fixed duration .* needs solver 'ipopt'"):
        jaxocp.solve(base.replace(tf_bounds=(0.6, 0.6), effort_weight=1.0), solver="ipm")
    with pytest.raises(JaxocpInputError, match="multi-segment mesh needs solver 'ipopt'"):
        jaxocp.solve(base.replace(via=VIA), solver="ipm")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--via", ""], "--via must be ';'-separated waypoints"),
        (["--via", "0.3,-1.6,0.3;;0.8,-1.7,0.9"], "--via must be ';'-separated waypoints"),
        (["--via", "0.3,x,0.3"], "--via waypoint 1 must be comma-separated rad"),
        (["--via", "0.3,-1.6"], r"via\[0\].q must have 3 entries"),
        (["--via", "0.3,-1.6,0.3", "--via-stop", "2"], "--via-stop must name waypoints 1..1"),
        (["--via-stop", "1"], "--via-stop, --via-qd and --via-dwell apply to the waypoints of --via"),
        (["--via", "0.3,-1.6,0.3", "--via-dwell", "1=-2"], "--via-dwell must be 'INDEX=SECONDS' items"),
        (["--tf", "0.1"], "--tf 0.1 s is below the shortest time the speed limits allow"),
        (["--tf", "0.6", "--tf-max", "0.7"], "give --tf .* or --tf-max"),
        (["--qd0", "0,0,9"], r"qd0\[2\] \(q3\) = 9 is outside"),
    ],
)
def test_cli_task_errors_are_one_line_before_any_compile(args, message, capsys):
    from jaxocp.cli import main

    assert main(["solve", "r3m2", "--dynamics", "ref", "--nodes", "10", *args]) == 1  # an input error
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxocp: error:"), err
    assert __import__("re").search(message, err[0]), err[0]


def test_cli_cycle_with_stop_writes_ros2_output(tmp_path):
    from jaxocp.cli import main

    out = tmp_path / "out"
    code = main(["solve", "r3m2", "--dynamics", "ref", "--nodes", "10", "--via", "0.3,-1.6,0.3;0.6,-1.9,0.6",
                 "--via-stop", "2", "--via-dwell", "2=0.1", "--tf-max", "5", "--out", str(out),
                 "--rate", "100"])  # fmt: skip
    assert code == 0
    rec = json.loads((out / "solution.json").read_text())
    assert [w["mode"] for w in rec["via"]] == ["pass", "stop"] and rec["via"][1]["dwell_s"] == 0.1
    assert [g["mode"] for g in rec["legs"]] == ["pass", "stop", "dwell", "goal"]
    msg = read_ros2_trajectory(out / "trajectory.yaml")
    assert msg["points"][-1]["positions"] == pytest.approx([1.0, -1.95, 1.0], abs=1e-12)
    assert Path(out / "trajectory.csv").is_file()


def test_stopping_at_every_waypoint_is_the_sum_of_separate_moves(base, cycle):
    """A cycle that stops at every waypoint decouples into its legs: its t_f is the sum of the separate
    rest-to-rest moves on the same discretisation, so it serves as that sum where separate solves would compile
    other node counts."""
    stops = jaxocp.solve(base.replace(via=[{"q": w.q, "stop": True} for w in cycle.problem.via]), open_loop=False)
    q, _ = cycle.problem.knots()
    separate = [jaxocp.solve(base.replace(q0=a, qf=b), open_loop=False) for a, b in zip(q[:-1], q[1:], strict=True)]
    assert stops.converged and stops.tf == pytest.approx(sum(s.tf for s in separate), rel=1e-7)
    assert cycle.tf < stops.tf


@pytest.mark.slow
def test_seven_joint_arm_cycle_passes_its_waypoints_faster_than_stopping_at_each():
    arm7 = Path(__file__).parent / "models" / "arm7_menagerie_style.xml"
    p = jaxocp.TimeOptimalProblem.from_mjcf(arm7, q0="key:home", qf="key:ready", payload_body="tool", load_kg=1.0)
    d = p.qf - p.q0
    lo, hi = p.q_bounds[:, 0] + 0.05, p.q_bounds[:, 1] - 0.05
    w = [np.clip(p.q0 + f * d + off, lo, hi) for f, off in ((0.25, 0.1), (0.5, -0.1), (0.75, 0.05))]
    cycle = jaxocp.solve(p.replace(nodes=6, via=[w[0], {"q": w[1], "stop": True}, w[2]]), open_loop=False)
    assert cycle.converged and [g["mode"] for g in cycle.legs] == ["pass", "stop", "pass", "goal"]
    at = sample_states(cycle, np.array([g["end_s"] for g in cycle.legs]))
    q, _ = cycle.problem.knots()
    assert np.abs(at["q"] - q[1:]).max() <= 1e-9 and np.abs(at["qd"][1]).max() <= 1e-9
    assert cycle.between_nodes["hermite"]["max_qd_violation"] == 0.0
    # the separate rest-to-rest moves, as one NLP on the same legs (see the test above)
    stops = jaxocp.solve(p.replace(nodes=6, via=[{"q": x, "stop": True} for x in w]), open_loop=False)
    assert stops.converged and cycle.tf < stops.tf


def test_replanning_mid_motion_starts_moving_and_continues_the_plan(base, cycle):
    plan = jaxocp.solve(base, open_loop=False)
    at = 0.4 * plan.tf
    state = sample_states(plan, np.array([at]))
    again = jaxocp.replan(plan, at, open_loop=False)
    cold = jaxocp.solve(again.problem, open_loop=False)
    assert again.converged and np.array_equal(again.problem.qd0, state["qd"][0])
    assert np.abs(again.problem.qd0).max() > 0.1  # it starts moving
    assert again.tf == pytest.approx(cold.tf, rel=1e-7) and again.iterations < cold.iterations
    assert again.tf <= plan.tf - at + 2e-3  # the rest of an optimal plan is nearly optimal (discretisation)
    # a cycle replanned after its first waypoint keeps the waypoints it has not passed
    later = jaxocp.replan(cycle, cycle.legs[1]["start_s"] + 0.01, open_loop=False)
    assert later.converged and len(later.problem.via) == 2 and [g["mode"] for g in later.legs][-1] == "goal"
    with pytest.raises(JaxocpInputError, match=r"at_s must be in \[0, t_f\)"):
        jaxocp.replan(plan, plan.tf + 1.0)


def test_dwell_holds_the_arm_at_rest_for_exactly_its_time(base, cycle):
    via = [[0.3, -1.6, 0.3], {"q": [0.6, -1.9, 0.6], "stop": True, "dwell_s": 0.25}, [0.8, -1.7, 0.9]]
    s = jaxocp.solve(base.replace(via=via), open_loop=False)
    assert s.converged and [g["mode"] for g in s.legs] == ["pass", "stop", "dwell", "pass", "goal"]
    hold = s.legs[2]
    assert hold["duration_s"] == pytest.approx(0.25, abs=1e-12) and hold["to"] == "via[1]"
    t = np.linspace(hold["start_s"], hold["end_s"], 7)
    at = sample_states(s, t)
    assert np.abs(at["q"] - [0.6, -1.9, 0.6]).max() <= 1e-9 and np.abs(at["qd"]).max() <= 1e-9
    # the moves around the dwell are those of the same cycle without it (the dwell decouples them)
    stops = jaxocp.solve(base.replace(via=[via[0], {"q": via[1]["q"], "stop": True}, via[2]]), open_loop=False)
    assert s.tf == pytest.approx(stops.tf + 0.25, rel=1e-7)
    with pytest.raises(JaxocpInputError, match=r"via\[0\]: a dwell .* holds the arm at rest: give stop too"):
        base.replace(via=[{"q": [0.3, -1.6, 0.3], "dwell_s": 0.2}])
    with pytest.raises(JaxocpInputError, match=r"via\[0\].dwell_s must be a finite time >= 0 s"):
        base.replace(via=[{"q": [0.3, -1.6, 0.3], "stop": True, "dwell_s": -1.0}])
