"""The executable trajectory: what a controller receives between the collocation nodes, and how far it is from
the bounds and from the model's dynamics.

The LGL polynomial through the nodes leaves the bounds between them where controls switch (bang-bang arcs):
on the Table 1 task its controls reach 1.36x the voltage bound at 20 nodes. The exported trajectory is
therefore bound-preserving by construction:

* u(t): piecewise linear between the node controls (a box is convex, so every sample is inside its bounds);
* q(t): the cubic Hermite interpolant of the node positions with the node velocities as slopes, clamped to
  the position bounds; qd(t): its derivative, clamped to the velocity bounds;
* qdd(t) and the joint torques: the model's forward dynamics and actuation at (q, qd, u) of each sample.

It passes through every node exactly, so it starts at (q0, qd0) and ends at (qf, qdf). How well it obeys the
dynamics is measured by :func:`jaxocp.simulate.open_loop_check` under exactly these controls.
Units: t in s, q in rad (m), qd in rad/s, qdd in rad/s^2, u in control units, torques in N m (N).
"""

from __future__ import annotations

from dataclasses import dataclass

from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import apply_interpolation, interpolation_matrix
from jaxocp.mesh import in_batches
from jaxocp.mesh import interpolate as interpolate_mesh
from jaxocp.problem import TimeOptimalProblem

import jax.numpy as jnp
import numpy as np

INTERPOLATIONS = ("hermite", "lgl", "lgl_clamped")


def interpolate_nodes(problem: TimeOptimalProblem, tf: float, t_nodes: np.ndarray, values: dict, t_s) -> dict:
    """Node values (each (n, m)) at times t_s (s) in [0, t_f] by Lagrange interpolation: the collocation
    polynomial (one per segment on a mesh). It may leave the bounds between the nodes."""
    t_s = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
    mesh = problem.node_mesh
    if mesh.segments > 1:  # one polynomial per segment
        return {k: interpolate_mesh(mesh, t_nodes, v, t_s) for k, v in values.items()}
    tau = 2.0 * t_s / tf - 1.0
    nodes = 2.0 * t_nodes / tf - 1.0
    L = interpolation_matrix(nodes, tau)  # one matrix for every quantity
    return {k: apply_interpolation(L, v) for k, v in values.items()}


@dataclass(frozen=True, eq=False)
class NodeTrajectory:
    """A plan at its collocation nodes: t_f (s), node times t (n,) s, q (n, nq) rad, qd (n, nq) rad/s and
    u (n, nu) control units, on ``problem``. What every check between the nodes reads (a
    :class:`~jaxocp.solution.Solution` offers the same attributes)."""

    problem: TimeOptimalProblem
    tf: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray

    def interpolate(self, t_s) -> dict[str, np.ndarray]:
        """q, qd, u at times t_s (s): the collocation polynomial (see :func:`interpolate_nodes`)."""
        return interpolate_nodes(self.problem, self.tf, self.t, {"q": self.q, "qd": self.qd, "u": self.u}, t_s)


