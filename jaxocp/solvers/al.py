"""Augmented Lagrangian with jaxopt's L-BFGS-B inner solves: the fast approximate solver (jit + vmap).

    min_z  t_f + lam . c(z) + (rho / 2) |c(z)|^2   over the box l <= z <= u,   then  lam <- lam + rho c(z)

with the integral form of the defects that the solver notes found best conditioned: the n x nx defect block
is premultiplied by the invertible Q = [v^T; B pinv(D)] (v: D's left null vector with |v|_1 = 1,
B = [-1 | I]), so rows 1..N read X_k - X_0 - (t_f/2) (E f)_k with E = B pinv(D) and row 0 reads
-(t_f/2) v^T f. The penalty is held fixed (1e2-1e3 worked best) and the multipliers do the work.

Measured on this NLP (``python bench/bench_solvers.py``, ``bench/results/solvers_cpu.json``): it stalls
within 0.2-2 % of the optimum with its defects not closed (R3M2: 20 nodes 0.2 % below, 100 nodes 1.8 % above).
Its status says "converged" only when the raw defects meet the same tolerances as the other solvers;
otherwise it returns its best point with "max_iterations" and the defect it could not close.
Useful as a fast planner and as a warm start for ipm or IPOPT.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import jaxocp._setup  # noqa: F401  (x64 and XLA flags)
from jaxocp._cache.keys import structure_key
from jaxocp._cache.solves import compile_and_run
from jaxocp._cache.traces import register_types
from jaxocp.solvers.result import RawResult, Status
from jaxocp.tolerances import DEFECT_TOL
from jaxocp.transcription import Task, Transcription, task_of

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


class ALOptions(NamedTuple):
    """Augmented-Lagrangian settings."""

    rho: float = 300.0  # penalty on the scaled integral-form defects
    outer_iter: int = 40
    inner_iter: int = 400  # L-BFGS-B iterations per outer iteration
    inner_tol: float = 1e-9
    history_size: int = 10
    defect_tol: float = DEFECT_TOL  # raw-defect tolerance for "converged"


class ALResult(NamedTuple):
    z: Array
    lam: Array
    outer: Array
    inner_total: Array
    max_raw_defect: Array
    converged: Array


register_types(ALResult)


def integral_form(D: np.ndarray) -> np.ndarray:
    """Q (n x n) with Q @ (D X - (t_f/2) F) the integral-form defects (see module docstring)."""
    n = D.shape[0]
    U, S, _ = np.linalg.svd(D)
    v = U[:, -1] / np.sum(np.abs(U[:, -1]))  # left null vector: v^T D = 0
    B = np.concatenate([-np.ones((n - 1, 1)), np.eye(n - 1)], axis=1)
    return np.concatenate([v[None], B @ np.linalg.pinv(D)], axis=0)


def _jaxopt():
    """jaxopt, imported on first use (0.46 s of ``import jaxocp`` otherwise), without the warning it emits on its
    first import that it is unmaintained."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"(?i).*jaxopt.*", category=DeprecationWarning)
        import jaxopt
    return jaxopt


def make_al(tr: Transcription, options: ALOptions | None = None):
    """Return ``solve(task, z0, lam0) -> ALResult``, pure (jit- and vmap-able)."""
    jaxopt = _jaxopt()

    o = options or ALOptions()
    Q = jnp.asarray(integral_form(tr.mesh.D))

    def cons(z, task):
        return (Q @ tr.raw_defects(z, task) / tr.x_scale).ravel()

    def lagrangian(z, lam, task):
        c = cons(z, task)
        return tr.objective(z, task) + jnp.dot(lam, c) + 0.5 * o.rho * jnp.dot(c, c)

    inner = jaxopt.LBFGSB(
        fun=lagrangian, maxiter=o.inner_iter, tol=o.inner_tol, history_size=o.history_size, implicit_diff=False
    )

    def raw_defect(z, task):
        return jnp.max(jnp.abs(tr.raw_defects(z, task)))

    def solve(task: Task, z0: Array, lam0: Array) -> ALResult:
        lo, hi = tr.z_bounds(task)  # the t_f bounds are the task's (traced)
        z0 = jnp.clip(z0, lo, hi)

        def cond(s):
            _, _, k, _, err, _, _ = s
            return (k < o.outer_iter) & (err > o.defect_tol)

        def body(s):
            z, lam, k, inner_total, _, best_z, best_err = s
            z, st = inner.run(z, (lo, hi), lam, task)
            lam = lam + o.rho * cons(z, task)
            err = raw_defect(z, task)
            better = err < best_err
            return (
                z,
                lam,
                k + 1,
                inner_total + st.iter_num,
                err,
                jnp.where(better, z, best_z),
                jnp.minimum(err, best_err),
            )

        err0 = raw_defect(z0, task)
        z, lam, k, inner_total, err, best_z, best_err = jax.lax.while_loop(cond, body, (z0, lam0, 0, 0, err0, z0, err0))
        return ALResult(best_z, lam, k, inner_total, best_err, best_err <= o.defect_tol)

    return solve


def run_al(tr: Transcription, z0: np.ndarray | None = None, options: ALOptions | None = None) -> RawResult:
    """Solve one problem with AL + L-BFGS-B; "solved" only when the raw defects meet the tolerance."""
    options = options or ALOptions()
    task = task_of(tr.problem)
    z0 = jnp.asarray(tr.initial_guess() if z0 is None else z0)
    lam0 = jnp.zeros(tr.ncon)
    res, compile_s, wall_s = compile_and_run(
        ("al", structure_key(tr.problem), options), lambda: make_al(tr, options), task, z0, lam0
    )
    return RawResult(
        transcription=tr,
        problem=tr.problem,
        solver="al",
        z=np.asarray(res.z),
        multipliers=None,
        status=Status.SOLVED if bool(res.converged) else Status.MAX_ITERATIONS,
        iterations=int(res.outer),
        wall_s=wall_s,
        compile_s=compile_s,
        counters={
            "inner_iterations": int(res.inner_total),
            "max_raw_defect": float(res.max_raw_defect),
            "rho": options.rho,
        },
    )
