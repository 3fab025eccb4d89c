"""Derivatives of the optimal final time with respect to the problem's parameters, without re-solving.

At a local optimum z* of  min f(z)  s.t.  c(z; theta) = 0,  lo(theta) <= z <= hi(theta)  that satisfies the usual
regularity conditions (linearly independent active constraint gradients, second-order sufficiency, strict
complementarity), implicit differentiation of the KKT conditions gives the derivative of the optimal value as the
partial derivative of the Lagrangian (the envelope theorem):

    d f* / d theta = mu^T dc/dtheta (z*; theta) + nu_lo^T dlo/dtheta - nu_hi^T dhi/dtheta,

with the multipliers mu of the defects and nu >= 0 of the active bounds. jaxocp recomputes the multipliers at
the returned point (least squares on the inactive variables' stationarity, the active bounds being those the
point touches to ``active_tol``), so the figure does not depend on which solver produced the point, and reports
the stationarity residual beside it. For the pure minimum-time problem f = t_f, so this is d t_f* / d theta.

theta holds the payload mass (kg), the state and control bounds (rad, rad/s, control units) and offsets of any MJX
model fields (``body_mass``, ``actuator_gear``, ``dof_armature``, ...). :func:`optimal_tf` wraps a solve in a
custom VJP with this rule, so ``jax.grad`` of a function of the optimal t_f works, and ``jax.vmap`` runs one
solve per member (a host callback) with the derivatives batched.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solution import Solution
from jaxocp.transcription import Task, Transcription, build, task_of, tasks_of
from jaxocp.transcription.dense import dense_jacobian

import jax
import jax.numpy as jnp
import numpy as np

BOUND_PARAMETERS = ("load_kg", "u_bounds", "qd_bounds", "q_bounds")
SHORTHANDS = {"u_max": "u_bounds", "qd_max": "qd_bounds", "q_max": "q_bounds"}
ACTIVE_TOL = 1e-5
"""A variable within this distance of a bound (in the scaled units where the bound interval is [-1, 1]) counts as
on it."""


@dataclass(frozen=True)
class Sensitivity:
    """Derivatives of the optimum at a solution.

    Attributes:
      values: parameter name -> derivative of ``of`` in s per unit of the parameter (s/kg, s/V, s/(rad/s), s/rad,
        s per unit of an MJCF field); bounds give (n, 2) arrays [d/d lower, d/d upper], the shorthands
        ``u_max``/``qd_max``/``q_max`` the derivative for a symmetric limit +-v (d/d upper - d/d lower).
      of: the differentiated quantity ("t_f (s)", or the objective when the problem has an effort weight).
      stationarity: largest |gradient of the Lagrangian| over the free variables at the recomputed multipliers
        (s per scaled unit): how well the point satisfies the KKT conditions the formula assumes.
      active_bounds: number of variables on a bound.
      min_bound_multiplier: the most negative bound multiplier (s per scaled unit); clearly negative values mean
        the point is not a KKT point of the pure problem.
    """

    values: dict
    of: str
    stationarity: float
    active_bounds: int
    min_bound_multiplier: float
    notes: tuple[str, ...] = field(default=())

    def __getitem__(self, name: str):
        return self.values[name]

    def to_dict(self) -> dict:
        return {
            "values": {k: np.asarray(v).tolist() for k, v in self.values.items()},
            "of": self.of,
            "stationarity": self.stationarity,
            "active_bounds": self.active_bounds,
            "min_bound_multiplier": self.min_bound_multiplier,
            "notes": list(self.notes),
        }


# ---- the parameters as a pytree ----------------------------------------------------------------------------
def nominal_theta(problem: TimeOptimalProblem, model_fields: tuple[str, ...] = (), model=None) -> dict:
    """theta at the problem's values: load (kg), bounds ((n, 2) arrays) and zero offsets of the named MJX fields
    (``model``: the problem's MjModel if already loaded)."""
    theta = {
        "load_kg": jnp.asarray(problem.load_kg, jnp.float64),
        "u_bounds": jnp.asarray(problem.u_bounds),
        "qd_bounds": jnp.asarray(problem.qd_bounds),
        "q_bounds": jnp.asarray(problem.q_bounds),
    }
    if model_fields:
        model = _mjmodel(problem) if model is None else model
        theta["model"] = {f: jnp.zeros(getattr(model, f).shape) for f in model_fields}
    return theta


def _mjmodel(problem: TimeOptimalProblem):
    dyn = problem.dynamics
    model = dyn.mjmodel(problem.load_kg) if dyn.rhs_model is not None else None
    if model is None:
        raise JaxocpInputError(
            f"MJCF parameters need an MJX model; {dyn.name} is a {dyn.kind!r} model (use dynamics='mjx')"
        )
    return model


def _rhs(problem: TimeOptimalProblem, theta: dict):
    from jaxocp.dynamics.base import Params

    dyn, delta = problem.dynamics, theta.get("model")
    if delta:
        return lambda x, u: dyn.rhs_model(x, u, Params(theta["load_kg"]), delta)
    return lambda x, u: dyn.rhs(x, u, Params(theta["load_kg"]))


def _defects(tr: Transcription, z, task: Task, theta: dict):
    """Scaled defects (n nx,) with the dynamics at theta (scales fixed at the transcription's)."""
    tf, X, U = tr.unpack(z, task)
    F = jax.vmap(_rhs(tr.problem, theta))(X, U)
    return tr.scaled_defects(tf, X, F)


def _jacobian(tr: Transcription, z, task: Task, theta: dict):
    """Dense scaled defect Jacobian (n nx, nz) with the dynamics at theta, from per-node blocks."""
    tf, X, U = tr.unpack(z, task)
    f = _rhs(tr.problem, theta)
    F = jax.vmap(f)(X, U)
    JX, JU = jax.vmap(jax.jacfwd(f, argnums=(0, 1)))(X, U)
    return dense_jacobian(tr, tr.jacobian_blocks(tf, F, JX, JU))


def _z_bounds(tr: Transcription, theta: dict, task: Task):
    """Bounds of z (nz,) in the transcription's fixed scaling, as functions of theta's bounds."""
    n = tr.n
    xl = jnp.concatenate([theta["q_bounds"][:, 0], theta["qd_bounds"][:, 0]])
    xu = jnp.concatenate([theta["q_bounds"][:, 1], theta["qd_bounds"][:, 1]])
    ul, uu = theta["u_bounds"][:, 0], theta["u_bounds"][:, 1]

    def scaled(x, u, t):
        zx = jnp.tile((x - tr.x_center) / tr.x_scale, n - 2)
        zu = jnp.tile((u - tr.u_center) / tr.u_scale, n)
        return jnp.concatenate([(t / tr.tf_scale)[None], zx, zu])

    return scaled(xl, ul, task.tf_bounds[0]), scaled(xu, uu, task.tf_bounds[1])


def multipliers(tr: Transcription, z, task: Task, theta: dict, active_tol: float = ACTIVE_TOL):
    """KKT multipliers at z: (mu (n nx,), nu_lo (nz,), nu_hi (nz,), stationarity residual, active count)."""
    lo, hi = _z_bounds(tr, theta, task)
    at_lo, at_hi = z - lo <= active_tol, hi - z <= active_tol
    free = ~(at_lo | at_hi)
    J = _jacobian(tr, z, task, theta)
    g = tr.objective_grad(jnp.asarray(z), task)
    A = jnp.where(free[:, None], J.T, 0.0)
    mu = jnp.linalg.lstsq(A, -jnp.where(free, g, 0.0))[0]
    r = g + J.T @ mu
    nu_lo, nu_hi = jnp.where(at_lo, r, 0.0), jnp.where(at_hi, -r, 0.0)
    stationarity = jnp.max(jnp.where(free, jnp.abs(r), 0.0))
    return mu, nu_lo, nu_hi, stationarity, jnp.sum(~free)


def lagrangian_theta(tr: Transcription, z, task: Task, mu, nu_lo, nu_hi, theta: dict):
    """The parts of the Lagrangian that depend on theta (its theta-gradient is d f*/d theta)."""
    lo, hi = _z_bounds(tr, theta, task)
    return mu @ _defects(tr, z, task, theta) + nu_lo @ lo - nu_hi @ hi


def envelope_gradient(tr: Transcription, z, task: Task, theta: dict, active_tol: float = ACTIVE_TOL):
    """(d f*/d theta as a pytree like theta, stationarity, active count, min bound multiplier) at z (pure JAX)."""
    mu, nu_lo, nu_hi, stat, active = multipliers(tr, z, task, theta, active_tol)
    grad = jax.grad(lambda th: lagrangian_theta(tr, z, task, mu, nu_lo, nu_hi, th))(theta)
    return grad, stat, active, jnp.minimum(jnp.min(nu_lo), jnp.min(nu_hi))


# ---- public entry points -----------------------------------------------------------------------------------
def parameter_names(problem: TimeOptimalProblem, wrt) -> tuple[list[str], tuple[str, ...]]:
    """Validate ``wrt`` (see :func:`sensitivity`): (the names, the MJX model fields they need)."""
    if isinstance(wrt, str):
        wrt = (wrt,)
    wrt = list(wrt)
    if not wrt:
        raise JaxocpInputError("wrt must name at least one parameter")
    fields = []
    model = None
    for name in wrt:
        if name in BOUND_PARAMETERS or name in SHORTHANDS:
            continue
        from jaxocp.dynamics.mjcf_model import model_parameter

        try:
            model = _mjmodel(problem) if model is None else model
            fields.append(model_parameter(model, name)[0])
        except JaxocpInputError as exc:
            raise JaxocpInputError(f"wrt: {exc} (or one of {list(BOUND_PARAMETERS) + list(SHORTHANDS)})") from None
    return wrt, tuple(dict.fromkeys(fields))


def _pick(model, grad: dict, name: str):
    if name in BOUND_PARAMETERS:
        return np.asarray(grad[name]) if name != "load_kg" else float(grad[name])
    if name in SHORTHANDS:
        g = np.asarray(grad[SHORTHANDS[name]])
        return g[:, 1] - g[:, 0]
    from jaxocp.dynamics.mjcf_model import model_parameter

    fld, row = model_parameter(model, name)
    g = np.asarray(grad["model"][fld])
    return g if row is None else (float(g[row]) if g.ndim == 1 else g[row])


def sensitivity(solution: Solution, wrt=("load_kg",), active_tol: float = ACTIVE_TOL) -> Sensitivity:
    """d t_f* / d theta at a converged solution, by the envelope theorem (see the module docstring).

    Args:
      solution: a converged (or acceptable) :class:`Solution`. After an effort phase the derivative is taken at
        phase 1's minimum-time point (``Solution.phase1_z``): phase 2's point has t_f pinned, not minimised.
      wrt: names among "load_kg" (s/kg), "u_bounds", "qd_bounds", "q_bounds" ((n, 2): d/d lower, d/d upper),
        "u_max", "qd_max", "q_max" (a symmetric limit), and MJX model fields "FIELD" or "FIELD[NAME]"
        (e.g. "body_mass[arm3]" in s/kg, "actuator_gear[u2]" (row of 6), "dof_armature[q1]" in s/(kg m^2)).
      active_tol: distance (scaled units) within which a variable counts as on its bound.

    The figures are derivatives along the local optimum the solver found: where the task has several local
    optima, a re-solve at a changed parameter may jump to another one (seen on R3M1 near 7 kg).
    """
    return sensitivities([solution], wrt, active_tol)[0]


def sensitivities(solutions: list[Solution], wrt=("load_kg",), active_tol: float = ACTIVE_TOL) -> list[Sensitivity]:
    """:func:`sensitivity` for many solutions of one problem structure (same model, nodes, bounds), in one
    ``jax.vmap``-ed, compiled evaluation."""
    solutions = list(solutions)
    if not solutions:
        raise JaxocpInputError("sensitivities need at least one solution")
    for sol in solutions:
        if not isinstance(sol, Solution):
            raise JaxocpInputError(f"solution must be a jaxocp Solution, got {type(sol).__name__}")
        if sol.status not in ("converged", "acceptable"):
            raise JaxocpInputError(
                f"sensitivities need an optimum: a solution ended {sol.status!r} (need converged or acceptable)"
            )
    first = solutions[0].problem
    if first.has_path_limits:
        raise JaxocpInputError("sensitivities of jerk- or rate-limited plans are not supported (their inequality rows)")
    if any(s.problem.mesh is not None for s in solutions):
        raise JaxocpInputError("sensitivities work on one LGL segment: this solution is on a multi-segment mesh")
    key = (first.dynamics.cache_key or id(first.dynamics), first.nodes, first.bounds_key)
    for sol in solutions[1:]:
        p = sol.problem
        if (p.dynamics.cache_key or id(p.dynamics), p.nodes, p.bounds_key) != key:
            raise JaxocpInputError("sensitivities of several solutions need one model, node count and bounds")
    names, fields = parameter_names(first, wrt)
    tr = build(first)
    stack = lambda *xs: jnp.stack(xs)  # noqa: E731
    tasks = tasks_of([s.problem for s in solutions])
    model = _mjmodel(first) if fields else None  # loaded once: the solutions share one model
    thetas = jax.tree.map(stack, *[nominal_theta(s.problem, fields, model) for s in solutions])
    z = jnp.asarray(np.stack([s.z if s.phase1_z is None else s.phase1_z for s in solutions]))
    run = jax.jit(jax.vmap(lambda z, t, th: envelope_gradient(tr, z, t, th, active_tol)))
    grads, stat, active, nu_min = run(z, tasks, thetas)
    out = []
    for i, sol in enumerate(solutions):
        grad = jax.tree.map(lambda a, i=i: a[i], grads)
        of, notes = "t_f (s)", ()
        if sol.problem.effort_weight:
            w = sol.problem.effort_weight
            of = f"t_f + {w:g} s * mean squared scaled control: the problem's objective (s)"
            notes = ("the problem has an effort weight: this is the derivative of its objective, not of t_f alone",)
        if sol.effort_phase is not None and sol.phase1_z is None:
            notes += ("phase 1's point is not in this solution (a file from an older version): phase 2's used",)
        out.append(
            Sensitivity(
                values={name: _pick(model, grad, name) for name in names},
                of=of,
                stationarity=float(stat[i]),
                active_bounds=int(active[i]),
                min_bound_multiplier=float(nu_min[i]),
                notes=notes,
            )
        )
    return out


def apply_theta(problem: TimeOptimalProblem, theta: dict) -> TimeOptimalProblem:
    """The problem with theta's load, bounds and MJX field offsets (a new model when offsets are nonzero)."""
    changes = {}
    for fld, delta in (theta.get("model") or {}).items():
        delta = np.asarray(delta)
        if np.any(delta != 0):
            changes[fld] = getattr(_mjmodel(problem), fld) + delta
    prob = problem
    if changes:
        from jaxocp.dynamics.mjx import with_changes

        prob = prob.replace(dynamics=with_changes(problem.dynamics, changes))
    return prob.replace(
        load_kg=float(theta["load_kg"]),
        u_bounds=np.asarray(theta["u_bounds"]),
        qd_bounds=np.asarray(theta["qd_bounds"]),
        q_bounds=np.asarray(theta["q_bounds"]),
    )


def optimal_tf(problem: TimeOptimalProblem, theta: dict | None = None, solver: str = "ipopt", **solve_kwargs):
    """The minimum time t_f* (s) of ``problem`` with parameters ``theta`` (see :func:`nominal_theta`; missing
    keys keep the problem's values), differentiable: ``jax.grad`` uses the envelope rule of
    :func:`sensitivity` (no re-solve), ``jax.vmap`` solves each member in turn on the host. A solve that does
    not converge returns NaN (and so do its derivatives). ``solve_kwargs`` go to :func:`jaxocp.solve`
    (``open_loop`` defaults to False here)."""
    from jaxocp.pipeline import solve

    base = nominal_theta(problem, tuple((theta or {}).get("model", {})))
    theta = {**base, **(theta or {})}
    solve_kwargs.setdefault("open_loop", False)
    tr = build(problem)
    task = task_of(problem)

    def host(th):
        th = jax.tree.map(np.asarray, th)
        sol = solve(apply_theta(problem, th), solver=solver, **solve_kwargs)
        if sol.status not in ("converged", "acceptable"):
            return np.float64(np.nan), np.full(tr.nz, np.nan)
        return np.float64(sol.tf), tr.pack(sol.tf, np.concatenate([sol.q, sol.qd], 1), sol.u)

    shapes = (jax.ShapeDtypeStruct((), jnp.float64), jax.ShapeDtypeStruct((tr.nz,), jnp.float64))

    def solved(th):
        return jax.pure_callback(host, shapes, th, vmap_method="sequential")

    @jax.custom_vjp
    def tf_star(th):
        return solved(th)[0]

    def fwd(th):
        tf, z = solved(th)
        return tf, (th, z)

    gradient = jax.jit(lambda z, th: envelope_gradient(tr, z, task, th)[0])

    def bwd(res, g):
        th, z = res
        return (jax.tree.map(lambda a: g * a, gradient(z, th)),)

    tf_star.defvjp(fwd, bwd)
    return tf_star(theta)
