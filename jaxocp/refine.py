"""hp-adaptive mesh refinement: re-solve on multi-segment LGL meshes until the plan holds between the nodes.

A multi-segment mesh (:mod:`jaxocp.mesh`) has free segment durations and keeps each segment's polynomial
inside the bounds between its nodes, so its breakpoints move onto the switching times (bang-bang switches, the
entries and exits of speed-limited arcs) and every segment holds one smooth arc. The error indicator: every
node interval integrated under the exported controls (:func:`jaxocp.simulate.interval_check`), its end state
compared with the next node, relative to the state bounds' half ranges; per segment the largest.

1. Round 0 solves on ``problem``'s own mesh (one segment of ``nodes`` points).
2. The candidate meshes :data:`CANDIDATES` (uniform, free breakpoints) are solved from it; the lowest t_f that
   meets ``mesh_tol`` is kept (the NLP has local optima ~1e-5 s apart), else the candidate of smallest error
   goes on to step 3.
3. Segments above the tolerance get :data:`DEGREE_STEP` more points (p), or are halved (h) at ``max_points``,
   until every segment meets it or ``max_rounds``/``max_nodes`` is reached: then the converged round with the
   smallest error is returned, with status "tolerance_not_met" (measured on R3M1 at 7 kg: the 14 x 7
   candidate's 1.5e-4 against 1e-4; raising degrees moved the free breakpoints to other local optima with
   errors of 1e-3 to 2e-3).

With ``effort_phase`` on ("auto": six or more joints) the rounds solve for minimum time only and the effort
phase (:func:`jaxocp.solve`) runs once, on the chosen mesh. The result carries the table of rounds in
``Solution.refinement``.
"""

from __future__ import annotations

import dataclasses
import time

from jaxocp.errors import JaxocpInputError
from jaxocp.mesh import MAX_SEGMENT_POINTS, MAX_SEGMENTS, Mesh, segment_bounds
from jaxocp.pipeline import solve_outcome
from jaxocp.problem import TimeOptimalProblem
from jaxocp.simulate import interval_check
from jaxocp.solution import Solution, assemble
from jaxocp.solvers.choices import Solver, as_solver
from jaxocp.verify import Outcome

import numpy as np

CANDIDATES = ((10, 8), (12, 8), (14, 7))
"""The uniform meshes (segments, points each) of the first multi-segment round, each warm-started from the
one-segment solution. The free durations move the breakpoints onto the switching times, but the NLP has local
optima that differ by ~1e-5 s (Table 1: 10 x 8 gives t_f 0.4952023 s, 12 x 8 0.4951956 s, 14 x 7 0.4951891 s,
10 x 10 0.4952152 s, measured), so the lowest t_f among them that meets the tolerance is kept."""
DEGREE_STEP = 4


def segment_errors(sol: Solution | Outcome) -> np.ndarray:
    """Largest integrated error of each segment's node intervals, relative to the state half ranges (S,)."""
    mesh = sol.problem.node_mesh
    rel = np.asarray(_integrated(sol)["rel_error"])
    seg = mesh.segment_of_node[:-1]  # interval k lies in node k's segment (a junction's interval has length 0)
    return np.array([rel[seg == s].max() for s in range(mesh.segments)])


def _integrated(sol: Solution | Outcome) -> dict:
    bn = sol.between_nodes or {}
    return bn.get("integrated") or interval_check(sol)


def next_mesh(sol: Solution | Outcome, mesh_tol: float, max_points: int) -> tuple[Mesh, list[str]]:
    """The mesh of the next round (the segments above ``mesh_tol`` get :data:`DEGREE_STEP` more points, or are
    halved at ``max_points``; segment lengths from the solution's breakpoints) and what changed."""
    mesh = sol.problem.node_mesh
    errors = segment_errors(sol)
    ends = segment_bounds(sol.t, mesh)
    points, lengths, actions = [], [], []
    for s in range(mesh.segments):
        p, (a, b) = mesh.points[s], ends[s]
        if errors[s] <= mesh_tol:
            points.append(p)
            lengths.append(b - a)
        elif p + DEGREE_STEP <= max_points:
            points.append(p + DEGREE_STEP)
            lengths.append(b - a)
            actions.append(f"segment {s}: degree {p} -> {p + DEGREE_STEP} points")
        else:
            points += [p, p]
            lengths += [0.5 * (b - a)] * 2
            actions.append(f"segment {s}: halved ({p} + {p} points)")
    return Mesh(tuple(points), tuple(lengths)), actions


