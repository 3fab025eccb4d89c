"""Load an MJCF arm as users write them (Menagerie conventions) into the MjModel that jaxocp plans on.

Steps, each a small function over a ``mujoco.MjSpec`` or the compiled ``MjModel``:

1. :func:`parse` reads the file (``<include>`` and relative paths resolve against its folder). A URDF file goes
   through MuJoCo's own URDF compiler (visual meshes it cannot resolve, e.g. ``package://`` paths, are dropped;
   the fixed base merges into the world); :func:`add_urdf_drives` then gives every moving joint a motor (gear
   1, ctrl = joint torque in N m, bounded by the URDF's ``<limit effort>``) and records its ``<limit
   velocity>`` as the joints' speed limits, which MuJoCo does not keep.
2. :func:`lock_joints` welds joints the user holds fixed (at their reference position).
3. :func:`strip_assets` drops mesh, height-field and texture files the dynamics never need; an inertia that
   would come from a missing mesh is an error naming the file and the body.
4. :func:`analyse_actuators` reads what each actuator is; :func:`apply_actuation` turns servos (a bias:
   ``position``, ``velocity``, ``intvelocity``, ``general`` with ``biastype``) into direct force inputs and
   moves every force limit into the control bounds, so that the planned controls never rely on MuJoCo's clamps.
5. :func:`check_model` rejects what the smooth MJX right-hand side cannot represent.

Units: control bounds in the actuator's ctrl units (V, A, or N m for a replaced servo); positions in rad (m
for slide joints).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

from jaxocp.errors import JaxocpInputError

import mujoco
import numpy as np

QD_MAX_FIELD = "jaxocp_qd_max"
DISABLED = (
    mujoco.mjtDisableBit.mjDSBL_CONTACT
    | mujoco.mjtDisableBit.mjDSBL_LIMIT
    | mujoco.mjtDisableBit.mjDSBL_EQUALITY
    | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    | mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
)
_SUPPORTED_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_TRN = mujoco.mjtTrn
_NONE = int(mujoco.mjtBias.mjBIAS_NONE)


@dataclass(frozen=True)
class ActuatorInfo:
    """How one actuator becomes a control input of the NLP.

    Attributes:
      name: actuator name.
      kind: "motor" (force = gain * ctrl, no bias) or the servo it was ("position", "velocity", "intvelocity",
        "general servo").
      replaced: True for servos: u is then the transmission's force (joint torque in N m, N for a slide joint,
        tendon force), gear 1, no gain or bias.
      target: "joint NAME" or "tendon NAME".
      u_bounds: (lower, upper) of u in its units.
      bound_source: which MJCF attributes the bounds come from.
    """

    name: str
    kind: str
    replaced: bool
    target: str
    u_bounds: tuple[float, float]
    bound_source: str

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "replaced_by_force_input": self.replaced,
            "target": self.target,
            "u_bounds": list(self.u_bounds),
            "bound_source": self.bound_source,
        }


@dataclass(frozen=True)
class ArmModel:
    """A compiled arm ready for MJX, with what the loading changed.

    Attributes:
      model: the MjModel (servos replaced, force limits off, constraints and control clamping disabled).
      actuators: one :class:`ActuatorInfo` per actuator, in model order; ``None`` bounds entries are NaN.
      keyframes: name -> qpos (nq,) of the model's keyframes (rad, m).
      removed_assets: asset files that were not loaded (meshes, textures, height fields).
      notes: warnings issued while loading (also emitted through :mod:`warnings`).
      locked: joints welded at their reference position.
      degrees: whether the file gives angles in degrees (MuJoCo's default without ``<compiler angle="radian"/>``);
        the model holds radians either way.
    """

    model: mujoco.MjModel
    actuators: tuple[ActuatorInfo, ...]
    keyframes: dict[str, np.ndarray] = field(default_factory=dict)
    removed_assets: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    locked: tuple[str, ...] = ()
    degrees: bool = False

    @property
    def ctrl_bounds(self) -> np.ndarray:
        """(nu, 2) control bounds; NaN where the MJCF gives none."""
        return np.array([a.u_bounds for a in self.actuators], dtype=np.float64).reshape(-1, 2)


def is_urdf(path: str | Path) -> bool:
    return Path(path).suffix.lower() == ".urdf"


def parse(path: str | Path) -> mujoco.MjSpec:
    """Parse an MJCF (or URDF) file without loading its asset files (meshes are read only at compile time)."""
    path = Path(path)
    kind = "URDF" if is_urdf(path) else "MJCF"
    if not path.is_file():
        raise JaxocpInputError(f"{kind} file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # MuJoCo's XML parser error
        detail = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        raise JaxocpInputError(f"malformed {kind} {path}: {detail}") from None
    if is_urdf(path):
        add_urdf_drives(spec, path)
    return spec


URDF_MOVING = ("revolute", "continuous", "prismatic")


def add_urdf_drives(spec: mujoco.MjSpec, path: Path) -> None:
    """A motor per moving URDF joint (ctrl = joint force in N m or N, within ``<limit effort>``) and the joints'
    ``<limit velocity>`` as :data:`QD_MAX_FIELD` (when every joint gives one). Read from the URDF's XML, since
    MuJoCo's URDF compiler creates no actuators and drops the velocity limits."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise JaxocpInputError(f"malformed URDF {path}: {exc}") from None
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type") in URDF_MOVING}
    speeds = []
    for joint in spec.joints:
        urdf = joints.get(joint.name)
        if urdf is None:
            continue
        limit = urdf.find("limit")
        effort = float(limit.get("effort", 0)) if limit is not None else 0.0
        if not effort > 0:
            raise JaxocpInputError(
                f"URDF {path}: joint {joint.name!r} has no <limit effort> > 0; jaxocp plans its torque within it"
            )
        act = spec.add_actuator(name=f"{joint.name}_effort", target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gear[0] = 1.0
        act.ctrlrange = [-effort, effort]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        speeds.append(float(limit.get("velocity", 0)))
    if speeds and all(v > 0 for v in speeds):
        spec.add_numeric(name=QD_MAX_FIELD, data=speeds, size=len(speeds))


def lock_joints(spec: mujoco.MjSpec, names: tuple[str, ...], label: str, model: mujoco.MjModel) -> None:
    """Weld the named joints (their bodies stay at the joint's reference position) and drop what drives or
    couples only them: actuators, fixed tendons and equality constraints. ``model`` is the spec compiled before."""
    if not names:
        return
    joints = {j.name: j for j in spec.joints}
    missing = [n for n in names if n not in joints]
    if missing:
        raise JaxocpInputError(
            f"{label}: lock names unknown joints {missing}; joints: {sorted(k for k in joints if k)}"
        )
    locked = set(names)
    dropped_tendons = set()
    for t in range(model.ntendon):
        adr, num = model.tendon_adr[t], model.tendon_num[t]
        members = {
            object_name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.wrap_objid[w]))
            for w in range(adr, adr + num)
            if int(model.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT)
        }
        if members & locked:
            tname = object_name(model, mujoco.mjtObj.mjOBJ_TENDON, t)
            if members - locked:
                raise JaxocpInputError(
                    f"{label}: tendon {tname!r} couples locked joints {sorted(members & locked)} with free ones "
                    f"{sorted(members - locked)}; lock all of them or none"
                )
            dropped_tendons.add(tname)
    for act in list(spec.actuators):
        if (act.trntype == _TRN.mjTRN_JOINT and act.target in locked) or (
            act.trntype == _TRN.mjTRN_TENDON and act.target in dropped_tendons
        ):
            spec.delete(act)
    for tendon in list(spec.tendons):
        if tendon.name in dropped_tendons:
            spec.delete(tendon)
    for eq in list(spec.equalities):
        if eq.name1 in locked or eq.name2 in locked:
            spec.delete(eq)
    for j in names:
        spec.delete(joints[j])


