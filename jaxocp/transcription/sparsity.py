"""The sparsity of the NLP's derivatives: which entries of the defect Jacobian and of the Lagrangian Hessian can
be nonzero, probed once per model.

The defect Jacobian is the constant D-part plus per-node blocks of df/d(x, u) and a t_f column; the Lagrangian
Hessian is block diagonal per node plus t_f cross terms. The pattern drops entries that are structurally zero in
df/d(x, u) and in the node Hessians (probed at random points with the node Jacobians only, see
:func:`probe_patterns`).
"""

from __future__ import annotations

from typing import NamedTuple

from jaxocp._cache import arrays
from jaxocp.dynamics.base import Dynamics
from jaxocp.transcription.layout import Layout

import jax.numpy as jnp
import numpy as np


class Sparsity(NamedTuple):
    """Triplet patterns of the scaled defect Jacobian and of the Lagrangian Hessian's lower triangle, with the
    index maps that place the node blocks' values in them."""

    jac_rows: np.ndarray
    jac_cols: np.ndarray
    hess_rows: np.ndarray
    hess_cols: np.ndarray
    hess_cover: tuple[int, ...]
    """The directions (state and control indices) the node Hessian pushes through the model."""
    jac_index: dict
    hess_index: dict
    hess_merge: np.ndarray | None = None
    """Where each node-block Hessian entry lands in (hess_rows, hess_cols) when entries repeat (a junction's
    two nodes share a state); None when none repeat."""


PROBES = ("forward", "reverse", "values")
"""How the sparsity probe reads the model: its forward-mode node Jacobians, reverse-mode rows of the lanes
executable, or f alone (finite moves: no derivative executable; what the ipm takes, as it compiles none)."""

CURVATURE_TOL = 1e-8
"""A second difference of f counts as curvature where it exceeds this fraction of the values it is formed from
(round-off leaves ~1e-15 of them; the arms' couplings leave more than 1e-4)."""


def probe_patterns(dyn: Dynamics, n: int, x_center, x_scale, u_center, u_scale, jacobian: str = "forward"):
    """Structural nonzeros of df/dx (nx, nx), df/du (nx, nu) and of the Hessian of mu . f over w = (x, u), and
    the Hessian's cover (the directions its node executable pushes through the model).

    Probed at n random nodes (``jacobian``, see :data:`PROBES`). With node Jacobians (forward mode or
    reverse-mode rows from the lanes executable; the two give the same pattern; no other second-order executable
    is compiled for it: the ipm and al never use IPOPT's node Hessian): an entry of df/dw is kept if it is
    nonzero at any node, and H[a, b] if df/dw_a changes (bitwise) when w_b moves, or df/dw_b when w_a moves; a
    pair whose second derivative vanishes leaves the other's tangent computed from unchanged values. With
    "values": an entry of df/dw where f changes (bitwise) when w moves, and H[a, b] where f's second difference
    over moves of w_a and w_b exceeds :data:`CURVATURE_TOL` of its terms at some node. The cover is every
    variable f depends on, less the controls that f is affine in (no control's df/du column moves when a
    control moves: a control's tangent meets only linear operations, whose coefficients depend on x); for a
    rigid arm it is the states. Kept on disk beside the traced functions.
    """
    rng = np.random.default_rng(12345)
    nx, nu = dyn.nx, dyn.nu
    X = x_center + rng.uniform(-0.9, 0.9, (n, nx)) * x_scale
    U = u_center + rng.uniform(-0.9, 0.9, (n, nu)) * u_scale
    load = rng.uniform(0.5, 10.0)
    key, probe = (dyn.cache_key if dyn.exact_hessian else None), (X, U, load)
    kind = "pattern-values" if jacobian == "values" else "pattern"  # the methods' patterns are kept apart
    stored = arrays.load(kind, key, probe)
    if stored is not None:
        return stored["jx"], stored["ju"], stored["h"], tuple(int(i) for i in stored["cover"])
    scale = np.r_[x_scale, u_scale]
    if jacobian == "values":
        px, pu, moves = _probe_by_values(dyn, X, U, load, 0.37 * scale)
    else:
        px, pu, moves = _probe_by_jacobians(dyn, X, U, load, 0.37 * scale, jacobian)
    if not dyn.exact_hessian:  # no second derivatives: dense node blocks (unused by quasi-Newton solvers)
        return px, pu, np.ones((nx + nu, nx + nu), bool), tuple(range(nx + nu))
    curved = moves[nx:, nx:].any(axis=0) | moves[nx:, nx:].any(axis=1)  # controls with a second derivative
    cover = tuple(int(i) for i in np.nonzero(np.r_[px.any(0), pu.any(0) & curved])[0])
    ph = moves | moves.T
    arrays.save(kind, key, probe, {"jx": px, "ju": pu, "h": ph, "cover": np.asarray(cover, int)})
    return px, pu, ph, cover


