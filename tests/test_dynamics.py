"""MJX dynamics of the R3M2 MJCF against R3M2SI's test vectors and the independent closed form (REF)."""

from __future__ import annotations

import subprocess
import sys

from jaxocp.dynamics import Params, from_mjcf
from jaxocp.dynamics.reference import R3M2_Q_MAX, R3M2_QD_MAX
from jaxocp.errors import JaxocpInputError

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import R3M2_TEST_VECTORS, random_states

X_MAX = np.concatenate([R3M2_Q_MAX, R3M2_QD_MAX])
U_MAX = np.full(3, 7.5)


@pytest.mark.parametrize("case", range(len(R3M2_TEST_VECTORS)))
@pytest.mark.parametrize("model", ["r3m2_mjx", "r3m2_ref"])
def test_r3m2_test_vectors(case, model, request):
    q, qd, u, load, qdd = R3M2_TEST_VECTORS[case]
    dyn = request.getfixturevalue(model)
    xdot = dyn.evaluate(np.r_[q, qd], np.asarray(u, float), load)
    np.testing.assert_array_equal(xdot[:3], qd)
    # the tabulated qdd carry 10-11 significant digits: compare relative to each entry, 1e-7 as required
    np.testing.assert_allclose(xdot[3:], qdd, rtol=1e-7, atol=0)


def test_mjx_equals_closed_form_at_random_states(r3m2_mjx, r3m2_ref):
    rng = np.random.default_rng(2022)
    x, u = random_states(rng, 1000, X_MAX, U_MAX)
    load = rng.uniform(0.0, 15.0, 1000)
    a = r3m2_mjx.evaluate(x, u, load)
    b = r3m2_ref.evaluate(x, u, load)
    rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-3 * np.abs(b).max())
    assert rel.max() <= 1e-9, rel.max()


def test_payload_changes_dynamics_without_recompiling(r3m2_mjx):
    x = np.r_[0.3, -1.0, 0.5, 0.5, -0.4, 1.0]
    u = np.array([1.0, -2.0, 3.0])
    f = jax.jit(lambda m: r3m2_mjx.rhs(jnp.asarray(x), jnp.asarray(u), Params(m)))
    a, b = f(0.0), f(15.0)
    assert f._cache_size() == 1
    assert np.abs(np.asarray(a) - np.asarray(b)).max() > 1.0  # 15 kg at the arm tip is felt


def test_jacfwd_and_jacrev_agree(r3m2_mjx):
    rng = np.random.default_rng(7)
    x, u = random_states(rng, 1, X_MAX, U_MAX)
    args = (jnp.asarray(x[0]), jnp.asarray(u[0]), Params(jnp.float64(7.0)))
    jf = jax.jit(jax.jacfwd(r3m2_mjx.rhs, argnums=(0, 1, 2)))(*args)
    jr = jax.jit(jax.jacrev(r3m2_mjx.rhs, argnums=(0, 1, 2)))(*args)
    for a, b in zip(jax.tree.leaves(jf), jax.tree.leaves(jr), strict=True):
        assert np.all(np.isfinite(np.asarray(a)))
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-10)
    # d qdd / d u = M^-1 B: nonzero; d qd / d qd = I
    np.testing.assert_array_equal(np.asarray(jf[0])[:3, 3:], np.eye(3))
    assert np.abs(np.asarray(jf[1])[3:]).min() > 0


def test_node_jacobians_match_finite_differences(r3m2_mjx):
    rng = np.random.default_rng(3)
    x, u = random_states(rng, 4, X_MAX, U_MAX)
    F, JX, JU = r3m2_mjx.node_jacobians(jnp.asarray(x), jnp.asarray(u), jnp.float64(5.0))
    h = 1e-6
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = h
        fd = (r3m2_mjx.evaluate(x + dx, u, 5.0) - r3m2_mjx.evaluate(x - dx, u, 5.0)) / (2 * h)
        np.testing.assert_allclose(np.asarray(JX)[:, :, j], fd, rtol=1e-5, atol=1e-5)


def test_import_emits_no_warning_or_output():
    code = "import jaxocp, jaxocp.solvers.ipopt, jaxocp.solvers.al as al; al._jaxopt(); import jaxopt"
    res = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout == "" and "Warning" not in res.stderr, (res.stdout, res.stderr)


def test_missing_mjcf(tmp_path):
    with pytest.raises(JaxocpInputError, match="not found"):
        from_mjcf(tmp_path / "nope.xml")


def test_mjx_that_cannot_read_this_mujoco_is_named(monkeypatch, r3m2_xml):
    # an MJX older than MuJoCo fails inside put_model on a renamed MjModel field (mujoco 4.1 with mjx 3.17)
    import jaxocp.dynamics.mjx as jm

    def old_put_model(model, impl):
        raise AttributeError("'mujoco._structs.MjModel' object has no attribute 'geom_solmix'")

    monkeypatch.setattr(jm.mjx, "put_model", old_put_model)
    with pytest.raises(RuntimeError, match=r"mujoco \S+ with mujoco-mjx \S+ do not fit together.*geom_solmix"):
        from_mjcf(r3m2_xml)


