"""The one path of a solve, behind the entry points :func:`solve` and :func:`solve_batch`.

A solve runs one way: the problem is transcribed (:mod:`jaxocp.transcription`), a backend returns a raw result
(:mod:`jaxocp.solvers.ipopt`, :mod:`~jaxocp.solvers.ipm`, :mod:`~jaxocp.solvers.al`), :func:`jaxocp.verify.judge`
verifies it, the phases (:mod:`jaxocp.solvers.phases`: the warm IPOPT restart, the effort phase) combine judged
results, and :func:`jaxocp.solution.assemble` builds the one :class:`~jaxocp.solution.Solution`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

from jaxocp._cache import stats
from jaxocp.collision.rounds import avoid, batch_rounds, batch_starts, share_pairs
from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import interpolate
from jaxocp.problem import TF_BOUNDS, TimeOptimalProblem
from jaxocp.solution import Solution, assemble, assemble_many
from jaxocp.solvers import batching, phases
from jaxocp.solvers.choices import IPM, SOLVERS, Solver, as_solver
from jaxocp.solvers.ipm_batch import run_ipm_members
from jaxocp.solvers.phases import EFFORT_PHASES, judged, judged_many
from jaxocp.trajectory import NodeTrajectory, sample_states
from jaxocp.transcription import Transcription, build
from jaxocp.transcription.layout import make_layout
from jaxocp.verify import Outcome

import numpy as np

__all__ = ["SOLVERS", "replan", "solve", "solve_batch", "solve_outcome", "warm_start_point"]


def warm_start_point(tr: Transcription, previous) -> np.ndarray:
    """z for ``tr`` from an earlier solution (or judged result): its t_f, and its q, qd, u interpolated to the
    new LGL nodes (on the same multi-segment mesh: its nodes and segment durations as they are).

    The boundary states always come from ``tr``'s problem, so a solution of a nearby task also serves.
    """
    durations = None
    if previous.problem.node_mesh.segments == 1:
        tau_old = 2.0 * previous.t / previous.tf - 1.0
        x_old = np.concatenate([previous.q, previous.qd], axis=1)
        X = interpolate(tau_old, x_old, tr.mesh.tau)
        U = interpolate(tau_old, previous.u, tr.mesh.tau)
    elif previous.problem.node_mesh.points == tr.mesh.points:  # the same mesh: its nodes and durations as they are
        X, U = np.concatenate([previous.q, previous.qd], axis=1), np.array(previous.u)
        slices = tr.mesh.slices()
        durations = np.array([previous.t[sl.stop - 1] - previous.t[sl.start] for sl in slices])
    else:  # the earlier mesh's polynomials at the new nodes, placed by the new mesh's fractions
        v = previous.interpolate(0.5 * (tr.mesh.tau + 1.0) * previous.tf)
        X, U = np.concatenate([v["q"], v["qd"]], axis=1), v["u"]
    prob = tr.problem
    X = np.clip(X, prob.x_lower, prob.x_upper)
    U = np.clip(U, prob.u_lower, prob.u_upper)
    X[0], X[-1] = prob.x0, prob.xf
    return tr.pack(float(np.clip(previous.tf, *prob.tf_bounds)), X, U, durations)


def solve(
    problem: TimeOptimalProblem,
    solver: str | Solver = "ipopt",
    warm_start: Solution | None = None,
    options=None,
    open_loop: bool = True,
    effort_phase: str = "auto",
    effort_tol: float | None = None,
) -> Solution:
    """Solve a minimum-time problem.

    Args:
      problem: the task and model.
      solver: a solver object (:class:`jaxocp.IPOPT`, :class:`jaxocp.IPM`, :class:`jaxocp.AL`, carrying its
        options) or its alias: "ipopt" (reference: IPOPT with sparse JAX derivatives) or "ipm" (the JAX
        primal-dual interior point: one jit-compiled function, vmappable; see :func:`solve_batch`) or "al"
        (augmented Lagrangian + jaxopt L-BFGS-B: fast and approximate, stalls within 0.2-2 % of the optimum;
        honest status).
      warm_start: an earlier :class:`Solution` (any node count, any solver) to start from; with the same node
        count its multipliers are reused as well.
      options: with an alias, the solver's options (``IpoptOptions`` for IPOPT, ``IPMOptions`` for ipm,
        ``ALOptions`` for al).
      open_loop: also integrate the controls open loop in MuJoCo and report the terminal error.
      effort_phase: "on", "off" or "auto" (on for arms with six or more joints, ipopt and ipm). Phase 2 holds
        t_f in [t_f*, t_f* (1 + effort_tol)] (t_f* from phase 1) and minimises the mean squared scaled control
        under the same constraints: the controls a time-optimal solution leaves free (non-critical joints)
        become unique and smooth. Phase 2 also starts from a phase 1 that stopped at the acceptable level
        (IPOPT's, or ipm's best iterate with KKT error <= 1e-6: t_f optimal to that level, the controls
        wandering along the directions t_f leaves free); t_f may then also fall by ``effort_tol``, and the
        result keeps the status "acceptable". The result is phase 2's when it converges and verifies, else
        phase 1's with its own status;
        ``Solution.effort_phase`` reports t_f, status and effort of both phases and the largest control rates.
      effort_tol: relative t_f tolerance of phase 2 (default 1e-6 with IPOPT, 1e-4 with ipm: see
        :data:`jaxocp.solvers.phases.EFFORT_PHASE_TOL_IPM`).
    """
    return assemble(solve_outcome(problem, solver, warm_start, options, effort_phase, effort_tol), open_loop)


@dataclass(frozen=True, eq=False)
class _Remainder(NodeTrajectory):
    """The rest of a plan, resampled at a new problem's node times: a warm start without multipliers."""

    multipliers: None = None


