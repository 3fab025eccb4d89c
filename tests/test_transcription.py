"""Structured exact derivatives of the transcription against dense autodiff of the whole NLP."""

from __future__ import annotations

from jaxocp import lgl, preset
from jaxocp.transcription import build, task_of
from jaxocp.transcription.dense import DefectJacobian, defect_jacobian, dense_jacobian, jacobian_gram

import jax
import jax.numpy as jnp
import numpy as np
import pytest


def _dense(rows, cols, vals, shape):
    out = np.zeros(shape)
    np.add.at(out, (rows, cols), np.asarray(vals))
    return out


@pytest.fixture(scope="module", params=["ref", "mjx"])
def dense_reference(request):
    """R3M2 at 20 nodes (the node functions the other tests compile), a perturbed point and multipliers, and
    jacfwd / hessian of the whole constraint vector there: the reference both derivative tests compare to."""
    p = preset("r3m2", nodes=20, dynamics=request.param, load_kg=4.0)
    tr = build(p)
    task = task_of(p)
    rng = np.random.default_rng(0)
    z = jnp.asarray(tr.initial_guess() + 0.3 * rng.normal(size=tr.nz))
    lam = jnp.asarray(rng.normal(size=tr.ncon))
    J_ref = np.asarray(jax.jit(jax.jacfwd(tr.constraints))(z, task))
    H_ref = np.asarray(jax.jit(jax.hessian(lambda v, t: jnp.dot(lam, tr.constraints(v, t))))(z, task))
    assert np.count_nonzero(J_ref) > tr.ncon and np.count_nonzero(np.tril(H_ref)) > tr.nz  # not trivially sparse
    return tr, task, z, lam, J_ref, H_ref


def test_sparse_jacobian_and_hessian_equal_dense_autodiff(dense_reference):
    tr, task, z, lam, J_ref, H_ref = dense_reference
    assert (
        len(set(zip(tr.sparsity.jac_rows, tr.sparsity.jac_cols, strict=True))) == tr.sparsity.jac_rows.size
    )  # no duplicates
    J = _dense(tr.sparsity.jac_rows, tr.sparsity.jac_cols, tr.jacobian_values(z, task), (tr.ncon, tr.nz))
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-12)
    assert np.all(tr.sparsity.hess_rows >= tr.sparsity.hess_cols)  # lower triangle, as IPOPT expects
    H = _dense(tr.sparsity.hess_rows, tr.sparsity.hess_cols, tr.hessian_values(z, lam, task), (tr.nz, tr.nz))
    np.testing.assert_allclose(H, np.tril(H_ref), rtol=1e-11, atol=1e-11)


def test_layout_and_defects_vanish_on_exact_polynomial():
    p = preset("r3m2", nodes=6, dynamics="ref")
    tr = build(p)
    assert tr.nz == 1 + 4 * 6 + 6 * 3 and tr.ncon == 36
    z = tr.initial_guess()
    tf, X, U = tr.unpack(jnp.asarray(z), task_of(p))
    np.testing.assert_allclose(np.asarray(X)[0], p.x0)
    np.testing.assert_allclose(np.asarray(X)[-1], p.xf)
    np.testing.assert_allclose(tr.pack(float(tf), np.asarray(X), np.asarray(U)), z)
    # the guess is linear in the node index (paper Eq. 42): q_k = q0 + k/(n-1) (qf - q0)
    np.testing.assert_allclose(np.asarray(X)[2, :3], p.q0 + 2 / 5 * (p.qf - p.q0))
    assert float(tf) == pytest.approx(1.5 / 3.0)
    D = lgl.differentiation_matrix(6)
    np.testing.assert_allclose(D @ np.ones(6), 0.0, atol=1e-13)


