"""The NLP as a dense interior point sees it: equality rows only and every variable boxed.

The transcription's inequality rows g(z) in [lower, upper] (today the clearance rows,
:mod:`jaxocp.transcription.clearance`) become equalities with one boxed slack each,

    y = [z, s],   c(y) = [defects(z), g(z) - s] = 0,   lower <= s <= upper,

so the interior point keeps its one form (log barrier on boxes, equality multipliers). A padding row has g = 0 and
its slack in [-1, 1]; a row without an upper bound gets ``lower +`` :data:`ROW_RANGE_M`. Without inequality rows
every method returns exactly what the transcription's own does (the same operations: results bit-identical).

Dense forms, from the structured ones of :mod:`jaxocp.transcription.dense`: with G = dg/dz,

    J = [[J_d, 0], [G, -I]],   J^T J = [[J_d^T J_d + G^T G, -G^T], [-G, I]],
    W = [[W_d + sum_i lam_i g_i'', 0], [0, 0]].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from jaxocp.dynamics.base import Array
from jaxocp.transcription.dense import dense_hessian, dense_jacobian, jacobian_gram
from jaxocp.transcription.layout import Task
from jaxocp.transcription.nlp import Transcription

import jax.numpy as jnp

ROW_RANGE_M = 10.0
"""Upper bound of a clearance row's slack over its lower bound (m): no kept pair of an arm's cell is this far
apart, so the bound never binds."""


class DenseKKT(NamedTuple):
    """The parts of one Newton system at (y, lam): constraints (ncon,), their Jacobian (ncon, nz), J^T J and the
    Lagrangian Hessian with the objective's (nz, nz)."""

    c: Array
    J: Array
    JtJ: Array
    W: Array


@dataclass(frozen=True, eq=False)
class SlackNLP:
    """The transcription ``tr`` with its inequality rows as slack equalities (see the module docstring)."""

    tr: Transcription

    @property
    def rows(self):
        return self.tr.clearance

    @property
    def m(self) -> int:
        """Inequality rows (slacks)."""
        return 0 if self.rows is None else self.rows.m

    @property
    def nz(self) -> int:
        return self.tr.nz + self.m

    @property
    def ncon(self) -> int:
        return self.tr.ncon + self.m

    def split(self, y: Array) -> tuple[Array, Array | None]:
        """y -> (z, s); s is None without inequality rows."""
        if self.rows is None:
            return y, None
        return y[: self.tr.nz], y[self.tr.nz :]

    def _slack_bounds(self, task: Task) -> tuple[Array, Array]:
        d = task.clearance
        on = d.active[:, None] > 0
        return jnp.where(on, d.lower, -1.0).ravel(), jnp.where(on, d.lower + ROW_RANGE_M, 1.0).ravel()

    def z_bounds(self, task: Task) -> tuple[Array, Array]:
        lo, hi = self.tr.z_bounds(task)
        if self.rows is None:
            return lo, hi
        slo, shi = self._slack_bounds(task)
        return jnp.concatenate([lo, slo]), jnp.concatenate([hi, shi])

    def _pad(self, v: Array) -> Array:
        return v if self.rows is None else jnp.concatenate([v, jnp.zeros(self.m)])

    def objective(self, y: Array, task: Task) -> Array:
        return self.tr.objective(self.split(y)[0], task)

    def objective_grad(self, y: Array, task: Task) -> Array:
        return self._pad(self.tr.objective_grad(self.split(y)[0], task))

    def objective_hess_diag(self, task: Task) -> Array:
        return self._pad(self.tr.objective_hess_diag(task))

    def constraints(self, y: Array, task: Task) -> Array:
        z, s = self.split(y)
        c = self.tr.constraints(z, task)
        return c if s is None else jnp.concatenate([c, self.rows.traced_values(z, task) - s])

    def extend(self, z0: Array, task: Task) -> Array:
        """A start y0 from a start z0 (nz of the transcription): each slack at its row's value (the interior
        point then pushes it inside its bounds)."""
        if self.rows is None or z0.shape[-1] == self.nz:
            return z0
        return jnp.concatenate([z0, self.rows.traced_values(z0, task)])

    def extend_multipliers(self, lam0: Array) -> Array:
        """Multipliers for every row from the defects' (the inequality rows' start at 0), or all of them."""
        if self.rows is None or lam0.shape[-1] == self.ncon:
            return lam0
        return jnp.concatenate([lam0, jnp.zeros(self.m)])

    def _stacked(self, z: Array, s: Array, task: Task, c: Array, J: Array) -> tuple[Array, Array, Array]:
        """The defects' c and J with the slack rows below them, and the rows' own Jacobian G (J P, nz)."""
        rows, m = self.rows, self.m
        G = rows.traced_jacobian(z, task, self.tr.nz)
        c = jnp.concatenate([c, rows.traced_values(z, task) - s])
        return c, jnp.block([[J, jnp.zeros((J.shape[0], m))], [G, -jnp.eye(m)]]), G

    def kkt(self, y: Array, lam: Array, task: Task, hessian: str, jacobian: str = "forward") -> DenseKKT:
        """Constraints, Jacobian, J^T J and the Lagrangian Hessian (with the objective's diagonal) at (y, lam);
        ``hessian`` and ``jacobian`` as :meth:`Transcription.derivatives` takes them."""
        tr = self.tr
        z, s = self.split(y)
        d = tr.derivatives(z, lam if s is None else lam[: tr.ncon], task, hessian, jacobian)
        J = dense_jacobian(tr, d.jac)
        JtJ = jacobian_gram(tr, d.jac)
        W = dense_hessian(tr, d.hess_vals) + jnp.diag(tr.objective_hess_diag(task))
        if s is None:
            return DenseKKT(d.c, J, JtJ, W)
        nz0, m = tr.nz, self.m
        c, J, G = self._stacked(z, s, task, d.c, J)
        JtJ = jnp.block([[JtJ + G.T @ G, -G.T], [-G, jnp.eye(m)]])
        W = W + self.rows.traced_hessian(z, lam[tr.ncon :], task, nz0)
        W = jnp.block([[W, jnp.zeros((nz0, m))], [jnp.zeros((m, nz0)), jnp.zeros((m, m))]])
        return DenseKKT(c, J, JtJ, W)

    def first(self, y: Array, task: Task, jacobian: str = "forward") -> tuple[Array, Array]:
        """Constraints and their dense Jacobian at y (node Jacobians as ``jacobian`` says)."""
        tr = self.tr
        z, s = self.split(y)
        c, jac = tr.first_derivatives(z, task, jacobian)
        J = dense_jacobian(tr, jac)
        if s is None:
            return c, J
        return self._stacked(z, s, task, c, J)[:2]