def replan(plan: Solution, at_s: float, solver: str | Solver = "ipopt", **changes) -> Solution:
    """Re-plan mid-motion: the task from the state ``plan``'s exported trajectory reaches at ``at_s`` (s), moving
    (q0, qd0 from there), to the plan's goal through the waypoints it has not passed yet, warm-started from
    the rest of the plan. ``changes`` are problem fields to change too (a new goal, load, bounds, ...); other
    keywords of :func:`solve` may be given as well (``options``, ``effort_phase``, ``open_loop``)."""
    if not isinstance(plan, Solution):
        raise JaxocpInputError(f"plan must be a jaxocp Solution, got {type(plan).__name__}")
    if not (np.isfinite(at_s) and 0.0 <= at_s < plan.tf):
        raise JaxocpInputError(f"at_s must be in [0, t_f) = [0, {plan.tf:.6g}) s, got {at_s!r}")
    solve_kwargs = {k: changes.pop(k) for k in ("options", "effort_phase", "effort_tol", "open_loop") if k in changes}
    old = plan.problem
    state = sample_states(plan, np.array([at_s]))
    task = {"q0": state["q"][0], "qd0": state["qd"][0]}
    if old.via:  # the waypoints not reached yet (a dwell under way is over: the arm moves on from its state)
        arrival = {}
        for g in plan.legs:
            if g["to"] != "qf":
                arrival.setdefault(int(g["to"][4:-1]), g["end_s"])
        left = [w for j, w in enumerate(old.via) if arrival[j] > at_s]
        moves = [p for p, kind in zip(old.node_mesh.points, old.leg_kinds(), strict=True) if kind == "move"]
        task.update(via=left, mesh=None, nodes=moves[-1])
    if old.collision is not None:  # the plan's rows and samples belong to its own nodes: found anew
        task["collision"] = old.collision.replace(kept=None, extra=())
    problem = old.replace(**{**task, **changes})
    remaining = plan.tf - at_s
    mesh = problem.node_mesh
    t = mesh.node_times(remaining * np.asarray(mesh.fractions))
    at = sample_states(plan, at_s + t)
    guess = _Remainder(problem=problem, tf=remaining, t=t, q=at["q"], qd=at["qd"], u=at["u"])
    return solve(problem, solver, warm_start=guess, **solve_kwargs)


def solve_outcome(
    problem: TimeOptimalProblem,
    solver: str | Solver = "ipopt",
    warm_start=None,
    options=None,
    effort_phase: str = "auto",
    effort_tol: float | None = None,
) -> Outcome:
    """:func:`solve` up to the judged result, before the solution is assembled (what :func:`jaxocp.refine`
    compares between rounds)."""
    if isinstance(solver, str) and solver not in SOLVERS:
        raise JaxocpInputError(f"unknown solver {solver!r}; available: {list(SOLVERS)}")
    if not isinstance(problem, TimeOptimalProblem):
        raise JaxocpInputError(f"problem must be a TimeOptimalProblem, got {type(problem).__name__}")
    chosen = as_solver(solver, options)
    effort_tol = chosen.effort_tol if effort_tol is None else effort_tol
    _check_effort_args(effort_phase, effort_tol)
    chosen.check(problem)
    chosen = chosen.for_problem(problem)
    if problem.collision is not None and problem.collision.active:  # phase 1 in rounds, from clear starts
        first = avoid(problem, lambda p, warm: _phase1(p, chosen, warm), warm_start)
        return _keep_starts(first, _effort_phase(first, chosen, effort_phase, effort_tol))
    return _effort_phase(_phase1(problem, chosen, warm_start), chosen, effort_phase, effort_tol)


