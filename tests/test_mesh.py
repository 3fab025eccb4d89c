"""Multi-segment LGL meshes (free segment durations) and the hp mesh refinement (issue 17, part 3)."""

from __future__ import annotations

import json

import jaxocp
from jaxocp import JaxocpInputError, Mesh, preset
from jaxocp.lgl import LGL
from jaxocp.mesh import interpolate
from jaxocp.transcription import build, task_of

import jax
import jax.numpy as jnp
import numpy as np
import pytest

TABLE1_CONTINUOUS_TF = 0.49519
"""Issue 17's estimate of the continuous optimum of the Table 1 task (Hermite-Simpson, 800 intervals), s."""


def _dense(rows, cols, vals, shape):
    out = np.zeros(shape)
    np.add.at(out, (rows, cols), np.asarray(vals))
    return out


def test_mesh_layout_times_and_piecewise_interpolation():
    mesh = Mesh((4, 5, 3), (2.0, 5.0, 3.0))
    assert mesh.n == 12 and mesh.n_states == 10 and mesh.fractions == (0.2, 0.5, 0.3)
    assert mesh.state_of_node.tolist() == [0, 1, 2, 3, 3, 4, 5, 6, 7, 7, 8, 9]
    t = mesh.node_times([0.2, 0.5, 0.3])
    assert t[3] == t[4] == 0.2 and t[8] == t[9] == 0.7 and t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(mesh.D @ np.ones(12), 0.0, atol=1e-13)  # rows annihilate constants
    assert np.all(mesh.D[:4, 4:] == 0) and np.all(mesh.D[4:9, :4] == 0)  # block diagonal
    # a different cubic on each segment (degree <= points - 1) is reproduced exactly between the nodes
    polys = [np.poly1d([1.0, -2.0, 0.5, 3.0]), np.poly1d([-4.0, 1.0, 2.0, 0.0, 1.0]), np.poly1d([2.0, 1.0, -1.0])]
    values = np.concatenate([polys[s](t[sl]) for s, sl in enumerate(mesh.slices())])[:, None]
    probe = np.array([0.05, 0.19, 0.2, 0.45, 0.69, 0.7, 0.99, 1.0])
    expect = [polys[0](0.05), polys[0](0.19), polys[1](0.2), polys[1](0.45), polys[1](0.69)]
    expect += [polys[2](0.7), polys[2](0.99), polys[2](1.0)]  # right-continuous at a junction
    np.testing.assert_allclose(interpolate(mesh, t, values, probe)[:, 0], expect, rtol=1e-12)
    one = Mesh.single(7)
    np.testing.assert_array_equal(one.tau, LGL.create(7).tau)


@pytest.mark.parametrize(
    ("points", "fractions", "match"),
    [
        ((4, 2), (0.5, 0.5), "points per segment"),
        ((4, 61), (0.5, 0.5), "points per segment"),
        ((4, 4), (0.5,), "fractions"),
        ((4, 4), (0.5, -0.1), "fractions"),
        ((4, 4), (0.5, float("nan")), "fractions"),
        ((4.5, 4), (0.5, 0.5), "points"),
    ],
)
def test_bad_meshes_are_refused_with_the_field(points, fractions, match):
    with pytest.raises(JaxocpInputError, match=match):
        Mesh(points, fractions)


def test_mesh_needs_ipopt_and_no_path_limits():
    p = preset("r3m2", nodes=20).replace(mesh=Mesh((10, 10), (0.5, 0.5)))
    assert p.nodes == 20 and p.mesh.segments == 2
    with pytest.raises(JaxocpInputError, match="needs solver 'ipopt'"):
        jaxocp.solve(p, solver="ipm")
    with pytest.raises(JaxocpInputError, match="one LGL segment"):
        jaxocp.solve(p.replace(jerk_max=100.0))
    with pytest.raises(JaxocpInputError, match="mesh_tol"):
        jaxocp.refine(preset("r3m2", nodes=20), mesh_tol=0.0)
    with pytest.raises(JaxocpInputError, match="jerk_max"):
        jaxocp.refine(preset("r3m2", nodes=20).replace(jerk_max=100.0), mesh_tol=1e-3)
    with pytest.raises(JaxocpInputError, match="mesh"):
        preset("r3m2", nodes=20).replace(mesh="3 segments")