def _mesh_files(spec: mujoco.MjSpec) -> dict[str, str]:
    return {m.name: m.file for m in spec.meshes}


def strip_assets(spec: mujoco.MjSpec, folder: Path, label: str) -> tuple[str, ...]:
    """Remove mesh and height-field geoms, meshes, height fields, textures and skins unless a body's inertia
    needs a mesh; returns the files left out. Raises when an inertia would come from a mesh file that is missing.
    """
    meshdir = folder / (spec.compiler.meshdir or spec.meshdir or "")
    files = _mesh_files(spec)
    from_geom = spec.compiler.inertiafromgeom
    always = from_geom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE
    needed: set[str] = set()
    for body in spec.bodies[1:]:  # [0] is the world body: its geoms carry no inertia
        uses_geoms = always or not body.explicitinertial
        if not uses_geoms:
            continue
        for g in body.geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_MESH and (g.mass > 0 or g.density > 0):
                fname = files.get(g.meshname, "")
                if not (meshdir / fname).is_file():
                    why = "compiler inertiafromgeom=true" if always else "it has no <inertial>"
                    raise JaxocpInputError(
                        f"{label}: the inertia of body {body.name!r} comes from mesh {g.meshname!r} ({why}), but "
                        f"its file {meshdir / fname} is missing; add an <inertial> to the body or restore the file"
                    )
                needed.add(g.meshname)
    removed = []
    for body in spec.bodies:
        for g in list(body.geoms):
            if g.type == mujoco.mjtGeom.mjGEOM_HFIELD or (
                g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname not in needed
            ):
                spec.delete(g)
    for m in list(spec.meshes):
        if m.name not in needed:
            if m.file:
                removed.append(m.file)
            spec.delete(m)
    for h in list(spec.hfields):
        if h.file:
            removed.append(h.file)
        spec.delete(h)
    for s in list(spec.skins):
        spec.delete(s)
    for mat in spec.materials:
        mat.textures = [""] * len(mat.textures)
    for t in list(spec.textures):
        if t.file:
            removed.append(t.file)
        spec.delete(t)
    for sensor in list(spec.sensors):  # sensors may name removed geoms; the planner reads none
        spec.delete(sensor)
    for pair in list(spec.pairs):
        spec.delete(pair)
    return tuple(removed)