def _phase1(problem: TimeOptimalProblem, chosen: Solver, warm_start) -> Outcome:
    """The backend's run on ``problem`` (an infeasible duration answered with the task's minimum time)."""
    first = _attempt(problem, chosen, warm_start)
    if first.status == "infeasible" and problem.tf_bounds[1] < TF_BOUNDS[1]:
        return _with_minimum_time(first, chosen)
    return first


def _effort_phase(first: Outcome, chosen: Solver, effort_phase: str, effort_tol: float) -> Outcome:
    """Phase 2 after ``first`` where it runs (see :func:`solve`); on a collision task on phase 1's rows and
    samples, its result judged by the same dense check (phase 1's is kept when it fails)."""
    problem = first.problem
    if first.status == "infeasible" and problem.tf_bounds[1] < TF_BOUNDS[1]:
        return first
    if not _two_phases(effort_phase, chosen, problem):
        return first
    report = phases.phase1_report(first, effort_tol)
    if not phases.qualifies(first):
        return phases.combined(first, first, report)
    second = _attempt(phases.pinned(first, effort_tol), chosen, first)
    report = phases.phase2_report(report, second)
    return phases.combined(first, second if second.converged else first, report)


def _keep_starts(first: Outcome, result: Outcome) -> Outcome:
    """``result`` with the starts and rounds of the collision search (reported on ``first``)."""
    starts = first.between_nodes["collision"].get("starts")
    between = dict(result.between_nodes)
    between["collision"] = {**between["collision"], "starts": starts}
    return dataclasses.replace(result, verdict=dataclasses.replace(result.verdict, between_nodes=between))


MINIMUM_TIME_WEIGHT = 1e-4
"""Effort weight (s) of the minimum-time solve behind an infeasible duration's hint: t_f within 1e-4 s of the
pure minimum, and robust convergence on many-joint arms."""


def _with_minimum_time(result: Outcome, solver: Solver) -> Outcome:
    """An infeasible fixed or bounded duration: solve the task without it and say its minimum time."""
    free = result.problem.replace(tf_bounds=TF_BOUNDS, effort_weight=MINIMUM_TIME_WEIGHT, tf_guess=None)
    best = _attempt(free, solver, None)
    if best.converged:
        hint = (
            f"the minimum time of this task is {best.tf:.6f} s (solved without the duration, effort weight "
            f"{MINIMUM_TIME_WEIGHT:g} s); a duration at or above it is feasible"
        )
    else:
        hint = f"the task without the duration did not converge either ({best.status}): see the other hints"
    verdict = dataclasses.replace(result.verdict, hints=(*result.verdict.hints, hint))
    return dataclasses.replace(result, verdict=verdict)


def _two_phases(effort_phase: str, solver: Solver, problem: TimeOptimalProblem) -> bool:
    """Whether the effort phase runs: "on", or "auto" for arms of six or more joints (where the solver has one)."""
    if problem.tf_fixed:  # the duration is given: the task's objective is the effort already
        return False
    return effort_phase == "on" or (effort_phase == "auto" and solver.effort_phase_auto and problem.dynamics.nq >= 6)


def _attempt(problem: TimeOptimalProblem, solver: Solver, warm_start) -> Outcome:
    """One backend run on ``problem`` (with the warm IPOPT restart where it applies), judged, with the start-up
    figures of the run in its counters."""
    before = stats.snapshot()
    t0 = time.perf_counter()
    solver.prepare(problem)
    tr = build(problem, jacobian=solver.probe_jacobian)
    build_s = time.perf_counter() - t0
    z0, lam0 = None, None
    if warm_start is not None:
        z0 = warm_start_point(tr, warm_start)
        same = warm_start.problem.node_mesh.points == problem.node_mesh.points and warm_start.multipliers is not None
        lam0 = warm_start.multipliers if same and warm_start.multipliers.shape == (tr.ncon,) else None
    result = solver.rescue(judged(solver.run(tr, z0, lam0)))
    raw = result.raw
    counters = {
        **raw.counters,
        "build_s": build_s,
        "solve_s": raw.wall_s,
        "solver_compile_s": raw.compile_s,
        **stats.startup_since(before),
    }
    return dataclasses.replace(
        result, raw=dataclasses.replace(raw, counters=counters), options=_options_dict(solver.options)
    )


def _options_dict(options) -> dict:
    d = options._asdict() if hasattr(options, "_asdict") else dataclasses.asdict(options)
    return {"type": type(options).__name__, **d}


