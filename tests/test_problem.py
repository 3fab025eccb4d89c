"""Problem validation: every bad input is named before anything compiles."""

from __future__ import annotations

from jaxocp import TimeOptimalProblem, preset
from jaxocp.errors import JaxocpInputError

import numpy as np
import pytest


def test_preset_r3m2_matches_table_1(r3m2_ref):
    p = preset("r3m2", dynamics="ref")
    np.testing.assert_array_equal(p.q0, [0.0, -1.5, 0.0])
    np.testing.assert_array_equal(p.qf, [1.0, -1.95, 1.0])
    np.testing.assert_array_equal(p.q_max, [2.97, 2.01, 2.86])
    np.testing.assert_array_equal(p.qd_max, [3.0, 1.5, 5.2])
    np.testing.assert_array_equal(p.u_max, [7.5, 7.5, 7.5])
    np.testing.assert_array_equal(p.qd0, 0.0)
    assert p.nodes == 20 and p.load_kg == 0.0
    assert p.tf_speed_bound == pytest.approx(1.0 / 3.0)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"nodes": 2}, r"nodes must be in \[3, 400\]"),
        ({"nodes": 3.5}, "nodes must be an integer"),
        ({"q0": [0.0, -2.5, 0.0]}, r"q0\[1\] \(q2\) = -2.5 is outside \[-2.01, 2.01\] given by q_bounds"),
        ({"qf": [3.0, 0.0, 0.0]}, r"qf\[0\] \(q1\)"),
        ({"qd0": [0.0, 2.0, 0.0]}, r"qd0\[1\].*qd_bounds"),
        ({"q0": [0.0, 0.0]}, "q0 must have 3 entries"),
        ({"qf": [0.0, np.nan, 0.0]}, "qf must be finite"),
        ({"u_max": [7.5, 0.0, 7.5]}, "u_max must be > 0"),
        ({"qd_max": [1.0, -1.0, 1.0]}, "qd_max must be > 0"),
        ({"load_kg": -1.0}, "load_kg must be a finite number >= 0"),
        ({"load_kg": np.inf}, "load_kg"),
        ({"tf_bounds": (1.0, 0.5)}, "tf_bounds"),
        ({"tf_guess": 500.0}, "tf_guess must be in tf_bounds"),
        (
            {"q_bounds": [[-1, 1], [0.5, 0.2], [-1, 1]]},
            r"q_bounds\[1\] \(q2\) = \[0.5, 0.2\] must satisfy lower < upper",
        ),
        ({"u_bounds": np.ones((3, 3))}, r"u_bounds must have shape \(3, 2\)"),
        ({"q_bounds": [[-3, 3]] * 3, "q_max": 2.0}, "give q_bounds or its shorthand q_max, not both"),
        ({"effort_weight": -1e-3}, r"effort_weight must be in \[0, 1\] s"),
    ],
)
def test_bad_problem_fields(changes, match):
    base = preset("r3m2", dynamics="ref")
    with pytest.raises(JaxocpInputError, match=match):
        base.replace(**changes)


def test_unknown_robot_and_dynamics():
    with pytest.raises(JaxocpInputError, match="unknown robot 'r9'; available"):
        preset("r9")
    with pytest.raises(JaxocpInputError, match="dynamics for r3m2 must be one of"):
        preset("r3m2", dynamics="fmu-typo")


def test_from_mjcf_takes_bounds_from_the_model(r3m2_xml):
    p = TimeOptimalProblem.from_mjcf(r3m2_xml, q0=[0, -1.5, 0], qf=[1, -1.95, 1], nodes=7)
    np.testing.assert_array_equal(p.q_max, [2.97, 2.01, 2.86])
    np.testing.assert_array_equal(p.qd_max, [3.0, 1.5, 5.2])
    np.testing.assert_array_equal(p.u_max, 7.5)


def test_shorthand_and_intervals():
    base = preset("r3m2", dynamics="ref")
    p = base.replace(qd_max=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(p.qd_bounds, [[-1, 1], [-2, 2], [-3, 3]])
    np.testing.assert_array_equal(p.qd_max, [1.0, 2.0, 3.0])
    a = base.replace(q_bounds=[[-2.97, 2.97], [-2.01, 2.01], [-2.86, 1.1]])
    with pytest.raises(AttributeError, match="q_max is only defined for symmetric bounds"):
        _ = a.q_max
    np.testing.assert_array_equal(a.x_lower[:3], [-2.97, -2.01, -2.86])
    np.testing.assert_array_equal(a.x_upper[:3], [2.97, 2.01, 1.1])
    # moving down a joint whose lower speed bound is smaller sets the speed bound on t_f
    b = base.replace(qd_bounds=[[-3, 3], [-0.5, 1.5], [-5.2, 5.2]])
    assert b.tf_speed_bound == pytest.approx(0.45 / 0.5)


def test_start_outside_a_range_read_in_degrees_names_the_angle_unit(tmp_path):
    # a file written in rad without <compiler angle="radian"/>: MuJoCo reads "-2 2" as degrees
    body = (
        "<worldbody><body><joint name='j' type='hinge' axis='0 1 0' range='-2 2'/>"
        "<inertial pos='0 0 0.1' mass='1' diaginertia='0.01 0.01 0.01'/></body></worldbody>"
        "<actuator><motor joint='j' ctrlrange='-5 5' ctrllimited='true'/></actuator>"
    )
    for compiler, unit_named in (("", True), ("<compiler angle='radian'/>", False)):
        xml = tmp_path / f"arm{int(unit_named)}.xml"
        xml.write_text(f"<mujoco>{compiler}{body}</mujoco>")
        problem = dict(q0=[1.0] if unit_named else [2.5], qf=[0.0], qd_max=[3.0])
        with pytest.raises(JaxocpInputError, match=r"q0\[0\] \(j\) = ") as err:
            TimeOptimalProblem.from_mjcf(xml, **problem)
        assert ("gives angles in degrees" in str(err.value)) == unit_named, str(err.value)
        if unit_named:
            assert f"{xml.name} gives angles in degrees" in str(err.value) and "[-2, 2] deg" in str(err.value)
