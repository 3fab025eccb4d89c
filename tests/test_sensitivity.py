"""Sensitivities of the optimal t_f (envelope theorem at the KKT point) against finite differences of re-solves."""

from __future__ import annotations

import jaxocp
from jaxocp.dynamics.mjx import with_changes
from jaxocp.errors import JaxocpInputError
from jaxocp.sensitivity import optimal_tf, sensitivities, sensitivity
from jaxocp.solvers.ipopt import IpoptOptions

import jax
import jax.numpy as jnp
import numpy as np
import pytest

TIGHT = IpoptOptions(tol=1e-13, constr_viol_tol=1e-13)


def _central(resolve, lo, hi, h):
    return (resolve(hi) - resolve(lo)) / (2 * h)


@pytest.fixture(scope="module")
def r3m2_7kg():
    prob = jaxocp.preset("r3m2", nodes=20, load_kg=7.0)
    sol = jaxocp.solve(prob, open_loop=False)
    assert sol.converged
    return prob, sol


def _tf(prob, start, options=None):
    sol = jaxocp.solve(prob, open_loop=False, warm_start=start, effort_phase="off", options=options)
    assert sol.converged, sol.status
    return sol.tf


def test_r3m2_sensitivities_match_finite_differences_of_resolves(r3m2_7kg):
    prob, sol = r3m2_7kg
    names = ("load_kg", "u_max", "qd_max", "body_mass[arm3]")
    s = sensitivity(sol, wrt=names)
    assert s.of == "t_f (s)" and s.stationarity < 1e-10 and s.min_bound_multiplier >= 0
    assert s.active_bounds > 0
    # payload (s/kg), central difference of warm-started re-solves
    fd = _central(lambda m: _tf(prob.replace(load_kg=m), sol), 7.0 - 0.01, 7.0 + 0.01, 0.01)
    assert s["load_kg"] == pytest.approx(fd, rel=1e-4)
    assert s["load_kg"] > 0  # a heavier payload is slower
    # the voltage limit of axis 1 and the speed limit of axis 1 (symmetric +-v), 0.1 % steps
    for key, field in (("u_max", "u_bounds"), ("qd_max", "qd_bounds")):
        bounds = np.asarray(getattr(prob, field))
        v = bounds[0, 1]

        def resolve(vv, field=field, bounds=bounds):
            b = bounds.copy()
            b[0] = [-vv, vv]
            return _tf(prob.replace(**{field: b}), sol)

        fd = _central(resolve, v * (1 - 1e-3), v * (1 + 1e-3), v * 1e-3)
        assert s[key][0] == pytest.approx(fd, rel=1e-4)
        assert s[key][0] < 0  # more voltage or speed buys time
    # a link mass and a gear ratio of the MJCF model, re-solved on changed models
    model = prob.dynamics.mjmodel()
    for name, base, h in (("body_mass[arm3]", float(model.body_mass[3]), 0.05),):

        def resolve(value, name=name):
            return _tf(prob.replace(dynamics=with_changes(prob.dynamics, {name: value})), sol)

        fd = _central(resolve, base - h, base + h, h)
        got = s[name] if np.ndim(s[name]) == 0 else s[name][0]
        assert got == pytest.approx(fd, rel=1e-4), name


def test_jax_grad_through_the_solver_equals_the_sensitivity(r3m2_7kg):
    prob, sol = r3m2_7kg
    s = sensitivity(sol, wrt=("load_kg", "u_bounds"))
    g = jax.grad(lambda m: optimal_tf(prob, {"load_kg": m}))(7.0)
    assert float(g) == pytest.approx(s["load_kg"], rel=1e-9)
    # gradient with respect to the whole bound array, through a function of t_f
    ub = jnp.asarray(prob.u_bounds)
    gb = jax.grad(lambda b: 2.0 * optimal_tf(prob, {"u_bounds": b}))(ub)
    np.testing.assert_allclose(np.asarray(gb), 2.0 * s["u_bounds"], rtol=1e-8, atol=1e-12)


