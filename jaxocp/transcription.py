"""LGL pseudospectral transcription of the minimum-time problem (paper Eqs. 15-26) as pure functions.

Decision vector z (all entries scaled to O(1)):

    z = [ t_f / tf_scale,  (X_1..X_{n-2} - x_center) / x_scale  (interior states, (n-2) x nx),
          (U_0..U_{n-1} - u_center) / u_scale ]

with x_center, x_scale the midpoints and half-widths of the state bounds (likewise for u), so every bound
interval [lower, upper] maps to z in [-1, 1] (symmetric bounds: x_center = 0, the plain division by the bound).

The boundary states X_0 = x0 and X_{n-1} = xf are fixed, so the boundary conditions are eliminated
rather than posed as constraints. Constraints: the n x nx collocation defects

    c_kj = [ (D X)_kj - (t_f / 2) f_j(X_k, U_k, load) ] / x_scale_j = 0,

and box bounds on z. Scaling follows the measured solver notes: states by their bounds, controls by their
limits, t_f by ``tf_scale`` (D annihilates constants, so the centres drop out of D X). Everything that varies
between tasks (x0, xf, load) is a traced :class:`Task`;
shapes, D and the scales are static, so sweeps over tasks never recompile.

Derivatives are exact and structured: the defect Jacobian is the constant D-part plus per-node blocks of
df/d(x, u) and a t_f column; the Lagrangian Hessian is block diagonal per node plus t_f cross terms. Blocks
come from ``vmap`` over nodes of one forward-over-reverse pass of the RHS (Hessian-vector products along
``hess_cover`` only); the sparsity pattern drops entries that are structurally zero in df/d(x, u) and in the
node Hessians (probed at random points with the node Jacobians only, see :func:`_probe_patterns`). Dense
solvers get J = A + N (A constant) and J^T J from that structure.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

from jaxocp._cache.folders import store_dir
from jaxocp._cache.keys import CODE_KEY
from jaxocp._cache.traces import register_types
from jaxocp.dynamics.base import Array, Dynamics
from jaxocp.mesh import Mesh, in_batches
from jaxocp.problem import TimeOptimalProblem

import jax
import jax.numpy as jnp
import numpy as np


class Task(NamedTuple):
    """Traced task data: start and goal states (nx,) in rad, rad/s, the payload mass (kg), the t_f bounds (2,)
    in s and the effort weight (s). Compiled solves take these as arguments, so tasks that differ only in them
    share one executable."""

    x0: Array
    xf: Array
    load_kg: Array
    tf_bounds: Array
    effort_weight: Array


class JacobianBlocks(NamedTuple):
    """The varying part of the scaled defect Jacobian: the t_f column (n nx,), the interior nodes' state blocks
    (n-2, nx, nx) (D's diagonal included) and every node's control blocks (n, nx, nu). The rest is D's
    off-diagonal part, constant."""

    tf_col: Array
    x_blocks: Array
    u_blocks: Array


class Derivatives(NamedTuple):
    """First and second derivatives of the NLP at (z, lam), from one pass over the nodes."""

    c: Array
    """Scaled defects (n nx,)."""
    jac: JacobianBlocks
    hess_vals: Array
    """Lagrangian Hessian values at (hess_rows, hess_cols)."""


register_types(Task)


def task_of(problem: TimeOptimalProblem) -> Task:
    f64 = jnp.float64
    return Task(
        jnp.asarray(problem.x0),
        jnp.asarray(problem.xf),
        jnp.asarray(problem.load_kg, f64),
        jnp.asarray(problem.tf_bounds, f64),
        jnp.asarray(problem.effort_weight, f64),
    )


def tasks_of(problems) -> Task:
    """The tasks of ``problems`` stacked along a leading axis (what a batched solve takes)."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *[task_of(p) for p in problems])


def _probe_patterns(dyn: Dynamics, n: int, x_center, x_scale, u_center, u_scale):
    """Structural nonzeros of df/dx (nx, nx), df/du (nx, nu) and of the Hessian of mu . f over w = (x, u), and
    the Hessian's cover (the directions its node executable pushes through the model).

    Probed at n random nodes with the compiled node Jacobians alone (no second-order executable is compiled
    for it: the ipm and al never use IPOPT's node Hessian): an entry of df/dw is kept if it is nonzero at any
    node, and H[a, b] if df/dw_a changes (bitwise) when w_b moves, or df/dw_b when w_a moves; a pair whose
    second derivative vanishes leaves the other's tangent computed from unchanged values. The cover is every
    variable f depends on, less the controls that f is affine in (no control's df/du column moves when a
    control moves: a control's tangent meets only linear operations, whose coefficients depend on x); for a
    rigid arm it is the states. Kept on disk beside the traced functions.
    """
    rng = np.random.default_rng(12345)
    nx, nu = dyn.nx, dyn.nu
    X = x_center + rng.uniform(-0.9, 0.9, (n, nx)) * x_scale
    U = u_center + rng.uniform(-0.9, 0.9, (n, nu)) * u_scale
    load = rng.uniform(0.5, 10.0)
    stored = pattern_file(dyn, X, U, load)
    if stored is not None and stored.is_file():
        with np.load(stored) as f:
            return f["jx"], f["ju"], f["h"], tuple(int(i) for i in f["cover"])
    X, U, load = jnp.asarray(X), jnp.asarray(U), jnp.float64(load)

    def jacobian(X, U):
        _, JX, JU = dyn.node_jacobians(X, U, load)
        return np.concatenate([np.asarray(JX), np.asarray(JU)], axis=2)  # (n, nx, nx + nu)

    J = jacobian(X, U)
    px, pu = (J[:, :, :nx] != 0).any(0), (J[:, :, nx:] != 0).any(0)
    if not dyn.exact_hessian:  # no second derivatives: dense node blocks (unused by quasi-Newton solvers)
        return px, pu, np.ones((nx + nu, nx + nu), bool), tuple(range(nx + nu))
    moves = np.zeros((nx + nu, nx + nu), bool)  # moves[a, b]: df/dw_a changed when w_b moved
    scale = np.r_[x_scale, u_scale]
    for b in range(nx + nu):
        step = 0.37 * scale[b]
        Jb = jacobian(X.at[:, b].add(step), U) if b < nx else jacobian(X, U.at[:, b - nx].add(step))
        moves[:, b] = (Jb != J).any(axis=(0, 1))
    curved = moves[nx:, nx:].any(axis=0) | moves[nx:, nx:].any(axis=1)  # controls with a second derivative
    cover = tuple(int(i) for i in np.nonzero(np.r_[px.any(0), pu.any(0) & curved])[0])
    ph = moves | moves.T
    if stored is not None:
        stored.parent.mkdir(parents=True, exist_ok=True)
        tmp = stored.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, jx=px, ju=pu, h=ph, cover=np.asarray(cover, int))
        tmp.replace(stored)
    return px, pu, ph, cover


