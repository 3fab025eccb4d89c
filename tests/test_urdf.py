"""URDF arms through MuJoCo's own URDF compiler: a 6-joint arm in ROS conventions (``package://`` meshes that do
not resolve) against its hand-written MJCF twin, the loading report and URDF errors."""

from __future__ import annotations

import json
from pathlib import Path

import jaxocp
from jaxocp import JaxocpInputError
from jaxocp.dynamics import Params

import jax
import jax.numpy as jnp
import numpy as np
import pytest

MODELS = Path(__file__).parent / "models"
URDF, TWIN = MODELS / "arm6_ros.urdf", MODELS / "arm6_ros_twin.xml"


@pytest.fixture(scope="module")
def models():
    return jaxocp.from_mjcf(URDF), jaxocp.from_mjcf(TWIN)


def test_urdf_reads_limits_drives_and_velocity_limits(models):
    arm, twin = models
    assert arm.nq == arm.nu == 6 and arm.joint_names == tuple(f"joint{i}" for i in range(1, 7))
    assert arm.actuator_names == tuple(f"joint{i}_effort" for i in range(1, 7))
    np.testing.assert_array_equal(arm.qd_max, [2.0, 2.0, 2.5, 3.0, 3.0, 3.5])  # <limit velocity>
    np.testing.assert_array_equal(arm.ctrl_range[:, 1], [150, 150, 80, 30, 30, 20])  # <limit effort>, N m
    np.testing.assert_array_equal(arm.q_range[1], [-2.2, 2.2])
    np.testing.assert_array_equal(arm.ctrl_range, twin.ctrl_range)
    np.testing.assert_array_equal(arm.q_range, twin.q_range)


def test_urdf_and_its_mjcf_twin_have_the_same_dynamics(models):
    arm, twin = models
    rng = np.random.default_rng(3)
    X = jnp.asarray(np.c_[rng.uniform(-2, 2, (25, 6)), rng.uniform(-3, 3, (25, 6))])
    U = jnp.asarray(rng.uniform(-1, 1, (25, 6)) * twin.ctrl_range[:, 1])
    a, b = (np.asarray(jax.jit(jax.vmap(lambda x, u, d=d: d.rhs(x, u, Params(0.0))))(X, U)) for d in (arm, twin))
    assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())
    assert np.abs(a[:, 6:]).max() > 1.0  # the motion is not trivial


@pytest.mark.slow
def test_the_urdf_optimum_is_the_twins():
    """Solved on the URDF, verified on the twin's own NLP (its defects from the twin's right-hand side, its
    bounds): the same point, so the same t_f, without compiling the twin's second derivatives."""
    from jaxocp.transcription import build, task_of
    from jaxocp.verify import verify

    task = {"q0": [0.0, -0.5, 1.0, 0.0, 0.5, 0.0], "qf": [1.0, 0.3, -0.2, 0.8, -0.4, 1.0], "nodes": 8}
    a = jaxocp.solve(jaxocp.TimeOptimalProblem.from_mjcf(URDF, **task), open_loop=False)
    twin = jaxocp.TimeOptimalProblem.from_mjcf(TWIN, **task)
    tr = build(twin)
    assert a.converged and np.array_equal(tr.z_lower, build(a.problem).z_lower)
    check = verify(tr, a.z, task_of(twin))
    assert check.meets() and check.max_defect <= 1e-9 and float(tr.unpack(a.z, task_of(twin))[0]) == a.tf


def test_cli_inspects_a_urdf(capsys):
    from jaxocp.cli import main

    assert main(["inspect", "--urdf", str(URDF), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    text = json.dumps(report)
    assert "joint6" in text and "joint6_effort" in text


def test_urdf_errors_are_one_clear_line(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(URDF.read_text().replace("</robot>", ""))
    with pytest.raises(JaxocpInputError, match=r"malformed URDF .*bad.urdf"):
        jaxocp.from_mjcf(bad)
    no_effort = tmp_path / "no_effort.urdf"
    no_effort.write_text(URDF.read_text().replace('effort="30"', 'effort="0"', 1))
    with pytest.raises(JaxocpInputError, match="joint 'joint4' has no <limit effort> > 0"):
        jaxocp.from_mjcf(no_effort)
    with pytest.raises(JaxocpInputError, match="URDF file not found"):
        jaxocp.from_mjcf(tmp_path / "absent.urdf")
