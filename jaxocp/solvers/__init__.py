"""Solvers for the transcribed minimum-time NLP, behind one entry point :func:`solve`."""

from __future__ import annotations

import time

from jaxocp import executable_store
from jaxocp.compile_cache import STATS
from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import interpolate
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solution import Solution
from jaxocp.transcription import Transcription, build

import numpy as np

SOLVERS = ("ipopt", "ipm", "al")


def warm_start_point(tr: Transcription, previous: Solution) -> np.ndarray:
    """z for ``tr`` from an earlier solution: its t_f, and its q, qd, u interpolated to the new LGL nodes.

    The boundary states always come from ``tr``'s problem, so a solution of a nearby task also serves.
    """
    if previous.problem.node_mesh.segments == 1:
        tau_old = 2.0 * previous.t / previous.tf - 1.0
        x_old = np.concatenate([previous.q, previous.qd], axis=1)
        X = interpolate(tau_old, x_old, tr.mesh.tau)
        U = interpolate(tau_old, previous.u, tr.mesh.tau)
    else:  # the earlier mesh's polynomials at the new nodes, placed by the new mesh's fractions
        v = previous.interpolate(0.5 * (tr.mesh.tau + 1.0) * previous.tf)
        X, U = np.concatenate([v["q"], v["qd"]], axis=1), v["u"]
    prob = tr.problem
    X = np.clip(X, prob.x_lower, prob.x_upper)
    U = np.clip(U, prob.u_lower, prob.u_upper)
    X[0], X[-1] = prob.x0, prob.xf
    return tr.pack(float(np.clip(previous.tf, *prob.tf_bounds)), X, U)


EFFORT_PHASES = ("auto", "on", "off")
EFFORT_PHASE_WEIGHT = 1.0
"""Weight (s) of the mean squared scaled control in phase 2, where t_f is held within its tolerance."""
EFFORT_PHASE_TOL = 1e-6
"""Default relative tolerance on t_f in phase 2 with IPOPT: t_f may rise to t_f* (1 + tol) and no further."""
EFFORT_PHASE_TOL_IPM = 1e-4
"""The ipm's default: with t_f held within 1e-6 of phase 1's its phase 2 does not converge (R3M1, 7 kg, 20
nodes: 300 iterations, KKT error stuck at 1.3e-5, measured, also with the lower t_f bound moved 1e-4 or 1e-3
away); within 1e-4 it converges in 61 iterations. IPOPT converges at 1e-6 (26 iterations)."""


def _effort_tol(effort_tol: float | None, solver: str) -> float:
    if effort_tol is not None:
        return effort_tol
    return EFFORT_PHASE_TOL_IPM if solver == "ipm" else EFFORT_PHASE_TOL


def solve(
    problem: TimeOptimalProblem,
    solver: str = "ipopt",
    warm_start: Solution | None = None,
    options=None,
    open_loop: bool = True,
    effort_phase: str = "auto",
    effort_tol: float | None = None,
) -> Solution:
    """Solve a minimum-time problem.

    Args:
      problem: the task and model.
      solver: "ipopt" (reference: IPOPT with exact sparse JAX derivatives) or "ipm" (the JAX primal-dual
        interior point: one jit-compiled function, vmappable; see :func:`solve_batch`) or "al" (augmented
        Lagrangian + jaxopt L-BFGS-B: fast and approximate, stalls 0.5-2 % above the optimum; honest status).
      warm_start: an earlier :class:`Solution` (any node count, any solver) to start from; with the same node
        count its multipliers are reused as well.
      options: solver options (``IpoptOptions`` for IPOPT, ``IPMOptions`` for ipm, ``ALOptions`` for al).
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
        :data:`EFFORT_PHASE_TOL_IPM`).
    """
    if solver not in SOLVERS:
        raise JaxocpInputError(f"unknown solver {solver!r}; available: {list(SOLVERS)}")
    if not isinstance(problem, TimeOptimalProblem):
        raise JaxocpInputError(f"problem must be a TimeOptimalProblem, got {type(problem).__name__}")
    effort_tol = _effort_tol(effort_tol, solver)
    _check_effort_args(effort_phase, effort_tol)
    _check_path_solver(problem, solver)
    _check_mesh_solver(problem, solver)
    two_phase = effort_phase == "on" or (effort_phase == "auto" and solver != "al" and problem.dynamics.nq >= 6)
    sol = _solve_once(problem, solver, warm_start, options, open_loop and not two_phase)
    if not two_phase:
        return sol
    return _effort_phase(sol, solver, options, open_loop, effort_tol)


