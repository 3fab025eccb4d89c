"""Plain-language reasons why a task cannot be solved, when the cause is simple to state.

Checked after a solve that did not converge (and by :func:`infeasibility_hints` on demand): a t_f upper bound
below what the speed limits allow, and a start or goal at rest that the actuators cannot hold against gravity
(and the other passive forces) within their bounds.
"""

from __future__ import annotations

from jaxocp.mesh import in_batches
from jaxocp.problem import TF_BOUNDS

import jax.numpy as jnp
import numpy as np


def speed_limit_time(problem) -> tuple[float, int]:
    """(s, joint index): the shortest t_f the joint speed limits allow for the distance each joint travels."""
    dq = problem.qf - problem.q0
    vmax = np.where(dq >= 0, problem.qd_bounds[:, 1], -problem.qd_bounds[:, 0])
    times = np.abs(dq) / np.maximum(vmax, 1e-300)
    j = int(np.argmax(times))
    return float(times[j]), j


HOLD_STEP = 1e-3
"""Central-difference step of :func:`holding_controls`, per unit of a control's half range (at least 1): f is
affine in the controls of a rigid arm, so the difference is exact up to round-off (~1e-13 / 1e-3 relative)."""


def holding_controls(problem) -> np.ndarray:
    """Controls (2, nu) that hold the start and the goal state with zero acceleration (least squares).

    df/du comes from central differences of f itself at the two states, evaluated in batches of the problem's
    node count on the f executable every solve compiles for its verification: no Jacobian executable is
    compiled for a hint (a cold one costs 10-20 s on two cores).
    """
    dyn, n, nq, nu = problem.dynamics, problem.node_batch, problem.dynamics.nq, problem.dynamics.nu
    lo, hi = np.asarray(problem.u_bounds, float).T
    half = np.where(np.isfinite(hi - lo), 0.5 * (hi - lo), 1.0)
    h = HOLD_STEP * np.maximum(1.0, half)
    U = np.concatenate([np.zeros((1, nu)), np.diag(h), -np.diag(h)])  # u = 0, then +h_j e_j, then -h_j e_j
    X = np.repeat(np.stack([problem.x0, problem.xf]), len(U), axis=0)
    F = np.asarray(in_batches(dyn.node_rhs, (X, np.tile(U, (2, 1))), jnp.float64(problem.load_kg), n))
    F = F[:, nq:].reshape(2, 2 * nu + 1, -1)  # (state, evaluation, nq): the accelerations
    B = (F[:, 1 : 1 + nu] - F[:, 1 + nu :]) / (2.0 * h)[None, :, None]  # (state, nu, nq): d qdd / du_j
    return np.stack([np.linalg.lstsq(B[k].T, -F[k, 0], rcond=None)[0] for k in range(2)])


def infeasibility_hints(problem) -> list[str]:
    """Reasons, in words, why ``problem`` may have no solution (empty when none of the simple causes holds)."""
    hints = []
    names = problem.dynamics.joint_names
    t_speed, j = speed_limit_time(problem)
    if problem.tf_bounds[1] < t_speed:
        hints.append(
            f"t_f is bounded by {problem.tf_bounds[1]:g} s, but joint {names[j]} needs at least {t_speed:.4g} s "
            f"to travel {abs(problem.qf[j] - problem.q0[j]):.4g} rad at its speed limit"
        )
    elif problem.tf_bounds[1] < TF_BOUNDS[1]:  # a duration the user gave: it may be below the minimum time
        hints.append(
            f"t_f is {'fixed at' if problem.tf_fixed else 'bounded by'} {problem.tf_bounds[1]:g} s: below the task's "
            "minimum time no motion exists; solve without the duration (--tf / --tf-max, tf_bounds) for the "
            f"minimum time (the speed limits alone allow {problem.tf_speed_bound:.4g} s)"
        )
    try:
        held = holding_controls(problem)
    except Exception:  # noqa: BLE001  (a hint must never hide the solver's own result)
        return hints
    actuators = problem.dynamics.actuator_names
    for label, u, qd in (("start", held[0], problem.qd0), ("goal", held[1], problem.qdf)):
        if np.any(qd != 0):
            continue
        lo, hi = problem.u_bounds[:, 0], problem.u_bounds[:, 1]
        over = np.maximum(u - hi, lo - u)
        k = int(np.argmax(over))
        if over[k] > 1e-9 * max(1.0, abs(hi[k])):
            hints.append(
                f"holding the {label} at rest against gravity needs {actuators[k]} = {u[k]:.4g}, outside its "
                f"bounds [{lo[k]:g}, {hi[k]:g}]: the actuator is too weak to hold this pose at "
                f"{problem.load_kg:g} kg, so a plan must leave or reach it while falling, which the other bounds "
                f"usually forbid"
            )
    return hints