def compile_spec(spec: mujoco.MjSpec, label: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise JaxocpInputError(f"{label}: MuJoCo cannot compile the model: {str(exc).strip()}") from None


def object_name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    """The name of object ``i`` of a kind, or "joint #3" style for unnamed ones."""
    return mujoco.mj_id2name(model, obj, i) or f"{obj.name.removeprefix('mjOBJ_').lower()} #{i}"


def _servo_kind(model: mujoco.MjModel, i: int) -> str:
    if int(model.actuator_biastype[i]) == _NONE:
        return "motor"
    kp, b = model.actuator_gainprm[i, 0], model.actuator_biasprm[i, :3]
    if int(model.actuator_dyntype[i]) == int(mujoco.mjtDyn.mjDYN_INTEGRATOR):
        return "intvelocity"
    if b[0] == 0 and np.isclose(b[1], -kp) and kp != 0:
        return "position"
    if b[0] == 0 and b[1] == 0 and np.isclose(b[2], -kp) and kp != 0:
        return "velocity"
    return "general servo"


def _interval(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([max(a[0], b[0]), min(a[1], b[1])])


def analyse_actuators(model: mujoco.MjModel, label: str) -> tuple[ActuatorInfo, ...]:
    """Classify every actuator and derive the bounds of its NLP input (see :class:`ActuatorInfo`)."""
    out = []
    njnt_act = np.zeros(model.njnt, int)
    for i in range(model.nu):
        if int(model.actuator_trntype[i]) in (int(_TRN.mjTRN_JOINT), int(_TRN.mjTRN_JOINTINPARENT)):
            njnt_act[model.actuator_trnid[i, 0]] += 1
    for i in range(model.nu):
        name = object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
        trn = int(model.actuator_trntype[i])
        tid = int(model.actuator_trnid[i, 0])
        if trn in (int(_TRN.mjTRN_JOINT), int(_TRN.mjTRN_JOINTINPARENT)):
            target = f"joint {object_name(model, mujoco.mjtObj.mjOBJ_JOINT, tid)}"
        elif trn == int(_TRN.mjTRN_TENDON):
            target = f"tendon {object_name(model, mujoco.mjtObj.mjOBJ_TENDON, tid)}"
        else:
            kind = {
                int(_TRN.mjTRN_SITE): "site",
                int(_TRN.mjTRN_BODY): "body",
                int(_TRN.mjTRN_SLIDERCRANK): "slider-crank",
            }
            raise JaxocpInputError(
                f"{label}: actuator {name!r} has a {kind.get(trn, str(trn))} transmission; jaxocp supports joint "
                "and tendon transmissions (joint=... or tendon=...)"
            )
        kind = _servo_kind(model, i)
        replaced = kind != "motor"
        gear = float(model.actuator_gear[i, 0])
        if not replaced:
            if int(model.actuator_dyntype[i]) != int(mujoco.mjtDyn.mjDYN_NONE):
                raise JaxocpInputError(
                    f"{label}: actuator {name!r} has activation dynamics (dyntype); jaxocp needs force = gain * ctrl "
                    "(dyntype='none')"
                )
            if int(model.actuator_gaintype[i]) != int(mujoco.mjtGain.mjGAIN_FIXED) or model.actuator_gainprm[i, 0] == 0:
                raise JaxocpInputError(
                    f"{label}: actuator {name!r} needs a fixed, nonzero gain (gaintype='fixed', gainprm[0] != 0)"
                )
        gain = 1.0 if replaced else float(model.actuator_gainprm[i, 0])
        scale = gear if replaced else 1.0  # a replaced servo's input is the transmission force: gear * force
        bounds = np.array([-np.inf, np.inf])
        sources = []
        if not replaced and model.actuator_ctrllimited[i]:
            bounds = _interval(bounds, model.actuator_ctrlrange[i])
            sources.append("ctrlrange")
        if model.actuator_forcelimited[i]:
            f = np.sort(model.actuator_forcerange[i] * (scale if replaced else 1.0 / gain))
            bounds = _interval(bounds, f)
            sources.append("forcerange")
        if target.startswith("joint") and model.jnt_actfrclimited[tid]:
            if njnt_act[tid] > 1:
                raise JaxocpInputError(
                    f"{label}: joint {target[6:]!r} has actuatorfrcrange and {njnt_act[tid]} actuators; jaxocp "
                    "bounds each actuator's input separately: move the limit to the actuators' forcerange"
                )
            f = np.sort(model.jnt_actfrcrange[tid] / (1.0 if replaced else gear * gain))
            bounds = _interval(bounds, f)
            sources.append(f"actuatorfrcrange of {target}")
        if replaced and not sources:
            raise JaxocpInputError(
                f"{label}: actuator {name!r} is a {kind} servo without force limits; jaxocp plans with direct "
                f"torque inputs and needs their bounds: add forcerange='lo hi' (N m) to the actuator or "
                f"actuatorfrcrange='lo hi' to its {target}"
            )
        if sources and not bounds[0] < bounds[1]:
            raise JaxocpInputError(
                f"{label}: actuator {name!r} has an empty input range {bounds.tolist()} from {' and '.join(sources)}"
            )
        if not sources:
            bounds = np.array([np.nan, np.nan])
        out.append(
            ActuatorInfo(name, kind, replaced, target, (float(bounds[0]), float(bounds[1])), " and ".join(sources))
        )
    return tuple(out)


def apply_actuation(model: mujoco.MjModel, actuators: tuple[ActuatorInfo, ...]) -> None:
    """Make servos direct force inputs (gain 1, gear 1, no bias) and switch every force clamp off in place:
    the NLP bounds the inputs instead, so the dynamics stay smooth."""
    for i, info in enumerate(actuators):
        if info.replaced:
            model.actuator_gaintype[i] = int(mujoco.mjtGain.mjGAIN_FIXED)
            model.actuator_gainprm[i] = 0.0
            model.actuator_gainprm[i, 0] = 1.0
            model.actuator_biastype[i] = _NONE
            model.actuator_biasprm[i] = 0.0
            model.actuator_gear[i] = 0.0
            model.actuator_gear[i, 0] = 1.0
        model.actuator_forcelimited[i] = 0
        model.actuator_ctrllimited[i] = 0
    model.jnt_actfrclimited[:] = 0


def _spec_drop_dynamics(spec: mujoco.MjSpec, model: mujoco.MjModel, actuators: tuple[ActuatorInfo, ...]) -> bool:
    """Servos with activation states (intvelocity) lose them before compiling (the input is a force)."""
    changed = False
    for i, info in enumerate(actuators):
        if info.replaced and int(model.actuator_dyntype[i]) != int(mujoco.mjtDyn.mjDYN_NONE):
            act = spec.actuators[i]
            act.dyntype = mujoco.mjtDyn.mjDYN_NONE
            act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.actdim = 0
            changed = True
    return changed


def check_model(model: mujoco.MjModel, label: str) -> list[str]:
    """Raise for what the smooth MJX RHS cannot represent; return notes for what is dropped (frictionloss)."""
    if model.nu == 0:
        raise JaxocpInputError(f"{label}: the model has no actuators; jaxocp needs at least one (<actuator>)")
    if model.njnt == 0:
        raise JaxocpInputError(f"{label}: the model has no joints")
    bad = [i for i in range(model.njnt) if int(model.jnt_type[i]) not in _SUPPORTED_JOINTS]
    if bad:
        names = [object_name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in bad]
        kinds = [mujoco.mjtJoint(int(model.jnt_type[i])).name.removeprefix("mjJNT_").lower() for i in bad]
        raise JaxocpInputError(
            f"{label}: joints {names} are {kinds} joints; jaxocp plans fixed-base arms of hinge and slide joints "
            "(a free or ball joint: weld the base, e.g. remove <freejoint>)"
        )
    if model.nq != model.nv:
        raise JaxocpInputError(f"{label}: nq ({model.nq}) != nv ({model.nv})")
    if model.neq:
        names = [object_name(model, mujoco.mjtObj.mjOBJ_EQUALITY, i) for i in range(model.neq)]
        raise JaxocpInputError(
            f"{label}: equality constraints {names} couple joints, which jaxocp does not model; hold the joints "
            "they involve fixed with lock=[...] (CLI: --lock j1,j2) or remove the <equality> elements"
        )
    unsupported = {
        "actuator damping": getattr(model, "actuator_damping", np.zeros(1)),
        "actuator armature": getattr(model, "actuator_armature", np.zeros(1)),
        "actuator delay": getattr(model, "actuator_delay", np.zeros(1)),
        "joint springyield": getattr(model, "jnt_springyield", np.zeros(1)),
        "polynomial dof damping": getattr(model, "dof_dampingpoly", np.zeros(1)),
        "polynomial joint stiffness": getattr(model, "jnt_stiffnesspoly", np.zeros(1)),
    }
    for what, arr in unsupported.items():
        if np.any(np.asarray(arr) != 0):
            raise JaxocpInputError(f"{label}: {what} is set, which MuJoCo MJX does not implement; remove it")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    moment = np.zeros((model.nu, model.nv))  # actuator_moment is stored sparse (MuJoCo >= 3.2)
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    moved = (moment != 0).any(axis=0)
    idle = [object_name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[d])) for d in np.nonzero(~moved)[0]]
    if idle:
        raise JaxocpInputError(
            f"{label}: joints {idle} have no actuator, so no trajectory can move them at will; add actuators or "
            "hold them fixed with lock=[...] (CLI: --lock)"
        )
    notes = []
    joint = mujoco.mjtObj.mjOBJ_JOINT
    friction = [object_name(model, joint, int(model.dof_jntid[d])) for d in np.nonzero(model.dof_frictionloss)[0]]
    if friction or np.any(model.tendon_frictionloss != 0):
        notes.append(
            f"frictionloss of {friction or 'tendons'} is dropped: dry friction is not smooth, so the planned "
            "torques do not include it (add it as feed-forward or leave margin in the torque limits)"
        )
    return notes


