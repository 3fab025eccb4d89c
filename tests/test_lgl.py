"""LGL points, weights, differentiation matrix and interpolation (paper Eqs. 15-21)."""

from __future__ import annotations

from jaxocp import lgl
from jaxocp.errors import JaxocpInputError

import numpy as np
import pytest
from numpy.polynomial import legendre as leg

SIZES = [3, 4, 5, 10, 20, 37, 64, 100, 150, 200]


@pytest.mark.parametrize("n", SIZES)
def test_quadrature_exact_to_degree_2N_minus_1(n):
    N = n - 1
    x, w = lgl.points(n), lgl.weights(n)
    for k in range(2 * N):  # degrees 0 .. 2N-1, Legendre basis keeps the integrands well scaled
        c = np.zeros(k + 1)
        c[k] = 1.0
        exact = 2.0 if k == 0 else 0.0
        assert abs(np.dot(w, leg.legval(x, c)) - exact) < 1e-13 * max(1, N), (n, k)
    assert abs(w.sum() - 2.0) < 1e-14


@pytest.mark.parametrize("n", SIZES)
def test_differentiation_exact_to_degree_N(n):
    N = n - 1
    x, D = lgl.points(n), lgl.differentiation_matrix(n)
    worst = 0.0
    for k in range(N + 1):
        c = np.zeros(k + 1)
        c[k] = 1.0
        exact = leg.legval(x, leg.legder(c))
        worst = max(worst, np.max(np.abs(D @ leg.legval(x, c) - exact)) / max(1.0, np.max(np.abs(exact))))
    assert worst < 2e-15 * N**2 + 1e-14, worst


def test_points_are_lgl_points():
    n = 30
    x = lgl.points(n)
    assert x[0] == -1.0 and x[-1] == 1.0 and np.all(np.diff(x) > 0)
    # interior points are the roots of P_N'
    deriv = leg.legval(x[1:-1], leg.legder(np.eye(n)[n - 1]))
    assert np.max(np.abs(deriv)) < 1e-10
    np.testing.assert_allclose(x, -x[::-1], atol=0)


@pytest.mark.parametrize("n", [3, 20, 200])
def test_corner_entries_fix_the_papers_typo(n):
    N = n - 1
    D = lgl.differentiation_matrix(n)
    np.testing.assert_allclose(D[0, 0], -N * (N + 1) / 4, rtol=1e-12)
    np.testing.assert_allclose(D[-1, -1], +N * (N + 1) / 4, rtol=1e-12)  # not N(4N+1)/4 as printed
    np.testing.assert_allclose(np.diag(D)[1:-1], 0.0, atol=1e-9 * N**2)
    # off-diagonal entries follow Eq. (21): P_N(x_k) / (P_N(x_i) (x_k - x_i))
    x = lgl.points(n)
    pN, _ = lgl.legendre(N, x)
    k, i = 1, n - 1
    np.testing.assert_allclose(D[k, i], pN[k] / (pN[i] * (x[k] - x[i])), rtol=1e-10)


@pytest.mark.parametrize("n", [5, 40, 200])
def test_barycentric_interpolation_reproduces_polynomials(n):
    x = lgl.points(n)
    rng = np.random.default_rng(n)
    c = rng.normal(size=n)  # random polynomial of degree n - 1
    t = np.concatenate([rng.uniform(-1, 1, 50), x[:3], [1.0]])
    got = lgl.interpolate(x, leg.legval(x, c), t)
    np.testing.assert_allclose(got, leg.legval(t, c), atol=1e-11 * np.abs(c).sum())
    vec = np.stack([leg.legval(x, c), 2 * leg.legval(x, c)], axis=1)  # vector-valued nodes
    np.testing.assert_allclose(lgl.interpolate(x, vec, t)[:, 1], 2 * got, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("bad", [2, 0, -3, 2.5, True, "20"])
def test_bad_point_count(bad):
    with pytest.raises(JaxocpInputError, match="nodes"):
        lgl.LGL.create(bad)


def test_node_times():
    g = lgl.LGL.create(5)
    t = g.times(0.5)
    assert t[0] == 0.0 and t[-1] == 0.5
