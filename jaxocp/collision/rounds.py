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
3. **Batches** (the ipm's :func:`jaxocp.solve_batch`): every member starts from its best ranked start, all share
   one set of kept pairs (:func:`batch_starts`), and the members whose dense check fails go on in rounds solved
   as batches too (:func:`batch_rounds`; each member with its own extra samples).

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
from jaxocp.transcription.layout import host_task, make_layout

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
    _, X, U = layout.unpack(z, host_task(problem))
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


def _rounds(problem, solve_once, warm, first=None):
    """Solve, check densely, add pairs and samples, until the dense check passes (or :data:`MAX_ROUNDS`); with
    ``first``, an outcome of ``problem`` solved already (a batch member's), that is round 0."""
    history = []
    out = None
    for r in range(MAX_ROUNDS):
        out = first if r == 0 and first is not None else solve_once(problem, warm)
        history.append(_round_entry(r, problem, out))
        problem = _tightened(out) if _another_round(out) else None
        if problem is None:
            break
        warm = out
    return out, history


def _tightened(out):
    """The problem of ``out`` with the pairs that came near kept and its dips below a margin as extra samples;
    None when that adds nothing."""
    problem = out.problem
    near, extra = dips(out.verdict.trajectory, node_intervals(make_layout(problem)))
    col = problem.collision
    new_extra = tuple(sorted(set(col.extra) | set(extra)))
    new_kept = tuple(sorted(set(col.kept) | set(near)))
    if new_extra == col.extra and new_kept == col.kept:
        return None
    return problem.replace(collision=col.replace(kept=new_kept, extra=new_extra))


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
    return _with_starts(best, tried)


def _with_starts(out, tried: list[dict]):
    """``out`` with the starts tried (and their rounds) in its collision report."""
    rep = dict(out.between_nodes.get("collision", {}), starts=tried)
    verdict = dataclasses.replace(out.verdict, between_nodes={**out.between_nodes, "collision": rep})
    return dataclasses.replace(out, verdict=verdict)


def _round_entry(r: int, problem, out) -> dict:
    rep = out.between_nodes.get("collision", {})
    return {"round": r, "status": out.status, "tf": float(out.tf), "iterations": int(out.iterations),
            "kept": len(problem.collision.kept or ()), "extra_samples": len(problem.collision.extra),
            "min_clearance_over_margin_m": rep.get("min_clearance_over_margin_m")}  # fmt: skip


def _another_round(out) -> bool:
    """Whether a solve that converged (or nearly) failed its dense check, so that tighter rows may pass it."""
    within = out.between_nodes.get("collision", {}).get("within", True)
    return not within and out.raw.status.value in ("converged", "acceptable")


def batch_starts(problems) -> tuple[list, list]:
    """The members of one batched solve with their starts: each member's best ranked start (label, guess,
    clearance; see :func:`ranked_starts`) and one set of kept pairs for all, the union of the pairs near any
    member's straight path or start (members of one compiled batch share their rows; a pair kept for one only
    adds rows that bound nothing near the others). Returns (problems, starts)."""
    starts = [ranked_starts(p)[0] for p in problems]
    near = [p.collision.near(guess.q) for p, (_, guess, _) in zip(problems, starts, strict=True)]
    return share_pairs(problems, near), starts


def share_pairs(problems, more=None) -> list:
    """``problems`` with one set of kept pairs: the union of theirs (and of ``more``, one tuple per problem)."""
    kept: set[int] = set()
    for i, p in enumerate(problems):
        kept |= set(p.collision.kept) | set(() if more is None else more[i])
    shared = tuple(sorted(kept))
    return [p.replace(collision=p.collision.replace(kept=shared)) for p in problems]


def batch_rounds(outcomes: list, starts: list, solve_members) -> list:
    """The batch members' outcomes (their first round, from ``starts``, see :func:`batch_starts`) taken through
    the rounds together: each round, the members whose dense check failed after a converged solve are solved
    again as one batch (``solve_members(problems, warm_starts) -> outcomes``) on their tightened rows, until
    none is left or :data:`MAX_ROUNDS`. Each is reported as :func:`avoid` reports its starts."""
    current = list(outcomes)
    history = [[_round_entry(0, o.problem, o)] for o in current]
    for r in range(1, MAX_ROUNDS):
        tightened = {i: _tightened(o) for i, o in enumerate(current) if _another_round(o)}
        todo = [i for i, p in tightened.items() if p is not None]
        if not todo:
            break
        for i, out in zip(todo, solve_members([tightened[i] for i in todo], [current[i] for i in todo]), strict=True):
            current[i] = out
            history[i].append(_round_entry(r, out.problem, out))
    return [
        _with_starts(
            out,
            [
                {
                    "start": f"{label} (batch)",
                    "path_clearance_over_margin_m": clearance,
                    "status": out.status,
                    "tf": float(out.tf),
                    "rounds": h,
                }
            ],
        )  # fmt: skip
        for out, (label, _, clearance), h in zip(current, starts, history, strict=True)
    ]


def _better(a, b) -> bool:
    """Converged beats not; then the shorter t_f; among failures the larger clearance."""
    if a.converged != b.converged:
        return a.converged
    if a.converged:
        return a.tf < b.tf
    ca = a.between_nodes.get("collision", {}).get("min_clearance_over_margin_m", -np.inf)
    cb = b.between_nodes.get("collision", {}).get("min_clearance_over_margin_m", -np.inf)
    return ca > cb
