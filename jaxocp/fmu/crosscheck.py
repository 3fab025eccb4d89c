"""Evaluate any FMI 2.0 Model Exchange FMU with fmpy and compare it with jaxocp's MJX dynamics.

Which FMU variables are the joint positions, velocities, inputs and payload is resolved per FMU
(:func:`resolve_mapping`): jaxocp's own names (q{i}, qd{i}, u{i}, load_kg, as :mod:`jaxocp.fmu.builder` writes
them), else the FMI 2.0 model structure (states from ``ModelStructure/Derivatives``, inputs by causality), or
templates the user gives (:class:`VariableMap`, ``--map`` on the CLI). The report states the mapping used.
"""

from __future__ import annotations

import ctypes
import zipfile
from dataclasses import dataclass
from pathlib import Path

from jaxocp.dynamics.base import Dynamics
from jaxocp.errors import JaxocpInputError
from jaxocp.trajectory import sample_states

import numpy as np


@dataclass(frozen=True)
class VariableMap:
    """How FMU variable names map onto (q, qd, u, load); ``{i}`` is the 1-based joint index.

    ``load`` may be None for an FMU without a payload parameter. Without a map, :func:`resolve_mapping` tries
    these defaults and otherwise infers the variables from the FMU's model structure.
    """

    q: str = "q{i}"
    qd: str = "qd{i}"
    u: str = "u{i}"
    load: str | None = "load_kg"

    @classmethod
    def parse(cls, text: str) -> VariableMap:
        """``"q=axis[{i}].q,qd=axis[{i}].w,u=voltage[{i}],load=loadMass"`` (``load=none``: no payload).

        Keys left out keep their defaults; q, qd and u templates must contain ``{i}``.
        """
        fields: dict[str, str | None] = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            key, sep, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not sep or key not in ("q", "qd", "u", "load") or not value:
                raise JaxocpInputError(
                    f"--map item {item!r}: expected KEY=TEMPLATE with KEY one of q, qd, u, load "
                    "(e.g. q=axis[{i}].q,qd=axis[{i}].w,u=voltage[{i}],load=loadMass)"
                )
            if key != "load" and "{i}" not in value:
                raise JaxocpInputError(f"--map {key}={value!r}: the template must contain {{i}} (joint 1..n)")
            fields[key] = None if key == "load" and value.lower() == "none" else value
        return cls(**fields)


@dataclass(frozen=True)
class FMUMapping:
    """The FMU variables used for each joint, resolved against one FMU.

    Attributes:
      q, qd, u: variable names per joint (rad, rad/s, control units); load: payload parameter (kg) or None.
      q_state, qd_state: indices of q and qd in the FMU's continuous-state vector (the order of
        ``ModelStructure/Derivatives``).
      how: "names" (the templates matched), "inferred" (from the model structure), or "--map".
      notes: how ambiguous choices were made.
    """

    q: tuple[str, ...]
    qd: tuple[str, ...]
    u: tuple[str, ...]
    load: str | None
    q_state: tuple[int, ...]
    qd_state: tuple[int, ...]
    how: str
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {
            "how": self.how,
            "q": list(self.q),
            "qd": list(self.qd),
            "u": list(self.u),
            "load": self.load,
            "notes": list(self.notes),
        }


_LOAD_WORDS = ("load", "payload", "mass")
_UNITS = {"q": ("rad", "m"), "qd": ("rad/s", "m/s"), "load": ("kg",)}


def _unit(v) -> str | None:
    unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit", None)
    return unit or None


def _check_units(path, role: str, variables, allowed) -> None:
    for v in variables:
        unit = _unit(v)
        if unit is not None and allowed and unit not in allowed:
            raise JaxocpInputError(
                f"{path}: {role} variable {v.name!r} is in {unit!r}; jaxocp's model uses {' or '.join(allowed)}, "
                "so the values cannot be compared (export the FMU in SI units)"
            )


