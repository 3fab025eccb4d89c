"""A primal-dual interior-point method in JAX for the transcribed minimum-time NLP (jit + vmap).

    min f(z)  s.t.  c(z) = 0,  l <= z <= u        (every variable is boxed in this NLP)

IPOPT's design, simplified to fixed shapes so that one compiled solve vmaps over tasks:
* log barrier on the box bounds, bound multipliers zl, zu, monotone (Fiacco-McCormick) barrier updates
  mu <- max(mu_floor, min(kappa mu, mu^theta)) once the barrier problem is solved to kappa_eps mu, with IPOPT's
  floor mu_floor = max(mu_min, tol / (kappa_eps + 1)) (a smaller mu only pins variables to their bounds);
* Newton steps on the primal-dual system with the exact Lagrangian Hessian W (per-node blocks from the
  transcription, scattered dense), with
  delta_w from IPOPT's inertia-correction schedule until the KKT matrix has the inertia of a local minimiser,
  tested and solved by a Cholesky factorisation of H + J^T J / delta_c (JAX has no symmetric indefinite
  factorisation), with iterative refinement to the exact Newton step;
* fraction-to-the-boundary rule tau = max(tau_min, 1 - mu) for primal and dual steps;
* IPOPT's filter line search on (|c|_1, barrier objective) with the switching condition, Armijo f-type
  steps and a second-order correction against the Maratos effect (a fixed-size filter, reset when mu changes;
  no restoration phase: a failed search takes its smallest trial step).
Under vmap each call runs as many Cholesky attempts and line-search trials as the busiest member needs;
``IPMOptions.batch_factorizations`` / ``batch_trials`` cap them per call, and a member's unfinished iteration
resumes at the next call (same iterates, more calls).
Dense linear algebra per problem is right at these sizes (a few hundred to ~2000 unknowns) and batches well
on a GPU. The loop has a fixed iteration budget and reports an honest status; finished batch members stop
changing (``vmap`` of ``lax.while_loop`` selects their old state).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

from jaxocp._cache.keys import structure_key
from jaxocp._cache.solves import compile_and_run
from jaxocp._cache.traces import register_types
from jaxocp.solvers.result import RawResult, Status
from jaxocp.transcription import Task, Transcription, task_of

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

EPS = float(np.finfo(np.float64).eps)
STATUS_CODES = {
    0: "converged",
    1: "max_iterations",
    3: "failed: non-finite",
    4: "acceptable",
    5: "infeasible",
}
"""The ipm's result codes (-1 while running). 4: the best iterate met ``acceptable_tol`` (IPOPT's "solved to
acceptable level"), either when the iteration cap was reached or after ``acceptable_iter`` iterations in a row at
the acceptable level without converging: that iterate is returned, optimal and feasible to the acceptable
tolerance, not to ``tol``."""
_STATUS = {0: Status.SOLVED, 1: Status.MAX_ITERATIONS, 3: Status.FAILED, 4: Status.ACCEPTABLE, 5: Status.INFEASIBLE}


def raw_result(tr: Transcription, res, i: int | None, wall_s: float, compile_s: float, counters: dict) -> RawResult:
    """The RawResult of one member (``i``; None for a single solve) of an :class:`IPMResult`."""
    pick = (lambda a: a) if i is None else (lambda a: a[i])
    code = int(pick(res.code))
    return RawResult(
        transcription=tr,
        problem=tr.problem,
        solver="ipm",
        z=np.asarray(pick(res.z)),
        multipliers=np.asarray(pick(res.lam)),
        status=_STATUS[code],
        message="non-finite",
        iterations=int(pick(res.iterations)),
        wall_s=wall_s,
        compile_s=compile_s,
        counters={
            "kkt_error": float(pick(res.kkt_error)),
            **({"final_mu": float(res.mu)} if i is None else {}),
            "factorizations": int(pick(res.factorizations)),
            "line_search_trials": int(pick(res.trials)),
            **counters,
        },
    )


class IPMOptions(NamedTuple):
    """Options (dimensionless unless noted); defaults follow IPOPT where it has the same option."""

    max_iter: int = 300
    tol: float = 1e-9  # scaled KKT error for convergence
    constr_tol: float = 1e-11  # max |c| of the scaled defects at convergence
    mu_init: float = 0.1
    warm_mu: float = 1e-6  # initial barrier parameter of a warm start with multipliers
    mu_min: float = 1e-11
    kappa_mu: float = 0.2
    theta_mu: float = 1.5
    kappa_eps: float = 10.0
    tau_min: float = 0.99
    bound_push: float = 1e-2
    delta_c: float = 1e-6  # dual regularisation of the inertia test; the step is refined to delta_c = 0
    refine_steps: int = 4  # iterative refinement steps of each KKT solve
    max_backtracks: int = 40
    armijo: float = 1e-8
    filter_size: int = 64
    acceptable_tol: float = 1e-6  # scaled KKT error (it bounds max |c| too) of an acceptable best iterate
    # stop "acceptable" after this many acceptable iterations in a row (IPOPT: 15); 0, the default, judges at the cap
    # only: with 15 a Table 2 member's phase 1 stopped acceptable and phase 2 then ended below its t_f
    acceptable_iter: int = 0
    stall_iter: int = 60  # iterations without a 10 % lower constraint violation that end a run "infeasible"
    stall_theta: float = 1e-4  # ... while the smallest max |c| seen stays above this
    # work per call of ``step`` (0: no limit): an iteration that needs more Cholesky attempts or line-search
    # trials goes on at the next call. Under vmap every member pays for the busiest member's inner loops; with
    # a limit an iteration of a busy member spans several calls instead (same iterates and result)
    batch_factorizations: int = 0
    batch_trials: int = 0


class IPMState(NamedTuple):
    z: Array
    lam: Array
    zl: Array
    zu: Array
    mu: Array
    delta_w: Array
    it: Array
    err: Array
    code: Array  # -1 running, else STATUS_CODES
    filt: Array  # (F, 2) filter entries (theta, phi); +inf = empty
    theta_init: Array
    best_err: Array  # smallest KKT error seen, and its iterate
    best_z: Array
    best_lam: Array
    theta_best: Array  # max |c| at the last 10 % improvement of the constraint violation
    it_best: Array  # the iteration of that improvement
    acc_count: Array  # acceptable iterations in a row
    factorizations: Array  # Cholesky attempts so far (inertia correction included)
    trials: Array  # line-search trial points so far (second-order corrections included)
    phase: Array  # 0: next call starts an iteration; 1: it resumes the inertia correction; 2: the line search
    delta_try: Array  # phase 1: the next inertia attempt's delta_w ...
    inertia_k: Array  # ... and its index in the schedule
    dz: Array  # phase 2: the Newton step (primal, constraint multipliers) being searched along ...
    dlam: Array
    ls_a: Array  # ... the next trial step size and the trials made
    ls_k: Array


class IPMResult(NamedTuple):
    z: Array
    lam: Array
    iterations: Array
    code: Array
    kkt_error: Array
    mu: Array
    factorizations: Array  # Cholesky attempts of the solve
    trials: Array  # line-search trial points of the solve


register_types(IPMResult)


def _dense_hessian(tr: Transcription, vals: Array) -> Array:
    low = jnp.zeros((tr.nz, tr.nz)).at[tr.hess_rows, tr.hess_cols].add(vals)
    return low + low.T - jnp.diag(jnp.diag(low))


def make_ipm(tr: Transcription, options: IPMOptions | None = None):
    """Return ``solve(task, z0, lam0, mu0) -> IPMResult``, a pure function to jit and vmap.

    mu0 is the initial barrier parameter (``options.mu_init`` cold, smaller for a warm start).
    """
    o = options or IPMOptions()
    # the effort weight and the t_f bounds come from the (traced) task; the Hessian values from the nodes
    # carry the dynamics only, the objective's diagonal is added from the task
    tr = dataclasses.replace(tr, effort_weight=0.0)
    nz, m = tr.nz, tr.ncon
    mu_floor = max(o.mu_min, o.tol / (o.kappa_eps + 1.0))

    def barrier(z, mu, task):
        lo, hi = tr.z_bounds(task)
        return tr.objective(z, task) - mu * jnp.sum(jnp.log(z - lo) + jnp.log(hi - z))

    def kkt_error(z, lam, zl, zu, c, J, mu, task):
        lo, hi = tr.z_bounds(task)
        rd = tr.objective_grad(z, task) + J.T @ lam - zl + zu
        s_max = 100.0
        sd = jnp.maximum(s_max, (jnp.sum(jnp.abs(lam)) + jnp.sum(zl) + jnp.sum(zu)) / (m + 2 * nz)) / s_max
        sc = jnp.maximum(s_max, (jnp.sum(zl) + jnp.sum(zu)) / (2 * nz)) / s_max
        comp = jnp.maximum(jnp.max(jnp.abs((z - lo) * zl - mu)), jnp.max(jnp.abs((hi - z) * zu - mu)))
        return jnp.maximum(jnp.maximum(jnp.max(jnp.abs(rd)) / sd, jnp.max(jnp.abs(c))), comp / sc)

    def inertia(W, sigma, JtJ, delta_prev, d_start, k_start, active):
        """IPOPT's inertia-correction schedule by Cholesky factorisations only, resumable across calls.

        With a dual regularisation delta_c > 0 the KKT matrix K = [[H, J^T], [J, -delta_c I]],
        H = W + Sigma + delta_w I, has the inertia (nz, m, 0) exactly when M = H + J^T J / delta_c is positive
        definite (Haynsworth), so one Cholesky of M both tests the inertia and solves K; delta_w follows
        IPOPT's schedule (0 first, then delta_prev / 3 or 1e-4, growing 8x or 100x) until it succeeds. The
        test is conservative for any delta_c: M positive definite implies v^T H v > 0 on null(J), i.e. the
        unregularised K has the inertia of a local minimiser.
        delta_c trades the conditioning of M against the contraction of the refinement: with 1e-7 the
        refined solve stalled at a relative residual of 1e-6 near the solution (cond(K) ~ 1e14; poor steps,
        2 of 64 random R3M2 tasks at the iteration cap); 1e-5 refines to 1e-15 there but stalls on other
        tasks (one load-sweep task needed 192 iterations); 1e-6 served all (256 random tasks, <= 74
        iterations).
        The schedule starts at attempt ``k_start`` (-1: the attempt at 0) with ``d_start`` and makes at most
        ``o.batch_factorizations`` attempts (0: no limit) while ``active``. Returns (L, ok, d, k, attempts):
        the last factor, whether it succeeded, the successful (or next) delta, the attempt index reached and
        the attempts made.
        """
        base = W + jnp.diag(sigma) + JtJ / o.delta_c
        d_first = jnp.where(delta_prev > 0, jnp.maximum(1e-20, delta_prev / 3.0), 1e-4)
        cap = o.batch_factorizations if o.batch_factorizations > 0 else 1 << 30

        def cond(s):
            return active & (~s[1]) & (s[3] < 40) & (s[4] < cap)

        def body(s):
            _, _, d, k, j = s
            L = jnp.linalg.cholesky(base + d * jnp.eye(nz))
            ok = jnp.all(jnp.isfinite(L))
            grown = jnp.where(k < 0, d_first, jnp.where(delta_prev > 0, 8.0 * d, 100.0 * d))
            return L, ok, jnp.where(ok, d, grown), k + 1, j + 1

        start = (jnp.zeros_like(base), jnp.asarray(False), d_start, k_start, 0)
        return jax.lax.while_loop(cond, body, start)

    def newton(L, W, sigma, J, delta_w, rz, c):
        """Primal-dual Newton step from the factor L of M = W + Sigma + delta_w I + J^T J / delta_c:
        ``refine_steps`` of iterative refinement against the unregularised K recover it.
        Returns (dz, dlam, solve_K(rhs))."""
        H = W + jnp.diag(sigma) + delta_w * jnp.eye(nz)

        def solve_reg(rhs):
            r1, r2 = rhs[:nz], rhs[nz:]
            dz = jax.scipy.linalg.cho_solve((L, True), r1 + J.T @ r2 / o.delta_c)
            return jnp.concatenate([dz, (J @ dz - r2) / o.delta_c])

        def residual(sol, rhs):
            return rhs - jnp.concatenate([H @ sol[:nz] + J.T @ sol[nz:], J @ sol[:nz]])

        def ksolve(rhs):
            """Refine towards [[H, J^T], [J, 0]]; keep the iterate of least residual. Where K is nearly
            singular (rank-deficient active Jacobian) refinement stalls and this stays near the regularised
            step, which is IPOPT's step for a singular K."""
            sol = solve_reg(rhs)
            res = residual(sol, rhs)
            best, best_norm = sol, jnp.linalg.norm(res)
            for _ in range(o.refine_steps):
                sol = sol + solve_reg(res)
                res = residual(sol, rhs)
                norm = jnp.linalg.norm(res)
                better = norm < best_norm
                best, best_norm = jnp.where(better, sol, best), jnp.minimum(norm, best_norm)
            return best

        sol = ksolve(-jnp.concatenate([rz, c]))
        return sol[:nz], sol[nz:], ksolve

    def step(state: IPMState, task: Task) -> IPMState:
        """One call: a whole iteration, or (with ``batch_factorizations`` / ``batch_trials`` set) the part of
        one that fits the per-call budget; a member whose inertia correction or line search is not done
        yet keeps it in ``phase`` and resumes at the next call from the same point (same z, so the same
        derivatives), so its iterates, iteration count and result do not depend on the budget."""
        z, lam, zl, zu = state.z, state.lam, state.zl, state.zu
        fresh, resumed_inertia, searching = state.phase == 0, state.phase == 1, state.phase == 2
        lo, hi = tr.z_bounds(task)
        d = tr.derivatives(z, lam, task)
        c, J = d.c, tr.dense_jacobian(d.jac)
        err0 = kkt_error(z, lam, zl, zu, c, J, 0.0, task)
        done = (err0 <= o.tol) & (jnp.max(jnp.abs(c)) <= o.constr_tol)
        cmax0 = jnp.max(jnp.abs(c))
        better = err0 < state.best_err
        improved = cmax0 < 0.9 * state.theta_best

        # barrier update (possibly several at once, as IPOPT does), at the start of an iteration only
        def mu_next(mu_):
            return jnp.maximum(mu_floor, jnp.minimum(o.kappa_mu * mu_, mu_**o.theta_mu))

        def dec_cond(s):
            mu_, k = s
            return (
                fresh & (kkt_error(z, lam, zl, zu, c, J, mu_, task) <= o.kappa_eps * mu_) & (mu_ > mu_floor) & (k < 5)
            )

        mu, _ = jax.lax.while_loop(dec_cond, lambda s: (mu_next(s[0]), s[1] + 1), (state.mu, 0))
        mu_changed = mu != state.mu
        filt = jnp.where(mu_changed, jnp.full_like(state.filt, jnp.inf), state.filt)

        dl, du = z - lo, hi - z
        sigma = zl / dl + zu / du
        W = _dense_hessian(tr, d.hess_vals) + jnp.diag(tr.objective_hess_diag(task))
        g = tr.objective_grad(z, task)
        rz = g + J.T @ lam - mu / dl + mu / du
        L, ok, d_next, k_att, factorizations = inertia(
            W,
            sigma,
            tr.jacobian_gram(d.jac),
            state.delta_w,
            jnp.where(resumed_inertia, state.delta_try, 0.0),
            jnp.where(resumed_inertia, state.inertia_k, -1),
            ~searching,
        )
        # the step exists once the schedule succeeded or ran out (a failed factor gives a non-finite step)
        direction_now = (~searching) & (ok | (k_att >= 40))
        delta_w = jnp.where(searching, state.delta_w, jnp.where(k_att == 0, 0.0, d_next))
        dz_n, dlam_n, ksolve = newton(L, W, sigma, J, delta_w, rz, c)
        dz = jnp.where(searching, state.dz, dz_n)
        dlam = jnp.where(searching, state.dlam, dlam_n)
        dzl = mu / dl - zl - (zl / dl) * dz
        dzu = mu / du - zu + (zu / du) * dz

        tau = jnp.maximum(o.tau_min, 1.0 - mu)

        def max_step(x, dx):
            ratio = jnp.where(dx < 0, -tau * x / jnp.where(dx < 0, dx, -1.0), jnp.inf)
            return jnp.minimum(1.0, jnp.min(ratio))

        a_max = jnp.minimum(max_step(dl, dz), max_step(du, -dz))
        a_dual = jnp.minimum(max_step(zl, dzl), max_step(zu, dzu))

        # ---- filter line search (Waechter & Biegler 2006) on (theta = |c|_1, phi = barrier objective) ----
        theta0 = jnp.sum(jnp.abs(c))
        phi0 = barrier(z, mu, task)
        dphi = jnp.dot(g - mu / dl + mu / du, dz)
        theta_max = 1e4 * jnp.maximum(1.0, state.theta_init)
        theta_min = 1e-4 * jnp.maximum(1.0, state.theta_init)

        def le(lhs, rhs, base):  # lhs <= rhs up to round-off in base (IPOPT's Compare_le)
            return lhs - rhs <= 10.0 * EPS * jnp.abs(base)

        def judge(zt, a):
            ct = tr.constraints(zt, task)
            theta_t, phi_t = jnp.sum(jnp.abs(ct)), barrier(zt, mu, task)
            finite = jnp.isfinite(theta_t) & jnp.isfinite(phi_t)
            in_filter = jnp.any((theta_t >= filt[:, 0]) & ~le(phi_t, filt[:, 1], filt[:, 1]))
            switching = (dphi < 0) & (a * (-dphi) ** 2.3 > theta0**1.1) & (theta0 <= theta_min)
            armijo = le(phi_t, phi0 + o.armijo * a * dphi, phi0)
            suff = (theta_t <= (1 - 1e-5) * theta0) | le(phi_t, phi0 - 1e-8 * theta0, phi0)
            ok = finite & (theta_t <= theta_max) & (~in_filter) & jnp.where(switching, armijo, suff)
            return ok, switching & armijo, ct, theta_t

        can_search = searching | direction_now
        trial_cap = o.batch_trials if o.batch_trials > 0 else 1 << 30

        def ls_cond(s):
            return can_search & (~s[2]) & (s[1] < o.max_backtracks) & (s[5] < trial_cap)

        def ls_body(s):
            a, k, _, _, _, n_trials = s
            zt = z + a * dz
            ok, f_type, ct, theta_t = judge(zt, a)

            # second-order correction on a rejected first trial (Maratos effect); computed only when it can be
            # used (under vmap the cond becomes a select, with lax.map it skips the extra KKT solve)
            def soc(_):
                zs = zt + ksolve(-jnp.concatenate([jnp.zeros(nz), ct]))[:nz]
                inside = jnp.all(zs - lo >= (1 - tau) * dl) & jnp.all(hi - zs >= (1 - tau) * du)
                ok_s, f_type_s, _, _ = judge(zs, a)
                return zs, inside & ok_s, f_type_s

            try_soc = (k == 0) & (~ok) & (theta_t >= theta0)
            zs, soc_ok, f_type_s = jax.lax.cond(try_soc, soc, lambda _: (zt, False, False), None)
            use_soc = try_soc & soc_ok
            accepted = ok | use_soc
            return (
                jnp.where(accepted, a, 0.5 * a),
                k + 1,
                accepted,
                jnp.where(use_soc, zs, zt),
                jnp.where(use_soc, f_type_s, f_type),
                n_trials + 1 + try_soc,
            )

        # a step that changes z only at round-off level is taken in full, without a search (IPOPT's tiny step)
        tiny = (~searching) & (jnp.max(jnp.abs(dz) / (1.0 + jnp.abs(z))) < 10.0 * EPS)
        a0 = jnp.where(searching, state.ls_a, a_max)
        k0 = jnp.where(searching, state.ls_k, jnp.where(tiny, o.max_backtracks, 0))
        a, k_ls, accepted, z_new, f_type, trials = jax.lax.while_loop(
            ls_cond, ls_body, (a0, k0, tiny, z + a0 * dz, tiny, 0)
        )
        complete = can_search & (accepted | (k_ls >= o.max_backtracks))
        # no acceptable step (IPOPT would enter restoration): take the smallest trial step and go on
        z_new = jnp.where(accepted, z_new, z + a * dz)
        # augment the filter after steps that were not f-type
        entry = jnp.array([(1 - 1e-5) * theta0, phi0 - 1e-8 * theta0])
        slot = state.it % filt.shape[0]
        filt_new = jnp.where(f_type & accepted, filt, filt.at[slot].set(entry))
        lam_new = lam + a * dlam
        zl_new = zl + a_dual * dzl
        zu_new = zu + a_dual * dzu
        # keep bound multipliers within a factor of mu / slack (IPOPT's kappa_sigma safeguard)
        dl_n, du_n = z_new - lo, hi - z_new
        k_s = 1e10
        zl_new = jnp.clip(zl_new, mu / (k_s * dl_n), k_s * mu / dl_n)
        zu_new = jnp.clip(zu_new, mu / (k_s * du_n), k_s * mu / du_n)

        finite = jnp.all(jnp.isfinite(z_new)) & jnp.all(jnp.isfinite(lam_new))
        # the constraint violation has stalled far from feasibility: a locally infeasible task (IPOPT would
        # end in restoration); ends the run with "infeasible"
        stalled = (state.it - state.it_best > o.stall_iter) & (state.theta_best > o.stall_theta)
        acc_count = jnp.where(err0 <= o.acceptable_tol, state.acc_count + 1, 0)
        settled = (o.acceptable_iter > 0) & (acc_count >= o.acceptable_iter)  # stuck at the acceptable level
        code = jnp.where(finite, jnp.where(stalled, 5, jnp.where(settled, 4, -1)), 3)
        work = {"factorizations": state.factorizations + factorizations, "trials": state.trials + trials}
        new = state._replace(
            z=jnp.where(finite, z_new, z),
            lam=jnp.where(finite, lam_new, lam),
            zl=jnp.where(finite, zl_new, zl),
            zu=jnp.where(finite, zu_new, zu),
            mu=mu,
            delta_w=delta_w,
            it=state.it + 1,
            err=err0,
            code=code,
            filt=filt_new,
            best_err=jnp.where(better, err0, state.best_err),
            best_z=jnp.where(better, z, state.best_z),
            best_lam=jnp.where(better, lam, state.best_lam),
            theta_best=jnp.where(improved, cmax0, state.theta_best),
            it_best=jnp.where(improved, state.it, state.it_best),
            acc_count=acc_count,
            phase=jnp.asarray(0),
            **work,
        )
        # an unfinished iteration: the barrier and filter of its start, and where to resume
        pending = state._replace(
            mu=mu,
            filt=filt,
            delta_w=jnp.where(direction_now, delta_w, state.delta_w),
            phase=jnp.where(can_search, 2, 1),
            delta_try=d_next,
            inertia_k=k_att,
            dz=dz,
            dlam=dlam,
            ls_a=a,
            ls_k=k_ls,
            **work,
        )
        # a converged point stays as it is (only its status changes)
        kept = state._replace(err=err0, code=jnp.asarray(0))
        return jax.tree.map(lambda x, y, w: jnp.where(done, x, jnp.where(complete, y, w)), kept, new, pending)

    def converged(state: IPMState, task: Task):
        c, jac = tr.first_derivatives(state.z, task)
        J = tr.dense_jacobian(jac)
        err = kkt_error(state.z, state.lam, state.zl, state.zu, c, J, 0.0, task)
        cmax = jnp.max(jnp.abs(c))
        acceptable = jnp.minimum(err, state.best_err) <= o.acceptable_tol
        return (err <= o.tol) & (cmax <= o.constr_tol), err, acceptable

    def init(task: Task, z0: Array, lam0: Array, mu0: Array) -> IPMState:
        """Start point; a warm start passes mu0 < mu_init: smaller bound push, centred bound multipliers."""
        lo, hi = tr.z_bounds(task)
        width = hi - lo
        warm = mu0 < o.mu_init
        bp = o.bound_push * jnp.minimum(1.0, mu0 / o.mu_init)
        push = jnp.minimum(bp * jnp.maximum(1.0, jnp.abs(lo)), 0.5 * width)
        push_u = jnp.minimum(bp * jnp.maximum(1.0, jnp.abs(hi)), 0.5 * width)
        z = jnp.clip(z0, lo + push, hi - push_u)
        theta_init = jnp.sum(jnp.abs(tr.constraints(z, task)))
        return IPMState(
            z,
            lam0,
            jnp.where(warm, mu0 / (z - lo), 1.0),
            jnp.where(warm, mu0 / (hi - z), 1.0),
            jnp.asarray(mu0, jnp.float64),
            jnp.asarray(0.0),
            jnp.asarray(0),
            jnp.asarray(jnp.inf),
            jnp.asarray(-1),
            jnp.full((o.filter_size, 2), jnp.inf),
            theta_init,
            jnp.asarray(jnp.inf),
            z,
            lam0,
            jnp.asarray(jnp.inf),
            jnp.asarray(0),
            jnp.asarray(0),
            jnp.asarray(0),
            jnp.asarray(0),
            jnp.asarray(0),
            jnp.asarray(0.0),
            jnp.asarray(-1),
            jnp.zeros_like(z),
            jnp.zeros_like(lam0),
            jnp.asarray(0.0),
            jnp.asarray(0),
        )

    def solve(task: Task, z0: Array, lam0: Array, mu0: Array) -> IPMResult:
        s0 = init(task, z0, lam0, mu0)

        def cond(s):
            return (s.code < 0) & (s.it < o.max_iter)

        return finish(jax.lax.while_loop(cond, lambda s: step(s, task), s0), task)

    def finish(s: IPMState, task: Task) -> IPMResult:
        """The result of a stopped run; an "acceptable" run returns its best iterate."""
        done, err, acceptable = converged(s, task)
        code = jnp.where(done, 0, jnp.where(s.code < 0, jnp.where(acceptable, 4, 1), s.code))
        best = (code == 4) & (s.best_err < err)
        return IPMResult(
            jnp.where(best, s.best_z, s.z),
            jnp.where(best, s.best_lam, s.lam),
            s.it,
            code,
            jnp.where(best, s.best_err, err),
            s.mu,
            s.factorizations,
            s.trials,
        )

    def running(s: IPMState):
        return (s.code < 0) & (s.it < o.max_iter)

    # for step-by-step inspection and for continuous batching (:mod:`jaxocp.solvers.continuous`)
    solve.init, solve.step, solve.converged, solve.finish, solve.running = init, step, converged, finish, running
    return solve


def run_ipm(
    tr: Transcription,
    z0: np.ndarray | None = None,
    lam0: np.ndarray | None = None,
    options: IPMOptions | None = None,
) -> RawResult:
    """Solve one problem with the JAX interior point (compiled once per structure, then reused).

    With multipliers ``lam0`` (a warm start from a solution of the same node count) the barrier starts at
    ``options.warm_mu``; otherwise at ``options.mu_init``.
    """
    options = options or IPMOptions()
    task = task_of(tr.problem)
    mu0 = jnp.float64(options.mu_init if lam0 is None else options.warm_mu)
    z0 = jnp.asarray(tr.initial_guess() if z0 is None else z0)
    lam0 = jnp.zeros(tr.ncon) if lam0 is None else jnp.asarray(lam0)
    res, compile_s, wall_s = compile_and_run(
        ("ipm", structure_key(tr.problem), options), lambda: make_ipm(tr, options), task, z0, lam0, mu0
    )
    return raw_result(tr, res, None, wall_s, compile_s, {})