STARTUP_KEYS = ("build_s", "traced_s", "export_loaded_s", "compiled_s", "executables_loaded", "prefetched_used",
                "prefetch_wait_s")  # fmt: skip
"""``Solution.timings`` entries of start-up work: a two-phase solve reports their sums over both phases."""


def _solve_once(problem, solver, warm_start, options, open_loop) -> Solution:
    before = dict(STATS)
    stored_before = dict(executable_store.STATS)
    t0 = time.perf_counter()
    tr = build(problem)
    build_s = time.perf_counter() - t0
    z0, lam0 = None, None
    if warm_start is not None:
        z0 = warm_start_point(tr, warm_start)
        same = warm_start.problem.node_mesh.points == problem.node_mesh.points and warm_start.multipliers is not None
        lam0 = warm_start.multipliers if same and warm_start.multipliers.shape == (tr.ncon,) else None
    if solver == "al":
        from jaxocp.solvers.al import ALOptions as kind
        from jaxocp.solvers.al import solve_al

        sol = solve_al(tr, z0=z0, options=_checked(options, kind, solver), open_loop=open_loop)
    elif solver == "ipm":
        from jaxocp.solvers.ipm import IPMOptions as kind
        from jaxocp.solvers.ipm import solve_ipm
        from jaxocp.solvers.ipopt import restart_from

        sol = restart_from(solve_ipm(tr, z0=z0, lam0=lam0, options=_checked(options, kind, solver), open_loop=False))
        if open_loop:
            from jaxocp.solution import attach_open_loop

            attach_open_loop(sol)
    else:
        from jaxocp.solvers.ipopt import IpoptOptions as kind
        from jaxocp.solvers.ipopt import solve_ipopt

        sol = solve_ipopt(tr, z0=z0, options=_checked(options, kind, solver), lam0=lam0, open_loop=open_loop)
    object.__setattr__(sol, "options", _options_dict(options or kind()))
    sol.timings.update(
        build_s=build_s,
        solve_s=sol.wall_s,
        solver_compile_s=sol.compile_s,
        traced_s=STATS["trace_s"] - before["trace_s"],
        export_loaded_s=STATS["load_s"] - before["load_s"],
        compiled_s=STATS["compile_s"] - before["compile_s"],
        executables_loaded=executable_store.STATS["stored_loaded"] - stored_before["stored_loaded"],
        prefetched_used=executable_store.STATS["prefetch_used"] - stored_before["prefetch_used"],
        prefetch_wait_s=executable_store.STATS["prefetch_wait_s"] - stored_before["prefetch_wait_s"],
    )
    return sol


def control_effort(sol: Solution) -> float:
    """Mean squared scaled control (dimensionless, 0..1): the quantity phase 2 minimises."""
    prob = sol.problem
    zu = (sol.u - 0.5 * (prob.u_lower + prob.u_upper)) / (0.5 * (prob.u_upper - prob.u_lower))
    return float(np.mean(zu**2))


def max_control_rate(sol: Solution) -> float:
    """Largest |du/dt| of the exported (piecewise-linear) controls, in control units per s."""
    dt = np.diff(sol.t)
    step = dt > 0  # a mesh junction's two nodes share one time: the control may jump there
    return float(np.max(np.abs(np.diff(sol.u, axis=0))[step] / dt[step, None]))