def _probe_by_jacobians(dyn: Dynamics, X, U, load, steps, jacobian: str):
    """(df/dx pattern, df/du pattern, moves): moves[a, b] where df/dw_a changed (bitwise) when w_b moved by
    steps[b]; None for moves without second derivatives."""
    nx, nu = dyn.nx, dyn.nu
    X, U, load = jnp.asarray(X), jnp.asarray(U), jnp.float64(load)
    node_jacobians = dyn.node_jacobians_reverse if jacobian == "reverse" else dyn.node_jacobians

    def jacobian_at(X, U):
        _, JX, JU = node_jacobians(X, U, load)
        return np.concatenate([np.asarray(JX), np.asarray(JU)], axis=2)  # (n, nx, nx + nu)

    J = jacobian_at(X, U)
    px, pu = (J[:, :, :nx] != 0).any(0), (J[:, :, nx:] != 0).any(0)
    moves = np.zeros((nx + nu, nx + nu), bool)  # moves[a, b]: df/dw_a changed when w_b moved
    if dyn.exact_hessian:
        for b in range(nx + nu):
            Jb = jacobian_at(X.at[:, b].add(steps[b]), U) if b < nx else jacobian_at(X, U.at[:, b - nx].add(steps[b]))
            moves[:, b] = (Jb != J).any(axis=(0, 1))
    return px, pu, moves


def _probe_by_values(dyn: Dynamics, X, U, load, steps):
    """:func:`_probe_by_jacobians` from f alone: df/dw_b's pattern where f changes (bitwise) when w_b moves by
    steps[b]; moves[a, b] where the second difference f(w + s_a + s_b) - f(w + s_a) - f(w + s_b) + f(w) exceeds
    :data:`CURVATURE_TOL` of the sum of its terms' magnitudes (a = b: moves of s_a and 2 s_a)."""
    nx, nu = dyn.nx, dyn.nu
    W = np.concatenate([X, U], axis=1)
    load = jnp.float64(load)

    def f(shift):  # f at every node, w moved by shift (nx + nu,)
        Wm = W + shift
        return np.asarray(dyn.node_rhs(jnp.asarray(Wm[:, :nx]), jnp.asarray(Wm[:, nx:]), load))

    m = nx + nu
    e = np.eye(m) * steps
    F0 = f(np.zeros(m))
    F1 = [f(e[a]) for a in range(m)]
    changed = np.stack([(Fa != F0).any(axis=0) for Fa in F1], axis=1)  # (nx outputs, m inputs)
    px, pu = changed[:, :nx], changed[:, nx:]
    moves = np.zeros((m, m), bool)
    if dyn.exact_hessian:
        for a in range(m):
            for b in range(a, m):
                Fab = f(e[a] + e[b])
                second = Fab - F1[a] - F1[b] + F0
                size = np.abs(Fab) + np.abs(F1[a]) + np.abs(F1[b]) + np.abs(F0)
                moves[a, b] = moves[b, a] = bool((np.abs(second) > CURVATURE_TOL * size).any())
    return px, pu, moves


