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
from jaxocp.trajectory import between_nodes_check, between_nodes_many, sample_states
from jaxocp.transcription import build
from jaxocp.verify import judge_many, node_trajectory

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


def _plan(problem, seed: int):
    """A node trajectory of ``problem`` near its initial guess, with controls and velocities that leave the
    bounds between the nodes (so every violation figure is nonzero somewhere)."""
    tr = build(problem)
    rng = np.random.default_rng(seed)
    z = np.asarray(tr.initial_guess(problem)) * (1.0 + 0.2 * rng.standard_normal(tr.nz))
    z[1:] += 0.4 * rng.standard_normal(tr.nz - 1)  # t_f (z[0]) stays positive
    raw = RawResult(tr, problem, "ipm", z, None, Status.SOLVED, 1, 0.0, 0.0)
    return node_trajectory(raw)


def test_between_node_checks_of_many_plans_equal_each_alone():
    # plans of several shapes in one call (other node counts, narrower bounds, a two-segment mesh): sampled
    # together, group by group, they give exactly what each gives alone, and what the exported trajectory's own
    # sampling (sample_states, as an export samples it) and the LGL polynomial give, to round-off
    base = jaxocp.preset("r3m2", nodes=10, dynamics="ref")
    narrow = base.replace(qd_bounds=0.7 * np.asarray(base.qd_bounds), u_bounds=0.8 * np.asarray(base.u_bounds))
    problems = [base, base.replace(nodes=8), narrow, base, base.replace(mesh=jaxocp.Mesh((5, 5), (0.5, 0.5))), narrow]
    plans = [_plan(p, seed) for seed, p in enumerate(problems)]
    many = between_nodes_many(plans)
    assert many == [between_nodes_check(plan) for plan in plans]
    assert len({m["lgl"]["max_qd_ratio"] for m in many}) == len(plans)  # each its own figures
    for plan, got in zip(plans, many, strict=True):
        s = np.linspace(0.0, 1.0, 22)[1:-1]
        t = (plan.t[:-1, None] + s[None] * np.diff(plan.t)[:, None]).ravel()
        assert got["samples"] == t.size
        for interp in ("hermite", "lgl"):
            v = sample_states(plan, t, interp)
            p = plan.problem
            for key, b in (("q", p.q_bounds), ("qd", p.qd_bounds), ("u", p.u_bounds)):
                over = max(float(np.max(np.maximum(v[key] - b[:, 1], b[:, 0] - v[key]))), 0.0)
                ratio = float(np.max(np.abs(v[key] - b.mean(axis=1)) / (0.5 * (b[:, 1] - b[:, 0]))))
                np.testing.assert_allclose(got[interp][f"max_{key}_violation"], over, rtol=1e-13, atol=1e-15)
                np.testing.assert_allclose(got[interp][f"max_{key}_ratio"], ratio, rtol=1e-13)
    assert any(m["lgl"]["max_u_violation"] > 0 for m in many) and any(m["hermite"]["max_q_ratio"] > 0.5 for m in many)
