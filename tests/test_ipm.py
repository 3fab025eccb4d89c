"""The JAX interior point against IPOPT: same t_f on R3M2 and on seeded random tasks; vmap == one by one."""

from __future__ import annotations

from jaxocp import IPM, preset, solve, solve_batch
from jaxocp.errors import JaxocpInputError
from jaxocp.solvers.ipm import IPMOptions, kkt_solver
from jaxocp.sweep import random_tasks

import jax
import jax.numpy as jnp
import numpy as np
import pytest


@pytest.fixture(scope="module")
def tasks():
    # the paper's task and 8 seeded random ones (starts/goals within 70 % of q_max, loads 0-15 kg)
    return random_tasks(preset("r3m2", nodes=20, dynamics="ref"), 9, seed=4)


@pytest.fixture(scope="module")
def ipopt_solutions(tasks):
    return [solve(p, solver="ipopt", open_loop=False) for p in tasks]


@pytest.fixture(scope="module")
def batch_solutions(tasks):
    return solve_batch(tasks, batch_mode="vmap")


def test_ipm_matches_ipopt_on_table1():
    p = preset("r3m2", nodes=20, dynamics="ref")
    ref = solve(p, solver="ipopt", open_loop=False)
    sol = solve(p, solver="ipm")
    assert sol.converged, sol.status
    assert abs(sol.tf - ref.tf) <= 1e-6 * ref.tf
    assert sol.max_defect <= 1e-8 and sol.max_bound_violation <= 1e-9
    assert sol.iterations < 150


def test_ipm_batch_matches_ipopt_on_random_tasks(ipopt_solutions, batch_solutions):
    for ref, sol in zip(ipopt_solutions, batch_solutions, strict=True):
        assert ref.converged
        assert sol.converged, (sol.problem.q0, sol.problem.qf, sol.status)
        assert abs(sol.tf - ref.tf) <= 1e-6 * ref.tf, (sol.tf, ref.tf)
        assert sol.max_defect <= 1e-8 and sol.max_bound_violation <= 1e-9


def test_vmapped_batch_equals_one_by_one(tasks, batch_solutions):
    for p, batched in list(zip(tasks, batch_solutions, strict=True))[:3]:
        single = solve(p, solver="ipm", open_loop=False)
        assert abs(single.tf - batched.tf) <= 1e-9 * single.tf
        assert single.iterations == batched.iterations
    mapped = solve_batch(tasks, batch_mode="map")
    assert mapped[0].timings["batch_mode"] == "map" and batch_solutions[0].timings["batch_mode"] == "vmap"
    for m, v in zip(mapped, batch_solutions, strict=True):
        assert abs(m.tf - v.tf) <= 1e-9 * v.tf and m.status == v.status


def test_a_larger_barrier_tolerance_factor_keeps_ipopts_floor():
    """``kappa_eps`` 100 (fewer iterations on random tasks) leaves the floor of mu at IPOPT's tol / 11: with
    tol / 101 the 9 kg task below stalled at its bounds until the 300-iteration cap."""
    from jaxocp.solvers.ipm import IPMOptions, mu_floor

    assert mu_floor(IPMOptions(kappa_eps=100.0)) == mu_floor(IPMOptions()) == 1e-9 / 11
    p = preset("r3m2", nodes=20, dynamics="ref").replace(load_kg=9.0)
    sol = solve_batch([p], options=IPMOptions(kappa_eps=100.0), ipopt_restart=False, effort_phase="off")[0]
    ref = solve_batch([p], ipopt_restart=False, effort_phase="off")[0]
    assert sol.converged and sol.iterations <= 60, (sol.status, sol.iterations)
    assert abs(sol.tf - ref.tf) <= 1e-9 * ref.tf


