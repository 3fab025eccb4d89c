"""Clearance rows: every kept geom pair at least its margin apart (m) along the exported trajectory.

The rows sit on the trajectory a controller receives (:mod:`jaxocp.trajectory`): between nodes k and k+1 of one
segment, q(s) is the cubic Hermite interpolant of the node positions with the node velocities as slopes,

    q(s) = H00(s) q_k + H01(s) q_k+1 + h (H10(s) qd_k + H11(s) qd_k+1),   h = t_k+1 - t_k = T tau_diff / 2,

so a sample's row depends on 4 nq + 1 local values (the two nodes' positions and velocities and the stage
duration T) that are affine in z. Samples sit at the nodes and at :data:`SAMPLES_PER_INTERVAL` points inside every
node interval, plus the points the dense check adds where the motion dipped below a margin between samples
(:func:`jaxocp.collision.rounds` adds them, round by round). Rows are

    d_p(q(s_j)) >= margin_p + SLACK_M     for every sample j and kept pair p,

padded to a multiple of :data:`SAMPLE_BUCKET` samples with rows that bound nothing, so the jitted functions keep
their shapes while samples are added. Jacobian and Hessian are those of the local values, mapped to z (the
Hessian's pattern: each interval's local block, fixed for a problem).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

from jaxocp._cache.traces import register_types
from jaxocp.collision.distance import pair_distance_fn
from jaxocp.lgl import LGL
from jaxocp.transcription.layout import Layout, Task

import jax
import jax.numpy as jnp
import numpy as np

SAMPLES_PER_INTERVAL = 3
"""Clearance samples inside every node interval, besides the nodes."""
SAMPLE_BUCKET = 32
SLACK_M = 2e-6
"""The rows ask for this much (m) over the margin, so the dense check's samples between the rows' samples hold
the margin to its tolerance (1e-6 m)."""
INACTIVE = -1e20
"""Lower bound of a padding row (IPOPT reads <= -1e19 as no bound)."""

Array = jax.Array


class ClearanceData(NamedTuple):
    """The samples of the clearance rows as arrays, for a solver that traces the rows (the ipm takes them in its
    :class:`~jaxocp.transcription.layout.Task`, so rounds that add samples within one bucket, and batch members
    with samples of their own, share one executable). J samples (padding included), P kept pairs, L = 4 nq + 1
    local values."""

    s: Array
    """(J,) position of each sample in its node interval, in [0, 1]."""
    a: Array
    """(J,) first node of the sample's interval."""
    b: Array
    """(J,) second node."""
    seg: Array
    """(J,) segment of the interval."""
    h_factor: Array
    """(J,) dtau / 2 of the interval: its duration h = T h_factor (s)."""
    cols: Array
    """(J, L) column in z of each local value, -1 where it is fixed (a boundary state)."""
    scales: Array
    """(J, L) d(local value) / d(z column)."""
    active: Array
    """(J,) 1 for a sample, 0 for padding."""
    lower: Array
    """(J, P) margin + :data:`SLACK_M` (m) of every row (the margin where padding)."""


register_types(ClearanceData)


def hermite_basis(s):
    """H00, H01, H10, H11 of the cubic Hermite interpolant at s in [0, 1]."""
    s2, s3 = s * s, s * s * s
    return 2 * s3 - 3 * s2 + 1, -2 * s3 + 3 * s2, s3 - 2 * s2 + s, s3 - s2