def refine(
    problem: TimeOptimalProblem,
    mesh_tol: float = 1e-4,
    solver: str | Solver = "ipopt",
    max_rounds: int = 8,
    max_nodes: int = 200,
    max_points: int = 16,
    warm_start: Solution | None = None,
    options=None,
    open_loop: bool = True,
    effort_phase: str = "auto",
) -> Solution:
    """Solve ``problem`` and refine its mesh until every node interval, integrated under the exported controls,
    ends within ``mesh_tol`` of the next node (relative to the state bounds' half ranges).

    See the module docstring for the rounds. Returns the chosen round's solution (on its mesh: ``sol.problem``);
    ``Solution.refinement`` holds the tolerance, whether it was met and a row per round (stage, segments, nodes,
    NLP variables, t_f, error, status, iterations, solve time, changes, which one was returned).
    """
    if not as_solver(solver, options).inequality_rows:
        raise JaxocpInputError(f"mesh refinement needs solver 'ipopt' (free segment durations), got {solver!r}")
    if problem.has_path_limits:
        raise JaxocpInputError("mesh refinement works without jerk_max and udot_max (they need one LGL segment)")
    if not (isinstance(mesh_tol, int | float) and 1e-10 <= mesh_tol <= 1.0):
        raise JaxocpInputError(f"mesh_tol must be a relative error in [1e-10, 1], got {mesh_tol!r}")
    for key, value, lo, hi in (
        ("max_rounds", max_rounds, 1, 50),
        ("max_nodes", max_nodes, 3, 400),
        ("max_points", max_points, 3, MAX_SEGMENT_POINTS),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise JaxocpInputError(f"{key} must be an integer in [{lo}, {hi}], got {value!r}")
    rows: list[dict] = []
    results: list[tuple[Outcome, float]] = []  # each round's result and its largest segment error

    def run(prob: TimeOptimalProblem, start, stage: str, phase: str = "off") -> tuple[Outcome, bool]:
        t0 = time.perf_counter()
        sol = solve_outcome(prob, solver, warm_start=start, options=options, effort_phase=phase)
        errors = segment_errors(sol)
        met = sol.converged and errors.max() <= mesh_tol
        mesh = prob.node_mesh
        rows.append(
            {
                "round": len(rows),
                "stage": stage,
                "segments": mesh.segments,
                "nodes": mesh.n,
                "variables": int(np.size(sol.z)),
                "points": list(mesh.points),
                "tf": sol.tf,
                "status": sol.status,
                "max_rel_error": float(errors.max()),
                "met": bool(met),
                "iterations": sol.iterations,
                "solve_s": sol.wall_s,
                "round_s": time.perf_counter() - t0,
            }
        )
        results.append((sol, float(errors.max())))
        return sol, met

    first, met = run(problem, warm_start, "start")
    chosen, chosen_met = first, met
    if not met and first.converged:
        tried = []
        for segments, points in CANDIDATES:
            mesh = Mesh.uniform(segments, points)
            if mesh.n > max_nodes:
                continue
            tried.append(run(problem.replace(mesh=mesh, tf_guess=first.tf), first, "candidate"))
        good = [t for t in tried if t[1]]
        if good:
            chosen, chosen_met = min(good, key=lambda t: t[0].tf)
        elif any(t[0].converged for t in tried):
            chosen = min((t[0] for t in tried if t[0].converged), key=lambda t: segment_errors(t).max())
        while not chosen_met and chosen.converged and chosen.problem.mesh is not None and len(rows) < max_rounds:
            new_mesh, actions = next_mesh(chosen, mesh_tol, max_points)
            rows[-1].setdefault("changes", actions)
            if new_mesh.n > max_nodes or new_mesh.segments > MAX_SEGMENTS:
                rows[-1]["stopped"] = f"next mesh: {new_mesh.n} nodes, {new_mesh.segments} segments (max {max_nodes})"
                break
            chosen, chosen_met = run(problem.replace(mesh=new_mesh, tf_guess=chosen.tf), chosen, "refine")
    if not chosen_met:  # none met the tolerance: the converged round with the smallest error
        done = [(r, err) for r, err in results if r.converged]
        if done:
            chosen = min(done, key=lambda pair: pair[1])[0]
    two_phase = effort_phase == "on" or (effort_phase == "auto" and problem.dynamics.nq >= 6)
    if two_phase and chosen.converged:  # the effort phase once, on the chosen mesh (kept if it still meets it)
        second, second_met = run(chosen.problem, chosen, "effort phase", effort_phase)
        if second.converged and (second_met or not chosen_met):
            chosen, chosen_met = second, second_met
    for row in rows:
        row["returned"] = row["tf"] == chosen.tf and row["nodes"] == chosen.problem.nodes
    report = {"mesh_tol": mesh_tol, "met": bool(chosen_met), "rounds": rows}
    missed = not chosen_met and chosen.converged
    override = "tolerance_not_met" if missed else chosen.status_override
    return assemble(dataclasses.replace(chosen, refinement=report, status_override=override), open_loop)
