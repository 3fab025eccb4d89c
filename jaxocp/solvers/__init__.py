"""Solvers for the transcribed minimum-time NLP, behind one entry point :func:`solve`."""

from __future__ import annotations

import time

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
    tau_old = 2.0 * previous.t / previous.tf - 1.0
    x_old = np.concatenate([previous.q, previous.qd], axis=1)
    X = interpolate(tau_old, x_old, tr.lgl.tau)
    U = interpolate(tau_old, previous.u, tr.lgl.tau)
    prob = tr.problem
    X = np.clip(X, prob.x_lower, prob.x_upper)
    U = np.clip(U, prob.u_lower, prob.u_upper)
    X[0], X[-1] = prob.x0, prob.xf
    return tr.pack(float(np.clip(previous.tf, *prob.tf_bounds)), X, U)


def solve(
    problem: TimeOptimalProblem,
    solver: str = "ipopt",
    warm_start: Solution | None = None,
    options=None,
    open_loop: bool = True,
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
    """
    if solver not in SOLVERS:
        raise JaxocpInputError(f"unknown solver {solver!r}; available: {list(SOLVERS)}")
    if not isinstance(problem, TimeOptimalProblem):
        raise JaxocpInputError(f"problem must be a TimeOptimalProblem, got {type(problem).__name__}")
    before = dict(STATS)
    t0 = time.perf_counter()
    tr = build(problem)
    build_s = time.perf_counter() - t0
    z0, lam0 = None, None
    if warm_start is not None:
        z0 = warm_start_point(tr, warm_start)
        same = warm_start.problem.nodes == problem.nodes and warm_start.multipliers is not None
        lam0 = warm_start.multipliers if same and warm_start.multipliers.shape == (tr.ncon,) else None
    if solver == "al":
        from jaxocp.solvers.al import ALOptions as kind
        from jaxocp.solvers.al import solve_al

        sol = solve_al(tr, z0=z0, options=_checked(options, kind, solver), open_loop=open_loop)
    elif solver == "ipm":
        from jaxocp.solvers.ipm import IPMOptions as kind
        from jaxocp.solvers.ipm import solve_ipm

        sol = solve_ipm(tr, z0=z0, lam0=lam0, options=_checked(options, kind, solver), open_loop=open_loop)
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
    )
    return sol


def _checked(options, kind, solver: str):
    if options is not None and not isinstance(options, kind):
        raise JaxocpInputError(f"options for solver {solver!r} must be {kind.__name__}, got {type(options).__name__}")
    return options


def _options_dict(options) -> dict:
    import dataclasses

    d = options._asdict() if hasattr(options, "_asdict") else dataclasses.asdict(options)
    return {"type": type(options).__name__, **d}


def solve_batch(
    problems: list[TimeOptimalProblem], options=None, devices=None, batch_mode: str = "auto"
) -> list[Solution]:
    """Solve many tasks of one robot structure (same model, nodes, bounds) in one compiled ipm call.

    ``devices`` and ``batch_mode`` as in :func:`jaxocp.sweep` (sharding over devices; vmap or lax.map).
    """
    from jaxocp.solvers.ipm import solve_ipm_batch

    return solve_ipm_batch(list(problems), options=options, devices=devices, batch_mode=batch_mode)