def solve_batch(
    problems: list[TimeOptimalProblem],
    options=None,
    devices=None,
    batch_mode: str = "auto",
    effort_phase: str = "auto",
    effort_tol: float | None = None,
    open_loop: bool = False,
    slots: int | None = None,
    ipopt_restart: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Solution]:
    """Solve many tasks of one robot structure (same model, nodes, bounds) in one compiled ipm call.

    ``devices`` and ``batch_mode`` as in :func:`jaxocp.sweep` (sharding over devices; vmap, lax.map, or
    "continuous": ``slots`` tasks in flight, a stopped one's slot taking the next task from the queue; by
    default 1024 on an accelerator, 64 on a CPU; ``progress`` gets a line of text after its compile and each
    round of a few iterations, and after the host has judged each batch's members and rescued the stalled ones);
    ``effort_phase``/``effort_tol`` as in :func:`solve`: phase 2 runs as a second batch through the same
    executable (t_f bounds and effort weight are traced), for the members whose phase 1 qualifies.
    ``ipopt_restart``: members that stop at the acceptable level get one warm IPOPT restart on the host, and
    members whose run stalled ("infeasible") one IPOPT solve from their initial guess
    (:func:`jaxocp.solvers.phases.ipopt_rescue`; solver "ipm+ipopt" when it converges).
    Tasks that avoid collisions start from their best clear candidate path and share one set of kept geom pairs;
    the members whose dense check fails go on in rounds, batched as well (:mod:`jaxocp.collision.rounds`).
    """

    def rescued(raws) -> list[Outcome]:
        t0 = time.perf_counter()
        results = judged_many(raws)
        if progress is not None:
            progress(f"judged {len(results)} members in {time.perf_counter() - t0:.1f} s")
        if not ipopt_restart:
            return results
        t0 = time.perf_counter()
        results = [ipm.rescue(r) for r in results]
        if progress is not None:
            progress(f"IPOPT rescue of stalled members in {time.perf_counter() - t0:.1f} s")
        return results

    problems = list(problems)
    ipm = IPM() if options is None else IPM(options)
    effort_tol = ipm.effort_tol if effort_tol is None else effort_tol
    _check_effort_args(effort_phase, effort_tol)
    for p in problems:
        ipm.check(p)
    members = dict(options=options, devices=devices, batch_mode=batch_mode, slots=slots, progress=progress)
    if any(p.collision is not None and p.collision.active for p in problems):
        problems, starts = batch_starts(problems)

        def solve_members(members_, warm_starts):
            """One batched solve of ``members_`` (sharing their kept pairs) from ``warm_starts``."""
            members_ = share_pairs(members_)
            z0 = np.stack([warm_start_point(make_layout(p), w) for p, w in zip(members_, warm_starts, strict=True)])
            lam = [w.multipliers for w in warm_starts]
            lam0 = np.stack(lam) if all(x is not None for x in lam) else None
            return rescued(run_ipm_members(members_, z0=z0, lam0=lam0, **members))

        firsts = batch_rounds(solve_members(problems, [g for _, g, _ in starts]), starts, solve_members)
    else:
        firsts = rescued(run_ipm_members(problems, **members))
    out = list(firsts)
    if _two_phases(effort_phase, ipm, problems[0]):
        reports = [phases.phase1_report(s, effort_tol) for s in firsts]
        go = [i for i, s in enumerate(firsts) if phases.qualifies(s)]
        if go:
            pinned = [phases.pinned(firsts[i], effort_tol) for i in go]
            if pinned[0].collision is not None and pinned[0].collision.active:  # rounds may have kept more pairs
                pinned = share_pairs(pinned)
            z0 = np.stack([firsts[i].z for i in go])
            lam0 = np.stack([firsts[i].multipliers for i in go])
            # a continuous batch of fewer members runs on phase 1's slots: its executables, no second compile
            first_slots = min(len(problems), slots or batching.default_slots(batching.resolve_devices(devices)))
            second = members | {"slots": first_slots, "pad_slots": True}
            seconds = rescued(run_ipm_members(pinned, z0=z0, lam0=lam0, **second))
            for i, second in zip(go, seconds, strict=True):
                reports[i] = phases.phase2_report(reports[i], second)
                out[i] = second if second.converged else firsts[i]
        out = [phases.combined(f, o, r) for f, o, r in zip(firsts, out, reports, strict=True)]
    return assemble_many(out, open_loop)


def _check_effort_args(effort_phase, effort_tol) -> None:
    if effort_phase not in EFFORT_PHASES:
        raise JaxocpInputError(f"effort_phase must be one of {list(EFFORT_PHASES)}, got {effort_phase!r}")
    if not (isinstance(effort_tol, int | float) and 0.0 < effort_tol <= 1e-2):
        raise JaxocpInputError(f"effort_tol must be a relative tolerance in (0, 1e-2], got {effort_tol!r}")