def test_mesh_derivatives_equal_dense_autodiff():
    """Free durations, shared junction states, per-segment D blocks: the sparse Jacobian and the merged Hessian
    triplets against jacfwd / hessian of the whole defect vector. On the closed-form model: the mesh's assembly
    does not depend on the right-hand side (MJX's node derivatives against dense autodiff are
    ``tests/test_transcription.py``'s), and the dense MJX Hessian of a whole mesh compiles for minutes."""
    p = preset("r3m2", nodes=10, dynamics="ref", load_kg=3.0).replace(mesh=Mesh((3, 4, 3), (0.2, 0.5, 0.3)))
    tr = build(p)
    task = task_of(p)
    assert tr.nz == 3 + (8 - 2) * 6 + 10 * 3
    rng = np.random.default_rng(1)
    z = jnp.asarray(tr.initial_guess() + 0.2 * rng.normal(size=tr.nz))
    assert len(set(zip(tr.sparsity.jac_rows, tr.sparsity.jac_cols, strict=True))) == tr.sparsity.jac_rows.size
    J = _dense(tr.sparsity.jac_rows, tr.sparsity.jac_cols, tr.jacobian_values(z, task), (tr.ncon, tr.nz))
    np.testing.assert_allclose(J, np.asarray(jax.jacfwd(tr.constraints)(z, task)), rtol=1e-12, atol=1e-12)
    lam = jnp.asarray(rng.normal(size=tr.ncon))
    assert (
        len(set(zip(tr.sparsity.hess_rows, tr.sparsity.hess_cols, strict=True))) == tr.sparsity.hess_rows.size
    )  # merged
    assert np.all(tr.sparsity.hess_rows >= tr.sparsity.hess_cols)
    H = _dense(tr.sparsity.hess_rows, tr.sparsity.hess_cols, tr.hessian_values(z, lam, task), (tr.nz, tr.nz))
    H_ref = np.asarray(jax.hessian(lambda v: jnp.dot(lam, tr.constraints(v, task)))(z))
    np.testing.assert_allclose(H, np.tril(H_ref), rtol=1e-11, atol=1e-11)


def test_two_free_segments_solve_verify_and_round_trip(tmp_path):
    p = preset("r3m2", nodes=20)
    p2 = p.replace(mesh=Mesh((10, 10), (0.5, 0.5)))
    sol = jaxocp.solve(p2)
    assert sol.converged and sol.max_defect < 1e-8 and sol.max_bound_violation == 0
    assert sol.t.size == 20 and sol.t[9] == sol.t[10]  # the junction: two nodes, one time
    np.testing.assert_array_equal(np.r_[sol.q[9], sol.qd[9]], np.r_[sol.q[10], sol.qd[10]])  # one state
    assert abs(sol.t[9] - 0.5 * sol.tf) > 1e-3  # the breakpoint moved
    assert sol.tf == pytest.approx(0.498, abs=2e-3)  # near the 20-node single segment's 0.498057 s
    # the exported plan (the segments' polynomials, clamped) stays in its bounds between the nodes
    dense = sol.sample(np.linspace(0, sol.tf, 2001))
    for key, b in (("q", p.q_bounds), ("qd", p.qd_bounds), ("u", p.u_bounds)):
        assert np.all(dense[key] >= b[:, 0] - 1e-12) and np.all(dense[key] <= b[:, 1] + 1e-12)
    with pytest.raises(JaxocpInputError, match="one LGL segment"):
        jaxocp.sensitivity(sol, ["load_kg"])
    path = sol.save(tmp_path / "solution.json")
    again = jaxocp.load_solution(path)
    assert again.problem.mesh == p2.mesh and again.tf == sol.tf
    np.testing.assert_array_equal(again.t, sol.t)
    assert json.loads(path.read_text())["problem"]["mesh"]["points"] == [10, 10]