def pattern_file(dyn: Dynamics, *probe) -> Path | None:
    """Where the probed sparsity of this model at these probe points is kept (None: not kept)."""
    folder = store_dir()
    if folder is None or dyn.cache_key is None or not dyn.exact_hessian:
        return None
    h = hashlib.sha256(f"{CODE_KEY}|{dyn.cache_key}".encode())
    for arr in probe:
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return folder / f"pattern-{h.hexdigest()[:32]}.npz"


@dataclass(frozen=True, eq=False)
class Transcription:
    """Static structure of the NLP for one problem: sizes, LGL data, scales, bounds and sparsity."""

    problem: TimeOptimalProblem
    mesh: Mesh
    x_center: np.ndarray
    x_scale: np.ndarray
    u_center: np.ndarray
    u_scale: np.ndarray
    tf_scale: float
    z_lower: np.ndarray
    z_upper: np.ndarray
    jac_rows: np.ndarray
    jac_cols: np.ndarray
    hess_rows: np.ndarray
    hess_cols: np.ndarray
    hess_cover: tuple[int, ...]
    _jac_index: dict
    _hess_index: dict
    effort_weight: float = 0.0
    hess_merge: np.ndarray | None = None
    """Where each node-block Hessian entry lands in (hess_rows, hess_cols) when entries repeat (a junction's
    two nodes share a state); None when none repeat."""

    @property
    def n(self) -> int:
        return self.mesh.n

    @property
    def segments(self) -> int:
        """LGL segments S; z starts with their durations (one segment: z[0] = t_f)."""
        return self.mesh.segments

    @property
    def n_states(self) -> int:
        return self.mesh.n_states

    @property
    def nx(self) -> int:
        return self.problem.dynamics.nx

    @property
    def nu(self) -> int:
        return self.problem.dynamics.nu

    @property
    def nz(self) -> int:
        return self.segments + (self.n_states - 2) * self.nx + self.n * self.nu

    @property
    def ncon(self) -> int:
        return self.n * self.nx

    # ---- layout ---------------------------------------------------------------------------------------------
    def x_col(self, i, l):
        """Column of scaled interior state X[i, l] (1 <= i <= n-2)."""
        return self.segments + (self.mesh.state_of_node[np.asarray(i)] - 1) * self.nx + np.asarray(l)

    def u_col(self, k, l):
        return self.segments + (self.n_states - 2) * self.nx + np.asarray(k) * self.nu + np.asarray(l)

    def unpack(self, z: Array, task: Task) -> tuple[Array, Array, Array]:
        """z -> (t_f in s, X (n, nx) in rad, rad/s, U (n, nu) in control units); NumPy in, NumPy out."""
        n, nx, nu, S, ns = self.n, self.nx, self.nu, self.segments, self.n_states
        xp = np if isinstance(z, np.ndarray) else jnp
        tf = z[0] * self.tf_scale if S == 1 else xp.sum(z[:S]) * self.tf_scale
        xi = z[S : S + (ns - 2) * nx].reshape(ns - 2, nx) * self.x_scale + self.x_center
        X = xp.concatenate([xp.asarray(task.x0)[None], xi, xp.asarray(task.xf)[None]], axis=0)
        if S > 1:
            X = X[self.mesh.state_of_node]
        U = z[S + (ns - 2) * nx :].reshape(n, nu) * self.u_scale + self.u_center
        return tf, X, U

    def durations(self, z: Array) -> Array:
        """Segment durations (S,) in s."""
        return z[: self.segments] * self.tf_scale

    def stage_durations(self, z: Array) -> Array:
        """What multiplies f/2 in each node's defect: t_f (a scalar) for one segment, else the duration (s) of
        each node's segment (n,)."""
        if self.segments == 1:
            return z[0] * self.tf_scale
        return self.durations(z)[self.mesh.segment_of_node]

    def node_times(self, z: np.ndarray) -> np.ndarray:
        """Node times (n,) in s of the point z."""
        return self.mesh.node_times(np.asarray(self.durations(np.asarray(z))))

    def pack(self, tf: float, X: np.ndarray, U: np.ndarray, durations: np.ndarray | None = None) -> np.ndarray:
        """(t_f, X (n, nx), U (n, nu)) -> z (numpy); the boundary rows of X are dropped (and a junction's second
        node). ``durations`` (S,) s default to t_f split by the mesh's fractions."""
        X = np.asarray(X, dtype=np.float64)
        U = np.asarray(U, dtype=np.float64)
        if self.segments > 1:
            X = X[self.mesh.state_nodes]
        T = tf * np.asarray(self.mesh.fractions) if durations is None else np.asarray(durations, dtype=np.float64)
        xs = (X[1:-1] - self.x_center) / self.x_scale
        return np.concatenate([T / self.tf_scale, xs.ravel(), ((U - self.u_center) / self.u_scale).ravel()])

    # ---- the model at the nodes, in batches of the problem's node batch (multi-segment meshes) --------------
    def at_nodes(self, fn, *arrays):
        """``fn(X, ..., load)`` over the nodes: at once for one segment, else in batches of
        :attr:`TimeOptimalProblem.node_batch` nodes (the last padded), so that every mesh of a refinement runs
        on the same compiled node functions."""
        batch = self.problem.node_batch
        if batch == self.n:
            return fn(*arrays)
        return in_batches(fn, arrays[:-1], arrays[-1], batch)

    def node_rhs(self, X: Array, U: Array, load_kg: Array) -> Array:
        """f at the nodes (n, nx)."""
        return self.at_nodes(self.problem.dynamics.node_rhs, X, U, load_kg)

    def node_jacobians(self, X: Array, U: Array, load_kg: Array):
        return self.at_nodes(self.problem.dynamics.node_jacobians, X, U, load_kg)

    def node_hessians(self, X: Array, U: Array, mu: Array, load_kg: Array, cover: tuple[int, ...] | None = None):
        """Gradients and Hessians of mu_k . f_k over (x_k, u_k), along ``cover`` (default: all directions; IPOPT's
        node Hessian, compiled on its first call)."""

        def fn(X, U, mu, load):
            return self.problem.dynamics.node_hessians(X, U, mu, load, cover)

        return self.at_nodes(fn, X, U, mu, load_kg)

    # ---- functions of z --------------------------------------------------------------------------------------
    def raw_defects(self, z: Array, task: Task) -> Array:
        """D X - (t_f/2) f(X, U), (n, nx), unscaled (rad, rad/s per unit of tau)."""
        _, X, U = self.unpack(z, task)
        return self._raw_defects(self.stage_durations(z), X, self.node_rhs(X, U, task.load_kg))

    def _per_node(self, T: Array, block: bool = False) -> Array:
        if self.segments == 1:
            return T
        return T[:, None, None] if block else T[:, None]

    def _raw_defects(self, T: Array, X: Array, F: Array) -> Array:
        return jnp.asarray(self.mesh.D) @ X - 0.5 * self._per_node(T) * F

    def scaled_defects(self, T: Array, X: Array, F: Array) -> Array:
        """Scaled defects (n nx,) from the stage durations T (:meth:`stage_durations`, s), the node states X and
        the node values F of f."""
        return (self._raw_defects(T, X, F) / self.x_scale).ravel()

    def constraints(self, z: Array, task: Task) -> Array:
        """Scaled defects, flattened row-major (n * nx,)."""
        return (self.raw_defects(z, task) / self.x_scale).ravel()

    # ---- objective: t_f (s) + effort_weight * mean of the squared scaled controls ---------------------------
    @cached_property
    def _u_slice(self) -> slice:
        return slice(self.segments + (self.n_states - 2) * self.nx, self.nz)

    @property
    def effort_scale(self) -> float:
        """Weight per squared scaled control: effort_weight / (n nu)."""
        return self.effort_weight / (self.n * self.nu)

    def _effort_scale(self, task: Task | None):
        return self.effort_scale if task is None else task.effort_weight / (self.n * self.nu)

    def objective(self, z: Array, task: Task | None = None) -> Array:
        """t_f in s, plus the effort weight (s) times the mean squared scaled control (0 by default): a strictly
        convex term in the controls that makes them unique where t_f leaves them free. The weight is the
        task's (traced) when ``task`` is given, else the problem's. numpy or JAX in and out."""
        zu = z[self._u_slice]
        tf = z[0] * self.tf_scale if self.segments == 1 else z[: self.segments].sum() * self.tf_scale
        return tf + self._effort_scale(task) * (zu @ zu)

    def objective_grad(self, z: Array | None = None, task: Task | None = None) -> Array:
        """Gradient of :meth:`objective` at z (numpy for numpy z or None; constant while the weight is 0)."""
        if z is None or isinstance(z, np.ndarray):
            g = np.zeros(self.nz)
            if self.effort_weight and z is not None:
                g[self._u_slice] = 2 * self.effort_scale * z[self._u_slice]
            g[: self.segments] = self.tf_scale
            return g
        g = jnp.zeros(self.nz).at[: self.segments].set(self.tf_scale)
        if task is None and not self.effort_weight:
            return g
        return g.at[self._u_slice].set(2 * self._effort_scale(task) * z[self._u_slice])

    def objective_hess_diag(self, task: Task) -> Array:
        """Diagonal of the objective's Hessian (nz,): 2 x the task's effort scale on the controls."""
        return jnp.zeros(self.nz).at[self._u_slice].set(2 * self._effort_scale(task))

    def z_bounds(self, task: Task) -> tuple[Array, Array]:
        """Bounds of z with the t_f entry from the task (traced): (lower, upper) (nz,)."""
        lo = jnp.asarray(self.z_lower).at[0].set(task.tf_bounds[0] / self.tf_scale)
        hi = jnp.asarray(self.z_upper).at[0].set(task.tf_bounds[1] / self.tf_scale)
        return lo, hi

    @cached_property
    def effort_hess_index(self) -> np.ndarray:
        """Positions in (hess_rows, hess_cols) of the control diagonal (where the effort term's Hessian lives)."""
        where = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(self.hess_rows, self.hess_cols, strict=True))}
        cols = np.arange(self._u_slice.start, self.nz)
        return np.array([where[(c, c)] for c in cols], dtype=int)

    def jacobian_blocks(self, T: Array, F: Array, JX: Array, JU: Array) -> JacobianBlocks:
        """The varying Jacobian blocks from the stage durations T (s), node values f, df/dx, df/du (raw units);
        ``tf_col`` is the column of each row's own segment duration (t_f for one segment)."""
        xs, us = self.x_scale, self.u_scale
        v_tf = (-0.5 * self.tf_scale * F / xs).ravel()
        Tb = self._per_node(T, block=True)
        jx = -0.5 * (Tb if self.segments == 1 else Tb[1:-1]) * JX[1:-1] * xs[None, None, :] / xs[None, :, None]
        jx = jx + jnp.asarray(np.diag(self.mesh.D)[1:-1])[:, None, None] * jnp.eye(self.nx)
        ju = -0.5 * Tb * JU * us[None, None, :] / xs[None, :, None]
        return JacobianBlocks(v_tf, jx, ju)

    def jacobian_from_nodes(self, T: Array, F: Array, JX: Array, JU: Array) -> Array:
        """Jacobian values at (jac_rows, jac_cols) from node values f, df/dx, df/du (raw units)."""
        return self._sparse_values(self.jacobian_blocks(T, F, JX, JU))

    def _sparse_values(self, b: JacobianBlocks) -> Array:
        idx = self._jac_index
        v_x = b.x_blocks[:, idx["x_j"], idx["x_l"]].ravel()
        v_u = b.u_blocks[:, idx["u_j"], idx["u_l"]].ravel()
        return jnp.concatenate([b.tf_col, jnp.asarray(idx["d_vals"]), v_x, v_u])

    # ---- dense forms for dense KKT solvers: J = A + N, A (D's off-diagonal part) constant -------------------
    @cached_property
    def _dense_layout(self) -> dict:
        n, nx, nu, nz = self.n, self.nx, self.nu, self.nz
        idx = self._jac_index
        A = np.zeros((self.ncon, nz))
        A[idx["d_rows"], idx["d_cols"]] = idx["d_vals"]
        i = np.arange(1, n - 1)[:, None, None]
        k = np.arange(n)[:, None, None]
        ax, bx = np.arange(nx)[None, :, None], np.arange(nx)[None, None, :]
        au, bu = np.arange(nu)[None, :, None], np.arange(nu)[None, None, :]
        xb = np.broadcast_to(self.x_col(i, bx), (n - 2, nx, nx))
        ub = np.broadcast_to(self.u_col(k, bu), (n, nx, nu))
        return {
            "A": A,
            "AtA": A.T @ A,
            "At3": A[:, 1 : 1 + (n - 2) * nx].T.reshape(-1, n, nx),  # x rows of A^T, by defect node
            "x_at": (np.broadcast_to(i * nx + ax, (n - 2, nx, nx)), xb),
            "u_at": (np.broadcast_to(k * nx + ax, (n, nx, nu)), ub),
            "xx_at": (np.broadcast_to(self.x_col(i, ax), (n - 2, nx, nx)), xb),
            "xu_at": (
                np.broadcast_to(self.x_col(i, ax), (n - 2, nx, nu)),
                np.broadcast_to(self.u_col(i, bu), (n - 2, nx, nu)),
            ),
            "uu_at": (np.broadcast_to(self.u_col(k, au), (n, nu, nu)), np.broadcast_to(self.u_col(k, bu), (n, nu, nu))),
        }

    def dense_jacobian(self, b: JacobianBlocks) -> Array:
        """The scaled defect Jacobian as a dense (n nx, nz) array."""
        lay = self._dense_layout
        J = jnp.asarray(lay["A"]).at[:, 0].set(b.tf_col)
        return J.at[lay["x_at"]].add(b.x_blocks).at[lay["u_at"]].add(b.u_blocks)

    def jacobian_gram(self, b: JacobianBlocks) -> Array:
        """J^T J (nz, nz) from the structure J = A + N: A^T A is constant and N (t_f column, node blocks) has
        disjoint row blocks per node, so this costs O(n^2 nx^2 (nx + nu)) flops instead of the dense
        O(n^3 nx^2 (nx + nu)) (at 100 R3M2 nodes ~5 instead of ~900 MFlop)."""
        lay = self._dense_layout
        n, nx, nu, nz = self.n, self.nx, self.nu, self.nz
        nxi = (n - 2) * nx
        v = b.tf_col.reshape(n, nx)
        at3 = jnp.asarray(lay["At3"])
        c0 = jnp.einsum("ckj,kj->c", at3, v)
        cx = jnp.einsum("cij,ijl->cil", at3[:, 1:-1], b.x_blocks).reshape(nxi, nxi)
        cu = jnp.einsum("ckj,kjl->ckl", at3, b.u_blocks).reshape(nxi, n * nu)
        C = jnp.zeros((nz, nz)).at[1 : 1 + nxi].set(jnp.concatenate([c0[:, None], cx, cu], axis=1))  # A^T N
        # N^T N: only products within one node's rows and with the t_f column remain
        r0 = jnp.concatenate(
            [
                jnp.sum(v * v)[None],
                jnp.einsum("ij,ijl->il", v[1:-1], b.x_blocks).ravel(),
                jnp.einsum("kj,kjl->kl", v, b.u_blocks).ravel(),
            ]
        )
        xu = jnp.einsum("ija,ijb->iab", b.x_blocks, b.u_blocks[1:-1])
        G = jnp.asarray(lay["AtA"]) + C + C.T
        G = G.at[0].add(r0).at[1:, 0].add(r0[1:])
        G = G.at[lay["xx_at"]].add(jnp.einsum("ija,ijb->iab", b.x_blocks, b.x_blocks))
        G = G.at[lay["xu_at"]].add(xu).at[lay["xu_at"][::-1]].add(xu)
        return G.at[lay["uu_at"]].add(jnp.einsum("kja,kjb->kab", b.u_blocks, b.u_blocks))

    def derivatives(self, z: Array, lam: Array, task: Task) -> Derivatives:
        """Defects, Jacobian blocks and Lagrangian Hessian values at (z, lam) in one forward-over-reverse pass
        over the nodes (see :meth:`Dynamics.node_derivatives`)."""
        _, X, U = self.unpack(z, task)
        T = self.stage_durations(z)
        mu = self.multipliers_raw(lam)
        F, JX, JU, G, H = self.problem.dynamics.node_derivatives(X, U, mu, task.load_kg, self.hess_cover)
        c = self.scaled_defects(T, X, F)
        return Derivatives(c, self.jacobian_blocks(T, F, JX, JU), self.hessian_from_nodes(T, G, H))

    def jacobian_values(self, z: Array, task: Task) -> Array:
        """Values of the constraint Jacobian at (jac_rows, jac_cols)."""
        return self._sparse_values(self.first_derivatives(z, task)[1])

    def first_derivatives(self, z: Array, task: Task) -> tuple[Array, JacobianBlocks]:
        """Scaled defects (n nx,) and the Jacobian blocks at z."""
        _, X, U = self.unpack(z, task)
        T = self.stage_durations(z)
        F, JX, JU = self.node_jacobians(X, U, task.load_kg)
        return self.scaled_defects(T, X, F), self.jacobian_blocks(T, F, JX, JU)

    def multipliers_raw(self, lam: Array) -> Array:
        """Constraint multipliers (n * nx,) -> multipliers of the raw defects (n, nx)."""
        return lam.reshape(self.n, self.nx) / self.x_scale

    def hessian_from_nodes(self, T: Array, G: Array, H: Array, obj_factor: Array | float = 1.0) -> Array:
        """Lagrangian Hessian values (lower triangle) from the stage durations T (s) and per-node gradients and
        Hessians of mu_k . f_k, plus ``obj_factor`` times the objective's (the effort term's control diagonal)."""
        s = jnp.asarray(np.concatenate([self.x_scale, self.u_scale]))
        H = -0.5 * self._per_node(T, block=True) * H * s[None, :, None] * s[None, None, :]
        G = -0.5 * self.tf_scale * G * s[None, :]
        idx = self._hess_index
        bnd = jnp.array([0, self.n - 1])
        v_int = H[1:-1][:, idx["int_a"], idx["int_b"]].ravel()
        v_bnd = H[bnd][:, idx["bnd_a"], idx["bnd_b"]].ravel()
        g_int = G[1:-1][:, idx["tf_int"]].ravel()
        g_bnd = G[bnd][:, idx["tf_bnd"]].ravel()
        vals = jnp.concatenate([v_int, v_bnd, g_int, g_bnd])
        if self.hess_merge is not None:
            vals = jnp.zeros(self.hess_rows.size).at[jnp.asarray(self.hess_merge)].add(vals)
        if self.effort_weight:
            vals = vals.at[self.effort_hess_index].add(obj_factor * 2 * self.effort_scale)
        return vals

    def hessian_values(self, z: Array, lam: Array, task: Task) -> Array:
        """Values of the Lagrangian Hessian sum_i lam_i c_i(z) (lower triangle) at (hess_rows, hess_cols)."""
        _, X, U = self.unpack(z, task)
        G, H = self.node_hessians(X, U, self.multipliers_raw(lam), task.load_kg, self.hess_cover)
        return self.hessian_from_nodes(self.stage_durations(z), G, H)

    def initial_guess(self, problem: TimeOptimalProblem | None = None) -> np.ndarray:
        """Paper Eqs. (42)-(44): states linear in the node index from x0 to xf, zero controls (the nearest
        bound where 0 is outside the control bounds), t_f guess.

        ``problem`` (default: this transcription's) may be any task of the same structure.
        """
        prob = problem or self.problem
        # one segment: linear in the node index (the paper's); a mesh: linear in time
        s = (np.linspace(0.0, 1.0, self.n) if self.segments == 1 else 0.5 * (self.mesh.tau + 1.0))[:, None]
        X = prob.x0[None] + s * (prob.xf - prob.x0)[None]
        U = np.broadcast_to(np.clip(0.0, prob.u_lower, prob.u_upper), (self.n, self.nu))
        return self.pack(prob.tf_initial, X, U)