@functools.lru_cache(maxsize=32)
def _local_functions(scene, pairs: tuple[int, ...], nq: int):
    """Jitted (values, Jacobians, Hessians) of the kept pairs' distances over samples of local values.

    The derivatives go through q only (nq directions, not the 4 nq + 1 local values): with q(v) from the Hermite
    basis, dq/dv = [H00 I, H01 I, h H10 I, h H11 I, H10 qd_k + H11 qd_k+1], and the only second derivatives of q(v)
    are d2q / dh dqd_k = H10 I and d2q / dh dqd_k+1 = H11 I.
    """
    with jax.ensure_compile_time_eval():  # constants, also when first called inside a trace (the ipm's)
        dist = pair_distance_fn(scene, pairs)
        eye = jnp.eye(nq)

    def q_and_dq(v, s):
        qa, qb, va, vb, h = v[:nq], v[nq : 2 * nq], v[2 * nq : 3 * nq], v[3 * nq : 4 * nq], v[4 * nq]
        h00, h01, h10, h11 = hermite_basis(s)
        q = h00 * qa + h01 * qb + h * (h10 * va + h11 * vb)
        dq = jnp.concatenate([h00 * eye, h01 * eye, h * h10 * eye, h * h11 * eye, (h10 * va + h11 * vb)[:, None]], 1)
        return q, dq, h10, h11

    def at(v, s):
        return dist(q_and_dq(v, s)[0])

    def jac(v, s):
        q, dq, _, _ = q_and_dq(v, s)
        closest = dist.closest(q)
        return jax.jacfwd(lambda x: dist.at(x, closest))(q) @ dq  # (P, 4 nq + 1)

    def hess(v, s, lam):
        q, dq, h10, h11 = q_and_dq(v, s)

        def weighted(x):  # s* following x: the exact Hessian (see jaxocp.collision.distance)
            return lam @ dist.at(x, dist.refined(x))

        grad = jax.grad(weighted)
        gq, hq = grad(q), jax.jacfwd(grad)(q)
        cross = jnp.zeros((4 * nq + 1, 4 * nq + 1))
        cross = cross.at[4 * nq, 2 * nq : 3 * nq].set(h10 * gq).at[4 * nq, 3 * nq : 4 * nq].set(h11 * gq)
        return dq.T @ hq @ dq + cross + cross.T

    return (
        jax.jit(jax.vmap(at)),
        jax.jit(jax.vmap(jac)),
        jax.jit(jax.vmap(hess)),
    )


def node_intervals(tr: Layout) -> np.ndarray:
    """(first node, second node, local tau difference, segment) of every node interval inside a segment."""
    out = []
    for seg, (sl, p) in enumerate(zip(tr.mesh.slices(), tr.mesh.points, strict=True)):
        tau = LGL.create(p).tau
        for i in range(p - 1):
            out.append((sl.start + i, sl.start + i + 1, tau[i + 1] - tau[i], seg))
    return np.array(out, dtype=np.float64)


def base_samples(tr: Layout) -> list[tuple[int, float]]:
    """(interval, s) of the standard samples: each interval's start and :data:`SAMPLES_PER_INTERVAL` points inside
    (the start node, fixed, has none)."""
    count = len(node_intervals(tr))
    s = np.arange(SAMPLES_PER_INTERVAL + 1) / (SAMPLES_PER_INTERVAL + 1)
    return [(k, float(v)) for k in range(count) for v in s if (k, v) != (0, 0.0)]