@pytest.mark.slow
def test_refined_table1_meets_issue_17_targets():
    """Table 1 (R3M2, 0 kg) refined from 20 nodes at mesh_tol 1e-4: t_f within 1e-5 s of the continuous optimum
    with fewer NLP variables than one 100-node segment (889), the tolerance met, and open loop under the
    exported (bounded) controls within 1e-3 rad of the goal (one 100-node segment: 2e-2 rad)."""
    sol = jaxocp.refine(preset("r3m2", nodes=20), mesh_tol=1e-4)
    ref = sol.refinement
    assert sol.converged and ref["met"]
    assert abs(sol.tf - TABLE1_CONTINUOUS_TF) < 1e-5
    assert build(sol.problem).nz < build(preset("r3m2", nodes=100)).nz == 889
    assert sol.between_nodes["integrated"]["max_rel_error"] <= 1e-4
    assert sol.open_loop["max_terminal_q_error_rad"] < 1e-3
    rows = ref["rounds"]
    assert rows[0]["segments"] == 1 and sum(r["returned"] for r in rows) == 1
    assert [r["variables"] for r in rows if r["returned"]] == [build(sol.problem).nz]
    assert min(r["tf"] for r in rows if r["met"]) == sol.tf


def test_fixed_durations_keep_the_split_and_round_trip(tmp_path):
    """A fixed mesh: the durations stay at their fractions of t_f, the plan verifies, and t_f is no lower than the
    free mesh's from the same start (a fixed split is one point of the free one's feasible set)."""
    fixed = preset("r3m2", nodes=20).replace(mesh=Mesh((4, 6, 5), (0.3, 0.5, 0.2), free_durations=False))
    sol = jaxocp.solve(fixed)
    assert sol.converged and sol.max_defect < 1e-8 and sol.max_bound_violation == 0
    junctions = sol.t[[3, 9]]
    np.testing.assert_allclose(junctions, np.array([0.3, 0.8]) * sol.tf, rtol=1e-10)
    assert build(fixed).paths is None  # no polynomial rows: the junctions stay put, the export is Hermite's
    dense = sol.sample(np.linspace(0, sol.tf, 2001))
    for key, b in (("q", fixed.q_bounds), ("qd", fixed.qd_bounds), ("u", fixed.u_bounds)):
        assert np.all(dense[key] >= b[:, 0] - 1e-12) and np.all(dense[key] <= b[:, 1] + 1e-12)
    free = jaxocp.solve(fixed.replace(mesh=Mesh((4, 6, 5), (0.3, 0.5, 0.2))))
    assert free.converged and np.abs(free.t[[3, 9]] / free.tf - [0.3, 0.8]).max() > 1e-3  # they moved
    assert sol.tf >= free.tf - 1e-9
    path = sol.save(tmp_path / "fixed.json")
    again = jaxocp.load_solution(path)
    assert again.problem.mesh == fixed.mesh and not again.problem.mesh.free_durations
    assert json.loads(path.read_text())["problem"]["mesh"]["free_durations"] is False
    with pytest.raises(JaxocpInputError, match="free_durations"):
        Mesh((4, 4), (0.5, 0.5), free_durations="no")


@pytest.mark.parametrize(
    "problem",
    [
        preset("r3m2", nodes=10).replace(mesh=Mesh((4, 5, 3), (0.2, 0.5, 0.3))),
        preset("r3m2", nodes=9, jerk_max=100.0, udot_max=50.0),
    ],
    ids=["mesh-bounds", "jerk-rate"],
)
def test_path_row_jacobian_equals_forward_mode_over_all_of_z(problem):
    """The path rows' Jacobian (constant part + the durations' columns) against jacfwd over every z entry."""
    tr = build(problem)
    rows, task = tr.paths, task_of(problem)
    rng = np.random.default_rng(5)
    for _ in range(3):
        z = jnp.asarray(rng.uniform(-0.9, 0.9, tr.nz)).at[: tr.segments].set(rng.uniform(0.2, 2.0, tr.segments))
        full = np.asarray(jax.jacfwd(rows.values)(z, task))
        np.testing.assert_allclose(
            _dense(rows.jac_rows, rows.jac_cols, rows.jacobian_values(z, task), full.shape), full, atol=1e-14
        )
