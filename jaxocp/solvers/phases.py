"""What runs around a backend: the warm IPOPT restart of a result that stopped just short, and the effort phase
that makes the controls a minimum-time solution leaves free unique. Both combine judged results
(:class:`~jaxocp.verify.Outcome`); neither builds a solution.
"""

from __future__ import annotations

import dataclasses

from jaxocp._cache.stats import STARTUP
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solvers.ipopt import run_ipopt
from jaxocp.transcription import build
from jaxocp.verify import Outcome, judge, judge_many

import numpy as np

RESTART_STATUSES = ("acceptable", "tolerance_not_met")
"""Results that get one warm restart: IPOPT's "acceptable" level, and its success whose raw defect is above
jaxocp's 1e-8 check (the check runs on jaxocp's scaling, IPOPT's test on its own)."""
RESTART_DEFECT = 1e-4
"""Largest raw defect of such a result that a warm restart may repair."""
STALLED_STATUS = "infeasible"
"""The ipm's status for a run whose constraint violation stalled far from feasibility. The ipm has no restoration
phase, so that proves nothing about the task: such a member gets one cold IPOPT solve (:func:`ipopt_rescue`)."""

EFFORT_PHASES = ("auto", "on", "off")
EFFORT_PHASE_WEIGHT = 1.0
"""Weight (s) of the mean squared scaled control in phase 2, where t_f is held within its tolerance."""
EFFORT_PHASE_TOL = 1e-6
"""Default relative tolerance on t_f in phase 2 with IPOPT: t_f may rise to t_f* (1 + tol) and no further."""
EFFORT_PHASE_TOL_IPM = 1e-4
"""The ipm's default: with t_f held within 1e-6 of phase 1's its phase 2 does not converge (R3M1, 7 kg, 20
nodes: 300 iterations, KKT error stuck at 1.3e-5, also with the lower t_f bound moved 1e-4 or 1e-3 away);
within 1e-4 it converges in 61 iterations. IPOPT converges at 1e-6 (26 iterations)."""
ACCEPTABLE_DEFECT = 1e-5
"""Largest raw defect of an "acceptable" phase 1 that phase 2 may start from (phase 2 restores feasibility)."""
STARTUP_KEYS = ("build_s", *STARTUP)
"""``Solution.timings`` entries of start-up work: a two-phase solve reports their sums over both phases."""


def judged(raw) -> Outcome:
    """A backend's raw result with its verdict."""
    return Outcome(raw, judge(raw))


def judged_many(raws) -> list[Outcome]:
    """:func:`judged` of a batch's results (the model evaluated for all of them together where that pays, see
    :func:`jaxocp.verify.judge_many`)."""
    raws = list(raws)
    return [Outcome(r, v) for r, v in zip(raws, judge_many(raws), strict=True)]


# ---- the warm IPOPT restart -------------------------------------------------------------------------------------
def restartable(result: Outcome) -> bool:
    return (
        result.status in RESTART_STATUSES
        and result.multipliers is not None
        and result.verification.max_defect <= RESTART_DEFECT
    )


def ipopt_rescue(result: Outcome) -> Outcome:
    """What follows an ipm run: the warm IPOPT restart of :func:`ipopt_restart` where it applies; a run that
    stalled (:data:`STALLED_STATUS`) gets one IPOPT solve from the problem's own initial guess instead (its last
    point is where the ipm got stuck). Measured: of 4096 random R3M2 tasks (20 nodes, effort weight 1e-3 s) the
    ipm stalled on one, a short move (t_f 0.068 s) that IPOPT solves from the initial guess in 45 iterations.
    Returns IPOPT's result when it converges, else ``result`` unchanged."""
    if result.status != STALLED_STATUS:
        return ipopt_restart(result)
    again = judged(run_ipopt(build(result.raw.problem)))
    return restarted(result, again, start="initial guess") if again.converged else result


def restarted(before: Outcome, again: Outcome, start: str = "warm") -> Outcome:
    """The converged restart ``again`` with the counts of both runs and ``counters["restarted"]`` saying what it
    started from (``start``: "warm", from ``before``'s point, or "initial guess"); solver "ipopt", or
    "ipm+ipopt" after another solver."""
    report = {
        "by": "ipopt",
        "start": start,
        "status_before": before.status,
        "defect_before": before.max_defect,
        "tf_before": before.tf,
        "iterations_before": before.iterations,
        "restart_s": again.wall_s,
        "restart_compile_s": again.compile_s,
        "restart_iterations": again.iterations,
    }
    raw = dataclasses.replace(
        again.raw,
        solver=before.solver if before.solver == "ipopt" else f"{before.solver}+ipopt",
        iterations=before.iterations + again.iterations,
        wall_s=before.wall_s + again.wall_s,
        compile_s=before.compile_s + again.compile_s,
        counters={**before.raw.counters, **again.raw.counters, "restarted": report},
    )
    return dataclasses.replace(again, raw=raw, options=before.options)