ACCEPTABLE_DEFECT = 1e-5
"""Largest raw defect of an "acceptable" phase 1 that phase 2 may start from (phase 2 restores feasibility)."""


def _qualifies(first: Solution) -> bool:
    """Whether phase 2 may start from this phase-1 result: a converged and verified point, or one at the
    acceptable level (t_f optimal to the acceptable tolerance, nearly feasible)."""
    if first.status == "converged":
        return first.verification.meets()
    return first.status == "acceptable" and first.max_defect <= ACCEPTABLE_DEFECT and first.max_bound_violation == 0


def _pinned(first: Solution, tol: float) -> TimeOptimalProblem:
    """Phase 2's problem: t_f in [t_f*, t_f* (1 + tol)] (t_f* (1 - tol) below after an acceptable phase 1,
    whose t_f is optimal to that level only), the effort weight of phase 2."""
    prob = first.problem
    lo = first.tf if first.status == "converged" else first.tf * (1.0 - tol)
    hi = min(first.tf * (1.0 + tol), prob.tf_bounds[1])
    lo = max(lo, prob.tf_bounds[0])
    return prob.replace(
        tf_bounds=(lo, hi), effort_weight=EFFORT_PHASE_WEIGHT, tf_guess=float(np.clip(first.tf, lo, hi))
    )


def _phase1_report(first: Solution, tol: float) -> dict:
    return {
        "tol": tol,
        "tf_phase1": first.tf,
        "status_phase1": first.status,
        "iterations_phase1": first.iterations,
        "restarted_phase1": first.timings.get("restarted"),
        "effort_phase1": control_effort(first),
        "max_du_dt_phase1": max_control_rate(first),
        "used": f"phase 1 (phase 2 skipped: phase 1 ended {first.status})",
    }


def _phase2_report(report: dict, second: Solution) -> None:
    report.update(
        tf_phase2=second.tf,
        status_phase2=second.status,
        iterations_phase2=second.iterations,
        effort_phase2=control_effort(second),
        max_du_dt_phase2=max_control_rate(second),
        solve_s_phase2=second.wall_s,
        used="phase 2" if second.converged else f"phase 1 (phase 2 ended {second.status})",
    )


def _effort_phase(first: Solution, solver: str, options, open_loop: bool, tol: float) -> Solution:
    """Phase 2: t_f held within tol of phase 1's, the control effort minimised from phase 1's point."""
    report = _phase1_report(first, tol)
    if not _qualifies(first):
        return _finish(first, first, report, open_loop)
    second = _solve_once(_pinned(first, tol), solver, first, options, False)
    _phase2_report(report, second)
    return _finish(first, second if second.converged else first, report, open_loop)


def _finish(first: Solution, chosen: Solution, report: dict, open_loop: bool) -> Solution:
    """The chosen phase's solution, on the user's problem, with both phases' figures and the open-loop check."""
    from jaxocp.solution import attach_open_loop

    if chosen is not first:
        # the user's problem (its own t_f bounds and effort weight); phase 2's bounds lie inside them
        object.__setattr__(chosen, "problem", first.problem)
        if first.status != "converged":  # t_f is optimal to phase 1's acceptable level only: say so
            object.__setattr__(chosen, "status", first.status)
        for key in STARTUP_KEYS:
            chosen.timings[key] = chosen.timings.get(key, 0.0) + first.timings.get(key, 0.0)
        chosen.timings["solve_s"] = first.wall_s + chosen.wall_s
        object.__setattr__(chosen, "wall_s", first.wall_s + chosen.wall_s)
        object.__setattr__(chosen, "iterations", first.iterations + chosen.iterations)
        object.__setattr__(chosen, "compile_s", first.compile_s + chosen.compile_s)
        object.__setattr__(chosen, "phase1_z", np.asarray(first.z))
    if report is not None:
        object.__setattr__(chosen, "effort_phase", report)
    if open_loop:
        attach_open_loop(chosen)
    return chosen


def _checked(options, kind, solver: str):
    if options is not None and not isinstance(options, kind):
        raise JaxocpInputError(f"options for solver {solver!r} must be {kind.__name__}, got {type(options).__name__}")
    return options


