"""Simulation of a plan under its exported controls: every node interval integrated on its own, and the whole
motion open loop in C MuJoCo. What a user executes is the exported trajectory (:mod:`jaxocp.trajectory`), so
both runs take its controls, never the collocation polynomial's unless the plan is jerk- or rate-limited."""

from __future__ import annotations

import time
from collections.abc import Callable

from jaxocp.trajectory import chunked, export_interp, sample_states

import numpy as np


def rk4_step(f: Callable[[np.ndarray, int], np.ndarray], x: np.ndarray, h) -> np.ndarray:
    """One classical Runge-Kutta step of length h (s; a scalar, or a column (rows, 1) per row of x).

    ``f(x, stage)`` is the state derivative at the step's start (stage 0), its middle (1, 2) and its end (3).
    """
    k1 = f(x, 0)
    k2 = f(x + 0.5 * h * k1, 1)
    k3 = f(x + 0.5 * h * k2, 2)
    k4 = f(x + h * k3, 3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def interval_check(sol, substeps: int = 16) -> dict:
    """The continuous-time error between the nodes: every node interval [t_k, t_k+1] integrated with RK4
    (``substeps`` steps) from the node state X_k under the exported controls, compared with X_k+1.

    ``sol``: a :class:`~jaxocp.solution.Solution` or :class:`~jaxocp.trajectory.NodeTrajectory`. Returns the
    largest error in q (rad) and qd (rad/s), the worst interval's error relative to the state bounds' half
    ranges (the mesh-refinement indicator, ``max_rel_error``, and ``rel_error`` per interval), and the worst
    bound violation of these integrated arcs (rad, rad/s). The model is evaluated with the solver's own node
    function (batches of ``nodes`` states), so nothing new is compiled.
    """
    prob = sol.problem
    dyn = prob.dynamics
    nq = dyn.nq
    x = np.concatenate([sol.q, sol.qd], axis=1)[:-1]  # start of every interval, (n-1, nx)
    h = np.diff(sol.t) / substeps  # (n-1,)
    t0 = sol.t[:-1]
    # the interval's own end is its left limit (on a mesh the next segment's controls start at a junction)
    end = sol.t[1:] - 1e-12 * sol.tf
    worst = np.zeros(2 * nq)
    lo, hi = prob.x_lower, prob.x_upper
    for j in range(substeps):
        t = t0 + j * h
        stage_t = (t, t + 0.5 * h, t + 0.5 * h, np.minimum(t + h, end))

        def f(xs: np.ndarray, stage: int, stage_t=stage_t) -> np.ndarray:
            u = sample_states(sol, stage_t[stage])["u"]  # the exported controls at the stage time
            return chunked(dyn.node_rhs, xs, u, prob.load_kg, prob.node_batch)

        x = rk4_step(f, x, h[:, None])
        worst = np.maximum(worst, np.max(np.maximum(x - hi, lo - x), axis=0))
    err = np.abs(x - np.concatenate([sol.q, sol.qd], axis=1)[1:])
    half = 0.5 * (hi - lo)
    rel = np.max(err / half, axis=1)
    return {
        "substeps": substeps,
        "controls": "exported (" + export_interp(sol) + ")",
        "max_q_error_rad": float(err[:, :nq].max()),
        "max_qd_error_rad_s": float(err[:, nq:].max()),
        "max_rel_error": float(rel.max()),
        "worst_interval": int(np.argmax(rel)),
        "rel_error": rel.tolist(),
        "max_q_violation": float(max(worst[:nq].max(), 0.0)),
        "max_qd_violation": float(max(worst[nq:].max(), 0.0)),
    }


def open_loop_check(sol, steps: int = 4000) -> dict:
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
        + ("the LGL polynomial (jerk/rate-limited plan)" if prob.has_path_limits else "piecewise linear")
        + ", within the bounds",
        "steps": steps,
        "terminal_q_error_rad": q_err.tolist(),
        "terminal_qd_error_rad_s": qd_err.tolist(),
        "max_terminal_q_error_rad": float(q_err.max()),
        "max_terminal_qd_error_rad_s": float(qd_err.max()),
    }


def simulate(sol) -> tuple[dict | None, dict | None, dict]:
    """Both runs of a plan: (the interval integration, or None for models without exact derivatives such as
    FMUs, slow to evaluate; the open-loop run, or None for models without an MJCF file; their times in s).

    Single solves run this by default; batches only with ``open_loop=True`` (0.08 s per member)."""
    timings = {}
    t0 = time.perf_counter()
    integrated = interval_check(sol) if sol.problem.dynamics.exact_hessian else None
    timings["interval_check_s"] = time.perf_counter() - t0
    if sol.problem.dynamics.mjcf_path is None:
        return integrated, None, timings
    t0 = time.perf_counter()
    open_loop = open_loop_check(sol)
    timings["open_loop_s"] = time.perf_counter() - t0
    return integrated, open_loop, timings
