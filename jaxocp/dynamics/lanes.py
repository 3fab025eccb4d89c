"""Lanes: one reverse-mode executable that serves two node functions.

A lane is a point w = (x, u) and a cotangent c (nx,): the lanes executable
(:meth:`~jaxocp.dynamics.base.Dynamics.node_lanes`) returns f(w) and c . df/dw at every lane of every node.
The same executable, at the same shapes, gives

* the node Jacobians by rows: lanes at the node's own point with the cotangents e_1 .. e_nx
  (:func:`jacobian_lanes`, :func:`jacobian_from_lanes`);
* the "differences" node Hessian of mu . f: lanes at w and at w + h e_s for s in the cover, each with the
  cotangent mu (:func:`difference_lanes`, :func:`difference_hessian`).

So a first solve compiles one derivative executable where forward-mode Jacobians would add another (see
:data:`~jaxocp.dynamics.base.JACOBIANS`). Every function here is a small jit of array bookkeeping (it traces
in milliseconds); the model is only ever evaluated inside the lanes executable.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

DIFFERENCE_STEP = 2e-8
"""Relative step of the "differences" Hessian: h = DIFFERENCE_STEP * max(1, |w|) in w's units (rad, rad/s, control
units), about sqrt(machine epsilon). Measured at 20 random nodes against the exact Hessian: largest error 8e-8
(R3M2) and 5e-8 (R3M1) of the largest entry."""


def lane_count(nx: int, cover: tuple[int, ...]) -> int:
    """Lanes per node of one executable that serves both uses: nx Jacobian rows, or 1 + |cover| Hessian points."""
    return max(nx, 1 + len(cover))


@partial(jax.jit, static_argnums=2)
def jacobian_lanes(X: jax.Array, U: jax.Array, lanes: int) -> tuple[jax.Array, jax.Array]:
    """Points (n, lanes, nw) and cotangents (n, lanes, nx) whose lanes give the rows of df/dw at each node: every
    lane at the node's point, lane i with cotangent e_i (the lanes past nx with 0)."""
    n, nx = X.shape
    W = jnp.broadcast_to(jnp.concatenate([X, U], axis=1)[:, None], (n, lanes, nx + U.shape[1]))
    C = jnp.broadcast_to(jnp.eye(lanes, nx), (n, lanes, nx))
    return W, C


@partial(jax.jit, static_argnums=2)
def jacobian_from_lanes(F: jax.Array, G: jax.Array, nx: int) -> tuple[jax.Array, jax.Array, jax.Array]:
    """f (n, nx), df/dx (n, nx, nx) and df/du (n, nx, nu) from the lanes of :func:`jacobian_lanes`."""
    return F[:, 0], G[:, :nx, :nx], G[:, :nx, nx:]


@partial(jax.jit, static_argnums=(3, 4))
def difference_lanes(
    X: jax.Array, U: jax.Array, mu: jax.Array, cover: tuple[int, ...], lanes: int
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Points (n, lanes, nw), cotangents (n, lanes, nx) and steps h (n, |cover|) of the differences Hessian of
    mu . f: lane 0 at w, lane 1 + k at w + h_k e_{cover[k]}, the rest at w again; every cotangent mu."""
    w = jnp.concatenate([X, U], axis=1)
    n, nw = w.shape
    s = np.asarray(cover, dtype=int)
    h = DIFFERENCE_STEP * jnp.maximum(1.0, jnp.abs(w[:, s]))
    steps = jnp.asarray(np.eye(nw)[s])[None] * h[:, :, None]
    rest = jnp.broadcast_to(w[:, None], (n, lanes - 1 - s.size, nw))
    W = jnp.concatenate([w[:, None], w[:, None] + steps, rest], axis=1)
    C = jnp.broadcast_to(mu[:, None], (n, lanes, mu.shape[1]))
    return W, C, h


@partial(jax.jit, static_argnums=2)
def difference_hessian(G: jax.Array, h: jax.Array, cover: tuple[int, ...]) -> tuple[jax.Array, jax.Array]:
    """Gradient (n, nw) and Hessian (n, nw, nw) of mu . f from the lanes of :func:`difference_lanes`: the
    Hessian's cover rows by forward differences of exact gradients, the cover x cover block symmetrised, the
    other columns by symmetry."""
    s = np.asarray(cover, dtype=int)
    n, _, nw = G.shape
    grad = G[:, 0]
    hs = (G[:, 1 : 1 + s.size] - grad[:, None]) / h[:, :, None]  # (n, |S|, nw)
    block = hs[:, :, s]
    hs = hs.at[:, :, s].set(0.5 * (block + jnp.swapaxes(block, 1, 2)))
    H = jnp.zeros((n, nw, nw)).at[:, s].set(hs).at[:, :, s].set(jnp.swapaxes(hs, 1, 2))
    return grad, H