@pytest.mark.parametrize("rule", ["monotone", "probing"])
def test_the_barrier_rules_reach_the_same_optimum_and_the_default_takes_fewer_iterations(tasks, batch_solutions, rule):
    """The default ``mu_strategy="adaptive"`` (IPOPT's adaptive rule: the quality-function oracle with the fallback
    to the monotone rule), ``"monotone"`` (Fiacco-McCormick) and ``"probing"`` (Mehrotra's probing alone): the same
    t_f to 1e-9 relative on Table 1 and on the random tasks, every member converged by the ipm itself; the default
    in at most 0.8x the monotone rule's iterations (IPOPT's own take 0.67-0.69x its monotone iterations on such
    tasks); batched, a rule follows its one-by-one iterations."""
    from jaxocp import IPM
    from jaxocp.solvers.ipm import IPMOptions

    assert IPMOptions().mu_strategy == "adaptive"
    options = IPMOptions(mu_strategy=rule)
    sols = solve_batch(tasks, options=options, batch_mode="vmap", ipopt_restart=False, effort_phase="off")
    for default, sol in zip(batch_solutions, sols, strict=True):
        assert sol.converged and sol.solver == "ipm" and default.solver == "ipm", (sol.status, default.solver)
        assert abs(sol.tf - default.tf) <= 1e-9 * default.tf, (sol.tf, default.tf)
    if rule == "monotone":
        assert sum(s.iterations for s in batch_solutions) <= 0.8 * sum(s.iterations for s in sols)
    single = solve(tasks[0], solver=IPM(options), open_loop=False, effort_phase="off")
    assert single.iterations == sols[0].iterations and abs(single.tf - sols[0].tf) <= 1e-12 * single.tf
    with pytest.raises(JaxocpInputError, match="mu_strategy must be one of"):
        IPM(IPMOptions(mu_strategy="quality-function"))
    with pytest.raises(JaxocpInputError, match="mu_oracle must be one of"):
        IPM(IPMOptions(mu_strategy="adaptive", mu_oracle="loqo"))


def test_the_adaptive_rule_leaves_the_free_mode_without_progress_and_comes_back_with_it():
    """IPOPT's "kkt-error" globalization (:func:`adaptive_mode`): the free mode stays while the primal-dual error
    falls below REFS_RED_FACT times one of the last REFS_MAX references (always while fewer are recorded), and
    records the error; no progress, or a failed line search, switches to the fixed mode with mu from the average
    complementarity; progress there switches back. A resumed call keeps the mode."""
    from jaxocp.solvers.ipm import REFS_MAX, REFS_RED_FACT, IPMOptions, adaptive_mode, init
    from jaxocp.transcription import build, task_of
    from jaxocp.transcription.slacks import SlackNLP

    tr = build(preset("r3m2", nodes=5, dynamics="ref"))
    task = task_of(tr.problem)
    state = init(SlackNLP(tr), IPMOptions(), task, jnp.asarray(tr.initial_guess()), jnp.zeros(tr.ncon), 0.1)
    fresh = jnp.asarray(True)
    for k in range(REFS_MAX):  # no references yet: any error is progress, and becomes one
        mode = adaptive_mode(state, jnp.asarray(10.0 + k), fresh)
        assert bool(mode.free) and not bool(mode.to_fixed) and int(mode.n_refs) == k + 1
        state = state._replace(free_mode=mode.free, refs=mode.refs, n_refs=mode.n_refs)
    assert np.allclose(np.asarray(state.refs), [10.0, 11.0, 12.0, 13.0])
    stuck = adaptive_mode(state, jnp.asarray(REFS_RED_FACT * 13.0 * 1.0001), fresh)  # not below any reference
    assert not bool(stuck.free) and bool(stuck.to_fixed) and int(stuck.n_refs) == REFS_MAX
    assert bool(adaptive_mode(state, jnp.asarray(12.9), fresh).free)  # below the largest reference
    failed = adaptive_mode(state._replace(failed_searches=jnp.asarray(1)), jnp.asarray(1.0), fresh)
    assert not bool(failed.free) and bool(failed.to_fixed)
    fixed = state._replace(free_mode=jnp.asarray(False))
    back = adaptive_mode(fixed, jnp.asarray(5.0), fresh)
    assert bool(back.free) and not bool(back.to_fixed) and float(back.refs[0]) == 5.0  # the oldest replaced
    assert not bool(adaptive_mode(fixed, jnp.asarray(50.0), fresh).free)
    resumed = adaptive_mode(fixed, jnp.asarray(5.0), jnp.asarray(False))
    assert not bool(resumed.free) and int(resumed.n_refs) == REFS_MAX


