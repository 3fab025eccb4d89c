"""Verification of a backend's result on the unscaled NLP, and the honest status that follows from it.

A result is "converged" only when its backend says so **and** the raw defects, the bounds and (for jerk- or
rate-limited plans) the dense path check hold. :func:`judge` is the one place that decides this; the effort
phase and the restarts read its :class:`Verdict`, and :func:`jaxocp.solution.assemble` turns it into a
:class:`~jaxocp.solution.Solution`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from jaxocp.collision.check import clearance_check
from jaxocp.hints import infeasibility_hints
from jaxocp.members import MEMBER_CHUNK, batched_by_default, per_member
from jaxocp.solvers.result import RawResult
from jaxocp.tolerances import BOUND_TOL, DEFECT_TOL
from jaxocp.trajectory import NodeTrajectory, between_nodes_check, between_nodes_many, sample_states
from jaxocp.transcription import Task, Transcription, host_task
from jaxocp.transcription.paths import path_check

import jax.numpy as jnp
import numpy as np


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


def verify(tr: Transcription, z: np.ndarray, task: Task, F: np.ndarray | None = None) -> Verification:
    """Evaluate the raw defects and bound violations of z: :func:`verification_arrays` in NumPy around the
    model's compiled node function (eager JAX would compile each of its ~50 small operations in a fresh
    process: ~0.8 s on 2 cores). ``F``: f at z's nodes (n, nx) where the caller evaluated it already."""
    prob = tr.problem
    z = np.asarray(z, dtype=np.float64)
    tf, X, U = tr.unpack(z, task)
    if F is None:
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
class Verdict:
    """A raw result judged: its node trajectory, verification, status, checks between the nodes and hints.

    Attributes:
      trajectory: the nodes (t_f, t, q, qd, u) of the result's point.
      verification: defects and bound violations at the nodes.
      status: "converged" only when the backend succeeded and every check holds; "tolerance_not_met" when it
        succeeded and a check does not; else the backend's own status.
      between_nodes: the exported and LGL trajectories sampled between the nodes (and "path", the dense jerk
        and rate check, for limited plans; "collision", the dense clearance check of every geom pair, see
        :func:`jaxocp.collision.check.clearance_check`).
      hints: simple causes in words when the result did not converge.
      legs: with waypoints, each leg's start time, duration and end, and how far the exported trajectory is
        from the waypoint at the leg's end time (see :func:`leg_report`); None without.
      verification_s: seconds spent judging.
    """

    trajectory: NodeTrajectory
    verification: Verification
    status: str
    between_nodes: dict = field(default_factory=dict)
    hints: tuple[str, ...] = ()
    legs: tuple[dict, ...] | None = None
    verification_s: float = 0.0


def leg_report(traj: NodeTrajectory) -> tuple[dict, ...]:
    """Per leg of a task with waypoints: start and end time and duration (s), the point it ends at ("via[j]"
    or "qf"), its mode ("pass", "stop", "velocity" at a waypoint, "dwell" held there, "goal"), and the largest
    |q - w| (rad) and, where the waypoint fixes it, |qd - w_qd| (rad/s) of the exported trajectory at the
    leg's end time."""
    prob = traj.problem
    mesh = prob.node_mesh
    starts = traj.t[mesh.starts]
    ends = np.r_[starts[1:], traj.tf]
    at = sample_states(traj, ends)
    q, qd = prob.knots()
    idx, kinds = prob.knot_waypoints(), prob.leg_kinds()
    legs = []
    for k in range(mesh.segments):
        qd_fixed = qd[k + 1]
        free = np.isnan(qd_fixed)
        j = idx[k + 1]
        mode = "goal" if j is None else ("dwell" if kinds[k] == "dwell" else prob.via[j].mode)
        legs.append(
            {
                "leg": k,
                "start_s": float(starts[k]),
                "duration_s": float(ends[k] - starts[k]),
                "end_s": float(ends[k]),
                "to": "qf" if j is None else f"via[{j}]",
                "mode": mode,
                "q_error_rad": float(np.max(np.abs(at["q"][k] - q[k + 1]))),
                "qd_error_rad_s": None if free.all() else float(np.max(np.abs(at["qd"][k] - qd_fixed)[~free])),
            }
        )
    return tuple(legs)


