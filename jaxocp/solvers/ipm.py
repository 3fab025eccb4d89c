"""A primal-dual interior-point method in JAX for the transcribed minimum-time NLP (jit + vmap).

    min f(z)  s.t.  c(z) = 0,  l <= z <= u        (every variable is boxed in this NLP)

(inequality rows, the clearance rows of collision avoidance, enter as equalities with boxed slacks:
:mod:`jaxocp.transcription.slacks`)

IPOPT's design, simplified to fixed shapes so that one compiled solve vmaps over tasks:
* log barrier on the box bounds, bound multipliers zl, zu; by default IPOPT's adaptive barrier rule (each
  iteration's mu from its quality-function oracle, with the fallback to the monotone rule), or the monotone
  (Fiacco-McCormick) updates alone, mu <- max(mu_floor, min(kappa mu, mu^theta)) once the barrier problem is
  solved to kappa_eps mu, or probing alone (``IPMOptions.mu_strategy``); IPOPT's floor at its default barrier
  tolerance factor, mu_floor = max(mu_min, tol / 11) (a smaller mu only pins variables to their bounds);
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
``IPMOptions.batch_factorizations`` / ``batch_trials`` cap them per call (one each in lock-step batches by
default), and a member's unfinished iteration resumes at the next call (same iterates, more calls).
Dense linear algebra per problem is right at these sizes (a few hundred to ~2000 unknowns) and batches well
on a GPU. The loop has a fixed iteration budget and reports an honest status; finished batch members stop
changing (``vmap`` of ``lax.while_loop`` selects their old state).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import NamedTuple

from jaxocp._cache.keys import structure_key
from jaxocp._cache.solves import compile_and_run
from jaxocp._cache.traces import register_types
from jaxocp.errors import JaxocpInputError
from jaxocp.solvers.result import RawResult, Status
from jaxocp.transcription import Task, Transcription, task_of
from jaxocp.transcription.slacks import SlackNLP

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
    6: "failed: line search",
}
"""The ipm's result codes (-1 while running). 4: the best iterate met ``acceptable_tol`` (IPOPT's "solved to
acceptable level"), either when the iteration cap was reached or after ``acceptable_iter`` iterations in a row at
the acceptable level without converging: that iterate is returned, optimal and feasible to the acceptable
tolerance, not to ``tol``. 5: the constraint violation stalled above ``stall_theta`` (``stall_iter`` iterations
without progress, or ``stall_searches`` failed line searches in a row); with no restoration phase this does not
prove the task infeasible (``solve`` and ``solve_batch`` then try IPOPT from the initial guess). 6:
``stall_searches`` failed line searches in a row at a feasible point (the smallest max |c| seen within
``stall_theta``): the run would repeat them to the iteration cap, so it ends as it would there ("acceptable" if its
best iterate met ``acceptable_tol``), else with this code."""
_STATUS = {
    0: Status.SOLVED,
    1: Status.MAX_ITERATIONS,
    3: Status.FAILED,
    4: Status.ACCEPTABLE,
    5: Status.INFEASIBLE,
    6: Status.FAILED,
}


def raw_result(tr: Transcription, res, i: int | None, wall_s: float, compile_s: float, counters: dict) -> RawResult:
    """The RawResult of one member (``i``; None for a single solve) of an :class:`IPMResult` (z without the
    slacks; the defects' multipliers, and every row's where there are inequality rows)."""
    pick = (lambda a: a) if i is None else (lambda a: a[i])
    code = int(pick(res.code))
    lam = np.asarray(pick(res.lam))
    return RawResult(
        transcription=tr,
        problem=tr.problem,
        solver="ipm",
        z=np.asarray(pick(res.z))[: tr.nz],
        multipliers=lam[: tr.ncon],
        row_multipliers=lam if lam.size > tr.ncon else None,
        status=_STATUS[code],
        message=STATUS_CODES[code].removeprefix("failed: ") if code in (3, 6) else "",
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
    # barrier problems are solved to kappa_eps mu before mu falls (IPOPT's barrier_tol_factor and default). 100
    # takes 15 % fewer iterations on 1024 random R3M2 tasks with effort weight 1e-3 s (27.0 -> 22.9 a task, all
    # converged) and 13 % on 128 such R3M1 tasks (33.0 -> 28.6, every t_f the same to 1e-7), the setting of the
    # GPU batches; but on Table 2 (R3M1 0 / 7 / 15 kg, effort phase) 22 % more iterations in all, and the 7 kg
    # minimum time 0.496623 s (IPOPT's) instead of 0.496610 s, so the default stays IPOPT's. The floor of mu
    # does not follow it (:func:`mu_floor`): with 100 in it (1e-11) a 9 kg R3M2 task stalled at its bounds
    kappa_eps: float = 10.0
    tau_min: float = 0.99
    bound_push: float = 1e-2
    delta_c: float = 1e-6  # dual regularisation of the inertia test; the step is refined to delta_c = 0
    refine_steps: int = 4  # the most iterative refinement steps of each KKT solve
    # IPOPT ``residual_ratio_max`` (its default 1e-10): refinement stops once |residual| / (min(|solution|,
    # 1e6 |rhs|) + |rhs|) is below this (after one step at least, and when a step no longer lowers the
    # residual); 0 (the default): always ``refine_steps`` steps. 1e-10 solves Table 1 at 20 nodes in 0.905x the
    # time (closed form; MJX 0.97x, 100 nodes 0.983x; the same iterations), but the stop is a threshold on
    # round-off: a continuous batch and one-by-one solves of the same tasks then part in their last bits (one
    # R3M2 task took 62 iterations instead of 63), and on a GPU batch it saved nothing (the slowest member sets
    # every call's steps)
    refine_tol: float = 0.0
    max_backtracks: int = 40
    # IPOPT ``alpha_min_frac`` (the same default): a line search also ends, without an acceptable trial, once the
    # step size falls below this times IPOPT's minimal step (from gamma_theta, gamma_phi and the switching rule;
    # where IPOPT enters restoration); 0: only ``max_backtracks`` ends it. A failed search then evaluates ~21
    # trial points, not 41: on 4096 random R3M2 tasks it changed only the one stalling member (652 -> 367
    # trials, the same iterations), on 128 R3M1 tasks nothing
    alpha_min_frac: float = 0.05
    armijo: float = 1e-8
    filter_size: int = 64
    acceptable_tol: float = 1e-6  # scaled KKT error (it bounds max |c| too) of an acceptable best iterate
    # stop "acceptable" after this many acceptable iterations in a row (IPOPT: 15); 0, the default, judges at the cap
    # only: with 15 a Table 2 member's phase 1 stopped acceptable and phase 2 then ended below its t_f
    acceptable_iter: int = 0
    stall_iter: int = 60  # iterations without a 10 % lower constraint violation that end a run "infeasible"
    stall_theta: float = 1e-4  # ... while the smallest max |c| seen stays above this
    # line searches in a row that found no acceptable trial (within max_backtracks, above the minimal step; the
    # step taken is then the smallest trial, IPOPT would enter restoration) that also end a run "infeasible"
    # while the smallest max |c| seen stays above stall_theta, and end it as the iteration cap would below it
    # (code 6 unless acceptable); 0: off. Such a member repeats its failed search at every iteration, and under
    # vmap its batch pays for them (R3M2 on an H200, 1024 slots: one stalled task made ten rounds 4.7x slower;
    # R3M1's effort phase on an H200, 1024 slots: two feasible members searched in vain to the 300-iteration cap,
    # 22 trials an iteration, 35 s of the phase's 36 s). Of 4096 random R3M2 tasks one converged after 7 failed
    # searches in a row (5 would have ended it)
    stall_searches: int = 15
    # work per call of ``step`` (0: no limit): an iteration that needs more Cholesky attempts or line-search
    # trials goes on at the next call. Under vmap every member pays for the busiest member's inner loops; with
    # a limit an iteration of a busy member spans several calls instead (same iterates and result). None (the
    # default): LOCKSTEP_BUDGET in lock-step batches (vmap, continuous), no limit one by one (a single solve,
    # lax.map), where a limit only adds calls (:func:`per_call_budgets`)
    batch_factorizations: int | None = None
    batch_trials: int | None = None
    # the barrier rule: "monotone" (Fiacco-McCormick, above: kappa_mu, theta_mu, kappa_eps) or "probing"
    # (Mehrotra's probing, IPOPT's adaptive mu_oracle "probing" in its free mode: each iteration's mu from the
    # complementarity an affine-scaling step would reach, solved with the iteration's own factor; no fallback to
    # the monotone rule) or "adaptive" (IPOPT's adaptive rule: a free mode whose mu comes from ``mu_oracle``, with
    # the "kkt-error" globalization: when the primal-dual error stops falling, or a line search fails, the
    # monotone rule takes over until the error is below a recent free iterate's again; :func:`adaptive_mode`).
    # On random tasks (effort weight 1e-3 s, bench/bench_ipm_options.py) "adaptive" takes 0.71x (1024 R3M2) and
    # 0.73x (128 R3M1, MJX) the monotone rule's iterations, every task converged, and 249 instead of 334 on
    # Table 2 with the effort phase; on a GPU batch of 8192 R3M1 tasks 18,226 verified solves a minute against
    # 14,335, all converged (bench/bench_ipm_batch.py); "probing" leaves one of those R3M1 tasks stalled
    mu_strategy: str = "adaptive"
    # the adaptive rule's free-mode oracle (IPOPT's mu_oracle): "quality-function" (IPOPT's default: sigma minimises
    # a linear model of the KKT error after the step, :func:`quality_function_mu`) or "probing" (:func:`probing_mu`)
    mu_oracle: str = "quality-function"
    # how the node Hessians are taken (jaxocp.dynamics.base.HESSIANS): "differences" (forward differences of exact
    # gradients: R3M2's ipm compiled in 112 s instead of 182 s on 2 cores, the same t_f and iterations) or "exact"
    # (forward-over-reverse)
    hessian: str = "differences"
    # how the node Jacobians are taken: "forward" (forward-mode tangents beside the Hessian's reverse pass),
    # "reverse" (with "differences" only: their rows as more lanes of that reverse pass, one kind of graph) or
    # "auto" (the default: :func:`chosen_jacobian` decides by the device the solve runs on)
    jacobian: str = "auto"


ORACLE_REFINE_STEPS = 1
"""Refinement steps of the mu oracles' solves (the affine-scaling and centring steps): they only choose mu, for which
one step (a relative residual of 3e-8 or less on R3M2, measured) serves as well as the Newton step's four: 1024
random R3M2 tasks took the same iterations with either, 0.8x the time an adaptive-rule solve."""

LOCKSTEP_BUDGET = 1
"""Cholesky attempts and line-search trials per call of a lock-step batch member (the default budgets there).
On one H100, 8192 random tasks (effort weight 1e-3 s, continuous batch of 1024 slots), against no limit on the
same machine: R3M1 6,958 -> 10,625 verified solves a minute, R3M2 33,788 -> 49,286; the same iterates."""


def per_call_budgets(options: IPMOptions, lockstep: bool) -> IPMOptions:
    """``options`` with budgets left at None resolved: :data:`LOCKSTEP_BUDGET` where members run in lock-step
    (vmap, continuous batches), 0 (no limit) where each runs its own loop (one solve, lax.map)."""
    for name in ("batch_factorizations", "batch_trials"):
        value = getattr(options, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0):
            raise JaxocpInputError(f"IPMOptions.{name} must be None (per batch mode) or an integer >= 0, got {value!r}")
    default = LOCKSTEP_BUDGET if lockstep else 0
    return options._replace(
        batch_factorizations=default if options.batch_factorizations is None else options.batch_factorizations,
        batch_trials=default if options.batch_trials is None else options.batch_trials,
    )


def chosen_jacobian(options: IPMOptions, platform: str) -> IPMOptions:
    """``options`` with an "auto" Jacobian decided for the devices of ``platform`` (jax's platform name):
    "reverse" on an accelerator with the differences Hessian, "forward" on a CPU and with the exact Hessian.

    Measured (8192 random tasks, effort weight 1e-3 s, 1024 continuous slots, one H100, each in a fresh
    cache): reverse rows compile R3M2 in 52.8 s instead of 70.4 s and R3M1 in 70.5 s instead of 120.7 s, and
    run 1.06x (R3M2) and 1.20x (R3M1) as long, so a batch's first call ends sooner below ~55,000 R3M1 tasks;
    forward mode suits a user who runs far more than that from one stored executable. On a 2-core CPU the
    reverse rows compile 27 % faster but a continuous batch runs 1.58x as long and one solve iterates 2.1x
    slower, which outweighs the compile after a few solves."""
    if options.jacobian != "auto":
        return options
    reverse = options.hessian == "differences" and platform != "cpu"
    return options._replace(jacobian="reverse" if reverse else "forward")


# ---- constants of IPOPT's algorithm, named after the IPOPT options (or the paper's symbols) they mirror ---------
S_MAX = 100.0
"""IPOPT ``s_max``: multipliers above this (on average) scale the dual and complementarity parts of the KKT error."""
FIRST_HESSIAN_PERTURBATION = 1e-4
"""IPOPT ``first_hessian_perturbation``: delta_w of the first inertia correction (no earlier one)."""
MIN_HESSIAN_PERTURBATION = 1e-20
"""IPOPT ``min_hessian_perturbation``: the smallest delta_w a correction starts from."""
PERTURB_DEC = 3.0
"""1 / IPOPT ``perturb_dec_fact``: a correction starts from the last successful delta_w divided by this."""
PERTURB_INC_FACT = 8.0
"""IPOPT ``perturb_inc_fact``: delta_w grows by this after a failed attempt (with an earlier delta_w)."""
PERTURB_INC_FACT_FIRST = 100.0
"""IPOPT ``perturb_inc_fact_first``: ... and by this on the first correction."""
MAX_INERTIA_ATTEMPTS = 40
"""Cholesky attempts of one inertia correction before the step is taken as it is (IPOPT's bound is
``max_hessian_perturbation``; 40 attempts reach delta_w ~ 1e30 from 1e-4)."""
MAX_BARRIER_UPDATES = 5
"""Barrier decreases at the start of one iteration (IPOPT may make several once the barrier problem is solved)."""
THETA_MAX_FACT = 1e4
"""IPOPT ``theta_max_fact``: the filter's upper bound on the constraint violation, relative to the initial one."""
THETA_MIN_FACT = 1e-4
"""IPOPT ``theta_min_fact``: below this violation (relative to the initial one) the switching condition applies."""
S_PHI = 2.3
"""IPOPT ``s_phi``: exponent of the objective decrease in the switching condition."""
S_THETA = 1.1
"""IPOPT ``s_theta``: exponent of the violation in the switching condition."""
GAMMA_THETA = 1e-5
"""IPOPT ``gamma_theta``: sufficient decrease of the violation (and the filter's margin)."""
GAMMA_PHI = 1e-8
"""IPOPT ``gamma_phi``: sufficient decrease of the barrier objective (and the filter's margin)."""
ALPHA_RED_FACTOR = 0.5
"""IPOPT ``alpha_red_factor``: the step is halved after a rejected trial."""
COMPARE_EPS = 10.0 * EPS
"""IPOPT's ``Compare_le`` tolerance: a <= b up to this times |base| (round-off of the barrier objective)."""
TINY_STEP_TOL = 10.0 * EPS
"""IPOPT ``tiny_step_tol``: a step this small relative to z is taken in full, without a search."""
KAPPA_SIGMA = 1e10
"""IPOPT ``kappa_sigma``: bound multipliers stay within [mu / (kappa_sigma s), kappa_sigma mu / s]."""
STALL_IMPROVEMENT = 0.9
"""A constraint violation below this fraction of the last recorded one counts as progress for ``stall_iter``."""
PROBING_SIGMA_MAX = 100.0
"""IPOPT ``sigma_max``: the probing rule's centring parameter (mu_aff / mu_avg)^3 is capped at this."""
REFS_MAX = 4
"""IPOPT ``adaptive_mu_kkterror_red_iters``: the adaptive rule's free mode compares the primal-dual error with the
last this many accepted free-mode iterates."""
REFS_RED_FACT = 0.9999
"""IPOPT ``adaptive_mu_kkterror_red_fact``: progress is an error at most this times one of those references."""
MONOTONE_INIT_FACTOR = 0.8
"""IPOPT ``adaptive_mu_monotone_init_factor``: the fixed mode starts at this times the average complementarity."""
QF_SIGMA_MIN = 1e-6
"""IPOPT ``sigma_min``: the quality function's search for sigma starts no lower than this."""
QF_SIGMA_TOL = 1e-2
"""IPOPT ``quality_function_section_sigma_tol``: the golden-section search ends at this relative width."""
QF_SECTION_STEPS = 8
"""IPOPT ``quality_function_max_section_steps``: at most this many golden-section steps."""
GOLDEN = (3.0 - 5.0**0.5) / 2.0
MU_STRATEGIES = ("monotone", "probing", "adaptive")
MU_ORACLES = ("quality-function", "probing")
BOUND_FRAC = 0.5
"""The initial point is pushed at most this fraction of a variable's range away from its bounds."""


class IPMState(NamedTuple):
    z: Array
    lam: Array
    zl: Array
    zu: Array
    mu: Array
    delta_w: Array
    it: Array
    code: Array  # -1 running, else STATUS_CODES
    ending: Array  # -1, or the code the run ends with (1 at the iteration cap) once the closing call has run
    err: Array  # the KKT error at z once the run has ended (inf before)
    filt: Array  # (F, 2) filter entries (theta, phi); +inf = empty
    theta_init: Array  # |c|_1 at the start point (NaN until the first call has evaluated it)
    best_err: Array  # smallest KKT error seen, and its iterate
    best_z: Array
    best_lam: Array
    theta_best: Array  # max |c| at the last 10 % improvement of the constraint violation
    it_best: Array  # the iteration of that improvement
    acc_count: Array  # acceptable iterations in a row
    failed_searches: Array  # line searches in a row that ended without an acceptable trial
    factorizations: Array  # Cholesky attempts so far (inertia correction included)
    trials: Array  # line-search trial points so far (second-order corrections included)
    phase: Array  # 0: next call starts an iteration; 1: it resumes the inertia correction; 2: the line search
    delta_try: Array  # phase 1: the next inertia attempt's delta_w ...
    inertia_k: Array  # ... and its index in the schedule
    dz: Array  # phase 2: the Newton step (primal, constraint multipliers) being searched along ...
    dlam: Array
    ls_a: Array  # ... the next trial step size and the trials made
    ls_k: Array
    free_mode: Array  # the adaptive rule: the free mode (True, mu from the oracle) or the monotone fallback ...
    refs: Array  # ... the primal-dual errors of the last REFS_MAX free-mode iterates (+inf: none yet) ...
    n_refs: Array  # ... and how many were recorded (the ring's next slot)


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


class IPMFunctions(NamedTuple):
    """The interior point for one transcription as pure functions (jit and vmap them), in the manner of optax:

    ``state = init(task, z0, lam0, mu0)``; ``while running(state): state = step(state, task)``;
    ``finish(state, task) -> IPMResult`` (it reads the status the last step set). ``solve(task, z0, lam0, mu0)``
    is that loop in one ``lax.while_loop``; ``converged(state, task)`` tests a state's point on its own. mu0 is the
    initial barrier parameter (``options.mu_init`` cold, smaller for a warm start). ``step(state, task,
    model_pass(state, task))`` is ``step(state, task)`` with the model's pass apart (two executables that compile
    side by side)."""

    init: Callable
    step: Callable
    running: Callable
    finish: Callable
    converged: Callable
    solve: Callable
    model_pass: Callable


# ---- the stages of one iteration (pure functions of the NLP, the options and arrays; z holds the slacks) -------
def barrier(nlp: SlackNLP, z: Array, mu: Array, task: Task) -> Array:
    """The barrier objective: t_f (+ effort) - mu sum(log(z - lo) + log(hi - z))."""
    lo, hi = nlp.z_bounds(task)
    return nlp.objective(z, task) - mu * jnp.sum(jnp.log(z - lo) + jnp.log(hi - z))


def kkt_error(nlp: SlackNLP, z, lam, zl, zu, c, J, mu, task: Task) -> Array:
    """IPOPT's scaled optimality error of the barrier problem with parameter mu (mu = 0: of the NLP)."""
    nz, m = nlp.nz, nlp.ncon
    lo, hi = nlp.z_bounds(task)
    rd = nlp.objective_grad(z, task) + J.T @ lam - zl + zu
    sd = jnp.maximum(S_MAX, (jnp.sum(jnp.abs(lam)) + jnp.sum(zl) + jnp.sum(zu)) / (m + 2 * nz)) / S_MAX
    sc = jnp.maximum(S_MAX, (jnp.sum(zl) + jnp.sum(zu)) / (2 * nz)) / S_MAX
    comp = jnp.maximum(jnp.max(jnp.abs((z - lo) * zl - mu)), jnp.max(jnp.abs((hi - z) * zu - mu)))
    return jnp.maximum(jnp.maximum(jnp.max(jnp.abs(rd)) / sd, jnp.max(jnp.abs(c))), comp / sc)


FLOOR_TOL_FACTOR = 10.0
"""The barrier tolerance factor in IPOPT's floor of mu, tol / (factor + 1): IPOPT's default, whatever
``IPMOptions.kappa_eps`` is."""


def mu_floor(o: IPMOptions) -> float:
    """IPOPT's floor of the barrier parameter (at its default barrier tolerance factor): a smaller mu only pins
    variables to their bounds."""
    return max(o.mu_min, o.tol / (FLOOR_TOL_FACTOR + 1.0))


def barrier_update(o: IPMOptions, mu: Array, error_at: Callable[[Array], Array], fresh: Array) -> Array:
    """Fiacco-McCormick: mu <- max(floor, min(kappa_mu mu, mu^theta_mu)) while the barrier problem is solved to
    kappa_eps mu (``error_at(mu)``), at most :data:`MAX_BARRIER_UPDATES` times, at the start of an iteration."""
    floor = mu_floor(o)

    def cond(s):
        mu_, k = s
        return fresh & (error_at(mu_) <= o.kappa_eps * mu_) & (mu_ > floor) & (k < MAX_BARRIER_UPDATES)

    def body(s):
        return jnp.maximum(floor, jnp.minimum(o.kappa_mu * s[0], s[0] ** o.theta_mu)), s[1] + 1

    return jax.lax.while_loop(cond, body, (mu, 0))[0]


def probing_mu(o: IPMOptions, ksolve, g, J, lam, c, dl, du, zl, zu) -> Array:
    """Mehrotra's probing (IPOPT's mu oracle "probing"): the affine-scaling step (the Newton step at mu = 0, by
    ``ksolve``, the iteration's own factor) taken to the boundary, and mu = sigma mu_avg with
    sigma = (mu_aff / mu_avg)^3 (at most :data:`PROBING_SIGMA_MAX`), mu_avg the average complementarity now
    and mu_aff the one the affine step reaches; never below the floor of mu."""
    nz = dl.shape[0]
    dz = ksolve(-jnp.concatenate([g + J.T @ lam, c]), ORACLE_REFINE_STEPS)[:nz]
    dzl, dzu = -zl - (zl / dl) * dz, -zu + (zu / du) * dz
    a_p = jnp.minimum(fraction_to_boundary(1.0, dl, dz), fraction_to_boundary(1.0, du, -dz))
    a_d = jnp.minimum(fraction_to_boundary(1.0, zl, dzl), fraction_to_boundary(1.0, zu, dzu))
    mu_avg = average_complementarity(dl, du, zl, zu)
    mu_aff = (jnp.dot(dl + a_p * dz, zl + a_d * dzl) + jnp.dot(du - a_p * dz, zu + a_d * dzu)) / (2 * nz)
    sigma = jnp.minimum(PROBING_SIGMA_MAX, (mu_aff / mu_avg) ** 3)
    return jnp.maximum(mu_floor(o), sigma * mu_avg)


def quality_function_mu(o: IPMOptions, ksolve, rhs_aff, rd, c, dl, du, zl, zu, tau) -> Array:
    """IPOPT's mu oracle "quality-function": the Newton step for mu = sigma mu_avg is the affine-scaling step plus
    sigma times the centring step (both by ``ksolve``, the iteration's factor); sigma minimises the quality
    function q(sigma) = (1 - a_d)^2 |rd|^2 / nz + (1 - a_p)^2 |c|^2 / m + |complementarity after the step|^2 / (2 nz)
    (the squared-2-norm linear model of the KKT error, a_p and a_d the fraction-to-the-boundary step sizes) by a
    golden-section search on [1, sigma_max] where q falls beyond sigma = 1, else on [max(sigma_min, floor / mu_avg),
    1 - sigma_tol], with IPOPT's section tolerance and step limit. ``rhs_aff``: -(g + J^T lam, c); ``rd``: the dual
    infeasibility g + J^T lam - zl + zu."""
    nz, m = dl.shape[0], c.shape[0]
    avg = average_complementarity(dl, du, zl, zu)
    aff = ksolve(rhs_aff, ORACLE_REFINE_STEPS)[:nz]
    cen = ksolve(jnp.concatenate([avg / dl - avg / du, jnp.zeros(m)]), ORACLE_REFINE_STEPS)[:nz]
    aff_l, aff_u = -zl - (zl / dl) * aff, -zu + (zu / du) * aff
    cen_l, cen_u = avg / dl - (zl / dl) * cen, avg / du + (zu / du) * cen
    dual2, primal2 = jnp.dot(rd, rd) / nz, jnp.dot(c, c) / max(m, 1)

    def q(sigma):
        dz, dzl, dzu = aff + sigma * cen, aff_l + sigma * cen_l, aff_u + sigma * cen_u
        a_p = jnp.minimum(fraction_to_boundary(tau, dl, dz), fraction_to_boundary(tau, du, -dz))
        a_d = jnp.minimum(fraction_to_boundary(tau, zl, dzl), fraction_to_boundary(tau, zu, dzu))
        comp = jnp.concatenate([(dl + a_p * dz) * (zl + a_d * dzl), (du - a_p * dz) * (zu + a_d * dzu)])
        return (1 - a_d) ** 2 * dual2 + (1 - a_p) ** 2 * primal2 + jnp.dot(comp, comp) / (2 * nz)

    below_1 = 1.0 - QF_SIGMA_TOL
    upward = q(below_1) > q(1.0)  # q falls beyond sigma = 1
    lo_in = jnp.where(upward, 1.0, jnp.maximum(QF_SIGMA_MIN, mu_floor(o) / avg))
    up_in = jnp.where(upward, PROBING_SIGMA_MAX, jnp.maximum(lo_in, below_1))

    def cond(s):
        lo, up, _, _, _, _, k = s
        return (up - lo >= QF_SIGMA_TOL * up) & (k < QF_SECTION_STEPS)

    def body(s):
        lo, up, m1, q1, m2, q2, k = s
        right = q1 > q2  # the minimum lies right of m1
        lo, up = jnp.where(right, m1, lo), jnp.where(right, up, m2)
        new = jnp.where(right, lo + (1 - GOLDEN) * (up - lo), lo + GOLDEN * (up - lo))
        q_new = q(new)
        m1, q1, m2, q2 = (
            jnp.where(right, m2, new),
            jnp.where(right, q2, q_new),
            jnp.where(right, new, m1),
            jnp.where(right, q_new, q1),
        )
        return lo, up, m1, q1, m2, q2, k + 1

    m1, m2 = lo_in + GOLDEN * (up_in - lo_in), lo_in + (1 - GOLDEN) * (up_in - lo_in)
    lo, up, m1, q1, m2, q2, _ = jax.lax.while_loop(cond, body, (lo_in, up_in, m1, q(m1), m2, q(m2), 0))
    sigma, q_best = jnp.where(q1 < q2, m1, m2), jnp.minimum(q1, q2)
    # an end of the interval the search never moved from is a candidate too
    end = jnp.where(up == up_in, up, lo)
    sigma = jnp.where(((up == up_in) | (lo == lo_in)) & (q(end) < q_best), end, sigma)
    sigma = jnp.where(lo_in >= up_in, jnp.where(upward, up_in, lo_in), sigma)  # nothing to search
    return jnp.maximum(mu_floor(o), sigma * avg)


def pd_error(nlp: SlackNLP, z, lam, zl, zu, c, J, task: Task) -> Array:
    """IPOPT's primal-dual error of the adaptive rule's globalization ("2-norm-squared"): the squared 2-norms of
    the dual infeasibility, the defects and the complementarity (at mu = 0), each over its number of entries."""
    lo, hi = nlp.z_bounds(task)
    rd = nlp.objective_grad(z, task) + J.T @ lam - zl + zu
    comp = jnp.concatenate([(z - lo) * zl, (hi - z) * zu])
    return jnp.dot(rd, rd) / rd.size + jnp.dot(c, c) / max(c.size, 1) + jnp.dot(comp, comp) / comp.size


class _Mode(NamedTuple):
    """The adaptive rule's decision at an iteration's start (:func:`adaptive_mode`)."""

    free: Array  # this iteration's mu comes from the oracle
    to_fixed: Array  # it has just left the free mode: mu restarts from the average complementarity
    refs: Array
    n_refs: Array


def adaptive_mode(state: IPMState, error: Array, fresh: Array) -> _Mode:
    """IPOPT's "kkt-error" globalization of its adaptive barrier rule. Progress: the primal-dual ``error`` is at
    most REFS_RED_FACT times one of the last REFS_MAX free-mode iterates' (always, before there are REFS_MAX).
    In the free mode, no progress or a failed line search switches to the fixed (monotone) mode; in the fixed
    mode, progress switches back. A free-mode iterate becomes a reference. Decided at an iteration's first
    call (``fresh``); a resumed call keeps the mode."""
    progress = jnp.any(error <= REFS_RED_FACT * state.refs)
    stay = state.free_mode & progress & (state.failed_searches == 0)
    free = jnp.where(fresh, stay | ((~state.free_mode) & progress), state.free_mode)
    remember = fresh & free
    slot = state.n_refs % REFS_MAX
    return _Mode(
        free=free,
        to_fixed=fresh & state.free_mode & ~free,
        refs=jnp.where(remember, state.refs.at[slot].set(error), state.refs),
        n_refs=state.n_refs + remember,
    )


def average_complementarity(dl, du, zl, zu) -> Array:
    return (jnp.dot(dl, zl) + jnp.dot(du, zu)) / (2 * dl.shape[0])


def inertia_correction(o: IPMOptions, W, sigma, JtJ, delta_prev, d_start, k_start, active):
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
    nz = W.shape[0]
    base = W + jnp.diag(sigma) + JtJ / o.delta_c
    d_first = jnp.where(
        delta_prev > 0, jnp.maximum(MIN_HESSIAN_PERTURBATION, delta_prev / PERTURB_DEC), FIRST_HESSIAN_PERTURBATION
    )
    cap = o.batch_factorizations if (o.batch_factorizations or 0) > 0 else 1 << 30

    def cond(s):
        return active & (~s[1]) & (s[3] < MAX_INERTIA_ATTEMPTS) & (s[4] < cap)

    def body(s):
        _, _, d, k, j = s
        # the lower triangle is factorised as it is (base is symmetric by construction: no symmetrising pass)
        L = jax.lax.linalg.cholesky(base + d * jnp.eye(nz), symmetrize_input=False)
        ok = jnp.all(jnp.isfinite(jnp.diag(L)))  # a failed factor is NaN throughout; a finite one is bounded
        grown = jnp.where(k < 0, d_first, jnp.where(delta_prev > 0, PERTURB_INC_FACT * d, PERTURB_INC_FACT_FIRST * d))
        return L, ok, jnp.where(ok, d, grown), k + 1, j + 1

    start = (jnp.zeros_like(base), jnp.asarray(False), d_start, k_start, 0)
    return jax.lax.while_loop(cond, body, start)


def kkt_solver(o: IPMOptions, L, W, sigma, J, delta_w):
    """solve_K(rhs) for the primal-dual Newton system K = [[W + Sigma + delta_w I, J^T], [J, 0]] from the factor
    L of M = W + Sigma + delta_w I + J^T J / delta_c: ``refine_steps`` of iterative refinement against the
    unregularised K recover its solution."""
    nz = W.shape[0]
    h_diag = sigma + delta_w  # H = W + diag(h_diag), applied without forming it

    def solve_reg(rhs):
        r1, r2 = rhs[:nz], rhs[nz:]
        dz = jax.scipy.linalg.cho_solve((L, True), r1 + J.T @ r2 / o.delta_c)
        return jnp.concatenate([dz, (J @ dz - r2) / o.delta_c])

    def residual(sol, rhs):
        dz = sol[:nz]
        return rhs - jnp.concatenate([W @ dz + h_diag * dz + J.T @ sol[nz:], J @ dz])

    def ksolve(rhs, steps: int | None = None):
        """Refine towards [[H, J^T], [J, 0]] (at most ``steps`` times, by default ``o.refine_steps``, IPOPT's
        rule for stopping earlier: ``o.refine_tol``); keep the iterate of least residual. Where K is nearly
        singular (rank-deficient active Jacobian) refinement stalls and this stays near the regularised step,
        which is IPOPT's step for a singular K."""
        most = o.refine_steps if steps is None else steps
        sol = solve_reg(rhs)
        res = residual(sol, rhs)
        scale = jnp.linalg.norm(rhs)

        def step(carry):
            i, sol, res, best, best_norm, _ = carry
            sol = sol + solve_reg(res)
            res = residual(sol, rhs)
            norm = jnp.linalg.norm(res)
            better = norm < best_norm
            return i + 1, sol, res, jnp.where(better, sol, best), jnp.minimum(norm, best_norm), better

        def more(carry):
            i, _, _, best, best_norm, better = carry
            ratio = best_norm / (jnp.minimum(jnp.linalg.norm(best), 1e6 * scale) + scale)
            return (i < most) & ((i == 0) | (better & ~(ratio < o.refine_tol)))

        carry = (0, sol, res, sol, jnp.linalg.norm(res), jnp.asarray(True))
        if o.refine_tol > 0:
            return jax.lax.while_loop(more, step, carry)[3]
        for _ in range(most):  # a fixed count: unrolled
            carry = step(carry)
        return carry[3]

    return ksolve


def fraction_to_boundary(tau: Array, x: Array, dx: Array) -> Array:
    """The largest step in (0, 1] that keeps x + a dx >= (1 - tau) x (x > 0)."""
    ratio = jnp.where(dx < 0, -tau * x / jnp.where(dx < 0, dx, -1.0), jnp.inf)
    return jnp.minimum(1.0, jnp.min(ratio))


def _le(lhs, rhs, base):
    """lhs <= rhs up to round-off in base (IPOPT's Compare_le)."""
    return lhs - rhs <= COMPARE_EPS * jnp.abs(base)


class _Search(NamedTuple):
    """What the filter line search of one iteration reads: the point, its step and its barrier figures."""

    z: Array
    dz: Array
    dl: Array
    du: Array
    tau: Array
    mu: Array
    filt: Array
    theta0: Array
    phi0: Array
    dphi: Array
    theta_max: Array
    theta_min: Array
    a_min: Array  # below this step size the search ends without an acceptable trial (alpha_min_frac)


def minimal_step(o: IPMOptions, theta0: Array, dphi: Array, theta_min: Array) -> Array:
    """IPOPT's smallest step size of a filter line search (Waechter & Biegler 2006, eq. 23), times
    ``alpha_min_frac`` (0: no such bound)."""
    descent = dphi < 0
    slope = jnp.where(descent, -dphi, 1.0)
    a_min = jnp.where(descent, jnp.minimum(GAMMA_THETA, GAMMA_PHI * theta0 / slope), GAMMA_THETA)
    switching = descent & (theta0 <= theta_min)
    a_min = jnp.where(switching, jnp.minimum(a_min, theta0**S_THETA / slope**S_PHI), a_min)
    return o.alpha_min_frac * a_min


def filter_judge(nlp: SlackNLP, o: IPMOptions, s: _Search, task: Task, zt: Array, a: Array):
    """Whether the trial point zt (step size a) is acceptable to the filter (Waechter & Biegler 2006):
    (accepted, f-type step, its defects, its violation)."""
    ct = nlp.constraints(zt, task)
    theta_t, phi_t = jnp.sum(jnp.abs(ct)), barrier(nlp, zt, s.mu, task)
    finite = jnp.isfinite(theta_t) & jnp.isfinite(phi_t)
    in_filter = jnp.any((theta_t >= s.filt[:, 0]) & ~_le(phi_t, s.filt[:, 1], s.filt[:, 1]))
    switching = (s.dphi < 0) & (a * (-s.dphi) ** S_PHI > s.theta0**S_THETA) & (s.theta0 <= s.theta_min)
    armijo = _le(phi_t, s.phi0 + o.armijo * a * s.dphi, s.phi0)
    suff = (theta_t <= (1 - GAMMA_THETA) * s.theta0) | _le(phi_t, s.phi0 - GAMMA_PHI * s.theta0, s.phi0)
    ok = finite & (theta_t <= s.theta_max) & (~in_filter) & jnp.where(switching, armijo, suff)
    return ok, switching & armijo, ct, theta_t


def filter_line_search(nlp: SlackNLP, o: IPMOptions, s: _Search, task: Task, ksolve, can_search, a0, k0, tiny):
    """Backtracking from a0 along dz until the filter accepts a trial (or ``max_backtracks``, or a step below
    ``s.a_min``, or the per-call ``batch_trials`` budget), with a second-order correction of a rejected first
    trial (Maratos effect).
    Each pass of the loop evaluates one trial point, so the model's constraints appear once in its graph: a
    rejected first trial sets up its corrected point, which the next pass judges at the same step size (it
    belongs to the same backtracking step and is never cut off by the budget between the two).
    Returns (a, trials made in the search, accepted, the accepted point, f-type, trial points evaluated)."""
    nz = nlp.nz
    lo, hi = nlp.z_bounds(task)
    trial_cap = o.batch_trials if (o.batch_trials or 0) > 0 else 1 << 30

    def cond(c):
        a, k, accepted, _, _, n_trials, correcting, _ = c
        more = (k < o.max_backtracks) & (n_trials < trial_cap) & (a >= s.a_min)
        return can_search & (~accepted) & (more | correcting)

    def body(c):
        a, k, _, _, _, n_trials, correcting, zs = c
        zt = jnp.where(correcting, zs, s.z + a * s.dz)
        ok, f_type, ct, theta_t = filter_judge(nlp, o, s, task, zt, a)
        inside = jnp.all(zt - lo >= (1 - s.tau) * s.dl) & jnp.all(hi - zt >= (1 - s.tau) * s.du)
        accepted = ok & (inside | ~correcting)  # a corrected point must also keep the fraction to the boundary
        # a rejected first trial: its second-order correction is the next pass's point (computed only when it
        # is used: under vmap the cond becomes a select, with lax.map it skips the extra KKT solve)
        try_soc = (~correcting) & (k == 0) & (~ok) & (theta_t >= s.theta0)
        zs_next = jax.lax.cond(
            try_soc, lambda _: zt + ksolve(-jnp.concatenate([jnp.zeros(nz), ct]))[:nz], lambda _: zt, None
        )
        return (
            jnp.where(accepted | try_soc, a, ALPHA_RED_FACTOR * a),
            jnp.where(try_soc, k, k + 1),
            accepted,
            zt,
            f_type,
            n_trials + 1,
            try_soc,
            zs_next,
        )

    start = (a0, k0, tiny, s.z + a0 * s.dz, tiny, 0, jnp.asarray(False), s.z)
    return jax.lax.while_loop(cond, body, start)[:6]


def model_pass(nlp: SlackNLP, o: IPMOptions, state: IPMState, task: Task) -> tuple:
    """The model's part of :func:`step` at the state's point: the node derivatives its KKT system is built from
    (:meth:`SlackNLP.node_derivatives`), for a caller that runs it as an executable of its own."""
    return nlp.node_derivatives(state.z, state.lam, task, o.hessian, o.jacobian)


def step(nlp: SlackNLP, o: IPMOptions, state: IPMState, task: Task, nodes: tuple | None = None) -> IPMState:
    """One call: a whole iteration, or (with ``batch_factorizations`` / ``batch_trials`` set) the part of
    one that fits the per-call budget; a member whose inertia correction or line search is not done
    yet keeps it in ``phase`` and resumes at the next call from the same point (same z, so the same
    derivatives), so its iterates, iteration count and result do not depend on the budget. ``nodes``, if
    given, is :func:`model_pass` at this state (else the step evaluates it)."""
    z, lam, zl, zu = state.z, state.lam, state.zl, state.zu
    fresh, resumed_inertia, searching = state.phase == 0, state.phase == 1, state.phase == 2
    closing = state.ending >= 0  # the run ends here: only the status at z (what finish reports) is computed
    lo, hi = nlp.z_bounds(task)
    k = nlp.kkt(z, lam, task, o.hessian, o.jacobian, nodes)
    c, J = k.c, k.J
    err0 = kkt_error(nlp, z, lam, zl, zu, c, J, 0.0, task)
    done = (err0 <= o.tol) & (jnp.max(jnp.abs(c)) <= o.constr_tol)
    theta_init = jnp.where(jnp.isnan(state.theta_init), jnp.sum(jnp.abs(c)), state.theta_init)
    state = state._replace(theta_init=theta_init)
    cmax0 = jnp.max(jnp.abs(c))
    better = err0 < state.best_err
    improved = cmax0 < STALL_IMPROVEMENT * state.theta_best

    mu = state.mu
    dl, du = z - lo, hi - z
    mode = (
        adaptive_mode(state, pd_error(nlp, z, lam, zl, zu, c, J, task), fresh) if o.mu_strategy == "adaptive" else None
    )
    if o.mu_strategy != "probing":  # a monotone barrier update (possibly several at once, as IPOPT does) ...
        monotone_now = fresh if mode is None else fresh & ~mode.free & ~mode.to_fixed  # ... at an iteration's start
        mu = barrier_update(o, mu, lambda mu_: kkt_error(nlp, z, lam, zl, zu, c, J, mu_, task), monotone_now)
    if mode is not None:  # the fixed mode starts from the average complementarity
        mu = jnp.where(
            mode.to_fixed, jnp.maximum(mu_floor(o), MONOTONE_INIT_FACTOR * average_complementarity(dl, du, zl, zu)), mu
        )
    sigma = zl / dl + zu / du
    W = k.W
    g = nlp.objective_grad(z, task)
    L, ok, d_next, k_att, factorizations = inertia_correction(
        o,
        W,
        sigma,
        k.JtJ,
        state.delta_w,
        jnp.where(resumed_inertia, state.delta_try, 0.0),
        jnp.where(resumed_inertia, state.inertia_k, -1),
        (~searching) & (~closing),
    )
    # the step exists once the schedule succeeded or ran out (a failed factor gives a non-finite step)
    direction_now = (~searching) & (ok | (k_att >= MAX_INERTIA_ATTEMPTS))
    delta_w = jnp.where(searching, state.delta_w, jnp.where(k_att == 0, 0.0, d_next))
    ksolve = kkt_solver(o, L, W, sigma, J, delta_w)
    if o.mu_strategy != "monotone":  # mu from the oracle, once the iteration's factor exists
        free = direction_now if mode is None else direction_now & mode.free
        if o.mu_strategy == "adaptive" and o.mu_oracle == "quality-function":
            tau_free = jnp.maximum(o.tau_min, 1.0 - err0)  # IPOPT's free-mode tau
            rd = g + J.T @ lam - zl + zu
            rhs_aff = -jnp.concatenate([g + J.T @ lam, c])
            mu = jnp.where(free, quality_function_mu(o, ksolve, rhs_aff, rd, c, dl, du, zl, zu, tau_free), mu)
        else:
            mu = jnp.where(free, probing_mu(o, ksolve, g, J, lam, c, dl, du, zl, zu), mu)
    mu_changed = mu != state.mu
    filt = jnp.where(mu_changed, jnp.full_like(state.filt, jnp.inf), state.filt)
    rz = g + J.T @ lam - mu / dl + mu / du
    sol_n = ksolve(-jnp.concatenate([rz, c]))
    dz_n, dlam_n = sol_n[: nlp.nz], sol_n[nlp.nz :]
    dz = jnp.where(searching, state.dz, dz_n)
    dlam = jnp.where(searching, state.dlam, dlam_n)
    dzl = mu / dl - zl - (zl / dl) * dz
    dzu = mu / du - zu + (zu / du) * dz

    tau = jnp.maximum(o.tau_min, 1.0 - mu)
    a_max = jnp.minimum(fraction_to_boundary(tau, dl, dz), fraction_to_boundary(tau, du, -dz))
    a_dual = jnp.minimum(fraction_to_boundary(tau, zl, dzl), fraction_to_boundary(tau, zu, dzu))

    # ---- filter line search (Waechter & Biegler 2006) on (theta = |c|_1, phi = barrier objective) ----
    theta0 = jnp.sum(jnp.abs(c))
    phi0 = barrier(nlp, z, mu, task)
    dphi = jnp.dot(g - mu / dl + mu / du, dz)
    theta_max = THETA_MAX_FACT * jnp.maximum(1.0, theta_init)
    theta_min = THETA_MIN_FACT * jnp.maximum(1.0, theta_init)
    a_min = minimal_step(o, theta0, dphi, theta_min)
    search = _Search(z, dz, dl, du, tau, mu, filt, theta0, phi0, dphi, theta_max, theta_min, a_min)  # field order
    can_search = searching | direction_now
    # a step that changes z only at round-off level is taken in full, without a search (IPOPT's tiny step)
    tiny = (~searching) & (jnp.max(jnp.abs(dz) / (1.0 + jnp.abs(z))) < TINY_STEP_TOL)
    a0 = jnp.where(searching, state.ls_a, a_max)
    k0 = jnp.where(searching, state.ls_k, jnp.where(tiny, o.max_backtracks, 0))
    a, k_ls, accepted, z_new, f_type, trials = filter_line_search(
        nlp, o, search, task, ksolve, can_search, a0, k0, tiny
    )
    complete = can_search & (accepted | (k_ls >= o.max_backtracks) | (a < a_min))
    outcome = _Iteration(
        err0=err0,
        done=done,
        closing=closing,
        cmax0=cmax0,
        better=better,
        improved=improved,
        filt=filt,
        delta_w=delta_w,
        d_next=d_next,
        k_att=k_att,
        factorizations=factorizations,
        direction_now=direction_now,
        dz=dz,
        dlam=dlam,
        dzl=dzl,
        dzu=dzu,
        a_dual=a_dual,
        can_search=can_search,
        a=a,
        k_ls=k_ls,
        accepted=accepted,
        z_new=z_new,
        f_type=f_type,
        trials=trials,
        complete=complete,
    )
    if mode is not None:
        state = state._replace(free_mode=mode.free, refs=mode.refs, n_refs=mode.n_refs)
    return accept(nlp, o, state, task, search, outcome)


class _Iteration(NamedTuple):
    """What one call of :func:`step` computed, for :func:`accept`."""

    err0: Array  # KKT error at the start (mu = 0)
    done: Array  # converged at the start: the state stays
    closing: Array  # the run's last call: the state stays, its final status set
    cmax0: Array
    better: Array  # a new best KKT error
    improved: Array  # a 10 % lower constraint violation
    filt: Array  # the filter after the barrier update
    delta_w: Array
    d_next: Array  # the inertia schedule's next (or successful) delta_w and attempt index
    k_att: Array
    factorizations: Array
    direction_now: Array  # the Newton step was computed in this call
    dz: Array
    dlam: Array
    dzl: Array
    dzu: Array
    a_dual: Array
    can_search: Array
    a: Array  # the line search: step size, trials, acceptance, point, f-type, trial points evaluated
    k_ls: Array
    accepted: Array
    z_new: Array
    f_type: Array
    trials: Array
    complete: Array  # the iteration ended in this call


def accept(nlp: SlackNLP, o: IPMOptions, state: IPMState, task: Task, s: _Search, it: _Iteration) -> IPMState:
    """The state after one call of :func:`step`: the new iterate (a complete iteration), the pending one (an
    inertia correction or line search to resume) or the old one (converged, only its status changes)."""
    z, lam, zl, zu, mu = state.z, state.lam, state.zl, state.zu, s.mu
    lo, hi = nlp.z_bounds(task)
    # no acceptable step (IPOPT would enter restoration): take the smallest trial step and go on
    z_new = jnp.where(it.accepted, it.z_new, z + it.a * it.dz)
    # augment the filter after steps that were not f-type
    entry = jnp.array([(1 - GAMMA_THETA) * s.theta0, s.phi0 - GAMMA_PHI * s.theta0])
    slot = state.it % it.filt.shape[0]
    filt_new = jnp.where(it.f_type & it.accepted, it.filt, it.filt.at[slot].set(entry))
    lam_new = lam + it.a * it.dlam
    zl_new = zl + it.a_dual * it.dzl
    zu_new = zu + it.a_dual * it.dzu
    # keep bound multipliers within a factor of mu / slack (IPOPT's kappa_sigma safeguard)
    dl_n, du_n = z_new - lo, hi - z_new
    zl_new = jnp.clip(zl_new, mu / (KAPPA_SIGMA * dl_n), KAPPA_SIGMA * mu / dl_n)
    zu_new = jnp.clip(zu_new, mu / (KAPPA_SIGMA * du_n), KAPPA_SIGMA * mu / du_n)

    finite = jnp.all(jnp.isfinite(z_new)) & jnp.all(jnp.isfinite(lam_new))
    # the constraint violation has stalled far from feasibility: a locally infeasible task (IPOPT would
    # end in restoration); ends the run with "infeasible"
    failed_searches = jnp.where(it.accepted, 0, state.failed_searches + 1)
    no_step = (o.stall_searches > 0) & (failed_searches >= o.stall_searches)
    stalled = ((state.it - state.it_best > o.stall_iter) | no_step) & (state.theta_best > o.stall_theta)
    stuck = no_step & ~(state.theta_best > o.stall_theta)  # feasible, yet no step: end as at the cap, code 6
    acc_count = jnp.where(it.err0 <= o.acceptable_tol, state.acc_count + 1, 0)
    settled = (o.acceptable_iter > 0) & (acc_count >= o.acceptable_iter)  # stuck at the acceptable level
    code = jnp.where(finite, jnp.where(stalled, 5, jnp.where(settled, 4, -1)), 3)
    # a run that stops (this code, or the iteration cap) has one more call, which evaluates its last point
    ending = jnp.where(code >= 0, code, jnp.where(state.it + 1 >= o.max_iter, 1, jnp.where(stuck, 6, -1)))
    work = {"factorizations": state.factorizations + it.factorizations, "trials": state.trials + it.trials}
    new = state._replace(
        z=jnp.where(finite, z_new, z),
        lam=jnp.where(finite, lam_new, lam),
        zl=jnp.where(finite, zl_new, zl),
        zu=jnp.where(finite, zu_new, zu),
        mu=mu,
        delta_w=it.delta_w,
        it=state.it + 1,
        ending=ending,
        filt=filt_new,
        best_err=jnp.where(it.better, it.err0, state.best_err),
        best_z=jnp.where(it.better, z, state.best_z),
        best_lam=jnp.where(it.better, lam, state.best_lam),
        theta_best=jnp.where(it.improved, it.cmax0, state.theta_best),
        it_best=jnp.where(it.improved, state.it, state.it_best),
        acc_count=acc_count,
        failed_searches=failed_searches,
        phase=jnp.asarray(0),
        **work,
    )
    # an unfinished iteration: the barrier and filter of its start, and where to resume
    resume = {
        "mu": mu,
        "filt": it.filt,
        "delta_w": jnp.where(it.direction_now, it.delta_w, state.delta_w),
        "phase": jnp.where(it.can_search, 2, 1),
        "delta_try": it.d_next,
        "inertia_k": it.k_att,
        "dz": it.dz,
        "dlam": it.dlam,
        "ls_a": it.a,
        "ls_k": it.k_ls,
    }
    pending = state._replace(**resume, **work)
    # a converged point stays as it is, and so does the last point of a run that ends: only the status changes
    # (converged, else the ending's code; at the iteration cap, or after failed searches at a feasible point,
    # "acceptable" if the best iterate met acceptable_tol)
    capped = (state.ending == 1) | (state.ending == 6)
    acceptable = jnp.minimum(it.err0, state.best_err) <= o.acceptable_tol
    final = jnp.where(it.done, 0, jnp.where(capped & acceptable, 4, state.ending))
    kept = state._replace(code=final, err=it.err0)
    stays = it.done | it.closing
    return jax.tree.map(lambda x, y, w: jnp.where(stays, x, jnp.where(it.complete, y, w)), kept, new, pending)


def converged(nlp: SlackNLP, o: IPMOptions, state: IPMState, task: Task):
    """(converged at ``tol``, the KKT error, acceptable: the error or the best seen within ``acceptable_tol``)."""
    c, J = nlp.first(state.z, task, o.jacobian)
    err = kkt_error(nlp, state.z, state.lam, state.zl, state.zu, c, J, 0.0, task)
    cmax = jnp.max(jnp.abs(c))
    acceptable = jnp.minimum(err, state.best_err) <= o.acceptable_tol
    return (err <= o.tol) & (cmax <= o.constr_tol), err, acceptable


def init(nlp: SlackNLP, o: IPMOptions, task: Task, z0: Array, lam0: Array, mu0: Array) -> IPMState:
    """Start point; a warm start passes mu0 < mu_init: smaller bound push, centred bound multipliers. z0 and
    lam0 may leave out the slacks and the inequality rows' multipliers (:meth:`SlackNLP.extend`)."""
    z0, lam0 = nlp.extend(z0, task), nlp.extend_multipliers(lam0)
    lo, hi = nlp.z_bounds(task)
    width = hi - lo
    warm = mu0 < o.mu_init
    bp = o.bound_push * jnp.minimum(1.0, mu0 / o.mu_init)
    push = jnp.minimum(bp * jnp.maximum(1.0, jnp.abs(lo)), BOUND_FRAC * width)
    push_u = jnp.minimum(bp * jnp.maximum(1.0, jnp.abs(hi)), BOUND_FRAC * width)
    z = jnp.clip(z0, lo + push, hi - push_u)
    return IPMState(
        z=z,
        lam=lam0,
        zl=jnp.where(warm, mu0 / (z - lo), 1.0),
        zu=jnp.where(warm, mu0 / (hi - z), 1.0),
        mu=jnp.asarray(mu0, jnp.float64),
        delta_w=jnp.asarray(0.0),
        it=jnp.asarray(0),
        code=jnp.asarray(-1),
        ending=jnp.asarray(-1 if o.max_iter > 0 else 1),
        err=jnp.asarray(jnp.inf),
        filt=jnp.full((o.filter_size, 2), jnp.inf),
        theta_init=jnp.asarray(jnp.nan),
        best_err=jnp.asarray(jnp.inf),
        best_z=z,
        best_lam=lam0,
        theta_best=jnp.asarray(jnp.inf),
        it_best=jnp.asarray(0),
        acc_count=jnp.asarray(0),
        failed_searches=jnp.asarray(0),
        factorizations=jnp.asarray(0),
        trials=jnp.asarray(0),
        phase=jnp.asarray(0),
        delta_try=jnp.asarray(0.0),
        inertia_k=jnp.asarray(-1),
        dz=jnp.zeros_like(z),
        dlam=jnp.zeros_like(lam0),
        ls_a=jnp.asarray(0.0),
        ls_k=jnp.asarray(0),
        free_mode=jnp.asarray(True),
        refs=jnp.full((REFS_MAX,), jnp.inf),
        n_refs=jnp.asarray(0),
    )


def running(o: IPMOptions, s: IPMState) -> Array:
    """Whether ``s`` needs another :func:`step` (the last one, at the iteration cap or after a stop, only sets the
    status of the last point)."""
    return s.code < 0


def finish(nlp: SlackNLP, o: IPMOptions, s: IPMState, task: Task) -> IPMResult:
    """The result of a stopped run (code and KKT error from its last :func:`step`, so this evaluates nothing: the
    model appears only in the step's graph); an "acceptable" run returns its best iterate. A run still going
    has code -1."""
    code, err = s.code, s.err
    best = (code == 4) & (s.best_err < err)
    return IPMResult(  # in field order: z, lam, iterations, code, kkt_error, mu, factorizations, trials
        jnp.where(best, s.best_z, s.z),
        jnp.where(best, s.best_lam, s.lam),
        s.it,
        code,
        jnp.where(best, s.best_err, err),
        s.mu,
        s.factorizations,
        s.trials,
    )


def make_ipm(tr: Transcription, options: IPMOptions | None = None) -> IPMFunctions:
    """The interior point for ``tr`` as an :class:`IPMFunctions` of pure functions (to jit and vmap).

    The effort weight and the t_f bounds come from the (traced) task: the node Hessian values carry the dynamics
    only and the objective's diagonal is added from the task. With clearance rows the task carries their samples
    (:func:`ipm_task`) and the iterates hold the slacks after z (:class:`SlackNLP`)."""
    o = options or IPMOptions()
    nlp = SlackNLP(dataclasses.replace(tr, effort_weight=0.0))

    def solve(task: Task, z0: Array, lam0: Array, mu0: Array) -> IPMResult:
        state = jax.lax.while_loop(
            functools.partial(running, o), lambda s: step(nlp, o, s, task), init(nlp, o, task, z0, lam0, mu0)
        )
        return finish(nlp, o, state, task)

    return IPMFunctions(
        init=functools.partial(init, nlp, o),
        step=functools.partial(step, nlp, o),
        running=functools.partial(running, o),
        finish=functools.partial(finish, nlp, o),
        converged=functools.partial(converged, nlp, o),
        solve=solve,
        model_pass=functools.partial(model_pass, nlp, o),
    )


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
    options = chosen_jacobian(per_call_budgets(options or IPMOptions(), lockstep=False), jax.default_backend())
    task = ipm_task(tr, tr.problem)
    mu0 = jnp.float64(options.mu_init if lam0 is None else options.warm_mu)
    z0 = jnp.asarray(tr.initial_guess() if z0 is None else z0)
    lam0 = jnp.zeros(tr.ncon) if lam0 is None else jnp.asarray(lam0)
    res, compile_s, wall_s = compile_and_run(
        ipm_key("ipm", tr, options), lambda: make_ipm(tr, options).solve, task, z0, lam0, mu0
    )
    return raw_result(tr, res, None, wall_s, compile_s, {})


def ipm_task(tr: Transcription, problem) -> Task:
    """The traced task of ``problem`` on ``tr``, with the samples of ``tr``'s clearance rows where it has them."""
    task = task_of(problem)
    return task if tr.clearance is None else task._replace(clearance=tr.clearance.data())


def ipm_key(kind: str, tr: Transcription, options: IPMOptions, *rest) -> tuple:
    """The key of ``tr``'s compiled ipm of ``kind`` ("ipm", "ipm-batch", ...): its structure, the options,
    ``rest`` (batch mode and devices) and the clearance rows' signature where it has them."""
    rows = () if tr.clearance is None else (tr.clearance.signature,)
    return (kind, structure_key(tr.problem), options, *rest, *rows)