@pytest.mark.parametrize(
    "task",
    [
        # random_tasks(r3m2, 64, seed=0) members 17 and 38: once 300-iteration failures (the refined KKT
        # solve stalled at a 1e-6 residual); load 9 kg: stalled at the bounds while mu fell to 1e-12
        {"index": 17},
        {"index": 38},
        {"load_kg": 9.0},
    ],
)
def test_ipm_converges_on_tasks_that_once_stalled(task):
    base = preset("r3m2", nodes=20, dynamics="ref")
    p = random_tasks(base, 64, seed=0)[task["index"]] if "index" in task else base.replace(load_kg=task["load_kg"])
    sol = solve(p, solver="ipm", open_loop=False)
    ref = solve(p, solver="ipopt", open_loop=False)
    assert sol.converged and sol.iterations <= 100, (sol.status, sol.iterations)
    assert abs(sol.tf - ref.tf) <= 1e-6 * ref.tf


def test_iteration_budget_is_honest():
    from jaxocp.solvers.ipm import IPMOptions

    sol = solve(preset("r3m2", nodes=20, dynamics="ref"), solver="ipm", options=IPMOptions(max_iter=5))
    assert sol.status == "max_iterations" and not sol.converged


def test_acceptable_ipm_result_is_restarted_with_ipopt(capsys):
    """An ipm run stopped at the acceptable level (here forced: a loose acceptable tolerance and a short
    budget, under the monotone rule, which needs 30 iterations here) gets one warm IPOPT restart; the restart
    converges to IPOPT's own t_f and says what it came from."""
    from jaxocp.solvers.ipm import IPMOptions

    p = preset("r3m2", nodes=20, dynamics="ref")
    at_cap = IPMOptions(mu_strategy="monotone", max_iter=24, acceptable_tol=1e-3, acceptable_iter=0)  # at the cap
    sol = solve(p, solver="ipm", options=at_cap, open_loop=False)
    ref = solve(p, solver="ipopt", open_loop=False)
    assert sol.solver == "ipm+ipopt" and sol.converged and sol.verification.meets()
    before = sol.timings["restarted"]
    assert before["by"] == "ipopt" and before["status_before"] == "acceptable" and before["iterations_before"] == 24
    assert sol.iterations == 24 + before["restart_iterations"]
    assert abs(sol.tf - ref.tf) <= 1e-9 * ref.tf
    from jaxocp.cli import _report_restarts

    _report_restarts(sol)  # the CLI says it
    assert "the result stopped 'acceptable' after 24 iterations; a warm IPOPT restart" in capsys.readouterr().err
    off = solve_batch([p], options=at_cap, ipopt_restart=False)[0]
    assert off.solver == "ipm" and off.status == "acceptable"


def test_ipm_stops_acceptable_after_acceptable_iter_in_a_row():
    """A run that stays at the acceptable level for ``acceptable_iter`` iterations stops there (IPOPT's
    acceptable_iter) with its best iterate, before the cap; the same run without it goes on to converge."""
    from jaxocp.solvers.ipm import IPMOptions

    p = preset("r3m2", nodes=20, dynamics="ref")
    free = solve_batch([p], options=IPMOptions(acceptable_iter=0), ipopt_restart=False, effort_phase="off")[0]
    loose = IPMOptions(acceptable_tol=1e-2, acceptable_iter=3)
    early = solve_batch([p], options=loose, ipopt_restart=False, effort_phase="off")[0]
    assert free.status == "converged" and early.status == "acceptable"
    assert early.iterations < free.iterations
    assert early.max_defect <= 1e-2 and abs(early.tf - free.tf) <= 1e-2 * free.tf


def test_a_step_with_its_model_pass_apart_is_the_same_step():
    """``step(state, task, model_pass(state, task))`` (two executables, as the continuous batch runs it) takes the
    iterates of ``step(state, task)`` (one), step after step to the end of a run: same statuses and iteration
    counts, the same points to round-off (on this CPU: to the last bit)."""
    from jaxocp.solvers.ipm import ipm_task, make_ipm
    from jaxocp.transcription import build

    p = preset("r3m2", nodes=12, dynamics="ref")
    tr = build(p)
    fns = make_ipm(tr, IPMOptions(max_iter=40))
    task = ipm_task(tr, p)
    fused = jax.jit(fns.step)
    model, apart = jax.jit(fns.model_pass), jax.jit(fns.step)
    state = fns.init(task, jnp.asarray(tr.initial_guess()), jnp.zeros(tr.ncon), jnp.float64(0.1))
    one = two = state
    calls = 0
    while fns.running(one) and calls < 60:
        one, two = fused(one, task), apart(two, task, model(two, task))
        calls += 1
        assert int(one.it) == int(two.it) and int(one.code) == int(two.code) and int(one.phase) == int(two.phase)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(two), strict=True):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=1e-300)
    assert int(one.code) == 0 and not fns.running(two) and calls > 10