def resolve_mapping(
    md, nq: int, variables: VariableMap | None = None, control_unit: str | None = None, path: str = "FMU"
) -> FMUMapping:
    """Which FMU variables are q, qd, u and the payload, for a model with ``nq`` joints and ``nq`` controls.

    With ``variables``, their templates must match (an error names the missing ones). Without, jaxocp's
    default names are tried, then the FMI 2.0 model structure decides: the continuous states are the
    ``derivative`` targets listed in ``ModelStructure/Derivatives`` (in that order); a state whose derivative
    is another state (an alias, as Modelica tools export der(q) = w) is a position and that state its velocity,
    otherwise the first nq states are the positions and the next nq the velocities; the inputs are the Real
    variables with ``causality="input"`` in order; the payload is the one Real parameter whose name contains
    load, payload or mass (none: no payload). Sizes and declared units must match the model.
    """
    by_name = {v.name: v for v in md.modelVariables}
    states = [d.variable.derivative for d in (md.derivatives or [])]
    if any(s is None for s in states):
        raise JaxocpInputError(f"{path}: a ModelStructure/Derivatives entry has no derivative attribute")
    state_pos = {s.name: k for k, s in enumerate(states)}
    if len(states) != 2 * nq:
        raise JaxocpInputError(
            f"{path}: the FMU has {len(states)} continuous states ({[s.name for s in states][:8]}...), the model "
            f"has {nq} joints: a cross-check needs exactly {2 * nq} (q and qd per joint, no motor or other states)"
        )

    def by_templates(vm: VariableMap, how: str) -> FMUMapping | None:
        q = tuple(vm.q.format(i=i + 1) for i in range(nq))
        qd = tuple(vm.qd.format(i=i + 1) for i in range(nq))
        u = tuple(vm.u.format(i=i + 1) for i in range(nq))
        wanted = q + qd + u + ((vm.load,) if vm.load else ())
        missing = [n for n in wanted if n not in by_name]
        if missing:
            if how == "names":
                return None
            raise JaxocpInputError(f"{path}: variables {missing} of the --map/VariableMap not found in the FMU")
        not_states = [n for n in q + qd if n not in state_pos]
        if not_states:
            raise JaxocpInputError(f"{path}: {not_states} are not continuous states of the FMU")
        return FMUMapping(q, qd, u, vm.load, tuple(state_pos[n] for n in q), tuple(state_pos[n] for n in qd), how)

    mapping = by_templates(variables, "--map") if variables is not None else by_templates(VariableMap(), "names")
    if mapping is None:
        mapping = _infer(md, states, nq, path)
    _check_units(path, "position", [by_name[n] for n in mapping.q], _UNITS["q"])
    _check_units(path, "velocity", [by_name[n] for n in mapping.qd], _UNITS["qd"])
    _check_units(path, "input", [by_name[n] for n in mapping.u], (control_unit,) if control_unit else ())
    if mapping.load:
        _check_units(path, "payload", [by_name[mapping.load]], _UNITS["load"])
    return mapping


def _infer(md, states, nq: int, path) -> FMUMapping:
    notes = []
    vr_state = {s.valueReference: k for k, s in enumerate(states)}
    vel_of = {}
    for k, d in enumerate(md.derivatives):
        j = vr_state.get(d.variable.valueReference)
        if j is not None and j != k:
            vel_of[k] = j
    if len(vel_of) == nq and len(set(vel_of.values())) == nq and not set(vel_of) & set(vel_of.values()):
        q_state = tuple(sorted(vel_of))
        qd_state = tuple(vel_of[k] for k in q_state)
        notes.append("positions and velocities paired by the FMU's derivative aliases (der(q) = qd)")
    else:
        q_state, qd_state = tuple(range(nq)), tuple(range(nq, 2 * nq))
        notes.append(f"no derivative aliases: states 1..{nq} taken as positions, {nq + 1}..{2 * nq} as velocities")
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    if len(inputs) != nq:
        raise JaxocpInputError(
            f"{path}: the FMU has {len(inputs)} Real inputs ({[v.name for v in inputs][:8]}), the model has {nq} "
            "controls; pass --map u=NAME{i} if the inputs are named otherwise"
        )
    params = [
        v
        for v in md.modelVariables
        if v.causality == "parameter" and v.type == "Real" and any(w in v.name.lower() for w in _LOAD_WORDS)
    ]
    if len(params) > 1:
        in_kg = [v for v in params if _unit(v) == "kg"]
        params = in_kg if len(in_kg) == 1 else params
    if len(params) > 1:
        raise JaxocpInputError(
            f"{path}: several payload candidates {[v.name for v in params]}; pass --map load=NAME (or load=none)"
        )
    load = params[0].name if params else None
    if load is None:
        notes.append("no payload parameter found: the FMU is compared at its own payload only")
    return FMUMapping(
        tuple(states[k].name for k in q_state),
        tuple(states[k].name for k in qd_state),
        tuple(v.name for v in inputs),
        load,
        q_state,
        qd_state,
        "inferred",
        tuple(notes),
    )