def test_malformed_mjcf(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='hinge'/></worldbody></mujoco>")
    with pytest.raises(JaxocpInputError, match="malformed MJCF"):
        from_mjcf(bad)


def test_model_without_actuators(tmp_path):
    xml = tmp_path / "noact.xml"
    xml.write_text(
        "<mujoco><worldbody><body><joint type='hinge'/><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/>"
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(JaxocpInputError, match="no actuators"):
        from_mjcf(xml)


def test_free_joint_rejected(tmp_path):
    xml = tmp_path / "free.xml"
    xml.write_text(
        "<mujoco><worldbody><body><freejoint name='f'/><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/>"
        "</body></worldbody><actuator><motor joint='f'/></actuator></mujoco>"
    )
    with pytest.raises(JaxocpInputError):
        from_mjcf(xml)


@pytest.mark.parametrize(
    ("x", "u", "load", "match"),
    [
        (np.r_[np.nan, 0, 0, 0, 0, 0], np.zeros(3), 0.0, "x has a non-finite"),
        (np.zeros(6), np.r_[0, np.inf, 0], 0.0, "u has a non-finite"),
        (np.zeros(5), np.zeros(3), 0.0, "last dimension 6"),
        (np.zeros(6), np.zeros(3), -1.0, "load_kg"),
    ],
)
def test_bad_inputs_are_named(r3m2_ref, x, u, load, match):
    with pytest.raises(JaxocpInputError, match=match):
        r3m2_ref.evaluate(x, u, load)


def test_model_limits_come_from_mjcf(r3m2_mjx):
    np.testing.assert_array_equal(r3m2_mjx.q_range[:, 1], R3M2_Q_MAX)
    np.testing.assert_array_equal(r3m2_mjx.qd_max, R3M2_QD_MAX)
    np.testing.assert_array_equal(r3m2_mjx.ctrl_range[:, 1], U_MAX)
    assert r3m2_mjx.has_payload and r3m2_mjx.joint_names == ("q1", "q2", "q3")


def test_mjx_rhs_and_derivatives_call_no_lapack(r3m2_mjx):
    """The MJX mass matrix is factorised with MJX's tree-sparse L^T D L (plain JAX ops): jaxlib 0.10's batched
    CPU LAPACK kernels deadlock when two run concurrently (the R3M1 100-node Hessian hung in potrf/trsm)."""
    nx, nu = r3m2_mjx.nx, r3m2_mjx.nu
    X, U, MU = jnp.zeros((4, nx)), jnp.zeros((4, nu)), jnp.ones((4, nx))
    fn = jax.jit(lambda X, U, MU: r3m2_mjx.node_derivatives(X, U, MU, jnp.float64(1.0), tuple(range(nx))))
    hlo = fn.lower(X, U, MU).as_text()
    assert "lapack" not in hlo.lower()
    assert "lapack" not in jax.jit(r3m2_mjx.rhs).lower(X[0], U[0], Params(0.0)).as_text().lower()


@pytest.mark.parametrize("preset, fewer, with_derivatives", [("r3m2", 3000, True), ("r3m1", 500, False)])
def test_graph_without_empty_equations_gives_f_and_its_derivatives_bit_for_bit(preset, fewer, with_derivatives):
    # the model's cached graph drops the equations that only make empty arrays (MJX's stages for features the
    # model lacks: R3M2's one fixed tendon runs the spatial-tendon code on zero wraps); f, a Jacobian column and
    # a vector-Jacobian product are those of the graph traced whole, to the last bit
    import jaxocp
    from jaxocp.dynamics.base import without_empty_equations

    from jax.extend.core import jaxpr_as_fun

    dyn = jaxocp.preset(preset).dynamics
    whole = jax.make_jaxpr(lambda x, u, m: dyn.rhs(x, u, Params(m)))(jnp.zeros(dyn.nx), jnp.zeros(dyn.nu), 0.0)
    pruned = without_empty_equations(whole)
    assert len(pruned.jaxpr.eqns) <= len(whole.jaxpr.eqns) - fewer
    assert without_empty_equations(pruned) is pruned  # nothing left to drop

    def derivatives(graph):
        def f(x, u):
            return jaxpr_as_fun(graph)(x, u, 7.0)[0]

        def all_three(x, u, dx, c):
            if not with_derivatives:  # (R3M1's derivative graphs take a minute to compile here)
                return (f(x, u),)
            fx, column = jax.jvp(f, (x, u), (dx, jnp.zeros_like(u)))
            return fx, column, *jax.vjp(f, x, u)[1](c)

        return jax.jit(all_three)

    rng = np.random.default_rng(1)
    ways = [derivatives(whole), derivatives(pruned)]
    for _ in range(2):
        args = [rng.standard_normal(n) for n in (dyn.nx, dyn.nu, dyn.nx, dyn.nx)]
        a, b = ([np.asarray(v) for v in way(*args)] for way in ways)
        assert all(np.abs(v).max() > 0 for v in a)
        for left, right in zip(a, b, strict=True):
            np.testing.assert_array_equal(left, right)