def test_the_model_runs_only_inside_the_step():
    """The status and KKT error a run ends with come from its last step (a closing call at the cap or after a
    stop), so ``init`` and ``finish`` evaluate nothing: their graphs hold no model. At the cap the error equals a
    separate evaluation of the same point to rounding."""
    from jaxocp.solvers.continuous import _pieces
    from jaxocp.solvers.ipm import IPMOptions, ipm_task, make_ipm
    from jaxocp.transcription import build, tasks_of

    import jax
    import jax.numpy as jnp

    p = preset("r3m2", nodes=12, dynamics="ref")
    tr = build(p)
    o = IPMOptions(max_iter=6)
    pieces = {name: make() for name, make in _pieces(tr, o).items()}
    tasks = tasks_of([p, p])
    z0 = jnp.asarray(np.stack([tr.initial_guess()] * 2))
    start = (tasks, z0, jnp.zeros((2, tr.ncon)), jnp.full(2, o.mu_init))
    state = jax.eval_shape(pieces["init"], *start)
    nodes = jax.eval_shape(pieces["model"], state, tasks)
    assert [a.shape[1:] for a in nodes] == [a.shape for a in tr.node_derivative_shapes()]
    lines = {
        "init": jax.jit(pieces["init"]).lower(*start).as_text().count("\n"),
        "finish": jax.jit(pieces["finish"]).lower(state, tasks).as_text().count("\n"),
        "model": jax.jit(pieces["model"]).lower(state, tasks).as_text().count("\n"),
        "update": jax.jit(pieces["update"]).lower(state, tasks, nodes).as_text().count("\n"),
    }
    assert lines["init"] < 300 and lines["finish"] < 300, lines
    assert lines["model"] > 5 * lines["init"] and lines["update"] > 20 * lines["init"], lines

    fns = make_ipm(tr, o)
    task = ipm_task(tr, p)
    state = fns.init(task, jnp.asarray(tr.initial_guess()), jnp.zeros(tr.ncon), jnp.float64(o.mu_init))
    steps = 0
    while fns.running(state):
        state = fns.step(state, task)
        steps += 1
    res = fns.finish(state, task)
    _, err, _ = fns.converged(state, task)  # the point evaluated on its own (forward-mode Jacobian)
    assert int(res.code) == 1 and int(res.iterations) == 6 and steps == 7  # six iterations and the closing call
    assert abs(float(res.kkt_error) - float(err)) <= 1e-12 * float(err)


def _stall_members(**options):
    """Members 2372 and 3239 of 4096 random R3M2 tasks (effort weight 1e-3 s), one by one under
    ``IPMOptions(**options)`` with the monotone rule (the figures below are that rule's):
    (statuses, iterations, line-search trial points, t_f in the z scale)."""
    from jaxocp.solvers.ipm import STATUS_CODES, IPMOptions
    from jaxocp.solvers.ipm_batch import run_ipm_batch
    from jaxocp.transcription import build, tasks_of

    import jax.numpy as jnp

    every = random_tasks(preset("r3m2", nodes=20, dynamics="ref").replace(effort_weight=1e-3), 4096)
    problems = [every[2372], every[3239]]
    tr = build(problems[0])
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in problems]))
    options = IPMOptions(**{"mu_strategy": "monotone", **options})
    res = run_ipm_batch(tr, tasks_of(problems), z0, options, batch_mode="map")[0]
    status = [STATUS_CODES[int(c)] for c in res.code]
    return status, np.asarray(res.iterations), np.asarray(res.trials), np.asarray(res.z[:, 0])


