"""Reliability: the effort phase makes controls unique without moving t_f beyond its tolerance; infeasible
tasks end "infeasible" with a reason; batch modes agree; a seeded robustness subset converges and verifies."""

from __future__ import annotations

import jaxocp
from jaxocp.hints import holding_controls, infeasibility_hints
from jaxocp.sweep import random_tasks

import jax.numpy as jnp
import numpy as np
import pytest


@pytest.fixture(scope="module")
def r3m1_phases():
    p = jaxocp.preset("r3m1", nodes=20, load_kg=7.0)
    off = jaxocp.solve(p, effort_phase="off", open_loop=False)
    # the same node Jacobians as the first solve ("auto" may take reverse rows there and forward mode after)
    same = jaxocp.IPOPT(jaxocp.IpoptOptions(jacobian=off.options["jacobian"]))
    return p, off, jaxocp.solve(p, solver=same, open_loop=False)


def test_effort_phase_keeps_tf_and_lowers_the_effort(r3m1_phases):
    p, off, on = r3m1_phases
    assert off.effort_phase is None and off.converged
    e = on.effort_phase
    assert e is not None and e["used"] == "phase 2" and on.converged  # "auto" is on for six axes
    assert e["tf_phase1"] == off.tf  # phase 1 is the plain solve, bit for bit
    assert off.tf <= on.tf <= off.tf * (1 + e["tol"]) + 1e-12  # t_f moved within its tolerance only
    assert e["effort_phase2"] < e["effort_phase1"]
    assert on.problem is p and on.verification.meets() and on.max_bound_violation == 0.0
    assert on.iterations == e["iterations_phase1"] + e["iterations_phase2"]


def test_effort_phase_is_off_by_default_for_three_axes_and_checked():
    p = jaxocp.preset("r3m2", nodes=12, dynamics="ref")
    assert jaxocp.solve(p, open_loop=False).effort_phase is None
    on = jaxocp.solve(p, open_loop=False, effort_phase="on", effort_tol=1e-5)
    assert on.converged and on.effort_phase["used"] == "phase 2"
    assert on.effort_phase["tf_phase1"] <= on.tf <= on.effort_phase["tf_phase1"] * (1 + 1e-5) + 1e-12
    for bad in ({"effort_phase": "yes"}, {"effort_tol": 0.5}, {"effort_tol": -1e-6}):
        with pytest.raises(jaxocp.JaxocpInputError, match="effort_"):
            jaxocp.solve(p, **bad)


@pytest.mark.parametrize("solver", ["ipopt", "ipm"])
def test_a_too_tight_tf_bound_ends_infeasible_with_the_reason(solver):
    p = jaxocp.preset("r3m2", nodes=12, dynamics="ref", tf_bounds=(0.001, 0.3))
    sol = jaxocp.solve(p, solver=solver, open_loop=False)
    assert sol.status == "infeasible" and not sol.converged
    assert any("needs at least 0.3333 s" in h for h in sol.hints), sol.hints
    assert sol.to_dict()["hints"] == list(sol.hints)


def test_a_weak_actuator_is_named():
    p = jaxocp.preset("r3m2", nodes=12, dynamics="ref")
    held = holding_controls(p)
    k = int(np.argmax(np.abs(held[0])))  # the actuator that works hardest to hold the start
    weak = np.array(p.u_bounds)
    weak[k] = [-0.5 * abs(held[0, k]), 0.5 * abs(held[0, k])]
    hints = infeasibility_hints(p.replace(u_bounds=weak))
    assert any("holding the start at rest" in h and p.dynamics.actuator_names[k] in h for h in hints), hints
    assert infeasibility_hints(p) == []