def ipopt_restart(result: Outcome, options=None, same_rows: bool = False) -> Outcome:
    """One warm IPOPT restart of ``result`` (its z and multipliers, on its own problem) when it is
    :func:`restartable` (never one at the iteration cap: that one never met the acceptable tolerance).

    ``same_rows``: an IPOPT result restarted on its own transcription with every row's multipliers and
    ``options``; otherwise another solver's result, on a transcription built anew, with the default options.
    Returns the restart when it converges (see :func:`restarted`), else ``result`` unchanged. Measured on R3M1
    random tasks: IPOPT's own "acceptable" results (84-738 iterations, dual infeasibility stuck near 1e-7 while
    the Hessian regularisation grows) all converge in 11-29 more iterations, at a t_f no higher than before;
    the ipm's own warm restart of its "acceptable" members runs to its 300-iteration cap again (its barrier and
    Cholesky-based inertia correction do not settle where the free joints' controls flatten the reduced
    Hessian), IPOPT's converges.
    """
    if not restartable(result):
        return result
    raw = result.raw
    if same_rows:
        again = judged(run_ipopt(raw.transcription, z0=raw.z, options=options, lam0=raw.row_multipliers))
    else:
        again = judged(run_ipopt(build(raw.problem), z0=raw.z, lam0=raw.multipliers))
    return restarted(result, again) if again.converged else result


# ---- the effort phase -------------------------------------------------------------------------------------------
def control_effort(sol) -> float:
    """Mean squared scaled control (dimensionless, 0..1): the quantity phase 2 minimises."""
    prob = sol.problem
    zu = (sol.u - 0.5 * (prob.u_lower + prob.u_upper)) / (0.5 * (prob.u_upper - prob.u_lower))
    return float(np.mean(zu**2))


def max_control_rate(sol) -> float:
    """Largest |du/dt| of the exported (piecewise-linear) controls, in control units per s."""
    dt = np.diff(sol.t)
    step = dt > 0  # a mesh junction's two nodes share one time: the control may jump there
    return float(np.max(np.abs(np.diff(sol.u, axis=0))[step] / dt[step, None]))


def qualifies(first: Outcome) -> bool:
    """Whether phase 2 may start from this phase-1 result: a converged and verified point, or one at the
    acceptable level (t_f optimal to the acceptable tolerance, nearly feasible)."""
    if first.status == "converged":
        return first.verification.meets()
    return first.status == "acceptable" and first.max_defect <= ACCEPTABLE_DEFECT and first.max_bound_violation == 0


def pinned(first: Outcome, tol: float) -> TimeOptimalProblem:
    """Phase 2's problem: t_f in [t_f*, t_f* (1 + tol)] (t_f* (1 - tol) below after an acceptable phase 1,
    whose t_f is optimal to that level only), the effort weight of phase 2."""
    prob = first.problem
    lo = first.tf if first.status == "converged" else first.tf * (1.0 - tol)
    hi = min(first.tf * (1.0 + tol), prob.tf_bounds[1])
    lo = max(lo, prob.tf_bounds[0])
    return prob.replace(
        tf_bounds=(lo, hi), effort_weight=EFFORT_PHASE_WEIGHT, tf_guess=float(np.clip(first.tf, lo, hi))
    )


def phase1_report(first: Outcome, tol: float) -> dict:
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


def phase2_report(report: dict, second: Outcome) -> dict:
    return {
        **report,
        "tf_phase2": second.tf,
        "status_phase2": second.status,
        "iterations_phase2": second.iterations,
        "effort_phase2": control_effort(second),
        "max_du_dt_phase2": max_control_rate(second),
        "solve_s_phase2": second.wall_s,
        "used": "phase 2" if second.converged else f"phase 1 (phase 2 ended {second.status})",
    }


def combined(first: Outcome, chosen: Outcome, report: dict) -> Outcome:
    """The chosen phase's result on the user's problem, with both phases' counts and the effort report."""
    if chosen is first:
        return dataclasses.replace(first, effort_phase=report)
    counters = dict(chosen.raw.counters)
    for key in STARTUP_KEYS:
        counters[key] = counters.get(key, 0.0) + first.timings.get(key, 0.0)
    counters["solve_s"] = first.wall_s + chosen.wall_s
    # the user's problem (its own t_f bounds and effort weight); phase 2's bounds lie inside them
    raw = dataclasses.replace(
        chosen.raw,
        problem=first.problem,
        wall_s=first.wall_s + chosen.wall_s,
        iterations=first.iterations + chosen.iterations,
        compile_s=first.compile_s + chosen.compile_s,
        counters=counters,
    )
    # t_f is optimal to phase 1's acceptable level only: say so
    override = first.status if first.status != "converged" else None
    return dataclasses.replace(
        chosen, raw=raw, status_override=override, effort_phase=report, phase1_z=np.asarray(first.z)
    )
