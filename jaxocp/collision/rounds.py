"""A collision-free plan in rounds: start where the arm is clear, solve, check densely, tighten, solve again.

1. **Starts.** The straight joint-space path often runs through an obstacle. Candidate paths go through a lifted
   midpoint instead (the middle of q0 and qf moved by a share of the range of one joint, either way); they are
   ranked by their least clearance over the margin on the C MuJoCo distances, the straight path first when it is
   clear. The best :data:`STARTS` are solved (each in its rounds) and the fastest verified plan is kept; a task
   with waypoints starts on its straight path only.
2. **Rounds.** After each solve the exported trajectory is checked densely (:mod:`jaxocp.collision.check`). A
   pair that came near but had no rows is kept from then on (the broad phase refreshed), a local minimum of a
   kept pair below its margin becomes an extra sample of the rows, and the task is solved again from the last
   point, up to :data:`MAX_ROUNDS` times, until the dense check passes.

The solve itself is the caller's (``solve_once(problem, warm_start) -> Outcome``), so this module sits below the
pipeline.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from jaxocp.collision.check import dips
from jaxocp.collision.options import straight_path
from jaxocp.trajectory import NodeTrajectory
from jaxocp.transcription.clearance import node_intervals
from jaxocp.transcription.layout import make_layout, task_of

import numpy as np

MAX_ROUNDS = 8
STARTS = 3
"""Candidate starts solved when the straight path is not clear (the fastest verified plan is kept)."""
LIFT = 0.35
"""How far a candidate's midpoint moves one joint, as a share of its range."""
LIFTED_JOINTS = 8
"""The joints (the first ones, proximal first) a candidate's midpoint moves (one each, either way)."""


@dataclass(frozen=True, eq=False)
class _Start(NodeTrajectory):
    """An initial guess at the problem's own nodes (a warm start without multipliers)."""

    multipliers: None = None


def candidate_paths(problem) -> list[tuple[str, np.ndarray]]:
    """(label, midpoint or None) of the straight path and of the lifted ones."""
    out: list[tuple[str, np.ndarray | None]] = [("straight", None)]
    if problem.via:
        return out
    lo, hi = problem.q_bounds[:, 0], problem.q_bounds[:, 1]
    mid = 0.5 * (problem.q0 + problem.qf)
    for j in range(min(LIFTED_JOINTS, problem.dynamics.nq)):
        for sign in (1.0, -1.0):
            m = mid.copy()
            m[j] = np.clip(m[j] + sign * LIFT * (hi[j] - lo[j]), lo[j], hi[j])
            out.append((f"{problem.dynamics.joint_names[j]} {'+' if sign > 0 else '-'}", m))
    return out


def _path(problem, mid, points: int = 21) -> np.ndarray:
    if mid is None:
        return straight_path(problem)
    s = np.linspace(0.0, 1.0, points)[:, None]
    return np.concatenate([problem.q0 + s * (mid - problem.q0), mid + s[1:] * (problem.qf - mid)])


def _guess(problem, mid) -> _Start:
    """The node values of a start: q piecewise linear in the node index through ``mid``, qd from the path's
    slope at t_f's guess, controls at 0 (the nearest bound where 0 is outside)."""
    layout = make_layout(problem)
    mesh = layout.mesh
    tf = problem.tf_initial
    t = mesh.node_times(tf * np.asarray(mesh.fractions))
    z = layout.initial_guess()
    _, X, U = layout.unpack(z, task_of(problem))
    X, U = np.array(X), np.array(U)
    nq = problem.dynamics.nq
    if mid is not None:
        s = np.linspace(0.0, 1.0, mesh.n)
        knots_s = np.array([0.0, 0.5, 1.0])
        knots = np.stack([problem.q0, mid, problem.qf])
        X[:, :nq] = np.stack([np.interp(s, knots_s, knots[:, i]) for i in range(nq)], axis=1)
    return _Start(problem=problem, tf=tf, t=t, q=X[:, :nq], qd=X[:, nq:], u=U)


