"""Jerk and control-rate limits, enforced on the collocation polynomial between the nodes as well as at them.

With ``jerk_max`` (rad/s^3 per joint) or ``udot_max`` (control units/s per actuator) a plan is smooth, and
its natural export is the LGL polynomial itself (``interp="lgl"``), which is C-infinity, rather than the
bound-preserving Hermite/linear export whose acceleration jumps at the nodes. The polynomial may overshoot a
bound between the constraint points by ~1e-4 of its half range; it is not clamped (a clamp would put jerk
spikes into it: 2.6x the limit, measured) and the overshoot is judged against :data:`PATH_TOL`.

So the NLP gets, besides the defects, inequality rows at the nodes and at :data:`SAMPLES_PER_INTERVAL` points
inside every node interval (the polynomial evaluated by the barycentric matrix P of
:func:`jaxocp.lgl.interpolation_matrix`, tau = 2 t / t_f - 1):

    jerk   d^2 qd / dt^2 = (4 / t_f^2) P D D Qd:   +-(P D D Qd)_j / jerk_max_j - t_f^2 / 4 <= 0,
    rate   du / dt       = (2 / t_f) P D U:        +-(P D U)_j / udot_max_j - t_f / 2 <= 0,
    bounds q, qd, u of the polynomial at the interior samples within their bounds (scaled, [-1, 1]).

The jerk is that of the exported velocity reference qd(t) (the third derivative of the motion). Every row is
affine in the node values and at most quadratic in t_f, so the Jacobian pattern is fixed and the Hessian has one
entry, (t_f, t_f). The rows are part of the transcription (:attr:`jaxocp.transcription.Transcription.paths`); of
the backends, IPOPT takes inequality rows. :func:`path_check` measures the exported trajectory densely afterwards
(what the limits are judged on).
"""

from __future__ import annotations

from dataclasses import dataclass

from jaxocp.lgl import LGL, differentiation_matrix, interpolation_matrix
from jaxocp.trajectory import bound_violations
from jaxocp.transcription.layout import Layout, Task, task_of

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array
SAMPLES_PER_INTERVAL = 16
"""Constraint points inside every node interval, besides the nodes. Measured on the R3M2 Table 1 task at 20
nodes (jerk 100 rad/s^3, or rate 100 V/s): the dense check then finds at most 1.00016x the jerk limit and
1.00088x the rate limit (4 points: 1.0036x, 1.011x; 8: 1.0011x, 1.0033x), the polynomial's controls and
velocities at most 1.2e-4 of their half range beyond their bounds (the export clamps that)."""
PATH_TOL = 1e-3
"""Relative excess of a jerk or rate limit, and excess over a bound as a fraction of its half range, measured
densely on the exported polynomial, that still verifies (it may peak between the constraint points)."""


MESH_SAMPLES_PER_INTERVAL = 4
"""On a multi-segment mesh: points inside every node interval where the segments' polynomials must keep q, qd
and u within their bounds. Without them a segment's polynomial bends across a switch inside it (far outside the
bounds between its nodes) and the free breakpoints need not move onto the switching times."""


def has_path_rows(problem) -> bool:
    """Whether the NLP has inequality rows: jerk or rate limits, or a mesh of free durations (polynomial bounds).
    The legs of a task with waypoints and the segments of a fixed mesh have none: their junctions do not move, and
    they export as single moves do (measured, R3M1 7 kg on 5 x 20 fixed points: 56 iterations, 6.2 s without
    the rows against 67 iterations, 36 s with them)."""
    return problem.has_path_limits or problem.free_breakpoints


def _interior_taus(tau: np.ndarray, per_interval: int) -> np.ndarray:
    s = np.arange(1, per_interval + 1) / (per_interval + 1)
    return (tau[:-1, None] + s[None] * np.diff(tau)[:, None]).ravel()