def node_arrays(raw: RawResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X (n, nx), U (n, nu) and the load (kg) of a result's nodes: what the model is evaluated at to judge it."""
    task = host_task(raw.transcription.problem)
    _, X, U = raw.transcription.unpack(np.asarray(raw.z, dtype=np.float64), task)
    return X, U, task.load_kg


def judge_many(raws: list[RawResult], batched: bool | None = None, chunk: int = MEMBER_CHUNK) -> list[Verdict]:
    """:func:`judge` of each result, f at all their nodes evaluated together where ``batched`` (default: on an
    accelerator, for a batch of :data:`~jaxocp.members.MIN_MEMBERS` or more; see :mod:`jaxocp.members`),
    ``chunk`` members a call. The same verdicts as one by one; each verdict's ``verification_s`` includes its
    share of the batched call."""
    raws = list(raws)
    t0 = time.perf_counter()
    trajs = [node_trajectory(r) for r in raws]
    betweens = between_nodes_many(trajs)  # sampled together: a share of the time each
    shares = [(time.perf_counter() - t0) / max(1, len(raws))] * len(raws)
    if not (batched_by_default(len(raws)) if batched is None else batched):
        values = [(None, share) for share in shares]
    else:
        values = per_member(raws, node_arrays, lambda r: r.transcription.problem.dynamics.members_rhs, chunk)
        values = [(f, share + s) for (f, share), s in zip(values, shares, strict=True)]
    verdicts = [(judge(r, f, t, b), share) for r, t, b, (f, share) in zip(raws, trajs, betweens, values, strict=True)]
    return [dataclasses.replace(v, verification_s=v.verification_s + share) for v, share in verdicts]


def node_trajectory(raw: RawResult) -> NodeTrajectory:
    """The node trajectory (t_f, node times, q, qd, u) of a result's point."""
    tr = raw.transcription
    tf, X, U = tr.unpack(np.asarray(raw.z, dtype=np.float64), host_task(tr.problem))
    nq = tr.problem.dynamics.nq
    return NodeTrajectory(problem=tr.problem, tf=float(tf), t=tr.node_times(raw.z), q=X[:, :nq], qd=X[:, nq:], u=U)


def judge(
    raw: RawResult, F: np.ndarray | None = None, traj: NodeTrajectory | None = None, between: dict | None = None
) -> Verdict:
    """Verify ``raw`` on its own transcription and decide its status (``F``: f at its nodes, ``traj`` its
    :func:`node_trajectory` and ``between`` its :func:`~jaxocp.trajectory.between_nodes_check`, where evaluated
    already, see :func:`judge_many`)."""
    t0 = time.perf_counter()
    tr = raw.transcription
    prob = tr.problem
    task = host_task(prob)
    check = verify(tr, raw.z, task, F)
    if raw.solved and check.meets():
        status = "converged"
    elif raw.solved:
        status = "tolerance_not_met"
    else:
        status = raw.status_word
    traj = node_trajectory(raw) if traj is None else traj
    between = between_nodes_check(traj) if between is None else dict(between)
    legs = leg_report(traj) if prob.via else None
    if legs is not None and status == "converged":
        worst = max(max(g["q_error_rad"], g["qd_error_rad_s"] or 0.0) for g in legs)
        if worst > BOUND_TOL:  # the exported trajectory must pass every waypoint at its time
            status = "tolerance_not_met"
    if prob.has_path_limits:
        between["path"] = path = path_check(traj)
        if status == "converged" and not path["within_limits"]:  # judged densely, not at the constraint points
            status = "tolerance_not_met"
    hints = () if status == "converged" else tuple(infeasibility_hints(prob))
    if prob.collision is not None:  # judged on the exported trajectory at 1 kHz, every pair of the scene
        between["collision"] = clear = clearance_check(traj)
        if not clear["within"]:
            if status == "converged":
                status = "tolerance_not_met"
            hints = (
                *hints,
                f"no collision-free plan: geoms {clear['closest_pair'].replace('/', ' and ')} come to "
                f"{clear['closest_distance_m']:.6g} m at t = {clear['closest_t_s']:.4g} s (margin "
                f"{clear['closest_distance_m'] - clear['min_clearance_over_margin_m']:g} m)",
            )
    return Verdict(traj, check, status, between, hints, legs, time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class Outcome:
    """A judged result with what the phases around it report: what :func:`jaxocp.solution.assemble` builds a
    solution from. Phases and refinement read it as they would a solution (t_f, nodes, status, counts).

    Attributes:
      raw: the returned backend result (counts of combined runs summed, the user's problem).
      verdict: its judgement; ``status`` may be overruled by a phase (see :attr:`status`).
      status_override: the status to show instead of the verdict's (an effort phase that started from an
        "acceptable" phase 1 keeps that status; a refinement that missed its tolerance says so).
      effort_phase, phase1_z, refinement, options: the reports of :func:`jaxocp.solve`'s phases.
    """

    raw: RawResult
    verdict: Verdict
    status_override: str | None = None
    effort_phase: dict | None = None
    phase1_z: np.ndarray | None = None
    refinement: dict | None = None
    options: dict | None = None

    def __getattr__(self, name: str):
        """Read as a :class:`~jaxocp.solution.Solution` is: ``status`` (the override, else the verdict's) and
        ``converged``; the raw result's z, multipliers, solver and counts (``timings``: its counters); the
        trajectory's t_f and nodes; the verdict's checks."""
        if name in ("status", "converged"):
            status = self.status_override or self.verdict.status
            return status if name == "status" else status == "converged"
        if name == "timings":
            return self.raw.counters
        for part, names in _DELEGATED:
            if name in names:
                return getattr(getattr(self, part), name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def interpolate(self, t_s) -> dict[str, np.ndarray]:
        return self.verdict.trajectory.interpolate(t_s)


_DELEGATED = (
    ("raw", ("problem", "z", "multipliers", "solver", "iterations", "wall_s", "compile_s")),
    ("verdict", ("trajectory", "verification", "between_nodes", "hints", "legs")),
    ("trajectory", ("tf", "t", "q", "qd", "u")),
    ("verification", ("max_defect", "max_bound_violation")),
)
