"""Evaluate any FMI 2.0 Model Exchange FMU with fmpy and compare it with jaxocp's MJX dynamics.

Variable names are mapped by :class:`VariableMap` (defaults: the names of FMUs built by
:mod:`jaxocp.fmu.builder`: states q{i}, qd{i}, inputs u{i}, parameter load_kg; an FMU from another tool,
e.g. a Modelica export with names like ``axis1.angle``, passes its own templates).
"""

from __future__ import annotations

import ctypes
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from jaxocp.dynamics.base import Dynamics
from jaxocp.errors import JaxocpInputError

import numpy as np


@dataclass(frozen=True)
class VariableMap:
    """How FMU variable names map onto (q, qd, u, load); ``{i}`` is the 1-based joint index.

    ``load`` may be None for an FMU without a payload parameter.
    """

    q: str = "q{i}"
    qd: str = "qd{i}"
    u: str = "u{i}"
    load: str | None = "load_kg"


@dataclass
class FMUModel:
    """An instantiated Model Exchange FMU, evaluated point by point: xdot = f(x, u, load)."""

    path: Path
    nq: int
    variables: VariableMap = field(default_factory=VariableMap)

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
        if md.modelExchange is None:
            raise JaxocpInputError(
                f"{self.path} has no Model Exchange interface (Co-Simulation only); the "
                "cross-check needs Model Exchange to evaluate derivatives"
            )
        by_name = {v.name: v for v in md.modelVariables}
        names = [t.format(i=i + 1) for t in (self.variables.q, self.variables.qd) for i in range(self.nq)]
        inputs = [self.variables.u.format(i=i + 1) for i in range(self.nq)]
        wanted = names + inputs + ([self.variables.load] if self.variables.load else [])
        missing = [n for n in wanted if n not in by_name]
        if missing:
            raise JaxocpInputError(
                f"{self.path}: variables {missing} not found (the mapping expects {wanted[:3]}...; "
                "pass a VariableMap for FMUs with other names)"
            )
        states = [d.variable.derivative for d in md.derivatives] if md.derivatives else []
        state_names = [getattr(v, "name", None) for v in states]
        if state_names[: 2 * self.nq] != names:
            raise JaxocpInputError(f"{self.path}: continuous states are {state_names}, expected {names}")
        self._vr_u = [by_name[n].valueReference for n in inputs]
        self._vr_load = by_name[self.variables.load].valueReference if self.variables.load else None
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
        self.nx = len(states)
        self.model_description = md

    def derivatives(self, x: np.ndarray, u: np.ndarray, load_kg: float = 0.0) -> np.ndarray:
        """xdot (..., 2nq) for states x (..., 2nq) and controls u (..., nq), one FMU call per point."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        u = np.broadcast_to(np.asarray(u, dtype=np.float64), x.shape[:-1] + (self.nq,))
        load = np.broadcast_to(np.asarray(load_kg, dtype=np.float64), x.shape[:-1])
        out = np.empty_like(x)
        xs, dx = (ctypes.c_double * self.nx)(), (ctypes.c_double * self.nx)()
        for k in range(x.shape[0]):
            if self._vr_load is not None:
                self._fmu.setReal([self._vr_load], [float(load[k])])
            self._fmu.setReal(self._vr_u, [float(v) for v in u[k]])
            xs[:] = [float(v) for v in x[k]]
            self._fmu.setContinuousStates(xs, self.nx)
            if self._fmu.getDerivatives(dx, self.nx) not in (0, None):
                raise RuntimeError(f"{self.path}: fmi2GetDerivatives failed at x = {x[k].tolist()}")
            out[k] = np.frombuffer(dx, dtype=np.float64)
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
) -> dict:
    """Compare an FMU's qdd with the problem's MJX dynamics at random states/controls within the bounds.

    With a ``solution`` (of this problem), also compares along its trajectory (the nodes) and integrates the
    FMU open loop under its controls (:func:`open_loop`). Returns a report: per-joint max absolute/relative
    error, the joints that disagree (relative error above ``rel_tol``), ``agrees``, and the FMU path.
    """
    dyn = problem.dynamics
    fmu = FMUModel(Path(fmu_path), dyn.nq, variables or VariableMap())
    try:
        x, u, loads = random_samples(problem, samples, (problem.load_kg, problem.load_kg), seed)
        report = crosscheck_samples(fmu, dyn, x, u, loads)
        if solution is not None:
            xs = np.concatenate([solution.q, solution.qd], axis=1)
            report["trajectory"] = crosscheck_samples(fmu, dyn, xs, solution.u, np.full(len(xs), problem.load_kg))
            report["open_loop"] = open_loop(fmu, solution)
    finally:
        fmu.close()
    worst = np.maximum(
        report["max_rel_error_per_joint"], report.get("trajectory", {}).get("max_rel_error_per_joint", 0.0)
    )
    bad = [dyn.joint_names[i] for i, r in enumerate(worst) if r > rel_tol]
    return {
        "fmu": str(Path(fmu_path).resolve()),
        "robot": problem.name,
        "load": problem.load_kg,
        "rel_tol": rel_tol,
        **report,
        "disagreeing_joints": bad,
        "agrees": not bad,
    }


def open_loop(fmu: FMUModel, solution, steps: int = 4000) -> dict:
    """Integrate the FMU open loop (classical RK4 on its derivatives) under the solution's interpolated
    controls from the solution's start state, and compare with the planned states (paper Section 5:
    desired vs actual). Returns the terminal and max state errors (rad, rad/s)."""
    prob = solution.problem
    nq = prob.dynamics.nq
    h = solution.tf / steps
    x = np.concatenate([prob.q0, prob.qd0])
    times = np.linspace(0.0, solution.tf, steps + 1)
    stage_t = np.concatenate([times[:-1, None] + np.array([0.0, 0.5, 0.5, 1.0])[None] * h]).ravel()
    u_all = solution.interpolate(stage_t)["u"].reshape(steps, 4, -1)
    plan = solution.interpolate(times)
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