def test_vmap_over_loads_and_batched_sensitivities(r3m2_7kg):
    prob, _ = r3m2_7kg
    loads = jnp.array([3.0, 11.0])
    tf, g = jax.vmap(jax.value_and_grad(lambda m: optimal_tf(prob, {"load_kg": m})))(loads)
    sols = [jaxocp.solve(prob.replace(load_kg=float(m)), open_loop=False) for m in loads]
    np.testing.assert_allclose(np.asarray(tf), [s.tf for s in sols], rtol=1e-12)
    batch = sensitivities(sols, wrt=("load_kg",))
    np.testing.assert_allclose(np.asarray(g), [b["load_kg"] for b in batch], rtol=1e-8)
    assert np.all(np.asarray(g) > 0) and g[0] != g[1]


def test_bad_requests_are_clear_errors(r3m2_7kg):
    prob, sol = r3m2_7kg
    with pytest.raises(JaxocpInputError, match="no body named 'link9'"):
        sensitivity(sol, wrt=("body_mass[link9]",))
    with pytest.raises(JaxocpInputError, match="not a float field"):
        sensitivity(sol, wrt=("bogus",))
    bad = jaxocp.solve(prob.replace(tf_bounds=(0.01, 0.2)), open_loop=False)
    assert not bad.converged
    with pytest.raises(JaxocpInputError, match="need converged or acceptable"):
        sensitivity(bad)
    ref = jaxocp.preset("r3m2", nodes=20, dynamics="ref")
    with pytest.raises(JaxocpInputError, match="need an MJX model"):
        from jaxocp.sensitivity import parameter_names

        parameter_names(ref, ("body_mass[arm3]",))
    with pytest.raises(JaxocpInputError, match="no body named"):
        with_changes(prob.dynamics, {"body_mass[nope]": 1.0})


def test_changed_model_reaches_the_open_loop_check(r3m2_7kg):
    prob, _ = r3m2_7kg
    heavy = with_changes(prob.dynamics, {"body_mass[arm3]": 70.0})
    assert heavy.cache_key != prob.dynamics.cache_key
    assert heavy.mjmodel().body_mass[3] == 70.0 and prob.dynamics.mjmodel().body_mass[3] != 70.0
    x, u = np.array([0.1, -1.0, 0.3, 0, 0, 0]), np.zeros(3)
    assert not np.allclose(heavy.evaluate(x, u, 7.0), prob.dynamics.evaluate(x, u, 7.0))


@pytest.mark.slow
def test_r3m1_sensitivity_after_the_effort_phase():
    """Six axes, 7 kg: the effort phase returns a pinned-t_f point; the derivative is taken at phase 1's."""
    prob = jaxocp.preset("r3m1", nodes=20, load_kg=7.0)
    sol = jaxocp.solve(prob, open_loop=False)
    assert sol.converged and sol.effort_phase["used"] == "phase 2" and sol.phase1_z is not None
    s = sensitivity(sol, wrt=("load_kg", "u_max", "body_mass[b3]"))
    # IPOPT's own stopping test (tol 1e-10 on its scaled KKT error) leaves ~7e-7 here; the figures are then
    # ~3e-5 relative from those at a 1e-13 point
    assert s.stationarity < 1e-5
    h = 0.01  # the value function curves: at h = 0.05 the central difference is 7e-4 off
    fd = _central(lambda m: _tf(prob.replace(load_kg=m), sol, TIGHT), 7.0 - h, 7.0 + h, h)
    assert s["load_kg"] == pytest.approx(fd, rel=1e-4)
    v = prob.u_bounds[0, 1]

    def resolve(vv):
        b = prob.u_bounds.copy()
        b[0] = [-vv, vv]
        return _tf(prob.replace(u_bounds=b), sol, TIGHT)

    assert s["u_max"][0] == pytest.approx(_central(resolve, v * (1 - 1e-4), v * (1 + 1e-4), v * 1e-4), rel=1e-4)