def load_arm(path: str | Path, lock: tuple[str, ...] = ()) -> ArmModel:
    """Load an MJCF arm for planning (see the module docstring). Raises :class:`JaxocpInputError`."""
    path = Path(path)
    label = str(path)
    spec = parse(path)
    removed = strip_assets(spec, path.parent, label)
    model = compile_spec(spec, label)
    keys = _keyframes(model)
    if lock:
        lock_joints(spec, tuple(lock), label, model)
        for k in list(spec.keys):  # their qpos still lists the locked joints
            spec.delete(k)
        model = compile_spec(spec, label)
        keys = {k: _select_joints(v, keys["__joints__"], model) for k, v in keys.items() if k != "__joints__"}
    else:
        del keys["__joints__"]
    actuators = analyse_actuators(model, label)
    if _spec_drop_dynamics(spec, model, actuators):
        model = compile_spec(spec, label)
    apply_actuation(model, actuators)
    notes = check_model(model, label)
    for note in notes:
        warnings.warn(f"{label}: {note}", stacklevel=2)
    model.opt.disableflags |= int(DISABLED)
    # the planner integrates nothing with the model's integrator; MJX lacks "implicit" (Menagerie's Panda uses
    # it), and the open-loop checks use RK4
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    # MJX's tree-sparse L^T D L of M is plain JAX arithmetic; the dense path calls LAPACK (potrf/trsm), whose
    # batched CPU kernels deadlock in jaxlib 0.10 when two of them run at once (seen in the R3M1 100-node
    # Hessian). Same values to 1e-14, same speed on the CPU for these arms.
    model.opt.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    return ArmModel(model, actuators, keys, removed, tuple(notes), tuple(lock), bool(spec.compiler.degree))


