"""Forward dynamics of an MJCF robot arm in MuJoCo MJX (JAX implementation, float64).

The model is loaded (:mod:`jaxocp.dynamics.mjcf_model`) with contact, joint-limit, equality, friction-loss
constraints and control clamping disabled, so qacc = M(q)^-1 (qfrc_actuator + qfrc_passive - qfrc_bias) is a
smooth function of (q, qd, u): joint ranges and control limits belong to the optimal control problem as bounds.
Only the smooth stages of ``mjx.forward`` run (no collision, constraint or sensor stages). The payload mass is a
traced parameter that is added to the mass of the payload body (no recompilation when it changes).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import jaxocp._setup  # noqa: F401  (x64, XLA flags, quiet MJX import)
from jaxocp.dynamics.base import Array, Dynamics, Params
from jaxocp.dynamics.mjcf_model import QD_MAX_FIELD, custom_numeric, load_arm, object_name
from jaxocp.errors import JaxocpInputError

import jax.numpy as jnp
import mujoco
import numpy as np

mjx = jaxocp._setup.mjx


def load_mjmodel(path: str | Path, lock: tuple[str, ...] = ()) -> mujoco.MjModel:
    """The MjModel jaxocp plans on (servos replaced, constraints and clamps off; see :func:`load_arm`)."""
    return load_arm(path, lock).model


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> tuple[str, ...]:
    return tuple(object_name(model, obj, i) for i in range(count))


def payload_id(model: mujoco.MjModel, payload_body: str | None, label: str) -> int:
    """Body id that carries the load (-1: none). An explicitly named body must exist."""
    name = payload_body or "payload"
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if pid < 0 and payload_body is not None:
        bodies = list(_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)[1:])
        raise JaxocpInputError(f"{label}: payload_body {payload_body!r} is not a body of the model; bodies: {bodies}")
    return pid


def set_payload(model: mujoco.MjModel, pid: int, load_kg: float, base_mass_kg: float) -> None:
    """Put the load (kg) on body ``pid`` of a C MjModel: a point mass at the body's centre of mass."""
    if pid >= 0:
        model.body_mass[pid] = base_mass_kg + load_kg


def smooth_forward(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """The smooth stages of ``mjx.forward`` through MJX's public API: kinematics through qacc_smooth (no
    collision, constraint or sensor stages; it compiles about 3x faster than ``mjx.forward``)."""
    d = mjx.kinematics(m, d)
    d = mjx.com_pos(m, d)
    d = mjx.tendon(m, d)
    d = mjx.crb(m, d)
    d = mjx.tendon_armature(m, d)
    d = mjx.factor_m(m, d)
    d = mjx.transmission(m, d)
    d = mjx.fwd_velocity(m, d)  # actuator/tendon velocities, com_vel, passive forces, rne, tendon bias
    d = mjx.fwd_actuation(m, d)
    return mjx.fwd_acceleration(m, d)


def from_mjcf(
    path: str | Path, payload_body: str | None = None, name: str | None = None, lock: tuple[str, ...] = ()
) -> Dynamics:
    """Build the MJX dynamics of an MJCF arm (loaded by :func:`jaxocp.dynamics.mjcf_model.load_arm`).

    Args:
      path: MJCF file (mesh and texture files may be missing when every body has an explicit inertial).
      payload_body: body that carries ``Params.load_kg`` (kg) as a point mass at its centre of mass, added to
        its own mass. Default: the body named ``payload`` if there is one, else no payload (the load must be 0).
      name: model name (default: the MJCF model name).
      lock: joints held fixed at their reference position (e.g. a gripper's fingers).

    Joint ranges (rad, m), the actuators' input bounds (ctrlrange, forcerange, actuatorfrcrange; servos become
    force inputs) and the optional custom numeric ``jaxocp_qd_max`` (rad/s) become the default bounds of
    problems built on this model.
    """
    path = Path(path)
    arm = load_arm(path, tuple(lock))
    model = arm.model
    nq = model.nq
    try:
        mx = mjx.put_model(model, impl="jax")
    except NotImplementedError as exc:
        raise JaxocpInputError(f"{path}: MuJoCo MJX does not support a feature of this model: {exc}") from None
    d0 = mjx.make_data(mx)
    pid = payload_id(model, payload_body, str(path))
    base_mass = float(model.body_mass[pid]) if pid >= 0 else 0.0

    def model_with(params: Params) -> mjx.Model:
        if pid < 0:
            return mx
        mass = jnp.asarray(params.load_kg, jnp.float64) + base_mass
        return mx.replace(body_mass=mx.body_mass.at[pid].set(mass))

    def data_at(x: Array, u: Array, params: Params) -> mjx.Data:
        m = model_with(params)
        d = d0.replace(qpos=x[:nq], qvel=x[nq:], ctrl=u)
        return smooth_forward(m, d)

    def rhs(x: Array, u: Array, params: Params) -> Array:
        d = data_at(x, u, params)
        return jnp.concatenate([x[nq:], d.qacc_smooth])

    def joint_torque(x: Array, u: Array, params: Params) -> Array:
        return data_at(x, u, params).qfrc_actuator

    q_range = np.array(model.jnt_range, dtype=np.float64)
    q_range[~model.jnt_limited.astype(bool)] = np.nan
    return Dynamics(
        name=name or (model.names[: model.names.index(b"\0")].decode() if model.names else path.stem),
        nq=nq,
        nu=model.nu,
        rhs=rhs,
        joint_torque=joint_torque,
        joint_names=_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        actuator_names=_names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        q_range=q_range,
        qd_max=custom_numeric(model, QD_MAX_FIELD, nq),
        ctrl_range=arm.ctrl_bounds,
        has_payload=pid >= 0,
        mjcf_path=path.resolve(),
        kind="mjx",
        payload_body=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, pid) if pid >= 0 else None,
        actuators=arm.actuators,
        keyframes=arm.keyframes,
        lock=tuple(lock),
        notes=arm.notes,
        removed_assets=arm.removed_assets,
        source={"mjcf": str(path.resolve()), "payload_body": payload_body, "lock": list(lock)},
        cache_key=model_key(model, pid, base_mass),
    )


def model_key(model: mujoco.MjModel, pid: int, base_mass: float) -> str:
    """Content hash of the compiled model (its MJB bytes) and the payload body: what the MJX RHS depends on."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return "mjx-" + hashlib.sha256(buf.tobytes() + f"|{pid}|{base_mass!r}".encode()).hexdigest()[:24]