def build(problem: TimeOptimalProblem, tf_scale: float = 0.1) -> Transcription:
    """Static NLP structure for ``problem`` (probes the RHS sparsity once; no large compile). The objective is
    t_f plus ``problem.effort_weight`` (s) times the mean squared scaled control."""
    effort_weight = problem.effort_weight
    mesh = problem.node_mesh
    dyn = problem.dynamics
    n, nx, nu, S, ns = mesh.n, dyn.nx, dyn.nu, mesh.segments, mesh.n_states
    seg = mesh.segment_of_node
    xl, xu, ul, uu = problem.x_lower, problem.x_upper, problem.u_lower, problem.u_upper
    x_center, x_scale = 0.5 * (xl + xu), 0.5 * (xu - xl)
    u_center, u_scale = 0.5 * (ul + uu), 0.5 * (uu - ul)
    px, pu, ph, cover = _probe_patterns(dyn, problem.node_batch, x_center, x_scale, u_center, u_scale)
    px |= np.eye(nx, dtype=bool)  # the D diagonal lands on the node block

    lo = np.concatenate([np.full(S, problem.tf_bounds[0]), -np.ones((ns - 2) * nx), -np.ones(n * nu)])
    hi = -lo
    hi[:S] = problem.tf_bounds[1] / tf_scale
    # one segment: z[0] = t_f within tf_bounds; a mesh: each duration within a factor SEGMENT_RANGE of its
    # guess (t_f guess x fraction), so no segment collapses to nothing (their sum is a row of IPOPT's)
    if S == 1:
        lo[0] = problem.tf_bounds[0] / tf_scale
    else:
        guess = problem.tf_initial * np.asarray(mesh.fractions)
        lo[:S] = guess / SEGMENT_RANGE / tf_scale
        hi[:S] = np.minimum(guess * SEGMENT_RANGE, problem.tf_bounds[1]) / tf_scale

    # Jacobian pattern: duration (t_f) column | D off-diagonal | node x blocks (interior) | node u blocks.
    tr = Transcription(
        problem, mesh, x_center, x_scale, u_center, u_scale, tf_scale, lo, hi, None, None, None, None, (), {}, {}
    )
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
    return Transcription(
        problem,
        mesh,
        x_center,
        x_scale,
        u_center,
        u_scale,
        tf_scale,
        lo,
        hi,
        np.concatenate(rows),
        np.concatenate(cols),
        hess_rows,
        hess_cols,
        cover,
        jac_index,
        hess_index,
        float(effort_weight),
        merge,
    )


SEGMENT_RANGE = 4.0
"""On a mesh each segment's duration stays within [guess / SEGMENT_RANGE, guess x SEGMENT_RANGE] (s), the guess
being the t_f guess times the segment's fraction: measured on Table 1, unbounded durations let segments
collapse (t_f 0.522 s instead of 0.4953 s after a refinement round)."""
