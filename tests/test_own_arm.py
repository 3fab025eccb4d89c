"""Bring your own arm: MJCF files written in MuJoCo Menagerie's conventions (tests/models/), interval bounds,
servos replaced by force inputs, models without their mesh files, and clear errors for what is not supported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jaxocp
from jaxocp.dynamics.mjcf_model import load_arm

import mujoco
import numpy as np
import pytest

MODELS = Path(__file__).parent / "models"
ARM7 = MODELS / "arm7_menagerie_style.xml"
ARM6 = MODELS / "arm6_position_servos.xml"
R3M2_XML = jaxocp.robots.mjcf_path("manutec_r3m2")


def run_cli(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "jaxocp.cli", *args], capture_output=True, text=True, timeout=timeout)


def _write(tmp_path: Path, text: str, name: str = "arm.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- loading ------------------------------------------------------------------------------------------------
def test_arm7_loads_without_its_mesh_files():
    assert not (ARM7.parent / "assets").exists()
    arm = load_arm(ARM7)
    assert arm.model.nq == 7 and arm.model.nu == 7
    assert "link2_collision.stl" in arm.removed_assets and len(arm.removed_assets) == 10
    assert arm.model.ngeom == 0  # every geom was a mesh
    # body masses exactly as written (the inertials are explicit)
    masses = {
        mujoco.mj_id2name(arm.model, mujoco.mjtObj.mjOBJ_BODY, b): arm.model.body_mass[b]
        for b in range(arm.model.nbody)
    }
    assert masses["link1"] == 4.2 and masses["link7"] == 0.7 and masses["tool"] == 0.2
    np.testing.assert_array_equal(arm.keyframes["home"], [0, 0.2, 0, -1.6, 0, 1.9, 0.8])


def test_servos_become_force_inputs_with_their_bounds():
    arm = load_arm(ARM7)
    a4 = arm.actuators[3]
    assert a4.replaced and a4.kind == "position" and a4.target == "joint joint4"
    assert a4.u_bounds == (-60.0, 60.0) and a4.bound_source == "forcerange"
    m = arm.model
    assert np.all(m.actuator_biastype == int(mujoco.mjtBias.mjBIAS_NONE)) and np.all(m.actuator_gainprm[:, 0] == 1)
    assert not m.actuator_forcelimited.any() and not m.actuator_ctrllimited.any()
    with pytest.warns(UserWarning, match="frictionloss of \\['shoulder_pan'\\] is dropped"):
        arm6 = load_arm(ARM6)
    wrist1 = arm6.actuators[3]
    assert wrist1.u_bounds == (-28.0, 28.0) and wrist1.bound_source == "actuatorfrcrange of joint wrist1"
    assert "frictionloss of ['shoulder_pan'] is dropped" in arm6.notes[0]


def test_motor_bounds_combine_ctrlrange_forcerange_and_gear(tmp_path):
    xml = """<mujoco><worldbody><body><joint name="j" axis="0 1 0" range="-1 2"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.05"/></body></worldbody>
      <actuator><motor name="m" joint="j" gear="10" ctrlrange="-5 5" forcerange="-3 4"/></actuator></mujoco>"""
    info = load_arm(_write(tmp_path, xml)).actuators[0]
    assert info.kind == "motor" and not info.replaced
    assert info.u_bounds == (-3.0, 4.0) and info.bound_source == "ctrlrange and forcerange"
    xml2 = xml.replace('forcerange="-3 4"', "").replace('range="-1 2"', 'range="-1 2" actuatorfrcrange="-20 30"')
    assert load_arm(_write(tmp_path, xml2)).actuators[0].u_bounds == (-2.0, 3.0)  # joint torque / gear


def test_velocity_and_intvelocity_servos_lose_their_bias_and_state(tmp_path):
    xml = """<mujoco><worldbody><body><joint name="a" axis="0 1 0" range="-1 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.05"/>
      <body pos="0 0 0.5"><joint name="b" axis="0 1 0" range="-1 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.05"/></body></body></worldbody>
      <actuator><velocity name="v" joint="a" kv="30" forcerange="-5 5"/>
      <intvelocity name="iv" joint="b" kp="50" actrange="-1 1" forcerange="-2 3"/></actuator></mujoco>"""
    arm = load_arm(_write(tmp_path, xml))
    assert [(a.kind, a.u_bounds) for a in arm.actuators] == [("velocity", (-5.0, 5.0)), ("intvelocity", (-2.0, 3.0))]
    assert arm.model.na == 0  # the integrator state of intvelocity is gone: u is the joint torque
    d = mujoco.MjData(arm.model)
    d.qvel[:], d.ctrl[:] = [0.7, -0.3], [1.25, -0.5]
    mujoco.mj_forward(arm.model, d)
    np.testing.assert_allclose(d.qfrc_actuator, [1.25, -0.5])


def test_problem_defaults_are_the_mjcf_intervals():
    p = jaxocp.TimeOptimalProblem.from_mjcf(ARM7, q0="key:home", qf="key:ready", payload_body="tool")
    np.testing.assert_array_equal(p.q_bounds[3], [-3.05, -0.07])
    np.testing.assert_array_equal(p.q_bounds[5], [-0.02, 3.75])
    np.testing.assert_array_equal(p.qd_bounds[0], [-2.2, 2.2])
    np.testing.assert_array_equal(p.u_bounds[6], [-12.0, 12.0])
    assert p.dynamics.payload_body == "tool" and p.effort_weight == 1e-4
    # the load is added to the tool's own 0.2 kg
    assert p.dynamics.mjmodel(load_kg=3.0).body_mass[mujoco.mj_name2id(p.dynamics.mjmodel(), 1, "tool")] == 3.2


def test_interval_bounds_map_to_the_unit_box():
    from jaxocp.transcription import build

    p = jaxocp.preset("r3m2", dynamics="ref", nodes=6).replace(
        q_bounds=[[-2.97, 2.97], [-2.01, 2.01], [-2.86, 1.1]], u_bounds=[[-7.5, 7.5], [-7.5, 7.5], [-2.0, 7.5]]
    )
    tr = build(p)
    np.testing.assert_allclose(tr.x_center[2], -0.88) and np.testing.assert_allclose(tr.x_scale[2], 1.98)
    z = tr.initial_guess()
    assert np.all(np.abs(z[1:]) <= 1)
    _, X, U = tr.unpack(z, jaxocp.transcription.task_of(p))
    np.testing.assert_allclose(np.asarray(U)[:, 2], 0.0, atol=1e-15)  # 0 V lies inside [-2, 7.5]
    np.testing.assert_allclose(tr.pack(*(np.asarray(a) for a in tr.unpack(z, jaxocp.transcription.task_of(p)))), z)


def test_asymmetric_range_is_respected(tmp_path):
    """The Table 1 optimum overshoots q3 to 1.30 rad. With the MJCF range of q3 set to [-2.86, 1.1] the old
    symmetric bound |q3| <= 2.86 let it go there; the interval keeps it at or below 1.1 rad."""
    xml = R3M2_XML.read_text().replace('range="-2.86 2.86"', 'range="-2.86 1.1"')
    mjcf_problem = jaxocp.TimeOptimalProblem.from_mjcf(
        _write(tmp_path, xml, "r3m2_asym.xml"), [0.0, -1.5, 0.0], [1.0, -1.95, 1.0], nodes=12
    )
    np.testing.assert_array_equal(mjcf_problem.q_bounds[2], [-2.86, 1.1])
    free = jaxocp.solve(jaxocp.preset("r3m2", dynamics="ref", nodes=12), open_loop=False)
    assert free.converged and free.q[:, 2].max() > 1.25  # the unconstrained optimum leaves [-2.86, 1.1]
    sol = jaxocp.solve(jaxocp.preset("r3m2", dynamics="ref", nodes=12, q_bounds=mjcf_problem.q_bounds), open_loop=False)
    assert sol.converged
    assert sol.q[:, 2].max() <= 1.1 + 1e-9 and sol.q[:, 2].max() > 1.1 - 1e-6  # active, not violated
    assert sol.tf > free.tf


# ---- bad input: one clear message each ------------------------------------------------------------------------
_ONE_LINK = """<mujoco><compiler meshdir="nowhere"/><asset>{asset}</asset>
  <worldbody><body name="link">{joint}{inertial}{geom}</body></worldbody>
  <actuator>{actuator}</actuator></mujoco>"""


@pytest.mark.parametrize(
    ("parts", "message"),
    [
        (
            {"actuator": '<position name="p" joint="j" kp="100"/>'},
            "actuator 'p' is a position servo without force limits; jaxocp plans with direct torque inputs and needs "
            "their bounds: add forcerange='lo hi' (N m) to the actuator or actuatorfrcrange='lo hi' to its joint j",
        ),
        (
            {"inertial": "", "geom": '<geom type="mesh" mesh="shell"/>'},
            "the inertia of body 'link' comes from mesh 'shell' (it has no <inertial>), but its file",
        ),
        ({"joint": '<freejoint name="j"/>'}, "joints ['j'] are ['free'] joints"),
        ({"actuator": '<motor name="m" site="s" ctrlrange="-1 1"/>', "geom": '<site name="s"/>'}, "site transmission"),
    ],
)
def test_unsupported_models_fail_clearly(tmp_path, parts, message):
    fields = {
        "asset": '<mesh name="shell" file="shell.stl"/>',
        "joint": '<joint name="j" axis="0 1 0" range="-1 1"/>',
        "inertial": '<inertial mass="1" pos="0 0 0.2" diaginertia="0.01 0.01 0.001"/>',
        "geom": "",
        "actuator": '<motor name="m" joint="j" ctrlrange="-1 1"/>',
    }
    fields.update(parts)
    with pytest.raises(jaxocp.JaxocpInputError) as err:
        load_arm(_write(tmp_path, _ONE_LINK.format(**fields)))
    assert message in str(err.value)


def test_equality_needs_lock_and_lock_welds_the_joints(tmp_path):
    xml = ARM7.read_text().replace(
        '<site name="attachment_site"/>',
        '<body name="finger_l"><inertial mass="0.02" pos="0 0 0" diaginertia="1e-6 1e-6 1e-6"/>'
        '<joint name="finger1" type="slide" axis="1 0 0" range="0 0.04"/></body>'
        '<body name="finger_r"><inertial mass="0.02" pos="0 0 0" diaginertia="1e-6 1e-6 1e-6"/>'
        '<joint name="finger2" type="slide" axis="-1 0 0" range="0 0.04"/></body>',
    )
    xml = xml.replace(
        "<actuator>",
        '<tendon><fixed name="split"><joint joint="finger1" coef="0.5"/><joint joint="finger2" coef="0.5"/></fixed>'
        '</tendon><equality><joint joint1="finger1" joint2="finger2"/></equality><actuator>'
        '<general name="gripper" tendon="split" forcerange="-100 100" ctrlrange="0 255" gainprm="0.0157" '
        'biasprm="0 -100 -10"/>',
    )
    xml = xml.replace('qpos="0 0.2 0 -1.6 0 1.9 0.8"', 'qpos="0 0.2 0 -1.6 0 1.9 0.8 0.04 0.04"')
    xml = xml.replace('qpos="0.9 -0.4 0.6 -2.2 -0.5 2.6 -0.6"', 'qpos="0.9 -0.4 0.6 -2.2 -0.5 2.6 -0.6 0.04 0.04"')
    xml = xml.replace('ctrl="0 0.2 0 -1.6 0 1.9 0.8"', "").replace('ctrl="0.9 -0.4 0.6 -2.2 -0.5 2.6 -0.6"', "")
    path = _write(tmp_path, xml)
    with pytest.raises(jaxocp.JaxocpInputError, match=r"equality constraints .* --lock"):
        load_arm(path)
    arm = load_arm(path, lock=("finger1", "finger2"))
    assert arm.model.nq == 7 and arm.model.nu == 7 and arm.locked == ("finger1", "finger2")
    np.testing.assert_array_equal(arm.keyframes["ready"], [0.9, -0.4, 0.6, -2.2, -0.5, 2.6, -0.6])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--q0", "0,0,-1", "--qf", "key:ready"), "q0 must have 7 entries"),
        (("--q0", "key:home", "--qf", "0,0,0"), "qf must have 7 entries"),
        (
            ("--q0", "0,0.2,0,0.0,0,1.9,0.8", "--qf", "key:ready"),
            "q0[3] (joint4) = 0 is outside [-3.05, -0.07] given by q_bounds",
        ),
        (("--q0", "key:rest", "--qf", "key:ready"), "has no keyframe 'rest'; keyframes: ['home', 'ready']"),
        (("--q0", "key:home", "--qf", "key:ready", "--payload-body", "flange"), "payload_body 'flange' is not a body"),
        (("--qf", "key:ready"), "--q0 is required with --mjcf"),
    ],
)
def test_cli_bad_arm_input(args, message):
    res = run_cli("solve", "--mjcf", str(ARM7), *args, timeout=120)
    assert res.returncode == 1, res.stderr
    assert message in res.stderr and "Traceback" not in res.stderr


def test_cli_servo_arm_needs_velocity_limits():
    res = run_cli("solve", "--mjcf", str(ARM6), "--q0", "key:home", "--qf", "-1,-1.2,1.2,-1.5,-1.2,0.4", timeout=120)
    assert res.returncode == 1 and "qd_bounds is required" in res.stderr and "--qd-max" in res.stderr
    assert "Traceback" not in res.stderr


def test_cli_negative_list_values():
    res = run_cli("solve", "r3m2", "--dynamics", "ref", "--nodes", "8", "--q0", "-0.5,-1,0.2", "--qf", "0.3,-1.4,-0.6",
                  "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["q0"] == [-0.5, -1.0, 0.2] and out["qf"] == [0.3, -1.4, -0.6] and out["status"] == "converged"


def test_cli_inspect_reports_what_is_missing():
    res = run_cli("inspect", "--mjcf", str(ARM6), "--json", timeout=120)
    assert res.returncode == 0, res.stderr
    rep = json.loads(res.stdout)
    assert [a["replaced_by_force_input"] for a in rep["actuators"]] == [True] * 6
    assert rep["joints"][2]["range"] == [-3.1416, 3.1416] and rep["keyframes"]["home"][0] == -1.5708
    assert any("--qd-max" in m for m in rep["missing"]) and rep["assets_not_loaded"] == ["shoulder.obj"]


# ---- the whole path: CLI solve, then an independent check in C MuJoCo ------------------------------------------
def _c_mujoco_model(path: Path) -> mujoco.MjModel:
    """The user's model as C MuJoCo compiles it, mesh geoms removed (this arm's inertials are all explicit),
    constraints and the actuators off: qfrc_applied carries the planned joint torques."""
    spec = mujoco.MjSpec.from_file(str(path))
    for body in spec.bodies:
        for g in list(body.geoms):
            spec.delete(g)
    for m in list(spec.meshes):
        spec.delete(m)
    model = spec.compile()
    d = mujoco.mjtDisableBit
    model.opt.disableflags |= int(
        d.mjDSBL_CONTACT | d.mjDSBL_LIMIT | d.mjDSBL_EQUALITY | d.mjDSBL_FRICTIONLOSS | d.mjDSBL_ACTUATION
    )
    return model


def _check_against_c_mujoco(path: Path, out: dict, payload_body: str) -> None:
    model = _c_mujoco_model(path)
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, payload_body)
    model.body_mass[pid] += out["load"]
    t, q, qd, tau = (np.asarray(out[k]) for k in ("t", "q", "qd", "tau"))
    # qdd of the returned trajectory: derivative of the degree n-1 interpolant of qd through the nodes
    tau_s = 2 * t / out["tf"] - 1
    qdd = np.stack(
        [
            np.polynomial.Legendre.fit(tau_s, qd[:, j], len(t) - 1).deriv()(tau_s) * 2 / out["tf"]
            for j in range(qd.shape[1])
        ],
        1,
    )
    data = mujoco.MjData(model)
    acc = []
    for k in range(len(t)):
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q[k], qd[k], tau[k]
        mujoco.mj_forward(model, data)
        acc.append(data.qacc.copy())
    acc = np.asarray(acc)
    np.testing.assert_allclose(acc, qdd, atol=1e-6 * np.abs(qdd).max())
    lo, hi = np.asarray(out["q_bounds"]).T
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    vlo, vhi = np.asarray(out["qd_bounds"]).T
    assert np.all(qd >= vlo - 1e-9) and np.all(qd <= vhi + 1e-9)
    ulo, uhi = np.asarray(out["u_bounds"]).T
    assert np.all(tau >= ulo - 1e-9) and np.all(tau <= uhi + 1e-9)  # servo inputs are the joint torques (gear 1)


@pytest.mark.slow
def test_cli_solves_arm7_and_c_mujoco_agrees():
    res = run_cli("solve", "--mjcf", str(ARM7), "--q0", "key:home", "--qf", "key:ready", "--payload-body", "tool",
                  "--load", "2", "--nodes", "15", "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "converged" and out["max_defect"] <= 1e-8
    assert out["tf"] > 0.4666  # the speed bound of this task: joint 4, 0.6 rad at 2.6 rad/s... joint 1, 0.9 / 2.2
    assert [a["name"] for a in out["actuation"] if a["replaced_by_force_input"]] == [
        f"actuator{i}" for i in range(1, 8)
    ]
    assert out["q_bounds"][3] == [-3.05, -0.07]
    _check_against_c_mujoco(ARM7, out, "tool")


@pytest.mark.slow
def test_cli_solves_servo_arm6_and_c_mujoco_agrees():
    res = run_cli("solve", "--mjcf", str(ARM6), "--q0", "key:home", "--qf", "-0.6,-1.1,1.0,-1.2,-1.0,0.6",
                  "--qd-max", "3.1", "--load", "1.5", "--nodes", "12", "--json")  # fmt: skip
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "converged" and out["max_defect"] <= 1e-8
    assert "frictionloss of ['shoulder_pan'] is dropped" in res.stderr
    _check_against_c_mujoco(ARM6, out, "payload")
