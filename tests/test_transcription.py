"""Structured exact derivatives of the transcription against dense autodiff of the whole NLP."""

from __future__ import annotations

from jaxocp import lgl, preset
from jaxocp.transcription import build, task_of

import jax
import jax.numpy as jnp
import numpy as np
import pytest


def _dense(rows, cols, vals, shape):
    out = np.zeros(shape)
    np.add.at(out, (rows, cols), np.asarray(vals))
    return out


@pytest.mark.parametrize("dynamics", ["ref", "mjx"])
def test_sparse_jacobian_and_hessian_equal_dense_autodiff(dynamics):
    p = preset("r3m2", nodes=5, dynamics=dynamics, load_kg=4.0)
    tr = build(p)
    task = task_of(p)
    rng = np.random.default_rng(0)
    z = jnp.asarray(tr.initial_guess() + 0.3 * rng.normal(size=tr.nz))
    assert len(set(zip(tr.jac_rows, tr.jac_cols, strict=True))) == tr.jac_rows.size  # no duplicates
    J = _dense(tr.jac_rows, tr.jac_cols, tr.jacobian_values(z, task), (tr.ncon, tr.nz))
    J_ref = np.asarray(jax.jacfwd(tr.constraints)(z, task))
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-12)

    lam = jnp.asarray(rng.normal(size=tr.ncon))
    assert np.all(tr.hess_rows >= tr.hess_cols)  # lower triangle, as IPOPT expects
    H = _dense(tr.hess_rows, tr.hess_cols, tr.hessian_values(z, lam, task), (tr.nz, tr.nz))
    H_ref = np.asarray(jax.hessian(lambda v: jnp.dot(lam, tr.constraints(v, task)))(z))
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


@pytest.mark.parametrize(("robot", "dynamics"), [("r3m2", "ref"), ("r3m2", "mjx")])
def test_fused_derivatives_and_dense_forms_equal_dense_autodiff(robot, dynamics):
    """One forward-over-reverse pass (Hessian along the cover only), the dense Jacobian A + N and the
    structured J^T J against jacfwd/hessian of the whole constraint vector."""
    p = preset(robot, nodes=5, dynamics=dynamics, load_kg=3.0)
    tr = build(p)
    task = task_of(p)
    # f is affine in the controls (and independent of the base angle q1): state directions suffice
    assert set(tr.hess_cover) <= set(range(tr.nx))
    rng = np.random.default_rng(1)
    z = jnp.asarray(tr.initial_guess() + 0.3 * rng.normal(size=tr.nz))
    lam = jnp.asarray(rng.normal(size=tr.ncon))
    d = tr.derivatives(z, lam, task)
    np.testing.assert_allclose(d.c, tr.constraints(z, task), rtol=1e-13, atol=1e-13)
    J_ref = np.asarray(jax.jacfwd(tr.constraints)(z, task))
    J = np.asarray(tr.dense_jacobian(d.jac))
    np.testing.assert_allclose(J, J_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.jacobian_gram(d.jac), J_ref.T @ J_ref, rtol=1e-11, atol=1e-10)
    H = _dense(tr.hess_rows, tr.hess_cols, d.hess_vals, (tr.nz, tr.nz))
    H_ref = np.asarray(jax.hessian(lambda v: jnp.dot(lam, tr.constraints(v, task)))(z))
    np.testing.assert_allclose(H, np.tril(H_ref), rtol=1e-11, atol=1e-11)


def test_hessian_cover_is_a_vertex_cover():
    from jaxocp.dynamics.base import hessian_cover

    star = np.zeros((5, 5), bool)
    star[0, 1:] = True  # no diagonal: the centre alone covers every nonzero
    assert hessian_cover(star) == (0,)
    p = np.eye(4, dtype=bool)
    p[3, 2] = True
    assert hessian_cover(p) == (0, 1, 2, 3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.random((7, 7)) < 0.3
        cover = set(hessian_cover(q))
        a, b = np.nonzero(q | q.T)
        assert all(i in cover or j in cover for i, j in zip(a, b, strict=True))
