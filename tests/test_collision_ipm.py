"""Collision avoidance with the JAX interior point and on LGL polynomials: the ipm's traced clearance rows against
IPOPT's and the rows on a multi-segment mesh's polynomials; with ``JAXOCP_COLLISION_SOLVES=1`` also a batch of
solves past a post (the ipm, batched rounds: about 11 minutes on 2 cores with a cold cache), a single ipm solve and
a mesh plan past the post.

The cell (tests/models/arm3_scene.xml): a 3-joint arm with capsule geoms and a post that its straight joint-space
motion between the keyframes "left" and "right" hits; small enough for the ipm to compile in CI.
"""

from __future__ import annotations

import jaxocp
from jaxocp.collision.check import TOL_M
from jaxocp.collision.options import straight_path
from jaxocp.problem import TimeOptimalProblem
from jaxocp.trajectory import sample_states
from jaxocp.transcription.clearance import node_intervals

import jax.numpy as jnp
import numpy as np
import pytest
from test_collision import ARM3, SOLVES, _dense_clearance


def test_the_traced_rows_equal_ipopts():
    """The ipm's dense, traced clearance rows (values, Jacobian, Hessian, from the samples in the task) equal the
    rows IPOPT evaluates on the host, at a point between the guess and a random one, with extra samples."""
    from jaxocp.solvers.ipm import ipm_task
    from jaxocp.transcription import build
    from jaxocp.transcription.slacks import SlackNLP

    problem = TimeOptimalProblem.from_mjcf(ARM3, "key:left", "key:right", nodes=8)
    problem = problem.replace(collision=problem.collision.replace(extra=((2, 0.1), (5, 0.6))))
    tr = build(problem)
    rows, task = tr.clearance, ipm_task(tr, problem)
    assert rows.m == 32 * len(problem.collision.kept) and int(rows.active.sum()) == 7 * 4 - 1 + 2
    rng = np.random.default_rng(0)
    z = 0.7 * tr.initial_guess() + 0.3 * rng.uniform(-1, 1, tr.nz)
    lam = rng.normal(size=rows.m)
    g = np.asarray(rows.traced_values(jnp.asarray(z), task))
    host = np.where(rows.active.repeat(rows.P), rows.values(z, task), 0.0)
    assert np.max(np.abs(g - host)) < 1e-14 and np.ptp(g) > 0.1
    G = np.asarray(rows.traced_jacobian(jnp.asarray(z), task, tr.nz))
    G_host = np.zeros_like(G)
    np.add.at(G_host, (rows.jac_rows, rows.jac_cols), rows.jacobian_values(z, task))
    on = rows.active.repeat(rows.P)  # padding rows: no bound on the host, zero when traced
    assert np.max(np.abs(G[on] - G_host[on])) < 1e-13 and np.abs(G).max() > 0.1 and not G[~on].any()
    H = np.asarray(rows.traced_hessian(jnp.asarray(z), jnp.asarray(lam), task, tr.nz))
    low = np.zeros_like(H)
    np.add.at(low, (rows.hess_rows, rows.hess_cols), rows.hessian_values(z, lam, task))
    H_host = low + low.T - np.diag(np.diag(low))
    assert np.max(np.abs(H - H_host)) < 1e-12 * np.abs(H).max() and np.abs(H - H.T).max() < 1e-14 * np.abs(H).max()
    # the slack form: c = [defects, g - s], its Jacobian [[J_d, 0], [G, -I]]
    nlp = SlackNLP(tr)
    y = nlp.extend(jnp.asarray(z), task)
    assert y.shape == (tr.nz + rows.m,) and nlp.ncon == tr.ncon + rows.m
    c, J = nlp.first(y, task)
    J = np.asarray(J.todense())
    assert np.max(np.abs(np.asarray(c)[tr.ncon :])) == 0.0  # the slacks start at the rows' values
    assert np.array_equal(J[tr.ncon :, tr.nz :], -np.eye(rows.m))
    lo, hi = (np.asarray(b)[tr.nz :] for b in nlp.z_bounds(task))
    assert np.array_equal(lo[on], rows.lower[on]) and np.all(lo[~on] == -1.0) and np.all(hi > lo)


@pytest.fixture(scope="module")
def post_cell():  # noqa: D103
    """The 3-joint arm's task past the post, solved by IPOPT with and without collision avoidance (12 nodes)."""
    problem = TimeOptimalProblem.from_mjcf(ARM3, "key:left", "key:right", nodes=12)
    col = problem.collision
    post = [i for i, p in enumerate(col.scene.pairs) if p.name == "forearm/post"]
    assert col.scene.distances(straight_path(problem), tuple(post)).min() < -0.05  # the straight path hits it
    ref, free = jaxocp.solve(problem, open_loop=False), jaxocp.solve(problem.replace(collision=False), open_loop=False)
    assert ref.converged and free.converged and ref.tf > free.tf * 1.01  # going around costs time
    return problem, ref