def test_fused_derivatives_and_dense_forms_equal_dense_autodiff(dense_reference):
    """One forward-over-reverse pass (Hessian along the cover only), the dense Jacobian A + N and the
    structured J^T J against jacfwd/hessian of the whole constraint vector."""
    tr, task, z, lam, J_ref, H_ref = dense_reference
    # f is affine in the controls (and independent of the base angle q1): state directions suffice
    assert set(tr.sparsity.hess_cover) <= set(range(tr.nx))
    d = tr.derivatives(z, lam, task)
    np.testing.assert_allclose(d.c, tr.constraints(z, task), rtol=1e-13, atol=1e-13)
    J = np.asarray(dense_jacobian(tr, d.jac))
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jacobian_gram(tr, d.jac), J_ref.T @ J_ref, rtol=1e-11, atol=1e-10)
    op = defect_jacobian(tr, d.jac)  # the interior point's operator: the same products without the matrix
    v, w = np.linspace(-1.0, 1.0, tr.nz), np.cos(np.arange(tr.ncon))
    assert isinstance(op, DefectJacobian)
    np.testing.assert_allclose(op @ v, J_ref @ v, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(op.T @ w, J_ref.T @ w, rtol=1e-12, atol=1e-11)
    H = _dense(tr.sparsity.hess_rows, tr.sparsity.hess_cols, d.hess_vals, (tr.nz, tr.nz))
    np.testing.assert_allclose(H, np.tril(H_ref), rtol=1e-11, atol=1e-11)


def _toy_dynamics():
    """Two joints: f ignores q_b, is cubic in u_a and affine in u_b (x-dependent gain)."""
    from jaxocp.dynamics.base import Dynamics

    def rhs(x, u, params):
        qa, _, qda, qdb = x
        qdd = jnp.stack([-jnp.sin(qa) + u[0] + 0.2 * u[0] ** 3, u[1] * (1 + 0.1 * jnp.cos(qa)) - 0.05 * qdb])
        return jnp.concatenate([jnp.stack([qda, qdb]), qdd])

    return Dynamics(
        name="toy",
        nq=2,
        nu=2,
        rhs=rhs,
        joint_torque=lambda x, u, p: u,
        joint_names=("a", "b"),
        actuator_names=("ua", "ub"),
        has_payload=False,
        kind="custom",
        payload_body=None,
    )


def test_hessian_cover_skips_what_f_ignores_and_controls_it_is_affine_in():
    """The probed cover: q_b (f ignores it) and u_b (affine) are left out, u_a (cubic) is in, and the sparse
    Hessian along that cover still equals the dense autodiff Hessian of the whole constraint vector."""
    from jaxocp.dynamics.base import TRACE_COUNTS
    from jaxocp.problem import TimeOptimalProblem

    p = TimeOptimalProblem(_toy_dynamics(), nodes=5, q0=[0.0, 0.0], qf=[1.0, 0.5], q_max=2.0, qd_max=3.0, u_max=2.0)
    traced = TRACE_COUNTS["second_order"]
    tr = build(p)
    assert TRACE_COUNTS["second_order"] == traced  # the probe traced no second-order pass (the ipm needs none)
    assert tr.sparsity.hess_cover == (0, 2, 3, 4)  # q_a, qd_a, qd_b, u_a
    task = task_of(p)
    rng = np.random.default_rng(3)
    z = jnp.asarray(tr.initial_guess() + 0.3 * rng.normal(size=tr.nz))
    lam = jnp.asarray(rng.normal(size=tr.ncon))
    H = _dense(tr.sparsity.hess_rows, tr.sparsity.hess_cols, tr.hessian_values(z, lam, task), (tr.nz, tr.nz))
    H_ref = np.asarray(jax.hessian(lambda v: jnp.dot(lam, tr.constraints(v, task)))(z))
    np.testing.assert_allclose(H, np.tril(H_ref), rtol=1e-12, atol=1e-12)
    assert np.count_nonzero(np.tril(H_ref)) > 0


@pytest.mark.parametrize("hessian", ["exact", "differences"])
def test_chunked_node_passes_equal_one_vmap(monkeypatch, hessian):
    """On the CPU a second-order node pass runs in padded chunks (lax.map); the result is that of one vmap."""
    import jaxocp.dynamics.base as base

    dyn = preset("r3m2", nodes=7, dynamics="ref").dynamics
    rng = np.random.default_rng(4)
    X, U, MU = (jnp.asarray(rng.normal(size=(7, k))) for k in (6, 3, 6))
    cover = tuple(range(6))
    whole = dyn.node_functions(cover, hessian)["hessians"](X, U, MU, jnp.float64(2.0))
    monkeypatch.setattr(base, "CPU_NODE_WORK", 30)  # 7 nodes x 6 directions x 3 joints: 4 chunks of 2, 1 padded
    chunked = dyn.node_functions(cover, hessian)["hessians"](X, U, MU, jnp.float64(2.0))
    # differences divide the rounding of the gradients (which another fusion moves) by the step, 2e-8
    tol = 1e-14 if hessian == "exact" else 1e-7
    for a, b in zip(whole, chunked, strict=True):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=0, atol=tol * max(1.0, float(np.abs(a).max())))