@pytest.mark.parametrize("robot, dynamics, load", [("r3m2", "ref", 0.0), ("r3m2", "mjx", 0.0), ("r3m1", "mjx", 7.0)])
def test_holding_controls_from_f_alone_match_the_jacobians(robot, dynamics, load):
    # the hint differences f itself (no Jacobian executable compiled for it); the controls equal the least
    # squares of the forward-mode Jacobian df/du, and with them the accelerations at both states vanish
    p = jaxocp.preset(robot, nodes=5, dynamics=dynamics, load_kg=load)
    dyn = p.dynamics
    before = set(dyn._jitted)
    held = holding_controls(p)
    assert set(dyn._jitted) - before <= {"node_rhs", "rhs_graph"}  # f and its traced graph, nothing else
    X = jnp.asarray(np.stack([p.x0, p.xf] + [p.x0] * 3))
    F, _, JU = (np.asarray(a) for a in dyn.node_jacobians(X, jnp.zeros((5, dyn.nu)), jnp.float64(load)))
    nq = dyn.nq
    for k in range(2):
        want = np.linalg.lstsq(JU[k, nq:], -F[k, nq:], rcond=None)[0]
        np.testing.assert_allclose(held[k], want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    U = np.concatenate([held, np.zeros((3, dyn.nu))])
    acc = np.asarray(dyn.node_rhs(X, jnp.asarray(U), jnp.float64(load)))[:2, nq:]
    assert np.abs(acc).max() < 1e-7


def test_batch_modes_and_repeats_agree_to_the_last_digit():
    tasks = random_tasks(jaxocp.preset("r3m2", nodes=10, dynamics="ref"), 3, seed=4)
    vm = jaxocp.solve_batch(tasks, batch_mode="vmap")
    mp = jaxocp.solve_batch(tasks, batch_mode="map")
    again = jaxocp.solve_batch(tasks, batch_mode="map")
    assert [s.status for s in vm] == [s.status for s in mp] == ["converged"] * 3
    assert [s.tf for s in mp] == [s.tf for s in again]  # same process, same input: same bits
    np.testing.assert_allclose([s.tf for s in vm], [s.tf for s in mp], rtol=1e-12, atol=0)


@pytest.mark.parametrize("solver", ["ipopt", "ipm"])
def test_seeded_random_tasks_converge_and_verify(solver):
    """A small subset of bench/robustness.py: R3M2 tasks within 95 % of the ranges, loads 0-15 kg."""
    tasks = random_tasks(jaxocp.preset("r3m2", nodes=12, dynamics="ref"), 6, seed=0, spread=0.95, keep_first=False)
    if solver == "ipm":
        sols = jaxocp.solve_batch(tasks)
    else:
        sols = [jaxocp.solve(p, open_loop=False) for p in tasks]
    for s in sols:
        assert s.status == "converged" and s.verification.meets(), (s.status, s.max_defect)
        assert s.between_nodes["hermite"]["max_u_violation"] == 0.0


def test_ipopt_success_just_above_the_defect_check_converges():
    """R3M2 random task 72 (95 % spread): IPOPT once reported success with a raw defect of 1.03e-8 (> 1e-8):
    its bound relaxation, clipped back at the end and amplified by D. Without the relaxation (and with the warm
    restart for what is left) it converges and verifies."""
    p = random_tasks(jaxocp.preset("r3m2", nodes=20), 200, seed=0, spread=0.95, keep_first=False)[72]
    s = jaxocp.solve(p, open_loop=False)
    assert s.status == "converged" and s.verification.meets()
    assert s.max_defect < 1e-10


def test_acceptable_phase1_is_restarted_to_convergence():
    """R3M1 random task 20 of the robustness suite (seed 0, 95 % spread, 0-15 kg): IPOPT ends "acceptable"
    after 84 iterations (dual infeasibility stuck at 6.4e-8: the free joints' controls flatten the reduced
    Hessian); one warm restart from that point converges, at a t_f no higher."""
    base = jaxocp.preset("r3m1", nodes=20)
    p = random_tasks(base, 100, seed=0, spread=0.95, keep_first=False, load_range_kg=(0.0, 15.0))[20]
    s = jaxocp.solve(p, open_loop=False, effort_phase="off")
    assert s.status == "converged" and s.verification.meets(), (s.status, s.max_defect)
    before = s.timings["restarted"]
    assert before["status_before"] == "acceptable"
    assert s.tf <= before["tf_before"] + 1e-12
    assert s.iterations - before["iterations_before"] <= 60


def test_no_bound_relaxation_keeps_the_defects_clean():
    """ROCR6 random task 0 (0-1 kg set of the robustness suite): with IPOPT's default bound relaxation (1e-8)
    its success left raw defects of 2.1e-8 (the clip back into the bounds, amplified by D); jaxocp's default
    (no relaxation) converges with defects near 1e-11 and needs no restart."""
    from jaxocp.solvers.ipopt import IpoptOptions, run_ipopt
    from jaxocp.solvers.phases import judged
    from jaxocp.transcription import build

    base = jaxocp.preset("rocr6", nodes=20)
    p = random_tasks(base, 50, seed=0, spread=0.95, keep_first=False, load_range_kg=(0.0, 1.0))[0]
    tr = build(p)
    relaxed = judged(run_ipopt(tr, options=IpoptOptions(bound_relax_factor=1e-8)))
    assert relaxed.timings["ipopt_status"] == 0 and relaxed.max_defect > 1e-8
    assert relaxed.status == "tolerance_not_met"
    clean = judged(run_ipopt(tr))
    assert clean.status == "converged" and clean.max_defect < 1e-10
    assert abs(clean.tf - relaxed.tf) < 1e-8
