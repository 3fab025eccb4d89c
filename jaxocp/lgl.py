"""Legendre-Gauss-Lobatto (LGL) points, quadrature weights, differentiation matrix and interpolation.

All functions work on the reference interval tau in [-1, 1] and return NumPy float64 arrays; the number of
points ``n`` (the paper's "nodes") is n = N + 1 for polynomial degree N. Points are sorted ascending,
tau_0 = -1, tau_N = +1.

Stability: points come from Newton's method on (1 - x^2) P_N'(x) started at the Chebyshev-Gauss-Lobatto
points; the differentiation matrix uses barycentric weights and the negative-sum trick for its diagonal,
which stays accurate to ~N^2 eps for several hundred points. Its corner entries equal -N(N+1)/4 and
+N(N+1)/4 to rounding (the paper's Eq. 21 prints N(4N+1)/4 for the last one: a typo).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from jaxocp.errors import JaxocpInputError

import numpy as np

MIN_POINTS = 3


def _check_points(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise JaxocpInputError(f"nodes must be an integer >= {MIN_POINTS}, got {n!r}")
    if n < MIN_POINTS:
        raise JaxocpInputError(f"nodes must be >= {MIN_POINTS} (number of LGL points), got {n}")
    return int(n)


def legendre(N: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Legendre polynomial P_N and P_{N-1} at x, by the three-term recurrence."""
    x = np.asarray(x, dtype=np.float64)
    p_prev, p = np.ones_like(x), x.copy()
    if N == 0:
        return p_prev, np.zeros_like(x)
    for k in range(2, N + 1):
        p_prev, p = p, ((2 * k - 1) * x * p - (k - 1) * p_prev) / k
    return p, p_prev


@lru_cache(maxsize=64)
def _points_and_weights(n: int) -> tuple[np.ndarray, np.ndarray]:
    N = n - 1
    x = -np.cos(np.pi * np.arange(n) / N)  # Chebyshev-Gauss-Lobatto start, ascending
    for _ in range(100):
        pN, pN1 = legendre(N, x)
        # Newton on (1 - x^2) P_N'(x) = N (P_{N-1} - x P_N); interior points only.
        f = N * (pN1 - x * pN)
        # derivative of f: -N(N+1) P_N (from Legendre's equation)
        df = -N * (N + 1) * pN
        step = np.zeros_like(x)
        step[1:-1] = f[1:-1] / df[1:-1]
        x = x - step
        if np.max(np.abs(step)) < 1e-16:
            break
    x[0], x[-1] = -1.0, 1.0
    x = 0.5 * (x - x[::-1])  # enforce exact symmetry
    pN, _ = legendre(N, x)
    w = 2.0 / (N * (N + 1) * pN**2)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def points(n: int) -> np.ndarray:
    """The n LGL points on [-1, 1], ascending (shape (n,))."""
    return _points_and_weights(_check_points(n))[0].copy()


def weights(n: int) -> np.ndarray:
    """LGL quadrature weights (shape (n,)); exact for polynomials of degree <= 2n - 3."""
    return _points_and_weights(_check_points(n))[1].copy()


def barycentric_weights(x: np.ndarray) -> np.ndarray:
    """Barycentric weights lambda_j = 1 / prod_{k != j} (x_j - x_k), normalised to max |lambda| = 1, of the
    points x (..., n): leading axes are independent point sets.

    Computed in log space so that several hundred points neither overflow nor underflow.
    """
    x = np.asarray(x, dtype=np.float64)
    diff = x[..., :, None] - x[..., None, :]
    diag = np.arange(x.shape[-1])
    diff[..., diag, diag] = 1.0
    log_mag = -np.sum(np.log(np.abs(diff)), axis=-1)
    sign = np.prod(np.sign(diff), axis=-1)
    return sign * np.exp(log_mag - np.max(log_mag, axis=-1, keepdims=True))


def differentiation_matrix(n: int) -> np.ndarray:
    """LGL differentiation matrix D (n x n): (D @ p(x))_k = p'(x_k) exactly for polynomials of degree <= n - 1."""
    x = points(n)
    lam = barycentric_weights(x)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    D = (lam[None, :] / lam[:, None]) / diff
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))  # rows annihilate constants exactly
    return D


def interpolation_matrix(x_nodes: np.ndarray, x_eval: np.ndarray) -> np.ndarray:
    """Matrix L (m x n) with L @ values = Lagrange interpolant of node values at x_eval (barycentric form 2).
    Leading axes of ``x_nodes`` (..., n) and ``x_eval`` (..., m) are independent sets: L (..., m, n)."""
    x_nodes = np.asarray(x_nodes, dtype=np.float64)
    x_eval = np.atleast_1d(np.asarray(x_eval, dtype=np.float64))
    lam = barycentric_weights(x_nodes)
    diff = x_eval[..., :, None] - x_nodes[..., None, :]
    exact = diff == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = lam[..., None, :] / diff
        L = terms / terms.sum(axis=-1, keepdims=True)
    hit = exact.any(axis=-1)
    L[hit] = exact[hit].astype(np.float64)
    return L


def interpolate(x_nodes: np.ndarray, values: np.ndarray, x_eval: np.ndarray) -> np.ndarray:
    """Barycentric Lagrange interpolation of node values (n, ...) at the points x_eval (m,) -> (m, ...)."""
    return apply_interpolation(interpolation_matrix(x_nodes, x_eval), values)


def apply_interpolation(L: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Node values (n, ...) through an :func:`interpolation_matrix` L (m x n) -> (m, ...): one L serves every
    quantity sampled at the same points."""
    return np.tensordot(L, np.asarray(values, dtype=np.float64), axes=(1, 0))


@dataclass(frozen=True)
class LGL:
    """LGL data for n points: ``tau`` (n,), quadrature ``w`` (n,), differentiation ``D`` (n, n)."""

    n: int
    tau: np.ndarray
    w: np.ndarray
    D: np.ndarray

    @classmethod
    def create(cls, n: int) -> LGL:
        n = _check_points(n)
        return cls(n=n, tau=points(n), w=weights(n), D=differentiation_matrix(n))

    def times(self, tf_s: float, t0_s: float = 0.0) -> np.ndarray:
        """Node times in s for the interval [t0_s, tf_s]."""
        return t0_s + 0.5 * (tf_s - t0_s) * (self.tau + 1.0)
