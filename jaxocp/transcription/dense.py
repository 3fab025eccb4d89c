"""Dense forms of the defect Jacobian and the Lagrangian Hessian for dense KKT solvers (the JAX interior point):
J = A + N with A, D's off-diagonal part, constant, and N the t_f column and the node blocks; J^T J from that
structure; the Hessian scattered from its lower triangle; J as a linear operator (products without the dense
matrix)."""

from __future__ import annotations

import weakref

from jaxocp.dynamics.base import Array
from jaxocp.transcription.nlp import JacobianBlocks, Transcription

import jax
import jax.numpy as jnp
import numpy as np

_LAYOUTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _layout(tr: Transcription) -> dict:
    """The constant parts and scatter indices of ``tr``'s dense forms (built once per transcription)."""
    lay = _LAYOUTS.get(tr)
    if lay is None:
        lay = _LAYOUTS[tr] = _build(tr)
    return lay


def _build(tr: Transcription) -> dict:
    n, nx, nu, nz = tr.n, tr.nx, tr.nu, tr.nz
    idx = tr.sparsity.jac_index
    A = np.zeros((tr.ncon, nz))
    A[idx["d_rows"], idx["d_cols"]] = idx["d_vals"]
    i = np.arange(1, n - 1)[:, None, None]
    k = np.arange(n)[:, None, None]
    ax, bx = np.arange(nx)[None, :, None], np.arange(nx)[None, None, :]
    au, bu = np.arange(nu)[None, :, None], np.arange(nu)[None, None, :]
    xb = np.broadcast_to(tr.x_col(i, bx), (n - 2, nx, nx))
    ub = np.broadcast_to(tr.u_col(k, bu), (n, nx, nu))
    at3 = A[:, 1 : 1 + (n - 2) * nx].T.reshape(-1, n, nx)  # x rows of A^T, by defect node
    x_cols = tr.x_col(np.arange(1, n - 1)[:, None], np.arange(nx)[None])
    u_cols = tr.u_col(np.arange(n)[:, None], np.arange(nu)[None])
    return {
        "A": A,
        # the operator's reshapes need the t_f column first, then the interior states and the controls in order
        "contiguous": tr.segments == 1
        and np.array_equal(x_cols.ravel(), 1 + np.arange((n - 2) * nx))
        and np.array_equal(u_cols.ravel(), 1 + (n - 2) * nx + np.arange(n * nu))
        and nz == 1 + (n - 2) * nx + n * nu
        and not np.any(A[:, 0])
        and not np.any(A[:, 1 + (n - 2) * nx :]),
        "AtA": A.T @ A,
        "At3": at3,
        "At_same": _same_state_part(at3, n, nx),
        "x_at": (np.broadcast_to(i * nx + ax, (n - 2, nx, nx)), xb),
        "u_at": (np.broadcast_to(k * nx + ax, (n, nx, nu)), ub),
        "xx_at": (np.broadcast_to(tr.x_col(i, ax), (n - 2, nx, nx)), xb),
        "xu_at": (
            np.broadcast_to(tr.x_col(i, ax), (n - 2, nx, nu)),
            np.broadcast_to(tr.u_col(i, bu), (n - 2, nx, nu)),
        ),
        "uu_at": (np.broadcast_to(tr.u_col(k, au), (n, nu, nu)), np.broadcast_to(tr.u_col(k, bu), (n, nu, nu))),
    }


def _same_state_part(at3: np.ndarray, n: int, nx: int) -> np.ndarray | None:
    """A^T's x rows as (n - 2, nx, n) values [a, j, k] = A[(k, j), x(a, j)] where A couples each state only
    with itself (the differentiation matrix acts per state): then A^T N needs products, not contractions. None
    if A has any entry between different states."""
    at4 = at3.reshape(n - 2, nx, n, nx)
    same = np.einsum("ajkj->ajk", at4)
    cross = at4.copy()
    cross[:, np.arange(nx), :, np.arange(nx)] = 0.0
    return same.copy() if not np.any(cross) else None


def dense_jacobian(tr: Transcription, b: JacobianBlocks) -> Array:
    """The scaled defect Jacobian as a dense (n nx, nz) array."""
    lay = _layout(tr)
    J = jnp.asarray(lay["A"]).at[:, 0].set(b.tf_col)
    return J.at[lay["x_at"]].add(b.x_blocks).at[lay["u_at"]].add(b.u_blocks)


