"""The NLP's variables: the layout of z, its scales and bounds, and the traced task data.

Decision vector z (all entries scaled to O(1)):

    z = [ t_f / tf_scale,  (X_1..X_{n-2} - x_center) / x_scale  (interior states, (n-2) x nx),
          (U_0..U_{n-1} - u_center) / u_scale ]

with x_center, x_scale the midpoints and half-widths of the state bounds (likewise for u), so every bound
interval [lower, upper] maps to z in [-1, 1] (symmetric bounds: x_center = 0, the plain division by the bound).
On a multi-segment mesh z starts with the S segment durations and a junction's two nodes share one state.
The boundary states X_0 = x0 and X_{n-1} = xf are fixed, so the boundary conditions are eliminated rather than
posed as constraints. Everything that varies between tasks (x0, xf, load, t_f bounds, effort weight) is a traced
:class:`Task`; shapes and scales are static, so sweeps over tasks never recompile.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

from jaxocp._cache.traces import register_types
from jaxocp.dynamics.base import Array
from jaxocp.mesh import Mesh
from jaxocp.problem import TimeOptimalProblem

import jax.numpy as jnp
import numpy as np

TF_SCALE = 0.1
"""z[0] = t_f / TF_SCALE (s): t_f of the paper's robots is O(0.1-1 s)."""


class Task(NamedTuple):
    """Traced task data: start and goal states (nx,) in rad, rad/s, the payload mass (kg), the t_f bounds (2,)
    in s and the effort weight (s). Compiled solves take these as arguments, so tasks that differ only in them
    share one executable. ``clearance``: the clearance rows' samples
    (:class:`~jaxocp.transcription.clearance.ClearanceData`) where a solver traces those rows (the ipm), else
    None (no leaves)."""

    x0: Array
    xf: Array
    load_kg: Array
    tf_bounds: Array
    effort_weight: Array
    clearance: object = None


register_types(Task)


def _host_fields(problem: TimeOptimalProblem) -> tuple[np.ndarray, ...]:
    """The :class:`Task` fields of ``problem`` as host arrays (x0, xf, load, t_f bounds, effort weight)."""
    f64 = np.float64
    return (
        np.asarray(problem.x0),
        np.asarray(problem.xf),
        np.asarray(problem.load_kg, f64),
        np.asarray(problem.tf_bounds, f64),
        np.asarray(problem.effort_weight, f64),
    )


def task_of(problem: TimeOptimalProblem) -> Task:
    """The task of ``problem`` as device arrays (what a compiled solve takes)."""
    return Task(*(jnp.asarray(a) for a in _host_fields(problem)))


def host_task(problem: TimeOptimalProblem) -> Task:
    """The task of ``problem`` as NumPy arrays, for host-side checks: no eager device transfers (a batch judges
    each member on the host)."""
    return Task(*_host_fields(problem))


def tasks_of(problems) -> Task:
    """The tasks of ``problems`` stacked along a leading axis (what a batched solve takes), stacked on the host
    and sent as one array per field: a stack of one device array per task took 140 s for 8192 tasks."""
    fields = zip(*(_host_fields(p) for p in problems), strict=True)
    return Task(*(jnp.asarray(np.stack(f)) for f in fields))