def test_failed_line_searches_in_a_row_end_a_stalled_run():
    """A run whose line searches find no acceptable trial ``stall_searches`` times in a row, far from feasible,
    ends "infeasible" there instead of repeating every backtrack until ``stall_iter``; a run that converges after
    a shorter series of failed searches is untouched: of the two members of :func:`_stall_members` the first
    stalls, the second converges after a series of failed searches in a row (7 on one CPU)."""
    from jaxocp.solvers.ipm import IPMOptions

    off, on, eager = _stall_members(stall_searches=0), _stall_members(), _stall_members(stall_searches=5)
    assert IPMOptions().stall_searches == 15
    assert off[0] == ["infeasible", "converged"] and on[0] == off[0], (off[0], on[0])
    assert on[1][0] <= off[1][0] - 30 and 3 * on[2][0] <= off[2][0], (on[1], off[1], on[2], off[2])
    assert on[1][1] == off[1][1] and on[2][1] == off[2][1] and abs(on[3][1] - off[3][1]) <= 1e-12 * off[3][1]
    # 5 ends the stalled run sooner still; whether it also ends the converging one depends on the round-off of its
    # path (its longest series of failed searches was 7 on one CPU, shorter on another): 15 keeps a margin
    assert eager[0][0] == "infeasible" and eager[1][0] < on[1][0], (eager, on)
    assert eager[0][1] == "infeasible" or (eager[1][1] == on[1][1] and eager[3][1] == on[3][1]), (eager, on)


def test_failed_line_searches_at_a_feasible_point_end_the_run_as_the_cap_would():
    """From a feasible point (a warm start at the optimum of another objective) with no backtracking allowed,
    every line search fails: after ``stall_searches`` of them in a row the run ends "failed: line search" instead
    of repeating them to the iteration cap (R3M1's effort phase on a GPU: two members did 300 such iterations)."""
    p = preset("r3m2", nodes=10, dynamics="ref")
    first = solve(p, solver="ipm", open_loop=False)
    pinned = p.replace(effort_weight=1.0, tf_bounds=(first.tf, first.tf * (1 + 1e-4)))
    kw = dict(warm_start=first, open_loop=False, effort_phase="off")
    stuck = solve(pinned, solver=IPM(IPMOptions(max_backtracks=0, stall_searches=3)), **kw)
    assert stuck.status == "failed: line search" and stuck.iterations == 3 and not stuck.converged
    assert stuck.max_defect < 1e-4  # near feasible throughout (the rule: max |c| within stall_theta)
    capped = solve(pinned, solver=IPM(IPMOptions(max_backtracks=0, stall_searches=0, max_iter=8)), **kw)
    assert capped.status == "max_iterations" and capped.iterations == 8  # without the rule: to the cap
    free = solve(pinned, solver=IPM(IPMOptions(stall_searches=3)), **kw)
    assert free.converged and free.iterations > 3  # searches that succeed are untouched


def test_minimal_step_follows_ipopt():
    """IPOPT's smallest step size of a line search (alpha_min_frac times gamma_theta; with a descent direction
    also gamma_phi theta / -dphi; in the switching region also theta^s_theta / (-dphi)^s_phi)."""
    from jaxocp.solvers.ipm import IPMOptions, minimal_step

    o = IPMOptions(alpha_min_frac=0.05)
    cases = [  # theta0, dphi, theta_min -> a_min
        (1.0, 0.5, 1e-4, 0.05 * 1e-5),  # no descent: gamma_theta
        (1.0, -1e-2, 1e-4, 0.05 * 1e-6),  # gamma_phi theta / -dphi = 1e-6 < gamma_theta
        (1e-5, -1.0, 1e-4, 0.05 * 1e-13),  # switching region: gamma_phi theta / -dphi = 1e-13 is the least
        (1e-5, -1e6, 1e-4, 0.05 * 1e-5**1.1 / 1e6**2.3),  # ... here theta^1.1 / (-dphi)^2.3 (5e-20) is the least
    ]
    for theta0, dphi, theta_min, expected in cases:
        got = float(minimal_step(o, theta0, dphi, theta_min))
        assert abs(got - expected) <= 1e-12 * expected, (theta0, dphi, got, expected)
    assert float(minimal_step(IPMOptions(alpha_min_frac=0.0), 1.0, -1e-2, 1e-4)) == 0.0


def test_a_minimal_step_shortens_failed_line_searches_only():
    """With IPOPT's ``alpha_min_frac`` a line search that finds nothing stops once its step falls below the minimal
    step instead of after all ``max_backtracks``: the stalling member of :func:`_stall_members` evaluates far
    fewer trial points in the same iterations, the converging one ends as before."""
    off, on = _stall_members(alpha_min_frac=0.0), _stall_members(alpha_min_frac=0.05)
    assert on[0] == off[0] == ["infeasible", "converged"], (off[0], on[0])
    assert on[1][0] == off[1][0] and 10 * on[2][0] <= 6 * off[2][0], (on[1], off[1], on[2], off[2])
    assert on[1][1] == off[1][1] and abs(on[3][1] - off[3][1]) <= 1e-12 * off[3][1], (on[1], off[1])


