"""The node Hessian by differences of exact gradients (IPOPT's default) against the forward-over-reverse one:
the same node Hessians to the differences' accuracy, the same optimum as the stored exact-Hessian results
(``tests/data/golden/``, solved with ``hessian="exact"``), the same verification, and a clear error for an
unknown method."""

from __future__ import annotations

import jaxocp
from jaxocp.transcription import build

import jax.numpy as jnp
import numpy as np
import pytest
from golden_cases import stored

DIFFERENCES = jaxocp.IPOPT(jaxocp.IpoptOptions(hessian="differences"))


def test_node_hessians_agree_with_the_exact_ones():
    # the closed-form R3M2 (the method does not depend on the model; MJX's exact Hessian takes ~30 s to compile)
    problem = jaxocp.preset("r3m2", nodes=12, dynamics="ref")
    tr = build(problem)
    rng = np.random.default_rng(7)
    X = jnp.asarray(tr.x_center + rng.uniform(-0.8, 0.8, (tr.n, tr.nx)) * tr.x_scale)
    U = jnp.asarray(tr.u_center + rng.uniform(-0.8, 0.8, (tr.n, tr.nu)) * tr.u_scale)
    mu = jnp.asarray(rng.normal(size=(tr.n, tr.nx)))
    cover = tr.sparsity.hess_cover
    dyn = problem.dynamics
    g_exact, h_exact = (np.asarray(a) for a in dyn.node_hessians(X, U, mu, 2.0, cover, "exact"))
    g_diff, h_diff = (np.asarray(a) for a in dyn.node_hessians(X, U, mu, 2.0, cover, "differences"))
    np.testing.assert_allclose(g_diff, g_exact, rtol=0, atol=1e-12 * np.abs(g_exact).max())  # exact either way
    err = np.abs(h_diff - h_exact).max() / np.abs(h_exact).max()
    assert 0 < err < 1e-6, err  # differences, not the same graph, and accurate to about sqrt(eps)
    # symmetric (IPOPT reads the lower triangle), to rounding
    np.testing.assert_allclose(h_diff, np.swapaxes(h_diff, 1, 2), rtol=0, atol=1e-14 * np.abs(h_diff).max())


def test_table1_optimum_is_the_exact_hessians():
    sol = jaxocp.solve(jaxocp.preset("r3m2", nodes=20), solver=DIFFERENCES)
    exact = stored("r3m2_20_ipopt")
    assert sol.status == "converged" and sol.options["hessian"] == "differences"
    assert abs(sol.tf - exact["tf"]) <= 1e-9 * exact["tf"], (sol.tf, exact["tf"])
    assert sol.max_defect <= 1e-8 and sol.max_bound_violation <= 1e-9
    np.testing.assert_allclose(sol.z, exact["z"], rtol=0, atol=1e-7)  # the same solution, not only its t_f


def test_r3m1_7kg_optimum_is_the_exact_hessians():
    problem = jaxocp.preset("r3m1", nodes=20, load_kg=7.0)
    sol = jaxocp.solve(problem, solver=DIFFERENCES)
    exact = stored("r3m1_7kg_ipopt")
    assert sol.status == exact["status"] == "converged"
    assert abs(sol.tf - exact["tf"]) <= 1e-7 * exact["tf"], (sol.tf, exact["tf"])


def test_unknown_hessian_is_refused_before_any_compile():
    with pytest.raises(jaxocp.JaxocpInputError, match=r"hessian must be one of \['differences', 'exact'\]"):
        jaxocp.IpoptOptions(hessian="bfgs")
    with pytest.raises(jaxocp.JaxocpInputError, match=r"IPMOptions.hessian must be one of"):
        jaxocp.IPM(jaxocp.IPMOptions(hessian="bfgs"))