def _options_dict(options) -> dict:
    import dataclasses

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
    slots: int = 64,
    ipopt_restart: bool = True,
) -> list[Solution]:
    """Solve many tasks of one robot structure (same model, nodes, bounds) in one compiled ipm call.

    ``devices`` and ``batch_mode`` as in :func:`jaxocp.sweep` (sharding over devices; vmap, lax.map, or
    "continuous": ``slots`` tasks in flight, a stopped one's slot taking the next task from the queue);
    ``effort_phase``/``effort_tol`` as in :func:`solve`: phase 2 runs as a second batch through the same
    executable (t_f bounds and effort weight are traced), for the members whose phase 1 qualifies.
    ``ipopt_restart``: members that stop at the acceptable level get one warm IPOPT restart on the host
    (:func:`jaxocp.solvers.ipopt.restart_from`; solver "ipm+ipopt" when it converges).
    """
    from jaxocp.solvers.ipm import solve_ipm_batch
    from jaxocp.solvers.ipopt import restart_from

    def rescued(sols: list[Solution]) -> list[Solution]:
        return [restart_from(s) for s in sols] if ipopt_restart else sols

    problems = list(problems)
    effort_tol = _effort_tol(effort_tol, "ipm")
    _check_effort_args(effort_phase, effort_tol)
    for p in problems:
        _check_path_solver(p, "ipm")
        _check_mesh_solver(p, "ipm")
    firsts = rescued(solve_ipm_batch(problems, options=options, devices=devices, batch_mode=batch_mode, slots=slots))
    two_phase = effort_phase == "on" or (effort_phase == "auto" and problems[0].dynamics.nq >= 6)
    if not two_phase:
        if open_loop:
            for s in firsts:
                _finish(s, s, None, True)
        return firsts
    reports = [_phase1_report(s, effort_tol) for s in firsts]
    go = [i for i, s in enumerate(firsts) if _qualifies(s)]
    out = list(firsts)
    if go:
        pinned = [_pinned(firsts[i], effort_tol) for i in go]
        z0 = np.stack([firsts[i].z for i in go])
        lam0 = np.stack([firsts[i].multipliers for i in go])
        seconds = rescued(
            solve_ipm_batch(
                pinned, options=options, z0=z0, devices=devices, batch_mode=batch_mode, lam0=lam0, slots=slots
            )
        )
        for i, second in zip(go, seconds, strict=True):
            _phase2_report(reports[i], second)
            out[i] = second if second.converged else firsts[i]
    for i, s in enumerate(firsts):
        out[i] = _finish(s, out[i], reports[i], open_loop)
    return out


def _check_path_solver(problem: TimeOptimalProblem, solver: str) -> None:
    from jaxocp.path_limits import has_path_limits

    if has_path_limits(problem) and solver != "ipopt":
        raise JaxocpInputError(f"jerk_max and udot_max need solver 'ipopt' (inequality rows), got {solver!r}")


def _check_mesh_solver(problem: TimeOptimalProblem, solver: str) -> None:
    if problem.mesh is not None and solver != "ipopt":
        raise JaxocpInputError(f"a multi-segment mesh needs solver 'ipopt' (free segment durations), got {solver!r}")
    if problem.mesh is not None:
        from jaxocp.path_limits import has_path_limits

        if has_path_limits(problem):
            raise JaxocpInputError("jerk_max and udot_max work on one LGL segment: leave out the mesh")


def _check_effort_args(effort_phase, effort_tol) -> None:
    if effort_phase not in EFFORT_PHASES:
        raise JaxocpInputError(f"effort_phase must be one of {list(EFFORT_PHASES)}, got {effort_phase!r}")
    if not (isinstance(effort_tol, int | float) and 0.0 < effort_tol <= 1e-2):
        raise JaxocpInputError(f"effort_tol must be a relative tolerance in (0, 1e-2], got {effort_tol!r}")