def jacobian_gram(tr: Transcription, b: JacobianBlocks) -> Array:
    """J^T J (nz, nz) from the structure J = A + N: A^T A is constant and N (t_f column, node blocks) has
    disjoint row blocks per node, so this costs O(n^2 nx^2 (nx + nu)) flops instead of the dense
    O(n^3 nx^2 (nx + nu)) (at 100 R3M2 nodes ~5 instead of ~900 MFlop)."""
    lay = _layout(tr)
    n, nx, nu, nz = tr.n, tr.nx, tr.nu, tr.nz
    nxi = (n - 2) * nx
    v = b.tf_col.reshape(n, nx)
    at3 = jnp.asarray(lay["At3"])
    c0 = jnp.einsum("ckj,kj->c", at3, v)
    same = lay["At_same"]
    if same is None:
        cx = jnp.einsum("cij,ijl->cil", at3[:, 1:-1], b.x_blocks).reshape(nxi, nxi)
        cu = jnp.einsum("ckj,kjl->ckl", at3, b.u_blocks).reshape(nxi, n * nu)
    else:  # the same values: each contraction over j has one nonzero term (exact as a product)
        same = jnp.asarray(same)[..., None]
        cx = (same[:, :, 1:-1] * jnp.swapaxes(b.x_blocks, 0, 1)[None]).reshape(nxi, nxi)
        cu = (same * jnp.swapaxes(b.u_blocks, 0, 1)[None]).reshape(nxi, n * nu)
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


def dense_hessian(tr: Transcription, vals: Array) -> Array:
    """The symmetric Lagrangian Hessian (nz, nz) from its lower-triangle values at (hess_rows, hess_cols)."""
    low = jnp.zeros((tr.nz, tr.nz)).at[tr.sparsity.hess_rows, tr.sparsity.hess_cols].add(vals)
    return low + low.T - jnp.diag(jnp.diag(low))


@jax.tree_util.register_pytree_node_class
class DefectJacobian:
    """The scaled defect Jacobian J = A + N as a linear operator: ``J @ v`` (nz,) -> (n nx,) and ``J.T @ w``
    (n nx,) -> (nz,), equal to the products with :func:`dense_jacobian`'s matrix without forming it. A acts per
    state where it couples each state only with itself (the differentiation matrix), else through its x columns;
    N through its t_f column and node blocks. Only for one-segment layouts (``_layout(tr)["contiguous"]``)."""

    def __init__(self, tr: Transcription, blocks: JacobianBlocks):
        self.tr, self.blocks = tr, blocks

    def tree_flatten(self):
        return (self.blocks,), self.tr

    @classmethod
    def tree_unflatten(cls, tr, children):
        return cls(tr, *children)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.tr.ncon, self.tr.nz)

    @property
    def T(self) -> TransposedJacobian:  # noqa: N802 (the matrix's name)
        return TransposedJacobian(self)

    def todense(self) -> Array:
        """The matrix (for checks)."""
        return dense_jacobian(self.tr, self.blocks)

    def __matmul__(self, v: Array) -> Array:
        tr, b = self.tr, self.blocks
        lay = _layout(tr)
        n, nx, nu = tr.n, tr.nx, tr.nu
        nxi = (n - 2) * nx
        vx, vu = v[1 : 1 + nxi].reshape(n - 2, nx), v[1 + nxi :].reshape(n, nu)
        same = lay["At_same"]
        if same is None:
            out = jnp.einsum("ckj,c->kj", jnp.asarray(lay["At3"]), v[1 : 1 + nxi])
        else:
            out = jnp.einsum("ajk,aj->kj", jnp.asarray(same), vx)
        out = out + jnp.einsum("kjl,kl->kj", b.u_blocks, vu)
        out = out.at[1:-1].add(jnp.einsum("ijl,il->ij", b.x_blocks, vx))
        return out.reshape(-1) + b.tf_col * v[0]

    def rmatvec(self, w: Array) -> Array:
        """J^T w."""
        tr, b = self.tr, self.blocks
        lay = _layout(tr)
        n, nx = tr.n, tr.nx
        w2 = w.reshape(n, nx)
        same = lay["At_same"]
        if same is None:
            ax = jnp.einsum("ckj,kj->c", jnp.asarray(lay["At3"]), w2).reshape(n - 2, nx)
        else:
            ax = jnp.einsum("ajk,kj->aj", jnp.asarray(same), w2)
        ax = ax + jnp.einsum("ijl,ij->il", b.x_blocks, w2[1:-1])
        au = jnp.einsum("kjl,kj->kl", b.u_blocks, w2)
        return jnp.concatenate([jnp.dot(b.tf_col, w)[None], ax.reshape(-1), au.reshape(-1)])


class TransposedJacobian:
    """``J.T`` of a Jacobian operator (one with ``rmatvec``): only its product."""

    def __init__(self, op):
        self.op = op

    def __matmul__(self, w: Array) -> Array:
        return self.op.rmatvec(w)


def defect_jacobian(tr: Transcription, b: JacobianBlocks) -> DefectJacobian | Array:
    """J as a :class:`DefectJacobian` where the layout allows it, else :func:`dense_jacobian`'s matrix."""
    return DefectJacobian(tr, b) if _layout(tr)["contiguous"] else dense_jacobian(tr, b)
