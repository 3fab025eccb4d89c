"""AL + jaxopt L-BFGS-B: an approximate solver whose status never claims what it did not reach."""

from __future__ import annotations

from jaxocp import preset, solve
from jaxocp.lgl import differentiation_matrix
from jaxocp.solvers.al import integral_form

import numpy as np
import pytest


@pytest.fixture(scope="module")
def pair():
    p = preset("r3m2", nodes=20, dynamics="ref")
    return solve(p, solver="al", open_loop=False), solve(p, solver="ipopt", open_loop=False)


def test_al_status_is_honest_and_gap_is_small(pair):
    al, ref = pair
    # measured on the Table 1 task at 20 nodes: the AL stalls with a raw defect of ~4.7e-3 (the solver notes'
    # stall) and must say so
    assert al.status == "max_iterations" and not al.converged
    assert 1e-3 < al.max_defect < 1e-2
    assert al.timings["max_raw_defect"] == pytest.approx(al.max_defect, rel=1e-6)
    assert abs(al.tf - ref.tf) / ref.tf < 0.02  # within the 0.5-2 % stall band of the solver notes
    assert al.max_bound_violation <= 1e-9  # L-BFGS-B keeps the box exactly


def test_al_warm_starts_ipm(pair):
    al, ref = pair
    warm = solve(al.problem, solver="ipm", warm_start=al, open_loop=False)
    assert warm.converged and abs(warm.tf - ref.tf) <= 1e-6 * ref.tf


def test_integral_form_matrix():
    D = differentiation_matrix(9)
    Q = integral_form(D)
    assert np.linalg.cond(Q) < 1e4
    QD = Q @ D
    np.testing.assert_allclose(QD[0], 0.0, atol=1e-12)  # row 0: v^T D = 0
    # rows 1..N: Q D X = X_k - X_0 for any X
    X = np.random.default_rng(0).normal(size=9)
    np.testing.assert_allclose((QD @ X)[1:], X[1:] - X[0], atol=1e-11)