def test_a_stalled_ipm_run_gets_ipopt_from_the_initial_guess(capsys):
    """The ipm's "infeasible" (a stall, with no restoration phase) proves nothing: member 2372 of the random
    tasks above is a short move IPOPT solves from the initial guess, and ``solve`` / ``solve_batch`` return that
    solve, saying what it came from; without the rescue the ipm's own status stays."""
    from jaxocp.cli import _report_restarts

    p = random_tasks(preset("r3m2", nodes=20, dynamics="ref").replace(effort_weight=1e-3), 4096)[2372]
    sol = solve(p, solver="ipm", open_loop=False)
    ref = solve(p, solver="ipopt", open_loop=False)
    assert ref.converged and sol.solver == "ipm+ipopt" and sol.converged and sol.verification.meets()
    report = sol.timings["restarted"]
    assert report["start"] == "initial guess" and report["status_before"] == "infeasible"
    assert sol.iterations == report["iterations_before"] + report["restart_iterations"]
    assert abs(sol.tf - ref.tf) <= 1e-9 * ref.tf
    _report_restarts(sol)
    assert "stopped 'infeasible' after" in capsys.readouterr().err
    batched = solve_batch([p])[0]
    assert batched.solver == "ipm+ipopt" and abs(batched.tf - ref.tf) <= 1e-9 * ref.tf
    off = solve_batch([p], ipopt_restart=False)[0]
    assert off.solver == "ipm" and off.status == "infeasible" and not off.converged


def test_batch_rejects_mixed_structures():
    a = preset("r3m2", nodes=20, dynamics="ref")
    b = preset("r3m2", nodes=21, dynamics="ref")
    with pytest.raises(JaxocpInputError, match=r"problems\[1\] differs"):
        solve_batch([a, b])


def test_kkt_refinement_stops_at_ipopts_residual_ratio_and_keeps_the_fixed_count_without_it():
    # a KKT system of the ipm's form: H = W + Sigma + delta_w I (positive definite), J of full row rank; the
    # factor is of the regularised M = H + J^T J / delta_c, so the first solve is off by ~delta_c
    rng = np.random.default_rng(3)
    nz, m = 40, 12
    A = rng.normal(size=(nz, nz))
    W = jnp.asarray(A @ A.T / nz)
    sigma = jnp.asarray(rng.uniform(0.1, 2.0, nz))
    J = jnp.asarray(rng.normal(size=(m, nz)))
    rhs = jnp.asarray(rng.normal(size=nz + m))
    K = np.block([[np.asarray(W) + np.diag(np.asarray(sigma)), np.asarray(J).T], [np.asarray(J), np.zeros((m, m))]])
    exact = np.linalg.solve(K, np.asarray(rhs))

    def solved(**fields):
        o = IPMOptions(**fields)
        L = jax.lax.linalg.cholesky(W + jnp.diag(sigma) + J.T @ J / o.delta_c, symmetrize_input=False)
        return np.asarray(kkt_solver(o, L, W, sigma, J, 0.0)(rhs))

    def ratio(sol):  # IPOPT's residual ratio
        res = np.linalg.norm(np.asarray(rhs) - K @ sol)
        return res / (min(np.linalg.norm(sol), 1e6 * np.linalg.norm(rhs)) + np.linalg.norm(rhs))

    unrefined = solved(refine_steps=0)
    assert ratio(unrefined) > 1e-8  # the regularised step alone is not the Newton step
    early, fixed = solved(refine_tol=1e-10), solved()  # IPOPT's rule; the default's fixed four steps
    assert ratio(early) < 1e-10 and ratio(fixed) < 1e-10
    np.testing.assert_allclose(early, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    np.testing.assert_allclose(fixed, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    # one step reaches the ratio here (3e-15), four reach round-off (2e-16): the early stop took one step
    one_step = solved(refine_steps=1)
    assert ratio(one_step) < 1e-10 and ratio(one_step) > 5 * ratio(fixed)
    assert abs(ratio(early) - ratio(one_step)) <= 0.1 * ratio(one_step)
    with pytest.raises(JaxocpInputError, match=r"IPMOptions.refine_tol must be a residual ratio in \[0, 1\)"):
        IPM(IPMOptions(refine_tol=float("nan")))