@dataclass(frozen=True, eq=False)
class ClearanceRows:
    """The clearance rows of one transcription (see the module docstring): ``values``, ``jacobian_values`` and
    ``hessian_values`` in NumPy, within [lower, upper], on the patterns (jac_rows, jac_cols), (hess_rows,
    hess_cols)."""

    tr: Layout
    scene: object
    pairs: tuple[int, ...]
    margins: np.ndarray
    samples: np.ndarray
    """(J, 2): interval index and s of every sample, padding included."""
    active: np.ndarray
    a: np.ndarray
    b: np.ndarray
    h_factor: np.ndarray
    """dtau / 2 of each sample's interval: h = T h_factor."""
    seg: np.ndarray
    cols: np.ndarray
    scales: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    jac_mask: np.ndarray
    jac_rows: np.ndarray
    jac_cols: np.ndarray
    hess_rows: np.ndarray
    hess_cols: np.ndarray
    hess_map: np.ndarray

    @property
    def m(self) -> int:
        return self.lower.size

    @property
    def P(self) -> int:
        return len(self.pairs)

    def local_values(self, z: np.ndarray, task: Task) -> np.ndarray:
        """(J, 4 nq + 1): each sample's node positions, velocities and interval duration h (s)."""
        tr = self.tr
        nq = tr.problem.dynamics.nq
        _, X, _ = tr.unpack(np.asarray(z, dtype=np.float64), task)
        X = np.asarray(X)
        T = np.asarray(tr.durations(np.asarray(z)))[self.seg]
        return np.concatenate(
            [X[self.a, :nq], X[self.b, :nq], X[self.a, nq:], X[self.b, nq:], (T * self.h_factor)[:, None]], axis=1
        )

    def _fns(self):
        return _local_functions(self.scene, self.pairs, self.tr.problem.dynamics.nq)

    def distances(self, z: np.ndarray, task: Task) -> np.ndarray:
        """Distances (J, P) in m of the kept pairs at the samples."""
        return np.asarray(self._fns()[0](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.samples[:, 1])))

    def values(self, z: np.ndarray, task: Task) -> np.ndarray:
        return self.distances(z, task).ravel()

    def jacobian_values(self, z: np.ndarray, task: Task) -> np.ndarray:
        J = np.asarray(self._fns()[1](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.samples[:, 1])))
        return (J * self.scales[:, None, :])[self.jac_mask]

    # ---- the same rows traced, as dense arrays (the ipm), from the samples in ClearanceData ------------------
    @property
    def signature(self) -> tuple:
        """What the traced rows' executables depend on besides the sample data: the kept pairs (by name), the
        stand-in capsules and the number of samples."""
        col = self.tr.problem.collision
        stand = sorted((k, tuple(v)) for k, v in col.settings()["stand_ins"].items())
        return ("clearance", tuple(self.scene.pairs[i].name for i in self.pairs), tuple(stand), len(self.samples))

    def data(self) -> ClearanceData:
        """This transcription's samples as :class:`ClearanceData` (the task field a traced solve takes)."""
        f64 = jnp.float64
        return ClearanceData(
            jnp.asarray(self.samples[:, 1], f64),
            jnp.asarray(self.a),
            jnp.asarray(self.b),
            jnp.asarray(self.seg),
            jnp.asarray(self.h_factor, f64),
            jnp.asarray(self.cols),
            jnp.asarray(self.scales, f64),
            jnp.asarray(self.active, f64),
            jnp.asarray(np.where(self.active[:, None], self.lower.reshape(-1, self.P), self.margins[None]), f64),
        )

    def traced_local_values(self, z: Array, task: Task) -> Array:
        """:meth:`local_values` in JAX, from ``task.clearance``."""
        d, nq = task.clearance, self.tr.problem.dynamics.nq
        _, X, _ = self.tr.unpack(z, task)
        h = self.tr.durations(z)[d.seg] * d.h_factor
        return jnp.concatenate([X[d.a, :nq], X[d.b, :nq], X[d.a, nq:], X[d.b, nq:], h[:, None]], axis=1)

    def traced_values(self, z: Array, task: Task) -> Array:
        """Distances (J P,) in m of the kept pairs at the samples (0 on padding rows)."""
        d = task.clearance
        return (self._fns()[0](self.traced_local_values(z, task), d.s) * d.active[:, None]).ravel()

    def traced_jacobian(self, z: Array, task: Task, nz: int) -> Array:
        """The rows' Jacobian as a dense (J P, nz) array."""
        d = task.clearance
        J = self._fns()[1](self.traced_local_values(z, task), d.s)  # (J, P, L)
        mask = (d.cols >= 0) * d.active[:, None]
        vals = J * (d.scales * mask)[:, None, :]
        rows = jnp.arange(J.shape[0] * J.shape[1]).reshape(J.shape[0], J.shape[1], 1)
        cols = jnp.where(d.cols >= 0, d.cols, 0)[:, None, :]
        return jnp.zeros((rows.size, nz)).at[rows, cols].add(vals)

    def traced_hessian(self, z: Array, lam: Array, task: Task, nz: int) -> Array:
        """sum_i lam_i times the Hessian of row i, as a dense symmetric (nz, nz) array (lam (J P,))."""
        d = task.clearance
        lam = lam.reshape(-1, self.P) * d.active[:, None]
        H = self._fns()[2](self.traced_local_values(z, task), d.s, lam)  # (J, L, L)
        w = d.scales * (d.cols >= 0)
        cols = jnp.where(d.cols >= 0, d.cols, 0)
        return jnp.zeros((nz, nz)).at[cols[:, :, None], cols[:, None, :]].add(H * w[:, :, None] * w[:, None, :])

    def hessian_values(self, z: np.ndarray, lam: np.ndarray, task: Task) -> np.ndarray:
        lam = np.asarray(lam, dtype=np.float64).reshape(-1, self.P) * self.active[:, None]
        H = np.asarray(
            self._fns()[2](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.samples[:, 1]), jnp.asarray(lam))
        )
        H = H * self.scales[:, :, None] * self.scales[:, None, :]
        keep = self.hess_map >= 0
        return np.bincount(self.hess_map[keep], weights=H[keep], minlength=self.hess_rows.size)


