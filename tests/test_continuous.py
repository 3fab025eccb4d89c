"""Continuous batching: a fixed set of slots, each stopped member's slot taking the next queued task, gives
every task the result of its own solve, in input order, failing members included."""

from __future__ import annotations

import jaxocp
from jaxocp.sweep import random_tasks

import numpy as np
import pytest


@pytest.fixture(scope="module")
def queue():
    base = jaxocp.preset("r3m2", nodes=10, dynamics="ref")
    tasks = random_tasks(base, 6, seed=3)
    # a member that cannot be solved (t_f bounded below the speed limit) in the middle of the queue
    tasks.insert(2, base.replace(tf_bounds=(0.001, 0.3)))
    return tasks


def test_continuous_batch_equals_one_by_one(queue):
    cont = jaxocp.solve_batch(queue, batch_mode="continuous", slots=3, effort_phase="off")
    solo = jaxocp.solve_batch(queue, batch_mode="map", effort_phase="off")  # each member on its own
    assert [s.problem for s in cont] == queue  # input order
    assert [s.status for s in cont] == [s.status for s in solo]
    assert cont[2].status == "infeasible" and all(s.converged for i, s in enumerate(cont) if i != 2)
    assert [s.iterations for s in cont] == [s.iterations for s in solo]
    np.testing.assert_allclose([s.tf for s in cont], [s.tf for s in solo], rtol=1e-12, atol=0)
    assert cont[0].timings["batch_mode"] == "continuous" and cont[0].timings["slots"] == 3


def test_bounded_work_per_call_keeps_each_tasks_own_solve(queue):
    # one Cholesky attempt and one line-search trial per call: iterations needing more span several calls
    from jaxocp.solvers.ipm import IPMOptions

    tight = IPMOptions(batch_factorizations=1, batch_trials=1)
    cont = jaxocp.solve_batch(queue, tight, batch_mode="continuous", slots=3, effort_phase="off")
    free = jaxocp.solve_batch(
        queue, IPMOptions(batch_factorizations=0, batch_trials=0), batch_mode="continuous", slots=3, effort_phase="off"
    )
    solo = jaxocp.solve_batch(queue, batch_mode="map", effort_phase="off")
    assert [s.status for s in cont] == [s.status for s in solo]
    assert [s.iterations for s in cont] == [s.iterations for s in solo]
    np.testing.assert_allclose([s.tf for s in cont], [s.tf for s in solo], rtol=1e-12, atol=0)
    # the same work, spread over more calls: every Cholesky attempt and line-search trial of each solve
    for key in ("factorizations", "line_search_trials"):
        assert [s.timings[key] for s in cont] == [s.timings[key] for s in solo]
    assert all(s.timings["factorizations"] >= s.iterations for s in solo)
    # the limit took effect: the same iterations needed more calls, so more rounds
    assert cont[0].timings["rounds"] > free[0].timings["rounds"]
    # and it is a lock-step batch's default: the options left at None run the same rounds as (1, 1)
    default = jaxocp.solve_batch(queue, batch_mode="continuous", slots=3, effort_phase="off")
    assert [s.timings["rounds"] for s in default] == [s.timings["rounds"] for s in cont]
    assert [s.timings["line_search_trials"] for s in default] == [s.timings["line_search_trials"] for s in cont]


def test_per_call_budgets_follow_the_batch_mode():
    from jaxocp.solvers.ipm import LOCKSTEP_BUDGET, IPMOptions, per_call_budgets

    lock, own = per_call_budgets(IPMOptions(), lockstep=True), per_call_budgets(IPMOptions(), lockstep=False)
    assert (lock.batch_factorizations, lock.batch_trials) == (LOCKSTEP_BUDGET, LOCKSTEP_BUDGET) == (1, 1)
    assert (own.batch_factorizations, own.batch_trials) == (0, 0)
    mixed = per_call_budgets(IPMOptions(batch_factorizations=0, batch_trials=3), lockstep=True)
    assert (mixed.batch_factorizations, mixed.batch_trials) == (0, 3)  # values given are kept
    for bad in (-1, 1.5, True):
        with pytest.raises(jaxocp.JaxocpInputError, match=r"IPMOptions.batch_trials must be None .* >= 0"):
            per_call_budgets(IPMOptions(batch_trials=bad), lockstep=True)


def test_more_slots_than_tasks_and_bad_slots(queue):
    few = jaxocp.solve_batch(queue[:2], batch_mode="continuous", slots=8, effort_phase="off")
    assert [s.converged for s in few] == [True, True]
    with pytest.raises(jaxocp.JaxocpInputError, match="slots must be a positive integer"):
        jaxocp.solve_batch(queue[:2], batch_mode="continuous", slots=0)


def test_tail_batch_keeps_each_tasks_own_solve(queue):
    # 4 slots with a tail batch of 2: the last running tasks move to the smaller compiled batch mid-solve
    from jaxocp.solvers.ipm_batch import run_ipm_batch
    from jaxocp.transcription import build, tasks_of

    import jax.numpy as jnp

    tr = build(queue[0])
    tasks = tasks_of(queue)
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in queue]))
    res, _, _, info = run_ipm_batch(tr, tasks, z0, batch_mode="continuous", slots=4, tail_slots=2)
    solo = jaxocp.solve_batch(queue, batch_mode="map", effort_phase="off")
    assert info["slots"] == 4 and info["tail_slots"] == 2 and info["rounds"] > info["tail_rounds"] > 0
    assert [int(c) for c in res.code] == [{"converged": 0, "infeasible": 5}[s.status] for s in solo]
    assert [int(i) for i in res.iterations] == [s.iterations for s in solo]
    np.testing.assert_allclose(np.asarray(res.z[:, 0]) * tr.tf_scale, [s.tf for s in solo], rtol=1e-12, atol=0)
    with pytest.raises(jaxocp.JaxocpInputError, match=r"tail_slots must be an integer in \[0, slots\)"):
        run_ipm_batch(tr, tasks, z0, batch_mode="continuous", slots=4, tail_slots=4)