def ranked_starts(problem) -> list[tuple[str, _Start, float]]:
    """The candidate starts, best first: (label, guess, least clearance over the margin along its path, m); the
    straight path first whenever it is clear."""
    col = problem.collision
    margins = np.array([col.margin_of(p) for p in col.scene.pairs])
    scored = []
    for label, mid in candidate_paths(problem):
        d = col.scene.distances(_path(problem, mid), distmax=1.0)
        scored.append((label, mid, float(np.min(d - margins[None]))))
    straight = scored[0]
    rest = sorted(scored[1:], key=lambda c: -c[2])
    order = [straight, *rest] if straight[2] >= 0 else sorted(scored, key=lambda c: -c[2])
    return [(label, _guess(problem, mid), clear) for label, mid, clear in order]


def _rounds(problem, solve_once, warm):
    """Solve, check densely, add pairs and samples, until the dense check passes (or :data:`MAX_ROUNDS`)."""
    history = []
    out = None
    for r in range(MAX_ROUNDS):
        out = solve_once(problem, warm)
        rep = out.between_nodes.get("collision", {})
        history.append(
            {"round": r, "status": out.status, "tf": float(out.tf), "iterations": int(out.iterations),
             "kept": len(problem.collision.kept or ()), "extra_samples": len(problem.collision.extra),
             "min_clearance_over_margin_m": rep.get("min_clearance_over_margin_m")}
        )  # fmt: skip
        if rep.get("within", True) or out.raw.status.value not in ("converged", "acceptable"):
            break
        near, extra = dips(out.verdict.trajectory, node_intervals(make_layout(problem)))
        col = problem.collision
        new_extra = tuple(sorted(set(col.extra) | set(extra)))
        new_kept = tuple(sorted(set(col.kept) | set(near)))
        if new_extra == col.extra and new_kept == col.kept:
            break
        problem = problem.replace(collision=col.replace(kept=new_kept, extra=new_extra))
        warm = out
    return out, history


def avoid(problem, solve_once, warm_start=None):
    """The collision-free plan of ``problem`` (an :class:`~jaxocp.verify.Outcome`): from ``warm_start``, or from
    the ranked candidate starts (see the module docstring). Its dense check sits in
    ``between_nodes["collision"]``, with the starts tried and the rounds of each."""
    if warm_start is not None:
        starts = [("warm start", warm_start, None)]
    else:
        starts = ranked_starts(problem)
        if starts[0][2] < 0:  # no clear straight path: a few clear candidates
            starts = [s for s in starts if s[2] >= 0][:STARTS] or starts[:1]
        else:
            starts = starts[:1]
    tried, best = [], None
    for label, guess, clearance in starts:
        col = problem.collision
        kept = tuple(sorted(set(col.kept) | set(col.near(guess.q))))
        out, history = _rounds(problem.replace(collision=col.replace(kept=kept)), solve_once, guess)
        tried.append({"start": label, "path_clearance_over_margin_m": clearance, "status": out.status,
                      "tf": float(out.tf), "rounds": history})  # fmt: skip
        if best is None or _better(out, best):
            best = out
    rep = dict(best.between_nodes.get("collision", {}), starts=tried)
    verdict = dataclasses.replace(best.verdict, between_nodes={**best.between_nodes, "collision": rep})
    return dataclasses.replace(best, verdict=verdict)


def _better(a, b) -> bool:
    """Converged beats not; then the shorter t_f; among failures the larger clearance."""
    if a.converged != b.converged:
        return a.converged
    if a.converged:
        return a.tf < b.tf
    ca = a.between_nodes.get("collision", {}).get("min_clearance_over_margin_m", -np.inf)
    cb = b.between_nodes.get("collision", {}).get("min_clearance_over_margin_m", -np.inf)
    return ca > cb