def _intervals(t_nodes: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index k of the node interval [t_k, t_k+1] holding each t, its length h (s) and s = (t - t_k) / h."""
    k = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, len(t_nodes) - 2)
    h = t_nodes[k + 1] - t_nodes[k]
    return k, h, (t - t_nodes[k]) / h


def piecewise_linear(t_nodes: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of node values (n, m) at times t (s), (len(t), m)."""
    k, _, s = _intervals(t_nodes, t)
    return _linear_blend(s[:, None], values[k], values[k + 1])


def hermite(t_nodes: np.ndarray, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite interpolant of positions q (n, m) with slopes qd (n, m): (q(t), dq/dt(t))."""
    k, h, s = _intervals(t_nodes, t)
    return _hermite_blend(s[:, None], h[:, None], q[k], q[k + 1], qd[k], qd[k + 1])


def _linear_blend(s: np.ndarray, v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
    return v0 * (1 - s) + v1 * s


def _hermite_blend(s, h, q0, q1, v0, v1) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity at s in [0, 1] of the interval of length h (s) from (q0, v0) to (q1, v1)."""
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    pos = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    vel = (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1
    return pos, vel


def default_interp(problem: TimeOptimalProblem) -> str:
    """The interpolation a plan of ``problem`` exports with by default (see :func:`export_interp`)."""
    if problem.has_path_limits:
        return "lgl"
    return "lgl_clamped" if problem.free_breakpoints else "hermite"


def export_interp(sol, interp: str = "auto") -> str:
    """The interpolation an export uses: "auto" is the smooth LGL polynomial for a jerk- or rate-limited plan
    (the limits hold on it between the nodes, see :mod:`jaxocp.transcription.paths`), the segments' polynomials
    clamped to the bounds on a mesh of free durations ("lgl_clamped": its breakpoints sit at the switches, so the
    polynomials are smooth and accurate between the nodes) and "hermite" otherwise (a task with waypoints too: its
    legs, and a fixed mesh's segments, export as single moves do)."""
    if interp == "auto":
        return default_interp(sol.problem)
    if interp not in INTERPOLATIONS:
        raise JaxocpInputError(f"interp must be one of {['auto', *INTERPOLATIONS]}, got {interp!r}")
    return interp


def sample_states(sol, t: np.ndarray, interp: str = "auto") -> dict[str, np.ndarray]:
    """q, qd, u of a solution at times t (s) in [0, t_f] (see the module docstring); ``interp="lgl"`` gives the
    collocation polynomial instead (not bound-preserving unless the plan has jerk or rate limits; "auto" picks,
    see :func:`export_interp`)."""
    interp = export_interp(sol, interp)
    t = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, sol.tf)
    prob = sol.problem
    if interp == "lgl":
        # not clamped: a jerk- or rate-limited plan's polynomial is held inside its bounds between the nodes to
        # ~1e-4 of a range (jaxocp.transcription.paths), and clamping that would put kinks (jerk spikes) into it
        return sol.interpolate(t)
    if interp == "lgl_clamped":
        v = sol.interpolate(t)
        return {
            k: np.clip(v[k], b[:, 0], b[:, 1])
            for k, b in (("q", prob.q_bounds), ("qd", prob.qd_bounds), ("u", prob.u_bounds))
        }
    q, qd = hermite(sol.t, sol.q, sol.qd, t)
    return _clamped(prob, q, qd, piecewise_linear(sol.t, sol.u, t))


def _clamped(prob: TimeOptimalProblem, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
    """The exported trajectory's samples: q, qd, u clamped to the problem's bounds (last axis: the joints)."""
    return {
        "q": np.clip(q, prob.q_bounds[:, 0], prob.q_bounds[:, 1]),
        "qd": np.clip(qd, prob.qd_bounds[:, 0], prob.qd_bounds[:, 1]),
        "u": np.clip(u, prob.u_bounds[:, 0], prob.u_bounds[:, 1]),
    }


def dynamics_at(
    dyn, q: np.ndarray, qd: np.ndarray, u: np.ndarray, load_kg: float, chunk: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """qdd (rad/s^2) and joint torques (N m) of the model at samples (len, nq), evaluated ``chunk`` samples at a
    time (with chunk = the node count the solver's own node functions serve, so nothing new is traced)."""

    X = np.concatenate([q, qd], axis=1)
    qdd = chunked(dyn.node_rhs, X, u, load_kg, chunk)[:, dyn.nq :]
    return qdd, chunked(dyn.node_torques, X, u, load_kg, chunk)


def chunked(fn, X: np.ndarray, U: np.ndarray, load_kg: float, chunk: int) -> np.ndarray:
    """``fn(X, U, load)`` of a node function over any number of rows, ``chunk`` rows at a time (the last chunk
    padded), so only the executable for ``chunk`` nodes is ever used."""
    return np.asarray(in_batches(fn, (X, U), jnp.float64(load_kg), chunk))


def sample(sol, t, interp: str = "auto", with_dynamics: bool = True) -> dict[str, np.ndarray]:
    """The trajectory at times t (s): t, q, qd, u and, with ``with_dynamics``, qdd and tau from the model."""
    t = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, sol.tf)
    out = {"t": t, **sample_states(sol, t, interp)}
    if with_dynamics:
        p = sol.problem
        out["qdd"], out["tau"] = dynamics_at(p.dynamics, out["q"], out["qd"], out["u"], p.load_kg, chunk=p.node_batch)
    return out


def sample_times(tf: float, rate_hz: float) -> np.ndarray:
    """0, 1/rate, 2/rate, ... < t_f, then t_f itself (s): a controller's grid that ends exactly at the goal."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise JaxocpInputError(f"rate_hz must be a finite number > 0 Hz, got {rate_hz!r}")
    count = int(np.floor(tf * rate_hz * (1 - 1e-12))) + 1
    return np.append(np.arange(count) / rate_hz, tf)


def export_times(sol, rate_hz: float) -> np.ndarray:
    """The times (s) an export samples: :func:`sample_times` at ``rate_hz`` and, for a task with waypoints, the
    time of every waypoint (a leg's end), so the exported samples pass each waypoint exactly."""
    t = sample_times(sol.tf, rate_hz)
    if not sol.problem.via:
        return t
    mesh = sol.problem.node_mesh
    return np.union1d(t, sol.t[mesh.starts[1:]])


def between_nodes_check(sol, per_interval: int = 20) -> dict:
    """Bound violations of the exported (Hermite) trajectory and of the LGL polynomial, sampled at
    ``per_interval`` points inside every node interval (see :func:`between_nodes_many`)."""
    return between_nodes_many([sol], per_interval)[0]


def between_nodes_many(sols: list, per_interval: int = 20) -> list[dict]:
    """:func:`between_nodes_check` of each plan. Plans of one shape (node count, mesh, bounds) are sampled
    together along a leading member axis: the same operations, element by element, as one plan alone (so the
    same figures), at a fraction of the per-plan cost of many small NumPy calls (a batch's judging)."""
    out: list[dict | None] = [None] * len(sols)
    groups: dict = {}
    for i, sol in enumerate(sols):
        p = sol.problem
        bounds = (np.asarray(b).tobytes() for b in (p.q_bounds, p.qd_bounds, p.u_bounds))
        groups.setdefault((len(sol.t), p.node_mesh.segments, *bounds), []).append(i)
    for members in groups.values():
        for i, report in zip(members, _between_group([sols[i] for i in members], per_interval), strict=True):
            out[i] = report
    return out


def _between_group(group: list, per_interval: int) -> list[dict]:
    """:func:`between_nodes_check` of plans of one shape, stacked: node times T (M, n), samples t (M, S)."""
    prob = group[0].problem
    s = np.linspace(0.0, 1.0, per_interval + 2)[1:-1]
    T = np.stack([sol.t for sol in group])
    tf = np.array([sol.tf for sol in group])[:, None]
    Q, QD, U = (np.stack([getattr(sol, k) for sol in group]) for k in ("q", "qd", "u"))
    t = (T[:, :-1, None] + s[None, None] * np.diff(T, axis=1)[:, :, None]).reshape(len(group), -1)
    t = np.clip(t, 0.0, tf)  # as sample_states clips
    rows, h, frac = _member_intervals(T, t)

    def at(A, shift):  # node values A (M, n, m) at each sample's interval start (shift 0) or end (1): (M, S, m)
        return np.take(A.reshape(-1, A.shape[-1]), rows + shift, axis=0)

    q, qd = _hermite_blend(frac[..., None], h[..., None], at(Q, 0), at(Q, 1), at(QD, 0), at(QD, 1))
    exported = _clamped(prob, q, qd, _linear_blend(frac[..., None], at(U, 0), at(U, 1)))
    if prob.node_mesh.segments == 1:  # the collocation polynomial of each plan, as interpolate_nodes has it
        L = interpolation_matrix(2.0 * T / tf - 1.0, 2.0 * t / tf - 1.0)  # (M, S, n)
        poly = {"q": L @ Q, "qd": L @ QD, "u": L @ U}
    else:  # one polynomial per segment: plan by plan
        each = [sol.interpolate(t[j]) for j, sol in enumerate(group)]
        poly = {key: np.stack([e[key] for e in each]) for key in ("q", "qd", "u")}
    reports = zip(_violations(prob, exported), _violations(prob, poly), strict=True)
    return [{"samples": int(t.shape[1]), "hermite": a, "lgl": b} for a, b in reports]


def _member_intervals(T: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_intervals` of each member (node times T (M, n), times t (M, S)): the interval's first node as a
    row of the members' nodes stacked (member * n + k), its length h (s) and s = (t - t_k) / h."""
    parts = [_intervals(Tj, tj) for Tj, tj in zip(T, t, strict=True)]
    k, h, s = (np.stack([part[i] for part in parts]) for i in range(3))
    return k + T.shape[1] * np.arange(T.shape[0])[:, None], h, s


def _violations(prob, values: dict) -> list[dict[str, float]]:
    """:func:`bound_violations` of each member: ``values`` q, qd, u of shape (M, samples, m)."""
    out = [{} for _ in range(values["q"].shape[0])]
    for key, b in (("q", prob.q_bounds), ("qd", prob.qd_bounds), ("u", prob.u_bounds)):
        # the extremes over the samples first: rounding is monotone, so max(v - hi) = max(v) - hi and
        # max |v - c| = max(|max(v) - c|, |min(v) - c|) hold exactly
        top, low = np.max(values[key], axis=1), np.min(values[key], axis=1)  # (M, m)
        over = np.max(np.maximum(top - b[:, 1], b[:, 0] - low), axis=1)
        centre, half = b.mean(axis=1), 0.5 * (b[:, 1] - b[:, 0])
        ratio = np.max(np.maximum(np.abs(top - centre), np.abs(low - centre)) / half, axis=1)
        for j, o in enumerate(out):
            o[f"max_{key}_violation"] = float(max(over[j], 0.0))
            o[f"max_{key}_ratio"] = float(ratio[j])
    return out


def bound_violations(sol, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> dict[str, float]:
    """Worst violation of each bound kind over samples (rad, rad/s, control units; 0 inside) and the worst
    excursion |value - centre| / half-width of each (<= 1 inside; for symmetric bounds |value| / bound)."""
    return _violations(sol.problem, {"q": q[None], "qd": qd[None], "u": u[None]})[0]