def _keyframes(model: mujoco.MjModel) -> dict:
    """name -> qpos of each keyframe, plus "__joints__": joint name -> qpos address (to re-map after locking)."""
    keys = {object_name(model, mujoco.mjtObj.mjOBJ_KEY, i): model.key_qpos[i].copy() for i in range(model.nkey)}
    keys["__joints__"] = {
        object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j): int(model.jnt_qposadr[j]) for j in range(model.njnt)
    }
    return keys


def _select_joints(qpos: np.ndarray, adr: dict[str, int], model: mujoco.MjModel) -> np.ndarray:
    return np.array([qpos[adr[object_name(model, mujoco.mjtObj.mjOBJ_JOINT, j)]] for j in range(model.njnt)])


def custom_numeric(model: mujoco.MjModel, name: str, size: int) -> np.ndarray | None:
    """The custom ``<numeric name=...>`` data as an array of ``size`` entries, or None if absent."""
    idx = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if idx < 0:
        return None
    adr, n = model.numeric_adr[idx], model.numeric_size[idx]
    if n != size:
        raise JaxocpInputError(f"custom numeric {name} must have {size} entries (one per joint), got {n}")
    return np.array(model.numeric_data[adr : adr + n], dtype=np.float64)


def load_mjmodel(path: str | Path, lock: tuple[str, ...] = ()) -> mujoco.MjModel:
    """The MjModel jaxocp plans on (servos replaced, constraints and clamps off; see :func:`load_arm`)."""
    return load_arm(path, lock).model