@dataclass
class FMUModel:
    """An instantiated Model Exchange FMU, evaluated point by point: xdot = f(x, u, load).

    ``variables`` (a :class:`VariableMap`) forces the names; without it they are resolved by
    :func:`resolve_mapping` (the result is in ``mapping``).
    """

    path: Path
    nq: int
    variables: VariableMap | None = None
    control_unit: str | None = None

    def __post_init__(self) -> None:
        import fmpy
        from fmpy.fmi2 import FMU2Model

        self.path = Path(self.path)
        if not self.path.is_file() or not zipfile.is_zipfile(self.path):
            raise JaxocpInputError(f"not an FMU (a zip archive with modelDescription.xml): {self.path}")
        try:
            md = fmpy.read_model_description(str(self.path))
        except Exception as exc:  # fmpy raises plain Exceptions for invalid model descriptions
            raise JaxocpInputError(f"invalid FMU {self.path}: {exc}") from None
        if md.fmiVersion != "2.0":
            raise JaxocpInputError(f"{self.path} is FMI {md.fmiVersion}; the cross-check reads FMI 2.0 FMUs")
        if md.modelExchange is None:
            raise JaxocpInputError(
                f"{self.path} has no Model Exchange interface (Co-Simulation only); the "
                "cross-check needs Model Exchange to evaluate derivatives"
            )
        self.mapping = resolve_mapping(md, self.nq, self.variables, self.control_unit, str(self.path))
        by_name = {v.name: v for v in md.modelVariables}
        self._vr_u = [by_name[n].valueReference for n in self.mapping.u]
        self._vr_load = by_name[self.mapping.load].valueReference if self.mapping.load else None
        self._order = np.asarray(self.mapping.q_state + self.mapping.qd_state)
        self._unzipdir = fmpy.extract(str(self.path))
        self._fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="jaxocp",
        )
        self._fmu.instantiate()
        self._fmu.setupExperiment(startTime=0.0)
        self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        self._fmu.enterContinuousTimeMode()
        self.nx = 2 * self.nq
        self.model_description = md

    def derivatives(self, x: np.ndarray, u: np.ndarray, load_kg: float = 0.0) -> np.ndarray:
        """xdot (..., 2nq) for states x (..., 2nq) and controls u (..., nq), one FMU call per point."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        u = np.broadcast_to(np.asarray(u, dtype=np.float64), x.shape[:-1] + (self.nq,))
        load = np.broadcast_to(np.asarray(load_kg, dtype=np.float64), x.shape[:-1])
        out = np.empty_like(x)
        xs, dx = (ctypes.c_double * self.nx)(), (ctypes.c_double * self.nx)()
        state = np.empty(self.nx)
        for k in range(x.shape[0]):
            if self._vr_load is not None:
                self._fmu.setReal([self._vr_load], [float(load[k])])
            elif float(load[k]) != 0.0:
                raise JaxocpInputError(f"{self.path}: the FMU has no payload parameter; compare it at load 0 kg")
            self._fmu.setReal(self._vr_u, [float(v) for v in u[k]])
            state[self._order] = x[k]  # jaxocp's (q, qd) into the FMU's state order
            xs[:] = state.tolist()
            self._fmu.setContinuousStates(xs, self.nx)
            if self._fmu.getDerivatives(dx, self.nx) not in (0, None):
                raise RuntimeError(f"{self.path}: fmi2GetDerivatives failed at x = {x[k].tolist()}")
            out[k] = np.frombuffer(dx, dtype=np.float64)[self._order]
        return out

    def close(self) -> None:
        self._fmu.terminate()
        self._fmu.freeInstance()


def crosscheck_samples(fmu: FMUModel, dyn: Dynamics, x: np.ndarray, u: np.ndarray, loads: np.ndarray) -> dict:
    """Per-joint max absolute and relative qdd error of the FMU against ``dyn`` at the given samples.

    The relative error of joint j at sample i is |qdd_fmu - qdd_mjx|_ij / max_k |qdd_mjx|_ik: componentwise,
    normalised by the sample's largest joint acceleration, so that a joint whose acceleration happens to be
    near zero does not turn rounding into a large ratio (rad/s^2 over rad/s^2).
    """
    a = fmu.derivatives(x, u, loads)[:, dyn.nq :]
    b = dyn.evaluate(x, u, loads)[:, dyn.nq :]
    err = np.abs(a - b)
    rel = err / np.maximum(np.max(np.abs(b), axis=1, keepdims=True), 1e-300)
    return {
        "samples": int(x.shape[0]),
        "max_abs_error_per_joint": err.max(axis=0).tolist(),
        "max_rel_error_per_joint": rel.max(axis=0).tolist(),
        "max_rel_error": float(rel.max()),
    }


def random_samples(problem, count: int, loads, seed: int = 0):
    """``count`` states, controls (uniform within the problem's bounds) and loads (kg, uniform in ``loads``)."""
    rng = np.random.default_rng(seed)
    xc, xh = 0.5 * (problem.x_upper + problem.x_lower), 0.5 * (problem.x_upper - problem.x_lower)
    uc, uh = 0.5 * (problem.u_upper + problem.u_lower), 0.5 * (problem.u_upper - problem.u_lower)
    x = xc + rng.uniform(-1, 1, (count, xc.size)) * xh
    u = uc + rng.uniform(-1, 1, (count, uc.size)) * uh
    lo, hi = loads
    return x, u, rng.uniform(lo, hi, count) if hi > lo else np.full(count, lo)


def crosscheck(
    problem,
    fmu_path: str | Path,
    samples: int = 1000,
    rel_tol: float = 1e-9,
    variables: VariableMap | None = None,
    seed: int = 0,
    solution=None,
    control_unit: str | None = None,
) -> dict:
    """Compare an FMU's qdd with the problem's MJX dynamics at random states/controls within the bounds.

    With a ``solution`` (of this problem), also compares along its trajectory (the nodes) and integrates the
    FMU open loop under its controls (:func:`open_loop`). ``variables`` forces the FMU variable names
    (otherwise :func:`resolve_mapping` finds them; ``control_unit``, e.g. "V", is then checked against the
    inputs' declared unit). Returns a report: the mapping used, per-joint max absolute/relative error, the
    joints that disagree (relative error above ``rel_tol``), ``agrees``, and the FMU path.
    """
    dyn = problem.dynamics
    fmu = FMUModel(Path(fmu_path), dyn.nq, variables, control_unit)
    try:
        x, u, loads = random_samples(problem, samples, (problem.load_kg, problem.load_kg), seed)
        report = crosscheck_samples(fmu, dyn, x, u, loads)
        if solution is not None:
            xs = np.concatenate([solution.q, solution.qd], axis=1)
            report["trajectory"] = crosscheck_samples(fmu, dyn, xs, solution.u, np.full(len(xs), problem.load_kg))
            report["open_loop"] = open_loop(fmu, solution)
    finally:
        mapping = fmu.mapping
        fmu.close()
    worst = np.maximum(
        report["max_rel_error_per_joint"], report.get("trajectory", {}).get("max_rel_error_per_joint", 0.0)
    )
    bad = [dyn.joint_names[i] for i, r in enumerate(worst) if r > rel_tol]
    return {
        "fmu": str(Path(fmu_path).resolve()),
        "robot": problem.name,
        "load": problem.load_kg,
        "mapping": mapping.to_dict(),
        "rel_tol": rel_tol,
        **report,
        "disagreeing_joints": bad,
        "agrees": not bad,
    }


def open_loop(fmu: FMUModel, solution, steps: int = 4000) -> dict:
    """Integrate the FMU open loop (classical RK4 on its derivatives) under the solution's exported controls
    (:func:`jaxocp.trajectory.sample_states`: within their bounds at every instant) from the start state, and
    compare with the exported states (paper Section 5: desired vs actual). Returns the terminal and max state
    errors (rad, rad/s)."""
    prob = solution.problem
    nq = prob.dynamics.nq
    h = solution.tf / steps
    x = np.concatenate([prob.q0, prob.qd0])
    times = np.linspace(0.0, solution.tf, steps + 1)
    stage_t = np.concatenate([times[:-1, None] + np.array([0.0, 0.5, 0.5, 1.0])[None] * h]).ravel()
    u_all = sample_states(solution, stage_t)["u"].reshape(steps, 4, -1)
    plan = sample_states(solution, times)
    planned = np.concatenate([plan["q"], plan["qd"]], axis=1)
    err_max = np.abs(x - planned[0])
    for k in range(steps):
        u = u_all[k]
        k1 = fmu.derivatives(x, u[0], prob.load_kg)[0]
        k2 = fmu.derivatives(x + 0.5 * h * k1, u[1], prob.load_kg)[0]
        k3 = fmu.derivatives(x + 0.5 * h * k2, u[2], prob.load_kg)[0]
        k4 = fmu.derivatives(x + h * k3, u[3], prob.load_kg)[0]
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        err_max = np.maximum(err_max, np.abs(x - planned[k + 1]))
    term = np.abs(x - np.concatenate([prob.qf, prob.qdf]))
    return {
        "integrator": "RK4 on the FMU's derivatives (fmpy)",
        "steps": steps,
        "terminal_q_error_rad": term[:nq].tolist(),
        "terminal_qd_error_rad_s": term[nq:].tolist(),
        "max_q_deviation_from_plan_rad": float(err_max[:nq].max()),
        "max_qd_deviation_from_plan_rad_s": float(err_max[nq:].max()),
    }