@dataclass(frozen=True, eq=False)
class Layout:
    """Where each NLP variable lives in z and how it is scaled: sizes, LGL mesh, scales (units of the state
    and control bounds) and the bounds of z."""

    problem: TimeOptimalProblem
    mesh: Mesh
    x_center: np.ndarray
    x_scale: np.ndarray
    u_center: np.ndarray
    u_scale: np.ndarray
    tf_scale: float
    z_lower: np.ndarray
    z_upper: np.ndarray

    @property
    def n(self) -> int:
        return self.mesh.n

    @property
    def segments(self) -> int:
        """LGL segments S; z starts with their durations (one segment: z[0] = t_f)."""
        return self.mesh.segments

    @property
    def n_states(self) -> int:
        return self.mesh.n_states

    @property
    def nx(self) -> int:
        return self.problem.dynamics.nx

    @property
    def nu(self) -> int:
        return self.problem.dynamics.nu

    @property
    def nz(self) -> int:
        return self.segments + (self.n_states - 2) * self.nx + self.n * self.nu

    @property
    def ncon(self) -> int:
        return self.n * self.nx

    def x_col(self, i, l):
        """Column of scaled interior state X[i, l] (1 <= i <= n-2)."""
        return self.segments + (self.mesh.state_of_node[np.asarray(i)] - 1) * self.nx + np.asarray(l)

    def u_col(self, k, l):
        return self.segments + (self.n_states - 2) * self.nx + np.asarray(k) * self.nu + np.asarray(l)

    def unpack(self, z: Array, task: Task) -> tuple[Array, Array, Array]:
        """z -> (t_f in s, X (n, nx) in rad, rad/s, U (n, nu) in control units); NumPy in, NumPy out."""
        n, nx, nu, S, ns = self.n, self.nx, self.nu, self.segments, self.n_states
        xp = np if isinstance(z, np.ndarray) else jnp
        tf = z[0] * self.tf_scale if S == 1 else xp.sum(z[:S]) * self.tf_scale
        xi = z[S : S + (ns - 2) * nx].reshape(ns - 2, nx) * self.x_scale + self.x_center
        X = xp.concatenate([xp.asarray(task.x0)[None], xi, xp.asarray(task.xf)[None]], axis=0)
        if S > 1:
            X = X[self.mesh.state_of_node]
        U = z[S + (ns - 2) * nx :].reshape(n, nu) * self.u_scale + self.u_center
        return tf, X, U

    def durations(self, z: Array) -> Array:
        """Segment durations (S,) in s."""
        return z[: self.segments] * self.tf_scale

    def stage_durations(self, z: Array) -> Array:
        """What multiplies f/2 in each node's defect: t_f (a scalar) for one segment, else the duration (s) of
        each node's segment (n,)."""
        if self.segments == 1:
            return z[0] * self.tf_scale
        return self.durations(z)[self.mesh.segment_of_node]

    def node_times(self, z: np.ndarray) -> np.ndarray:
        """Node times (n,) in s of the point z."""
        return self.mesh.node_times(np.asarray(self.durations(np.asarray(z))))

    def pack(self, tf: float, X: np.ndarray, U: np.ndarray, durations: np.ndarray | None = None) -> np.ndarray:
        """(t_f, X (n, nx), U (n, nu)) -> z (numpy); the boundary rows of X are dropped (and a junction's second
        node). ``durations`` (S,) s default to t_f split by the mesh's fractions."""
        X = np.asarray(X, dtype=np.float64)
        U = np.asarray(U, dtype=np.float64)
        if self.segments > 1:
            X = X[self.mesh.state_nodes]
        T = tf * np.asarray(self.mesh.fractions) if durations is None else np.asarray(durations, dtype=np.float64)
        xs = (X[1:-1] - self.x_center) / self.x_scale
        return np.concatenate([T / self.tf_scale, xs.ravel(), ((U - self.u_center) / self.u_scale).ravel()])

    def z_bounds(self, task: Task) -> tuple[Array, Array]:
        """Bounds of z with the t_f entry from the task (traced): (lower, upper) (nz,)."""
        lo = jnp.asarray(self.z_lower).at[0].set(task.tf_bounds[0] / self.tf_scale)
        hi = jnp.asarray(self.z_upper).at[0].set(task.tf_bounds[1] / self.tf_scale)
        return lo, hi

    @cached_property
    def _u_slice(self) -> slice:
        return slice(self.segments + (self.n_states - 2) * self.nx, self.nz)

    def initial_guess(self, problem: TimeOptimalProblem | None = None) -> np.ndarray:
        """Paper Eqs. (42)-(44): states linear in the node index from x0 to xf, zero controls (the nearest
        bound where 0 is outside the control bounds), t_f guess.

        ``problem`` (default: this transcription's) may be any task of the same structure.
        """
        prob = problem or self.problem
        if prob.via:  # piecewise linear in time through the waypoints (a free velocity guessed as 0)
            q, qd = prob.knots()
            knots = np.nan_to_num(np.concatenate([q, qd], axis=1))
            t = self.mesh.node_times(np.asarray(self.mesh.fractions))
            at = t[np.r_[self.mesh.starts, self.n - 1]]
            X = np.stack([np.interp(t, at, knots[:, i]) for i in range(self.nx)], axis=1)
            U = np.broadcast_to(np.clip(0.0, prob.u_lower, prob.u_upper), (self.n, self.nu))
            return self.pack(prob.tf_initial, X, U)
        # one segment: linear in the node index (the paper's); a mesh: linear in time
        s = (np.linspace(0.0, 1.0, self.n) if self.segments == 1 else 0.5 * (self.mesh.tau + 1.0))[:, None]
        X = prob.x0[None] + s * (prob.xf - prob.x0)[None]
        U = np.broadcast_to(np.clip(0.0, prob.u_lower, prob.u_upper), (self.n, self.nu))
        return self.pack(prob.tf_initial, X, U)