def build_clearance_rows(tr: Layout, extra=(), samples_at_least: int = 0) -> ClearanceRows | None:
    """The clearance rows of ``tr``'s problem (its kept pairs at the standard samples and the ``extra`` (interval,
    s) samples, padded to a multiple of :data:`SAMPLE_BUCKET` and to at least ``samples_at_least``, as batch
    members that share one executable need), or None when the problem keeps no pair."""
    col = getattr(tr.problem, "collision", None)
    if col is None or not col.kept:
        return None
    nq = tr.problem.dynamics.nq
    pairs = tuple(col.kept)
    margins = np.array([col.margin_of(col.scene.pairs[i]) for i in pairs])
    intervals = node_intervals(tr)
    samples = sorted(set(base_samples(tr)) | {(int(k), float(s)) for k, s in (*col.extra, *extra)})
    count = len(samples)
    total = -(-max(count, samples_at_least) // SAMPLE_BUCKET) * SAMPLE_BUCKET
    samples = np.array(samples + [samples[-1]] * (total - count), dtype=np.float64)
    active = np.arange(total) < count
    k = samples[:, 0].astype(int)
    a, b = intervals[k, 0].astype(int), intervals[k, 1].astype(int)
    seg = intervals[k, 3].astype(int)
    h_factor = 0.5 * intervals[k, 2]
    fixed_state = {0, tr.n_states - 1}
    L = 4 * nq + 1
    cols = np.full((total, L), -1, dtype=int)
    scales = np.zeros((total, L))
    state = tr.mesh.state_of_node
    for j in range(total):
        for slot, (node, offset) in enumerate(((a[j], 0), (b[j], 0), (a[j], nq), (b[j], nq))):
            if int(state[node]) in fixed_state:
                continue
            ls = np.arange(nq) + offset
            cols[j, slot * nq : (slot + 1) * nq] = tr.x_col(node, ls)
            scales[j, slot * nq : (slot + 1) * nq] = tr.x_scale[ls]
        cols[j, -1] = 0 if tr.segments == 1 else seg[j]
        scales[j, -1] = tr.tf_scale * h_factor[j]
    P = len(pairs)
    lower = np.where(active[:, None], margins[None] + SLACK_M, INACTIVE).ravel()
    upper = np.full(total * P, np.inf)
    jac_mask = np.broadcast_to((cols >= 0)[:, None, :], (total, P, L)).copy()
    rows = np.broadcast_to(np.arange(total * P).reshape(total, P, 1), (total, P, L))
    jac_rows, jac_cols = rows[jac_mask], np.broadcast_to(cols[:, None, :], (total, P, L))[jac_mask]
    # Hessian: the lower triangle (row >= col in z) of every interval's local block, in one shared pattern
    where: dict[tuple[int, int], int] = {}
    hess_map = np.full((total, L, L), -1, dtype=int)
    for j in range(total):
        for i1 in range(L):
            c1 = cols[j, i1]
            if c1 < 0:
                continue
            for i2 in range(L):
                c2 = cols[j, i2]
                if c2 < 0 or c2 > c1:
                    continue
                hess_map[j, i1, i2] = where.setdefault((int(c1), int(c2)), len(where))
    entries = np.array(list(where), dtype=int).reshape(-1, 2)
    return ClearanceRows(
        tr,
        col.scene,
        pairs,
        margins,
        samples,
        active,
        a,
        b,
        h_factor,
        seg,
        cols,
        scales,
        lower,
        upper,
        jac_mask,
        jac_rows.astype(int),
        jac_cols.astype(int),
        entries[:, 0],
        entries[:, 1],
        hess_map,
    )