@dataclass(frozen=True, eq=False)
class PathRows:
    """The inequality rows of one transcription: ``values(z, task)`` (m,) within [lower, upper], the Jacobian
    pattern (rows, cols) and its values, and the one Hessian entry (t_f, t_f)."""

    tr: Layout
    P_all: np.ndarray
    P_in: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    jac_rows: np.ndarray
    jac_cols: np.ndarray
    quadratic_rows: np.ndarray
    """Rows with a -t_f^2/4 term (jerk): the only second derivatives."""
    jac_constant: np.ndarray | None = None
    """The Jacobian values at (jac_rows, jac_cols) that do not depend on z: every column past the durations (the
    rows are affine in the node values); the durations' columns (t_f on one segment) hold 0 here."""

    @property
    def m(self) -> int:
        return self.lower.size

    def values(self, z: Array, task: Task) -> Array:
        tr, prob = self.tr, self.tr.problem
        tf, X, U = tr.unpack(z, task)
        nq = prob.dynamics.nq
        zX = (X - tr.x_center) / tr.x_scale
        zU = (U - tr.u_center) / tr.u_scale
        D = jnp.asarray(tr.mesh.D)
        rows = [
            (jnp.asarray(self.P_in) @ zX).T.ravel(),  # q, qd of the polynomial at interior samples (per state)
            (jnp.asarray(self.P_in) @ zU).T.ravel(),
        ]
        if prob.udot_max is not None:
            rate = (jnp.asarray(self.P_all) @ (D @ U)) / jnp.asarray(prob.udot_max)
            rows += [(rate - 0.5 * tf).T.ravel(), (-rate - 0.5 * tf).T.ravel()]
        if prob.jerk_max is not None:
            jerk = (jnp.asarray(self.P_all) @ (D @ (D @ X[:, nq:]))) / jnp.asarray(prob.jerk_max)
            rows += [(jerk - 0.25 * tf**2).T.ravel(), (-jerk - 0.25 * tf**2).T.ravel()]
        return jnp.concatenate(rows)

    def jacobian_values(self, z: Array, task: Task) -> Array:
        """Jacobian values at (jac_rows, jac_cols): the constant part plus the durations' columns, by forward mode
        along those S directions alone (all nz directions took ~100 ms a call on a 5 x 20 mesh)."""
        S = self.tr.segments
        head = jax.jacfwd(lambda d: self.values(z.at[:S].set(d), task))(z[:S])
        at = self.jac_cols < S
        return jnp.asarray(self.jac_constant).at[at].set(head[self.jac_rows[at], self.jac_cols[at]])

    def hessian_tf(self, z: Array, lam: Array) -> Array:
        """d^2 (lam . values) / dz_0^2: -tf_scale^2 / 2 times the sum of the jerk rows' multipliers."""
        return -0.5 * self.tr.tf_scale**2 * jnp.sum(lam[self.quadratic_rows])


