"""Solutions with their own verification: defects, bound violations, status, and an open-loop MuJoCo check."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from jaxocp.lgl import interpolate
from jaxocp.mesh import interpolate as interpolate_mesh
from jaxocp.path_limits import has_path_limits, path_check
from jaxocp.trajectory import between_nodes_check, interval_check, sample_states
from jaxocp.transcription import Task, Transcription

import jax.numpy as jnp
import numpy as np

DEFECT_TOL = 1e-8
BOUND_TOL = 1e-9


@dataclass(frozen=True)
class Verification:
    """What a solution achieved, measured on the unscaled NLP.

    Attributes:
      max_defect: max |D X - (t_f/2) f(X, U)| over nodes and states (rad or rad/s per unit of tau).
      max_bound_violation: max violation of the position (rad), velocity (rad/s) and control bounds and
        the t_f bounds (s), 0 when all hold.
      boundary_error: max |X_0 - x0|, |X_N - xf| (0 by construction: the boundary states are fixed).
    """

    max_defect: float
    max_bound_violation: float
    boundary_error: float = 0.0

    def meets(self, defect_tol: float = DEFECT_TOL, bound_tol: float = BOUND_TOL) -> bool:
        return bool(self.max_defect <= defect_tol and self.max_bound_violation <= bound_tol)


def verification_arrays(tr: Transcription, z, task: Task) -> tuple:
    """(max raw defect, max bound violation (>= 0), max boundary error) of z as JAX scalars.

    A pure function of (z, task), so it vmaps over a batch; :func:`verify` is its eager form for one point.
    """
    prob = tr.problem
    tf, X, U = tr.unpack(jnp.asarray(z), task)
    defect = jnp.max(jnp.abs(tr.raw_defects(jnp.asarray(z), task)))
    viol = jnp.max(
        jnp.stack(
            [
                jnp.max(jnp.maximum(prob.x_lower - X, X - prob.x_upper)),
                jnp.max(jnp.maximum(prob.u_lower - U, U - prob.u_upper)),
                prob.tf_bounds[0] - tf,
                tf - prob.tf_bounds[1],
                jnp.zeros(()),
            ]
        )
    )
    bnd = jnp.maximum(jnp.max(jnp.abs(X[0] - task.x0)), jnp.max(jnp.abs(X[-1] - task.xf)))
    return defect, viol, bnd


def verify(tr: Transcription, z: np.ndarray, task: Task) -> Verification:
    """Evaluate the raw defects and bound violations of z: :func:`verification_arrays` in NumPy around the
    model's compiled node function (eager JAX would compile each of its ~50 small operations in a fresh
    process: ~0.8 s on 2 cores)."""
    prob = tr.problem
    z = np.asarray(z, dtype=np.float64)
    tf, X, U = tr.unpack(z, task)
    F = np.asarray(tr.node_rhs(jnp.asarray(X), jnp.asarray(U), task.load_kg))
    T = tr.stage_durations(z)
    defect = float(np.max(np.abs(tr.mesh.D @ X - 0.5 * (T if np.ndim(T) == 0 else T[:, None]) * F)))
    viol = max(
        float(np.max(np.maximum(prob.x_lower - X, X - prob.x_upper))),
        float(np.max(np.maximum(prob.u_lower - U, U - prob.u_upper))),
        prob.tf_bounds[0] - tf,
        tf - prob.tf_bounds[1],
        0.0,
    )
    x0, xf = np.asarray(task.x0), np.asarray(task.xf)
    bnd = float(max(np.max(np.abs(X[0] - x0)), np.max(np.abs(X[-1] - xf))))
    return Verification(max_defect=defect, max_bound_violation=float(viol), boundary_error=bnd)


@dataclass(frozen=True, eq=False)
class Solution:
    """A minimum-time trajectory and what it achieved.

    Attributes:
      status: "converged" only when the solver met its tolerances and the verification holds;
        otherwise "max_iterations", "infeasible", "tolerance_not_met" or "failed: ...".
      tf: final time (s). t: node times (n,) in s. q (n, nq) rad, qd (n, nq) rad/s, u (n, nu) control units,
        tau (n, nq) joint torques in N m.
      verification: raw defect and bound violations of the returned point.
      iterations, wall_s (solve after compile), compile_s, solver: how it was obtained.
      open_loop: terminal error of the exported controls integrated open loop in MuJoCo
        (see :func:`open_loop_check`).
      between_nodes: bound violations between the nodes of the exported trajectory ("hermite") and of the LGL
        polynomial ("lgl"), see :func:`jaxocp.trajectory.between_nodes_check`; "integrated" (with the open-loop
        check): every node interval integrated under the exported controls (:func:`~jaxocp.trajectory.interval_check`);
        "path": the jerk and rate limits checked densely (:func:`jaxocp.path_limits.path_check`).
      hints: when the solve did not converge, simple causes stated in words (see :mod:`jaxocp.hints`).
      effort_phase: with a second (effort) phase, t_f, status, iterations, control effort and the largest
        control rate of both phases and which one was returned (see :func:`jaxocp.solve`); None without.
      refinement: with mesh refinement (:func:`jaxocp.refine`), its tolerance, whether it was met and a row per
        round; None without.
      phase1_z: when phase 2 was returned, phase 1's minimum-time point (the NLP vector, as ``z``): what
        :func:`jaxocp.sensitivity` differentiates at.
    """

    problem: object
    solver: str
    status: str
    tf: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    verification: Verification
    iterations: int
    wall_s: float
    compile_s: float
    z: np.ndarray = field(repr=False)
    multipliers: np.ndarray | None = field(default=None, repr=False)
    open_loop: dict | None = None
    timings: dict = field(default_factory=dict)
    between_nodes: dict | None = None
    options: dict | None = None
    effort_phase: dict | None = None
    hints: tuple[str, ...] = ()
    phase1_z: np.ndarray | None = field(default=None, repr=False)
    refinement: dict | None = None

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def max_defect(self) -> float:
        return self.verification.max_defect

    @property
    def max_bound_violation(self) -> float:
        return self.verification.max_bound_violation

    def sample(self, t_s, interp: str = "auto") -> dict[str, np.ndarray]:
        """The exported trajectory at times t_s (s): t, q, qd, qdd, u, tau, within every bound (see
        :mod:`jaxocp.trajectory`); ``interp="lgl"`` samples the collocation polynomial instead."""
        from jaxocp.trajectory import sample

        return sample(self, t_s, interp)

    def to_csv(self, path, rate_hz: float = 1000.0, interp: str = "auto"):
        """Write the trajectory resampled at ``rate_hz`` (Hz, ending exactly at t_f) as CSV; returns the path."""
        from jaxocp.io import write_csv

        return write_csv(self, path, rate_hz, interp)

    def plot(self, path=None, others=(), labels=None, interp: str = "auto"):
        """Figure of this solution (and ``others`` overlaid): control effort in % of its limit, q and qd per
        joint, bounds dashed, active arcs shaded (see :func:`jaxocp.plotting.plot_solutions`). Saves a PNG at
        ``path`` and returns it, or returns the matplotlib figure."""
        from jaxocp.plotting import plot_solutions

        return plot_solutions([self, *others], labels, path, interp=interp)

    def save(self, path):
        """Write ``solution.json``-style JSON that :func:`jaxocp.load_solution` reads back; returns the path."""
        from jaxocp.io import save_solution

        return save_solution(self, path)

    def interpolate(self, t_s) -> dict[str, np.ndarray]:
        """q, qd, u at times t_s (s) in [0, t_f] by Lagrange interpolation of the node values (the collocation
        polynomial: it may leave the bounds between nodes; :meth:`sample` does not)."""
        t_s = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        mesh = self.problem.node_mesh
        if mesh.segments > 1:  # one polynomial per segment
            return {k: interpolate_mesh(mesh, self.t, getattr(self, k), t_s) for k in ("q", "qd", "u")}
        tau = 2.0 * t_s / self.tf - 1.0
        nodes = 2.0 * self.t / self.tf - 1.0
        return {k: interpolate(nodes, getattr(self, k), tau) for k in ("q", "qd", "u")}

    def to_dict(self, arrays: bool = True) -> dict:
        """JSON-ready summary (arrays as nested lists)."""
        prob = self.problem
        out = {
            "robot": prob.name,
            "model": prob.dynamics.name,
            "dynamics": prob.dynamics.kind,
            "nodes": prob.nodes,
            "load": prob.load_kg,
            "q0": prob.q0.tolist(),
            "qf": prob.qf.tolist(),
            "solver": self.solver,
            "tf": self.tf,
            "status": self.status,
            "converged": self.converged,
            "max_defect": self.max_defect,
            "max_bound_violation": self.max_bound_violation,
            "effort_weight_s": prob.effort_weight,
            "q_bounds": prob.q_bounds.tolist(),
            "qd_bounds": prob.qd_bounds.tolist(),
            "u_bounds": prob.u_bounds.tolist(),
            "joint_names": list(prob.dynamics.joint_names),
            "actuator_names": list(prob.dynamics.actuator_names),
            "actuation": [a.to_dict() for a in prob.dynamics.actuators],
            "payload_body": prob.dynamics.payload_body if prob.dynamics.has_payload else None,
            "model_notes": list(prob.dynamics.notes),
            "iterations": self.iterations,
            "wall_s": self.wall_s,
            "compile_s": self.compile_s,
            "timings": self.timings,
            "open_loop": self.open_loop,
            "between_nodes": self.between_nodes,
            "effort_phase": self.effort_phase,
            "hints": list(self.hints),
            "mesh": None if prob.mesh is None else prob.mesh.to_dict(),
            "refinement": self.refinement,
        }
        if arrays:
            out.update(
                t=self.t.tolist(), q=self.q.tolist(), qd=self.qd.tolist(), u=self.u.tolist(), tau=self.tau.tolist()
            )
        return out


def make_solution(
    tr: Transcription,
    z: np.ndarray,
    task: Task,
    *,
    solver: str,
    solver_ok: bool,
    solver_status: str,
    iterations: int,
    wall_s: float,
    compile_s: float,
    multipliers: np.ndarray | None = None,
    timings: dict | None = None,
    open_loop: bool = True,
) -> Solution:
    """Unpack z, verify it and decide the status honestly: "converged" needs the solver's word and the check."""
    t_verify = time.perf_counter()
    prob = tr.problem
    tf, X, U = (np.asarray(a) for a in tr.unpack(jnp.asarray(z), task))
    check = verify(tr, z, task)
    if solver_ok and check.meets():
        status = "converged"
    elif solver_ok:
        status = "tolerance_not_met"
    else:
        status = solver_status
    nq = prob.dynamics.nq
    tau = np.asarray(tr.at_nodes(prob.dynamics.node_torques, jnp.asarray(X), jnp.asarray(U), task.load_kg))
    sol = Solution(
        problem=prob,
        solver=solver,
        status=status,
        tf=float(tf),
        t=tr.node_times(z),
        q=X[:, :nq],
        qd=X[:, nq:],
        u=U,
        tau=tau,
        verification=check,
        iterations=int(iterations),
        wall_s=float(wall_s),
        compile_s=float(compile_s),
        z=np.asarray(z),
        multipliers=multipliers,
        timings=timings or {},
    )
    object.__setattr__(sol, "between_nodes", between_nodes_check(sol))
    if has_path_limits(prob):
        sol.between_nodes["path"] = path = path_check(sol)
        if status == "converged" and not path["within_limits"]:  # judged densely, not at the constraint points
            object.__setattr__(sol, "status", "tolerance_not_met")
    if status != "converged":
        from jaxocp.hints import infeasibility_hints

        object.__setattr__(sol, "hints", tuple(infeasibility_hints(prob)))
    sol.timings["verification_s"] = time.perf_counter() - t_verify
    if open_loop:
        attach_open_loop(sol)
    return sol


