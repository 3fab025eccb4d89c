"""The solution a user receives: the plan, what it achieved, how it was obtained, and its exports.

:func:`assemble` is the one place a :class:`Solution` is built from a solve: it takes a backend's raw result
with its verdict (:mod:`jaxocp.verify`) and what the phases around it report, adds the joint torques at the
nodes and the simulation of the plan (:mod:`jaxocp.simulate`), and returns the immutable result.
:func:`load_solution` rebuilds one from its file.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

from jaxocp import io, plotting
from jaxocp.members import MEMBER_CHUNK, batched_by_default, per_member
from jaxocp.simulate import simulate
from jaxocp.trajectory import interpolate_nodes, sample
from jaxocp.transcription import host_task
from jaxocp.verify import Outcome, Verification

import jax.numpy as jnp
import numpy as np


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
        (see :func:`jaxocp.simulate.open_loop_check`).
      between_nodes: bound violations between the nodes of the exported trajectory ("hermite") and of the LGL
        polynomial ("lgl"), see :func:`jaxocp.trajectory.between_nodes_check`; "integrated" (with the open-loop
        check): every node interval integrated under the exported controls (:func:`~jaxocp.simulate.interval_check`);
        "path": the jerk and rate limits checked densely (:func:`jaxocp.transcription.paths.path_check`).
      hints: when the solve did not converge, simple causes stated in words (see :mod:`jaxocp.hints`).
      effort_phase: with a second (effort) phase, t_f, status, iterations, control effort and the largest
        control rate of both phases and which one was returned (see :func:`jaxocp.solve`); None without.
      refinement: with mesh refinement (:func:`jaxocp.refine`), its tolerance, whether it was met and a row per
        round; None without.
      legs: with waypoints (``problem.via``), each leg's start time, duration and end (s) and the exported
        trajectory's distance from the waypoint at that time (see :func:`jaxocp.verify.leg_report`); None
        without.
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
    legs: tuple[dict, ...] | None = None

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
        return sample(self, t_s, interp)

    def to_csv(self, path, rate_hz: float = 1000.0, interp: str = "auto"):
        """Write the trajectory resampled at ``rate_hz`` (Hz, ending exactly at t_f) as CSV; returns the path."""
        return io.write_csv(self, path, rate_hz, interp)

    def to_ros2(self, path, rate_hz: float = 1000.0, interp: str = "auto"):
        """Write the trajectory resampled at ``rate_hz`` as a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` in YAML
        (see :func:`jaxocp.io.ros2_trajectory`); returns the path."""
        return io.write_ros2_trajectory(self, path, rate_hz, interp)

    def plot(self, path=None, others=(), labels=None, interp: str = "auto"):
        """Figure of this solution (and ``others`` overlaid): control effort in % of its limit, q and qd per
        joint, bounds dashed, active arcs shaded (see :func:`jaxocp.plotting.plot_solutions`). Saves a PNG at
        ``path`` and returns it, or returns the matplotlib figure."""
        return plotting.plot_solutions([self, *others], labels, path, interp=interp)

    def save(self, path):
        """Write ``solution.json``-style JSON that :func:`jaxocp.load_solution` reads back; returns the path."""
        return io.save_solution(self, path)

    def interpolate(self, t_s) -> dict[str, np.ndarray]:
        """q, qd, u at times t_s (s) in [0, t_f] by Lagrange interpolation of the node values (the collocation
        polynomial: it may leave the bounds between nodes; :meth:`sample` does not)."""
        return interpolate_nodes(self.problem, self.tf, self.t, {"q": self.q, "qd": self.qd, "u": self.u}, t_s)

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
        if prob.via:
            out["via"] = [w.to_dict() for w in prob.via]
            out["legs"] = list(self.legs or ())
        if arrays:
            out.update(
                t=self.t.tolist(), q=self.q.tolist(), qd=self.qd.tolist(), u=self.u.tolist(), tau=self.tau.tolist()
            )
        return out


def _torque_args(outcome: Outcome) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X (n, nx), U (n, nu) and the load (kg) the joint torques of a judged result are evaluated at."""
    traj = outcome.verdict.trajectory
    load = host_task(outcome.raw.transcription.problem).load_kg
    return np.concatenate([traj.q, traj.qd], axis=1), traj.u, load


def assemble_many(
    outcomes: list[Outcome], open_loop: bool = True, batched: bool | None = None, chunk: int = MEMBER_CHUNK
) -> list[Solution]:
    """:func:`assemble` of each judged result, the joint torques at all their nodes evaluated together where
    ``batched`` (default: on an accelerator, for a batch of :data:`~jaxocp.members.MIN_MEMBERS` or more; see
    :mod:`jaxocp.members`), ``chunk`` members a call."""
    outcomes = list(outcomes)
    if not (batched_by_default(len(outcomes)) if batched is None else batched):
        return [assemble(o, open_loop) for o in outcomes]
    torques = per_member(outcomes, _torque_args, lambda o: o.raw.problem.dynamics.members_torques, chunk)
    return [assemble(o, open_loop, t) for o, t in zip(outcomes, torques, strict=True)]


def assemble(outcome: Outcome, open_loop: bool = True, torques: tuple[np.ndarray, float] | None = None) -> Solution:
    """The :class:`Solution` of a judged result: its nodes, the joint torques there, the verdict's checks and,
    with ``open_loop``, the plan simulated (every node interval integrated, and the whole motion in MuJoCo).
    ``torques``: the joint torques at the nodes (n, nq) and the seconds they took, where evaluated already
    (see :func:`assemble_many`)."""
    raw, verdict = outcome.raw, outcome.verdict
    traj = verdict.trajectory
    tr = raw.transcription
    t0 = time.perf_counter()
    if torques is None:
        X, U, load = _torque_args(outcome)
        tau, spent = tr.at_nodes(raw.problem.dynamics.node_torques, jnp.asarray(X), jnp.asarray(U), load), 0.0
    else:
        tau, spent = torques
    timings = {**raw.counters, "verification_s": verdict.verification_s + spent + time.perf_counter() - t0}
    between = dict(verdict.between_nodes)
    ol = None
    if open_loop:
        plan = traj if raw.problem is traj.problem else dataclasses.replace(traj, problem=raw.problem)
        integrated, ol, sim_timings = simulate(plan)
        if integrated is not None:
            between["integrated"] = integrated
        timings.update(sim_timings)
    nodes = {k: getattr(traj, k) for k in ("tf", "t", "q", "qd", "u")}
    reports = {k: getattr(outcome, k) for k in ("options", "effort_phase", "phase1_z", "refinement")}
    counts = {"iterations": int(raw.iterations), "wall_s": float(raw.wall_s), "compile_s": float(raw.compile_s)}
    return Solution(
        problem=raw.problem,
        solver=raw.solver,
        status=outcome.status,
        tau=np.asarray(tau),
        verification=verdict.verification,
        z=np.asarray(raw.z),
        multipliers=raw.multipliers,
        open_loop=ol,
        timings=timings,
        between_nodes=between,
        hints=verdict.hints,
        legs=verdict.legs,
        **nodes,
        **counts,
        **reports,
    )


def load_solution(path: str | Path) -> Solution:
    """Read a ``solution.json`` written by :meth:`Solution.save` (same arrays; its problem rebuilt)."""
    rec, prob = io.read_solution_record(path)
    ver = rec["verification"]
    arrays = {k: None if rec.get(k) is None else np.asarray(rec[k], dtype=np.float64)
              for k in ("t", "q", "qd", "u", "tau", "z", "multipliers", "phase1_z")}  # fmt: skip
    reports = {k: rec.get(k) for k in ("open_loop", "between_nodes", "effort_phase", "refinement")}
    counts = {"iterations": int(rec["iterations"]), **{k: float(rec[k]) for k in ("wall_s", "compile_s")}}
    return Solution(
        prob,
        rec["solver"],
        rec["status"],
        float(rec["tf"]),
        verification=Verification(ver["max_defect"], ver["max_bound_violation"], ver["boundary_error"]),
        timings=rec.get("timings") or {},
        options=rec.get("solver_options"),
        hints=tuple(rec.get("hints") or ()),
        legs=None if rec.get("legs") is None else tuple(rec["legs"]),
        **counts,
        **arrays,
        **reports,
    )