def make_layout(problem: TimeOptimalProblem, tf_scale: float = TF_SCALE) -> Layout:
    """The layout of ``problem``'s NLP: scales from its bounds, and the bounds of z."""
    mesh = problem.node_mesh
    dyn = problem.dynamics
    n, nx, nu, S, ns = mesh.n, dyn.nx, dyn.nu, mesh.segments, mesh.n_states
    xl, xu, ul, uu = problem.x_lower, problem.x_upper, problem.u_lower, problem.u_upper
    x_center, x_scale = 0.5 * (xl + xu), 0.5 * (xu - xl)
    u_center, u_scale = 0.5 * (ul + uu), 0.5 * (uu - ul)
    lo = np.concatenate([np.full(S, problem.tf_bounds[0]), -np.ones((ns - 2) * nx), -np.ones(n * nu)])
    hi = -lo
    hi[:S] = problem.tf_bounds[1] / tf_scale
    # one segment: z[0] = t_f within tf_bounds; a mesh: each duration within a factor SEGMENT_RANGE of its
    # guess (t_f guess x fraction), so no segment collapses to nothing (their sum is a row of IPOPT's)
    if S == 1:
        lo[0] = problem.tf_bounds[0] / tf_scale
    elif problem.via:  # a leg lasts at least what the speed limits allow for its distance, at most t_f's bound
        lo[:S] = np.maximum(problem.leg_speed_bounds(), 1e-6) / tf_scale
        hi[:S] = problem.tf_bounds[1] / tf_scale
        dwell = np.asarray(problem.leg_kinds()) == "dwell"
        hi[:S][dwell] = lo[:S][dwell]  # a dwell lasts exactly its time
    elif mesh.fixed_durations:  # T_s = fraction_s t_f (IPOPT's rows): t_f's bounds split the same way
        lo[:S] = problem.tf_bounds[0] * np.asarray(mesh.fractions) / tf_scale
        hi[:S] = problem.tf_bounds[1] * np.asarray(mesh.fractions) / tf_scale
    else:
        guess = problem.tf_initial * np.asarray(mesh.fractions)
        lo[:S] = guess / SEGMENT_RANGE / tf_scale
        hi[:S] = np.minimum(guess * SEGMENT_RANGE, problem.tf_bounds[1]) / tf_scale
    layout = Layout(problem, mesh, x_center, x_scale, u_center, u_scale, tf_scale, lo, hi)
    knots_q, knots_qd = problem.knots()
    for j in range(1, len(knots_q) - 1):  # a waypoint fixes the junction's q (and qd when it stops or is given)
        node = int(mesh.starts[j])
        fixed = np.r_[knots_q[j], knots_qd[j]]
        cols = layout.x_col(node, np.arange(nx))
        keep = ~np.isnan(fixed)
        value = (fixed - x_center) / x_scale
        lo[cols[keep]] = hi[cols[keep]] = value[keep]
    return layout


SEGMENT_RANGE = 4.0
"""On a mesh each segment's duration stays within [guess / SEGMENT_RANGE, guess x SEGMENT_RANGE] (s), the guess
being the t_f guess times the segment's fraction: measured on Table 1, unbounded durations let segments
collapse (t_f 0.522 s instead of 0.4953 s after a refinement round)."""