def test_a_split_step_keeps_each_tasks_own_solve(queue):
    # the accelerators' way (each step two executables, the model's pass apart, rounds driven call by call from
    # the host), forced on the CPU, with a tail batch: every task's own statuses, iterations and t_f
    from jaxocp.solvers.ipm_batch import run_ipm_batch
    from jaxocp.transcription import build, tasks_of

    import jax.numpy as jnp

    tr = build(queue[0])
    tasks = tasks_of(queue)
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in queue]))
    kw = dict(batch_mode="continuous", slots=4, tail_slots=2)
    split, _, _, info = run_ipm_batch(tr, tasks, z0, split_step=True, **kw)
    whole, _, _, whole_info = run_ipm_batch(tr, tasks, z0, **kw)
    assert info["split_step"] and not whole_info["split_step"]  # the CPU's default is one executable a round
    solo = jaxocp.solve_batch(queue, batch_mode="map", effort_phase="off")
    assert [int(c) for c in split.code] == [{"converged": 0, "infeasible": 5}[s.status] for s in solo]
    for name in ("code", "iterations", "factorizations", "trials"):
        assert np.array_equal(np.asarray(getattr(split, name)), np.asarray(getattr(whole, name))), name
    assert info["rounds"] == whole_info["rounds"] and info["tail_rounds"] == whole_info["tail_rounds"] > 0
    np.testing.assert_allclose(np.asarray(split.z[:, 0]) * tr.tf_scale, [s.tf for s in solo], rtol=1e-12, atol=0)


def test_the_tail_batch_runs_without_the_per_call_budgets(queue):
    # under budgets of one attempt and one trial per call the full batch's rounds stay near one trial per
    # iteration; the tail batch (here the infeasible member's failing line searches) runs whole iterations
    from jaxocp.solvers.continuous import ROUND_ITERS
    from jaxocp.solvers.ipm import IPMOptions
    from jaxocp.solvers.ipm_batch import run_ipm_batch
    from jaxocp.transcription import build, tasks_of

    import jax.numpy as jnp

    tr = build(queue[0])
    tasks = tasks_of(queue)
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in queue]))
    tight = IPMOptions(batch_factorizations=1, batch_trials=1)
    res, _, _, info = run_ipm_batch(tr, tasks, z0, tight, batch_mode="continuous", slots=4, tail_slots=2)
    free_options = IPMOptions(batch_factorizations=0, batch_trials=0)
    free, _, _, _ = run_ipm_batch(tr, tasks, z0, free_options, batch_mode="continuous", slots=4, tail_slots=2)
    for name in ("code", "iterations", "factorizations", "trials"):
        assert np.array_equal(np.asarray(getattr(res, name)), np.asarray(getattr(free, name))), name
    np.testing.assert_allclose(np.asarray(res.z[:, 0]), np.asarray(free.z[:, 0]), rtol=1e-12, atol=0)
    tail = info["tail_rounds"]
    assert tail > 0
    full, small = info["round_max_trials"][:-tail], info["round_max_trials"][-tail:]
    # a trial and its second-order correction per call at most in the full batch; a whole search in the tail
    assert max(full) <= 2 * ROUND_ITERS < max(small)


def test_a_smaller_batch_on_padded_slots_reuses_the_executables_and_keeps_each_tasks_solve(queue):
    # a second phase of fewer members runs on the first batch's slots (the extra ones idle): no new executable
    from jaxocp._cache.solves import _EXECUTABLES
    from jaxocp.solvers.ipm_batch import run_ipm_batch
    from jaxocp.transcription import build, tasks_of

    import jax.numpy as jnp

    tr = build(queue[0])

    def batch(members, **kw):
        tasks = tasks_of(members)
        z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in members]))
        return run_ipm_batch(tr, tasks, z0, batch_mode="continuous", **kw)

    batch(queue, slots=8)  # 7 tasks on 7 slots
    before = len(_EXECUTABLES)
    few = [queue[4], queue[2], queue[0]]
    res, _, _, info = batch(few, slots=7, pad_slots=True)
    assert len(_EXECUTABLES) == before and info["slots"] == 7
    solo = jaxocp.solve_batch(few, batch_mode="map", effort_phase="off")
    assert [int(c) for c in res.code] == [{"converged": 0, "infeasible": 5}[s.status] for s in solo]
    assert [int(i) for i in res.iterations] == [s.iterations for s in solo]
    np.testing.assert_allclose(np.asarray(res.z[:, 0]) * tr.tf_scale, [s.tf for s in solo], rtol=1e-12, atol=0)
    _, _, _, unpadded = batch(few, slots=7)  # without padding the batch is as large as its tasks: a compile
    assert unpadded["slots"] == 3 and len(_EXECUTABLES) > before


def test_the_effort_phase_of_a_continuous_batch_reuses_the_first_phases_executables(queue):
    # the infeasible member skips phase 2, so phase 2 has fewer members than phase 1's 7 slots
    from jaxocp._cache.solves import _EXECUTABLES

    jaxocp.solve_batch(queue, batch_mode="continuous", slots=8, effort_phase="off")
    before = len(_EXECUTABLES)
    sols = jaxocp.solve_batch(queue, batch_mode="continuous", slots=8, effort_phase="on")
    ran = [s for s in sols if "status_phase2" in s.effort_phase]
    assert len(ran) == len(queue) - 1 and all(s.effort_phase["status_phase2"] == "converged" for s in ran)
    assert len(_EXECUTABLES) == before