def build_path_rows(tr: Layout, per_interval: int | None = None) -> PathRows | None:
    """The path rows of ``tr``'s problem (``per_interval`` points inside every node interval, default
    :data:`SAMPLES_PER_INTERVAL`, on a mesh :data:`MESH_SAMPLES_PER_INTERVAL`), or None when it has neither a jerk
    nor a rate limit nor a multi-segment mesh."""
    prob = tr.problem
    if not has_path_rows(prob):
        return None
    if prob.mesh is not None:  # the polynomial bounds only: one block per segment, on its own tau_s
        per_interval = MESH_SAMPLES_PER_INTERVAL if per_interval is None else int(per_interval)
        blocks = []
        for sl, p in zip(prob.mesh.slices(), prob.mesh.points, strict=True):
            local = LGL.create(p).tau
            block = np.zeros(((p - 1) * per_interval, tr.n))
            block[:, sl] = interpolation_matrix(local, _interior_taus(local, per_interval))
            blocks.append(block)
        P_in = np.concatenate(blocks)
        P_all = np.zeros((0, tr.n))
    else:
        per_interval = SAMPLES_PER_INTERVAL if per_interval is None else int(per_interval)
        tau = tr.mesh.tau
        inner = _interior_taus(tau, per_interval)
        P_in = interpolation_matrix(tau, inner)
        P_all = interpolation_matrix(tau, np.sort(np.concatenate([tau, inner])))
    nx, nu, nq = tr.nx, tr.nu, prob.dynamics.nq
    m_box = P_in.shape[0] * (nx + nu)
    lower = [-np.ones(m_box)]
    upper = [np.ones(m_box)]
    k = P_all.shape[0]
    count = m_box
    quad = []
    if prob.udot_max is not None:
        lower.append(np.full(2 * k * nu, -np.inf))
        upper.append(np.zeros(2 * k * nu))
        count += 2 * k * nu
    if prob.jerk_max is not None:
        lower.append(np.full(2 * k * nq, -np.inf))
        upper.append(np.zeros(2 * k * nq))
        quad = np.arange(count, count + 2 * k * nq)
        count += 2 * k * nq
    lim = PathRows(tr, P_all, P_in, np.concatenate(lower), np.concatenate(upper), None, None, np.asarray(quad, int))
    # the pattern, from the Jacobian at a random point (rows are affine in the node values: exact zeros stay zero)
    rng = np.random.default_rng(7)
    z = jnp.asarray(rng.uniform(-0.5, 0.5, tr.nz)).at[0].set(1.0 + rng.uniform())
    J = np.asarray(jax.jacfwd(lim.values)(z, task_of(prob)))
    rows, cols = np.nonzero(J)
    constant = np.where(cols < tr.segments, 0.0, J[rows, cols])
    return PathRows(
        tr, P_all, P_in, lim.lower, lim.upper, rows.astype(int), cols.astype(int), np.asarray(quad, dtype=int), constant
    )


def path_check(sol, per_interval: int = 40) -> dict:
    """The jerk (d^2 qd/dt^2 of the polynomial export) and control rates of a solution, densely between the nodes:
    the largest |value| / limit of each (<= 1 inside), the rate of the piecewise-linear export too, the bound
    excursions of the polynomial export, the largest of all these ratios and whether it is within
    :data:`PATH_TOL`. Empty without limits."""
    prob = sol.problem
    if not prob.has_path_limits:
        return {}
    tau_nodes = 2.0 * sol.t / sol.tf - 1.0
    tau = np.unique(np.concatenate([tau_nodes, _interior_taus(tau_nodes, per_interval)]))
    P = interpolation_matrix(tau_nodes, tau)
    D = differentiation_matrix(len(sol.t))
    out = {"samples": int(tau.size)}
    if prob.jerk_max is not None:
        jerk = (4.0 / sol.tf**2) * (P @ (D @ (D @ sol.qd)))
        out["max_jerk_ratio"] = float(np.max(np.abs(jerk) / prob.jerk_max))
        out["max_jerk"] = np.max(np.abs(jerk), axis=0).tolist()
    if prob.udot_max is not None:
        rate = (2.0 / sol.tf) * (P @ (D @ sol.u))
        out["max_udot_ratio"] = float(np.max(np.abs(rate) / prob.udot_max))
        linear = np.diff(sol.u, axis=0) / np.diff(sol.t)[:, None]
        out["max_udot_ratio_linear_export"] = float(np.max(np.abs(linear) / prob.udot_max))
    poly = sol.interpolate(0.5 * (tau + 1.0) * sol.tf)
    out["lgl_bounds"] = b = bound_violations(sol, poly["q"], poly["qd"], poly["u"])
    ratios = [out.get("max_jerk_ratio", 0.0), out.get("max_udot_ratio", 0.0)]
    ratios += [b["max_q_ratio"], b["max_qd_ratio"], b["max_u_ratio"]]
    out["max_ratio"] = float(max(ratios))
    out["within_limits"] = bool(max(ratios) <= 1.0 + PATH_TOL)
    return out