def make_sparsity(layout: Layout, effort_weight: float, jacobian: str = "forward") -> Sparsity:
    """The patterns of ``layout``'s NLP (probes the model once, the way ``jacobian`` names, see :data:`PROBES`;
    the effort term adds the control diagonal)."""
    tr = layout
    problem, mesh, dyn = layout.problem, layout.mesh, layout.problem.dynamics
    n, nx, nu = mesh.n, dyn.nx, dyn.nu
    seg = mesh.segment_of_node
    px, pu, ph, cover = probe_patterns(
        dyn, problem.node_batch, layout.x_center, layout.x_scale, layout.u_center, layout.u_scale, jacobian
    )
    px |= np.eye(nx, dtype=bool)  # the D diagonal lands on the node block

    # Jacobian pattern: duration (t_f) column | D off-diagonal | node x blocks (interior) | node u blocks.
    rows, cols = [np.arange(n * nx)], [np.repeat(seg, nx)]
    k, i, j = np.meshgrid(np.arange(n), np.arange(1, n - 1), np.arange(nx), indexing="ij")
    off = (k != i) & (mesh.D[k, i] != 0)  # D is block diagonal on a mesh
    rows.append((k * nx + j)[off])
    cols.append(tr.x_col(i, j)[off])
    d_vals = mesh.D[k[off], i[off]]
    x_j, x_l = np.nonzero(px)
    kk = np.arange(1, n - 1)[:, None]
    rows.append((kk * nx + x_j[None]).ravel())
    cols.append(tr.x_col(kk, x_l[None]).ravel())
    u_j, u_l = np.nonzero(pu)
    kk = np.arange(n)[:, None]
    rows.append((kk * nx + u_j[None]).ravel())
    cols.append(tr.u_col(kk, u_l[None]).ravel())

    # Hessian pattern (lower triangle, row >= col): node blocks over free (x, u), then t_f cross terms.
    ph = ph | ph.T  # of the dynamics' Hessian; the effort term's diagonal is added separately
    if effort_weight:
        ph[np.arange(nx, nx + nu), np.arange(nx, nx + nu)] = True
    a, b = np.nonzero(np.tril(ph))
    free_int = np.ones(nx + nu, bool)
    free_bnd = np.r_[np.zeros(nx, bool), np.ones(nu, bool)]
    keep_b = free_bnd[a] & free_bnd[b]
    tf_dep = np.r_[px.any(axis=0), pu.any(axis=0)]  # variables that enter f at all
    tf_int = np.nonzero(tf_dep & free_int)[0]
    tf_bnd = np.nonzero(tf_dep & free_bnd)[0]

    def col_of(k, w):
        k, w = np.asarray(k), np.asarray(w)
        return np.where(w < nx, tr.x_col(np.maximum(k, 1), np.minimum(w, nx - 1)), tr.u_col(k, w - nx))

    hr, hc = [], []
    kk = np.arange(1, n - 1)[:, None]
    ra, cb = col_of(kk, a[None]), col_of(kk, b[None])
    hr.append(np.maximum(ra, cb).ravel())
    hc.append(np.minimum(ra, cb).ravel())
    kb = np.array([0, n - 1])[:, None]
    ra, cb = col_of(kb, a[keep_b][None]), col_of(kb, b[keep_b][None])
    hr.append(np.maximum(ra, cb).ravel())
    hc.append(np.minimum(ra, cb).ravel())
    hr.append(col_of(kk, tf_int[None]).ravel())
    hc.append(np.broadcast_to(seg[kk], (n - 2, tf_int.size)).ravel())
    hr.append(col_of(kb, tf_bnd[None]).ravel())
    hc.append(np.broadcast_to(seg[kb], (2, tf_bnd.size)).ravel())
    hess_rows, hess_cols = np.concatenate(hr), np.concatenate(hc)
    merge = None
    flat = hess_rows * tr.nz + hess_cols
    if np.unique(flat).size < flat.size:  # a junction's two nodes share a state: sum their entries
        uniq, merge = np.unique(flat, return_inverse=True)
        hess_rows, hess_cols = uniq // tr.nz, uniq % tr.nz

    jac_index = {"d_rows": rows[1], "d_cols": cols[1], "d_vals": d_vals, "x_j": x_j, "x_l": x_l, "u_j": u_j, "u_l": u_l}
    hess_index = {"int_a": a, "int_b": b, "bnd_a": a[keep_b], "bnd_b": b[keep_b], "tf_int": tf_int, "tf_bnd": tf_bnd}
    return Sparsity(
        np.concatenate(rows), np.concatenate(cols), hess_rows, hess_cols, cover, jac_index, hess_index, merge
    )