@pytest.mark.slow
@SOLVES
@pytest.mark.parametrize("batch_mode", ["map", "continuous"])
def test_a_batch_of_ipm_solves_goes_around_the_post(post_cell, batch_mode):
    """solve_batch with clearance rows (slack equalities in the ipm): every member from its best clear start,
    the rounds batched, each member converged by the ipm itself and clear along its 1 kHz export; the task IPOPT
    solved gives its t_f to 1e-7 relative. Also through continuous batching on one slot, where the second
    member (and each collision round's) waits in the queue for the first's slot."""
    problem, ref = post_cell
    tasks = [problem, problem.replace(q0=[1.0, 0.2, 1.0], qf=[-0.8, 0.4, 0.7])]
    sols = jaxocp.solve_batch(tasks, batch_mode=batch_mode, slots=1 if batch_mode == "continuous" else None)
    assert sols[0].timings["batch_mode"] == batch_mode
    for sol in sols:
        assert sol.converged and sol.solver == "ipm", sol.status
        report = sol.between_nodes["collision"]
        assert report["within"] and report["starts"][0]["rounds"][-1]["status"] == "converged"
        excess, pair = _dense_clearance(sol)
        assert excess >= -TOL_M, (excess, pair)
    assert abs(sols[0].tf - ref.tf) <= 1e-7 * ref.tf, (sols[0].tf, ref.tf)
    assert len(sols[1].between_nodes["collision"]["starts"][0]["rounds"]) > 1  # a member went on in rounds


@pytest.mark.slow
@SOLVES
def test_the_ipm_plans_around_the_post_as_ipopt_does(post_cell):
    """One ipm solve with the clearance rows: the same collision-free plan as IPOPT (t_f to 1e-7 relative)."""
    problem, ref = post_cell
    sol = jaxocp.solve(problem, solver="ipm", open_loop=False)
    assert sol.converged and sol.solver == "ipm" and sol.between_nodes["collision"]["within"]
    excess, pair = _dense_clearance(sol)
    assert excess >= -TOL_M, (excess, pair)
    assert abs(sol.tf - ref.tf) <= 1e-7 * ref.tf, (sol.tf, ref.tf)


def test_on_a_mesh_the_rows_sit_on_the_exported_polynomials():
    """On a multi-segment mesh the export is each segment's polynomial, and the rows measure exactly that: at
    every sample the rows' distances equal C MuJoCo's along those polynomials, at a point with free segment
    durations."""
    from jaxocp.mesh import Mesh
    from jaxocp.trajectory import NodeTrajectory, export_interp
    from jaxocp.transcription import build, task_of

    problem = TimeOptimalProblem.from_mjcf(ARM3, "key:left", "key:right", nodes=12)
    problem = problem.replace(mesh=Mesh((5, 6, 7), (0.3, 0.3, 0.4)), tf_guess=0.4)
    tr = build(problem)
    rows, task = tr.clearance, task_of(problem)
    assert rows.width == 7 and rows.cols.shape[1] == 7 * 3
    rng = np.random.default_rng(2)
    z = tr.initial_guess() + 0.05 * rng.uniform(-1, 1, tr.nz)
    z[: tr.segments] = np.array([0.12, 0.15, 0.16]) / tr.tf_scale  # durations other than the fractions' split
    _, X, U = (np.asarray(v) for v in tr.unpack(z, task))
    traj = NodeTrajectory(problem, float(tr.durations(z).sum()), tr.node_times(z), X[:, :3], X[:, 3:], U)
    assert export_interp(traj) == "lgl_clamped"
    intervals = node_intervals(tr)
    k, s = rows.samples[:, 0].astype(int), rows.samples[:, 1]
    ta, tb = traj.t[intervals[k, 0].astype(int)], traj.t[intervals[k, 1].astype(int)]
    q = sample_states(traj, ta + s * (tb - ta), interp="lgl")["q"]  # the polynomials (the export clamps them)
    d_c = rows.scene.distances(q, rows.pairs, distmax=1.0)
    apart = rows.active[:, None] & (d_c > 1e-4)  # (inside a contact MuJoCo's depth is no signed distance)
    assert apart.mean() > 0.6 and np.ptp(d_c[apart]) > 0.1
    assert np.max(np.abs(rows.distances(z, task) - d_c)[apart]) < 1e-12


@pytest.mark.slow
@SOLVES
def test_a_mesh_plan_goes_around_the_post():
    """The 3-joint task on three segments of six points (free durations), its rows on the polynomials: clear of
    the post along the 1 kHz export."""
    from jaxocp.mesh import Mesh

    problem = TimeOptimalProblem.from_mjcf(ARM3, "key:left", "key:right", nodes=12)
    single = jaxocp.solve(problem, open_loop=False)
    sol = jaxocp.solve(problem.replace(mesh=Mesh.uniform(3, 6), tf_guess=single.tf), warm_start=single, open_loop=False)
    assert sol.converged and sol.between_nodes["collision"]["within"]
    excess, pair = _dense_clearance(sol)
    assert excess >= -TOL_M, (excess, pair)
