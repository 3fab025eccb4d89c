"""Forward dynamics of an MJCF robot arm in MuJoCo MJX (JAX implementation, float64).

The model is loaded with contact, joint-limit, equality, friction-loss constraints and control clamping
disabled, so qacc = M(q)^-1 (qfrc_actuator + qfrc_passive - qfrc_bias) is a smooth function of (q, qd, u):
joint ranges and control limits belong to the optimal control problem as bounds. Only the smooth stages of
``mjx.forward`` run (no collision, constraint or sensor stages). The payload mass is a traced parameter that
replaces the mass of the body named ``payload`` (no recompilation when it changes).
"""

from __future__ import annotations

from pathlib import Path

import jaxocp._setup  # noqa: F401  (x64, XLA flags, quiet MJX import)
from jaxocp.dynamics.base import Array, Dynamics, Params
from jaxocp.errors import JaxocpInputError

import jax.numpy as jnp
import mujoco
import numpy as np

mjx = jaxocp._setup.mjx
from mujoco.mjx._src import forward as _mjx_forward  # noqa: E402
from mujoco.mjx._src import passive as _mjx_passive  # noqa: E402
from mujoco.mjx._src import smooth as _mjx_smooth  # noqa: E402

QD_MAX_FIELD = "jaxocp_qd_max"
_DISABLED = (
    mujoco.mjtDisableBit.mjDSBL_CONTACT
    | mujoco.mjtDisableBit.mjDSBL_LIMIT
    | mujoco.mjtDisableBit.mjDSBL_EQUALITY
    | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    | mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
)
_SUPPORTED_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def load_mjmodel(path: str | Path) -> mujoco.MjModel:
    """Load and check an MJCF file; constraints and control clamping are switched off.

    Raises:
      JaxocpInputError: missing file, malformed MJCF, no actuators, or joints other than hinge/slide.
    """
    path = Path(path)
    if not path.is_file():
        raise JaxocpInputError(f"MJCF file not found: {path}")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # MuJoCo's XML parser / compiler error
        raise JaxocpInputError(f"malformed MJCF {path}: {str(exc).strip()}") from None
    check_mjmodel(model, str(path))
    model.opt.disableflags |= int(_DISABLED)
    # MJX's tree-sparse L^T D L of M is plain JAX arithmetic; the dense path calls LAPACK (potrf/trsm), whose
    # batched CPU kernels deadlock in jaxlib 0.10 when two of them run at once (seen in the R3M1 100-node
    # Hessian). Same values to 1e-14, same speed on the CPU for these arms.
    model.opt.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    return model


def check_mjmodel(model: mujoco.MjModel, label: str) -> None:
    """Raise :class:`JaxocpInputError` if the model is not a fixed-base arm of hinge/slide joints with actuators."""
    if model.nu == 0:
        raise JaxocpInputError(f"{label}: the model has no actuators; jaxocp needs at least one (<actuator>)")
    if model.njnt == 0:
        raise JaxocpInputError(f"{label}: the model has no joints")
    bad = [i for i in range(model.njnt) if int(model.jnt_type[i]) not in _SUPPORTED_JOINTS]
    if bad:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) or f"#{i}" for i in bad]
        raise JaxocpInputError(f"{label}: joints {names} are not hinge or slide joints (free/ball not supported)")
    if model.nq != model.nv:
        raise JaxocpInputError(f"{label}: nq ({model.nq}) != nv ({model.nv})")


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> tuple[str, ...]:
    return tuple(mujoco.mj_id2name(model, obj, i) or f"{obj.name}{i}" for i in range(count))


def _custom_numeric(model: mujoco.MjModel, name: str, size: int) -> np.ndarray | None:
    idx = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if idx < 0:
        return None
    adr, n = model.numeric_adr[idx], model.numeric_size[idx]
    if n != size:
        raise JaxocpInputError(f"custom numeric {name} must have {size} entries, got {n}")
    return np.array(model.numeric_data[adr : adr + n], dtype=np.float64)


def smooth_forward(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """The smooth stages of ``mjx.forward``: kinematics through qacc_smooth (no collision/constraints/sensors)."""
    d = _mjx_smooth.kinematics(m, d)
    d = _mjx_smooth.com_pos(m, d)
    d = _mjx_smooth.tendon(m, d)
    d = _mjx_smooth.crb(m, d)
    d = _mjx_smooth.tendon_armature(m, d)
    d = _mjx_smooth.factor_m(m, d)
    d = _mjx_smooth.transmission(m, d)
    d = d.tree_replace(
        {
            "_impl.actuator_velocity": d._impl.actuator_moment @ d.qvel,
            "_impl.ten_velocity": d._impl.ten_J @ d.qvel,
        }
    )
    d = _mjx_smooth.com_vel(m, d)
    d = _mjx_passive.passive(m, d)
    d = _mjx_smooth.rne(m, d)
    d = _mjx_smooth.tendon_bias(m, d)
    d = _mjx_forward.fwd_actuation(m, d)
    return _mjx_forward.fwd_acceleration(m, d)


def from_mjcf(path: str | Path, payload_body: str = "payload", name: str | None = None) -> Dynamics:
    """Build the MJX dynamics of an MJCF arm.

    Args:
      path: MJCF file.
      payload_body: name of the body whose mass is ``Params.load_kg`` (kg); if the model has no such body,
        the load must stay 0.
      name: model name (default: the MJCF model name).

    Joint ranges (rad), control ranges and the optional custom numeric ``jaxocp_qd_max`` (rad/s) become the
    default bounds of problems built on this model.
    """
    model = load_mjmodel(path)
    nq = model.nq
    mx = mjx.put_model(model, impl="jax")
    d0 = mjx.make_data(mx)
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, payload_body)

    def model_with(params: Params) -> mjx.Model:
        if pid < 0:
            return mx
        return mx.replace(body_mass=mx.body_mass.at[pid].set(jnp.asarray(params.load_kg, jnp.float64)))

    def data_at(x: Array, u: Array, params: Params) -> mjx.Data:
        m = model_with(params)
        d = d0.replace(qpos=x[:nq], qvel=x[nq:], ctrl=u)
        return smooth_forward(m, d)

    def rhs(x: Array, u: Array, params: Params) -> Array:
        d = data_at(x, u, params)
        return jnp.concatenate([x[nq:], d.qacc_smooth])

    def joint_torque(x: Array, u: Array, params: Params) -> Array:
        return data_at(x, u, params).qfrc_actuator

    q_range = None
    if np.all(model.jnt_limited):
        q_range = np.array(model.jnt_range, dtype=np.float64)
    ctrl_range = None
    if np.all(model.actuator_ctrllimited):
        ctrl_range = np.array(model.actuator_ctrlrange, dtype=np.float64)
    return Dynamics(
        name=name or (model.names[: model.names.index(b"\0")].decode() if model.names else Path(path).stem),
        nq=nq,
        nu=model.nu,
        rhs=rhs,
        joint_torque=joint_torque,
        joint_names=_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        actuator_names=_names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        q_range=q_range,
        qd_max=_custom_numeric(model, QD_MAX_FIELD, nq),
        ctrl_range=ctrl_range,
        has_payload=pid >= 0,
        mjcf_path=Path(path).resolve(),
        kind="mjx",
    )