def object_names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> tuple[str, ...]:
    return tuple(object_name(model, obj, i) for i in range(count))


def payload_id(model: mujoco.MjModel, payload_body: str | None, label: str) -> int:
    """Body id that carries the load (-1: none). An explicitly named body must exist."""
    name = payload_body or "payload"
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if pid < 0 and payload_body is not None:
        bodies = list(object_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)[1:])
        raise JaxocpInputError(f"{label}: payload_body {payload_body!r} is not a body of the model; bodies: {bodies}")
    return pid


def set_payload(model: mujoco.MjModel, pid: int, load_kg: float, base_mass_kg: float) -> None:
    """Put the load (kg) on body ``pid`` of a C MjModel: a point mass at the body's centre of mass."""
    if pid >= 0:
        model.body_mass[pid] = base_mass_kg + load_kg


_OBJECT_OF_PREFIX = {
    "body_": mujoco.mjtObj.mjOBJ_BODY,
    "actuator_": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "jnt_": mujoco.mjtObj.mjOBJ_JOINT,
    "dof_": mujoco.mjtObj.mjOBJ_JOINT,
    "geom_": mujoco.mjtObj.mjOBJ_GEOM,
    "tendon_": mujoco.mjtObj.mjOBJ_TENDON,
}


def model_parameter(model: mujoco.MjModel, text: str) -> tuple[str, int | None]:
    """Parse ``"FIELD"`` or ``"FIELD[NAME]"`` (``NAME`` an object name or an integer index) into the MjModel
    field and row: e.g. ``"body_mass[arm3]"``, ``"actuator_gear[u2]"``, ``"dof_armature[q1]"`` (a joint's dof).
    Raises :class:`JaxocpInputError` naming the allowed fields or names."""
    field, _, rest = text.partition("[")
    value = getattr(model, field, None) if field and not field.startswith("_") else None
    if not isinstance(value, np.ndarray) or value.dtype != np.float64 or value.size == 0:
        prefixes = ", ".join(sorted(_OBJECT_OF_PREFIX))
        raise JaxocpInputError(
            f"{text!r}: {field!r} is not a float field of the MuJoCo model (examples: body_mass, body_inertia, "
            f"actuator_gear, dof_armature, dof_damping; fields start with {prefixes})"
        )
    if not rest:
        return field, None
    if not rest.endswith("]"):
        raise JaxocpInputError(f"{text!r}: write FIELD[NAME] (e.g. body_mass[link3])")
    key = rest[:-1].strip()
    rows = value.shape[0]
    obj = next((o for pre, o in _OBJECT_OF_PREFIX.items() if field.startswith(pre)), None)
    if key.lstrip("-").isdigit():
        row = int(key)
    elif obj is None:
        raise JaxocpInputError(f"{text!r}: rows of {field} have no names; give an index 0..{rows - 1}")
    else:
        row = mujoco.mj_name2id(model, obj, key)
        if row >= 0 and field.startswith("dof_"):
            row = int(model.jnt_dofadr[row])
        if row < 0:
            names = [object_name(model, obj, i) for i in range(_object_count(model, obj))]
            raise JaxocpInputError(f"{text!r}: no {obj.name.removeprefix('mjOBJ_').lower()} named {key!r}; {names}")
    if not 0 <= row < rows:
        raise JaxocpInputError(f"{text!r}: index {row} is outside 0..{rows - 1} of {field}")
    return field, row


def _object_count(model: mujoco.MjModel, obj: mujoco.mjtObj) -> int:
    return {
        mujoco.mjtObj.mjOBJ_BODY: model.nbody,
        mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
        mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
        mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
        mujoco.mjtObj.mjOBJ_TENDON: model.ntendon,
    }[obj]


def apply_changes(model: mujoco.MjModel, changes: dict) -> None:
    """Set MjModel entries in place: ``{"body_mass[arm3]": 5.0, "actuator_gear[u2]": 250.0}`` (a scalar for a
    multi-column row sets its first column, as MJCF's gear="250" does)."""
    for text, value in changes.items():
        field, row = model_parameter(model, str(text))
        target = getattr(model, field)
        value = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(value)):
            raise JaxocpInputError(f"changes[{text!r}] must be finite, got {value.tolist()}")
        if row is None:
            target[...] = value
        elif value.ndim == 0 and target.ndim == 2:
            target[row, 0] = value
        else:
            target[row] = value
