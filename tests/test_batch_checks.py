"""A batch judged and assembled with the model evaluated for all its members in a few calls gives the verdicts and
solutions that judging and assembling them one by one gives."""

from __future__ import annotations

import dataclasses

import jaxocp
from jaxocp.members import batched_by_default
from jaxocp.solution import assemble_many
from jaxocp.solvers.phases import judged
from jaxocp.solvers.result import RawResult, Status
from jaxocp.sweep import random_tasks
from jaxocp.transcription import build
from jaxocp.verify import judge_many

import numpy as np


def _raws(count: int) -> list[RawResult]:
    """Members of different loads, starts and goals at points near their initial guesses (nonzero controls, large
    defects, both of which depend on each member's load), half of them marked solved by the backend."""
    problems = random_tasks(jaxocp.preset("r3m2", nodes=12), count, seed=3)
    tr = build(problems[0])
    rng = np.random.default_rng(0)
    raws = []
    for i, p in enumerate(problems):
        member = dataclasses.replace(tr, problem=p)
        z = np.asarray(tr.initial_guess(p)) * (1.0 + 0.01 * rng.standard_normal(tr.nz)) + 0.05 * rng.standard_normal(
            tr.nz
        )
        status = Status.SOLVED if i % 2 == 0 else Status.MAX_ITERATIONS
        raws.append(RawResult(member, p, "ipm", z, None, status, 10, 0.0, 0.0))
    return raws


def test_a_batch_judged_together_equals_one_by_one():
    raws = _raws(5)
    assert len({r.problem.load_kg for r in raws}) == 5  # a member judged at another's load would differ
    alone = [judged(r).verdict for r in raws]
    together = judge_many(raws, batched=True, chunk=2)  # three calls, the last one padded
    for a, b in zip(alone, together, strict=True):
        assert a.status == b.status
        assert a.verification.max_defect > 1e-3  # the check has something to find
        np.testing.assert_allclose(b.verification.max_defect, a.verification.max_defect, rtol=1e-12)
        assert b.verification.max_bound_violation == a.verification.max_bound_violation
        assert b.between_nodes == a.between_nodes
        assert b.verification_s > 0.0
    assert {v.status for v in together} == {"tolerance_not_met", "max_iterations"}


def test_a_batch_assembled_together_equals_one_by_one():
    outcomes = [judged(r) for r in _raws(3)]
    alone = assemble_many(outcomes, open_loop=False, batched=False)
    together = assemble_many(outcomes, open_loop=False, batched=True, chunk=2)
    for a, b in zip(alone, together, strict=True):
        assert np.max(np.abs(a.tau)) > 1.0  # N m: torques another member would not share
        np.testing.assert_allclose(b.tau, a.tau, rtol=1e-12, atol=1e-12)
        assert b.status == a.status and b.tf == a.tf


def test_the_cpu_evaluates_members_one_by_one():
    assert not batched_by_default(100_000)  # a call per member costs ~0.3 ms on the CPU: no batched compile