def attach_open_loop(sol: Solution) -> None:
    """Integrate the plan: every node interval (:func:`~jaxocp.trajectory.interval_check`, into
    ``between_nodes["integrated"]``; not for FMUs, slow to evaluate) and, for models with an MJCF file, the whole
    motion open loop (:func:`open_loop_check`); store both and their time on ``sol``. Single solves do this by
    default; batches only with ``open_loop=True`` (0.08 s per member)."""
    t0 = time.perf_counter()
    if sol.problem.dynamics.exact_hessian:
        sol.between_nodes["integrated"] = interval_check(sol)
    sol.timings["interval_check_s"] = time.perf_counter() - t0
    if sol.problem.dynamics.mjcf_path is None:
        return
    t0 = time.perf_counter()
    object.__setattr__(sol, "open_loop", open_loop_check(sol))
    sol.timings["open_loop_s"] = time.perf_counter() - t0


def open_loop_check(sol: Solution, steps: int = 4000) -> dict:
    """Integrate the exported controls (:mod:`jaxocp.trajectory`: piecewise linear between the nodes, never
    outside their bounds) open loop with MuJoCo's RK4 from x0 and report the terminal error.

    The controls are held constant over each of ``steps`` RK4 steps of t_f / steps s (MuJoCo's own
    integrator on the model planned on, the payload mass set to the problem's load). The error is what
    feedback must correct when the plan is executed; it grows with the system's instability.
    """
    import mujoco

    prob = sol.problem
    model = prob.dynamics.mjmodel(prob.load_kg)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = sol.tf / steps
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = prob.q0, prob.qd0
    t_mid = (np.arange(steps) + 0.5) * model.opt.timestep
    u = sample_states(sol, t_mid)["u"]  # the exported controls (piecewise linear, or the smooth polynomial)
    for k in range(steps):
        data.ctrl[:] = u[k]
        mujoco.mj_step(model, data)
    q_err = np.abs(data.qpos - prob.qf)
    qd_err = np.abs(data.qvel - prob.qdf)
    return {
        "integrator": "mujoco RK4",
        "controls": "exported: "
        + ("the LGL polynomial (jerk/rate-limited plan)" if has_path_limits(prob) else "piecewise linear")
        + ", within the bounds",
        "steps": steps,
        "terminal_q_error_rad": q_err.tolist(),
        "terminal_qd_error_rad_s": qd_err.tolist(),
        "max_terminal_q_error_rad": float(q_err.max()),
        "max_terminal_qd_error_rad_s": float(qd_err.max()),
    }
