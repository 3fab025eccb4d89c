"""Forward dynamics of an MJCF robot arm in MuJoCo MJX (JAX implementation, float64).

The model is loaded (:mod:`jaxocp.dynamics.mjcf_model`) with contact, joint-limit, equality, friction-loss
constraints and control clamping disabled, so qacc = M(q)^-1 (qfrc_actuator + qfrc_passive - qfrc_bias) is a
smooth function of (q, qd, u): joint ranges and control limits belong to the optimal control problem as bounds.
Only the smooth stages of ``mjx.forward`` run (no collision, constraint or sensor stages). The payload mass is a
traced parameter that is added to the mass of the payload body (no recompilation when it changes).
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import jaxocp._setup  # noqa: F401  (x64, XLA flags, quiet MJX import)
from jaxocp.dynamics.base import Array, Dynamics, Params
from jaxocp.dynamics.mjcf_model import (
    QD_MAX_FIELD,
    apply_changes,
    custom_numeric,
    load_arm,
    object_names,
    payload_id,
)
from jaxocp.errors import JaxocpInputError

import jax.numpy as jnp
import mujoco
import numpy as np

mjx = jaxocp._setup.mjx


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


def _version_mismatch(exc: Exception) -> str:
    """Message for an MJX that cannot read this MuJoCo's MjModel (the two are released in step)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        have = f"mujoco {version('mujoco')} with mujoco-mjx {version('mujoco-mjx')}"
    except PackageNotFoundError:
        have = "this mujoco and mujoco-mjx"
    return (
        f"{have} do not fit together ({exc}); install matching releases, "
        f'e.g. pip install "mujoco-mjx=={mujoco.__version__}"'
    )


def from_mjcf(
    path: str | Path,
    payload_body: str | None = None,
    name: str | None = None,
    lock: tuple[str, ...] = (),
    changes: dict | None = None,
) -> Dynamics:
    """Build the MJX dynamics of an MJCF arm (loaded by :func:`jaxocp.dynamics.mjcf_model.load_arm`).

    Args:
      path: MJCF file (mesh and texture files may be missing when every body has an explicit inertial).
      payload_body: body that carries ``Params.load_kg`` (kg) as a point mass at its centre of mass, added to
        its own mass. Default: the body named ``payload`` if there is one, else no payload (the load must be 0).
      name: model name (default: the MJCF model name).
      lock: joints held fixed at their reference position (e.g. a gripper's fingers).
      changes: MjModel entries set after loading, ``{"body_mass[arm3]": 5.0}`` (see :func:`apply_changes`):
        what a parameter study or a finite-difference check re-solves with.

    Joint ranges (rad, m), the actuators' input bounds (ctrlrange, forcerange, actuatorfrcrange; servos become
    force inputs) and the optional custom numeric ``jaxocp_qd_max`` (rad/s) become the default bounds of
    problems built on this model.
    """
    path = Path(path)
    arm = load_arm(path, tuple(lock))
    model = arm.model
    if changes:
        apply_changes(model, changes)
    nq = model.nq
    try:
        mx = mjx.put_model(model, impl="jax")
    except NotImplementedError as exc:
        raise JaxocpInputError(f"{path}: MuJoCo MJX does not support a feature of this model: {exc}") from None
    except AttributeError as exc:  # an MJX older than MuJoCo reads model fields MuJoCo has renamed or removed
        raise RuntimeError(_version_mismatch(exc)) from None
    d0 = mjx.make_data(mx)
    pid = payload_id(model, payload_body, str(path))
    base_mass = float(model.body_mass[pid]) if pid >= 0 else 0.0

    def model_with(params: Params, delta: dict | None = None) -> mjx.Model:
        m = mx
        if delta:  # offsets added to model fields (traced: what sensitivities differentiate)
            m = m.replace(**{k: getattr(m, k) + v for k, v in delta.items()})
        if pid < 0:
            return m
        load = jnp.asarray(params.load_kg, jnp.float64)
        return m.replace(body_mass=m.body_mass.at[pid].add(load))

    def data_at(x: Array, u: Array, params: Params, delta: dict | None = None) -> mjx.Data:
        d = d0.replace(qpos=x[:nq], qvel=x[nq:], ctrl=u)
        return smooth_forward(model_with(params, delta), d)

    def rhs_model(x: Array, u: Array, params: Params, delta: dict | None) -> Array:
        d = data_at(x, u, params, delta)
        return jnp.concatenate([x[nq:], d.qacc_smooth])

    def rhs(x: Array, u: Array, params: Params) -> Array:
        return rhs_model(x, u, params, None)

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
        joint_names=object_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        actuator_names=object_names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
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
        mjcf_degrees=arm.degrees,
        source={"mjcf": str(path.resolve()), "payload_body": payload_body, "lock": list(lock)}
        | ({"changes": {str(k): np.asarray(v).tolist() for k, v in changes.items()}} if changes else {}),
        rhs_model=rhs_model,
        cache_key=model_key(model, pid, base_mass),
    )


def with_changes(dyn: Dynamics, changes: dict) -> Dynamics:
    """The same MJCF model with MjModel entries changed (see :func:`apply_changes`), e.g. a heavier link."""
    if dyn.mjcf_path is None or dyn.rhs_model is None:
        raise JaxocpInputError(f"model {dyn.name} ({dyn.kind}) has no MJCF file whose parameters could change")
    new = from_mjcf(dyn.mjcf_path, payload_body=dyn.payload_body, name=dyn.name, lock=dyn.lock, changes=changes)
    source = {k: v for k, v in dyn.source.items() if k != "changes"} | {"changes": new.source["changes"]}
    return dataclasses.replace(new, source=source)


def model_key(model: mujoco.MjModel, pid: int, base_mass: float) -> str:
    """Content hash of the compiled model (its MJB bytes) and the payload body: what the MJX RHS depends on."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return "mjx-" + hashlib.sha256(buf.tobytes() + f"|{pid}|{base_mass!r}".encode()).hexdigest()[:24]
