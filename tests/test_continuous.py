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


def test_more_slots_than_tasks_and_bad_slots(queue):
    few = jaxocp.solve_batch(queue[:2], batch_mode="continuous", slots=8, effort_phase="off")
    assert [s.converged for s in few] == [True, True]
    with pytest.raises(jaxocp.JaxocpInputError, match="slots must be a positive integer"):
        jaxocp.solve_batch(queue[:2], batch_mode="continuous", slots=0)
