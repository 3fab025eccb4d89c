"""Clearance rows: every kept geom pair at least its margin apart (m) along the exported trajectory.

The rows sit on the trajectory a controller receives (:mod:`jaxocp.trajectory`): between nodes k and k+1 of one
segment, q(s) is the cubic Hermite interpolant of the node positions with the node velocities as slopes,

    q(s) = H00(s) q_k + H01(s) q_k+1 + h (H10(s) qd_k + H11(s) qd_k+1),   h = t_k+1 - t_k = T tau_diff / 2,

so a sample's row depends on 4 nq + 1 local values (the two nodes' positions and velocities and the stage
duration T) that are affine in z. On a multi-segment mesh, and for jerk- or rate-limited plans, the export is
each segment's LGL polynomial (:func:`jaxocp.trajectory.default_interp`), q(tau) = sum_i w_i(tau) q_i over the
segment's p nodes, and a sample's row depends on those p nq positions, linearly (a mesh's export clamps the
polynomial to the bounds, which moves it only where it leaves them). Samples sit at the nodes and at
:data:`SAMPLES_PER_INTERVAL` points inside every node interval, plus the points the dense check adds where the
motion dipped below a margin between samples (:func:`jaxocp.collision.rounds` adds them, round by round). Rows are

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
from jaxocp.lgl import LGL, interpolation_matrix
from jaxocp.trajectory import default_interp
from jaxocp.transcription.layout import Layout, Task

import jax
import jax.numpy as jnp
import numpy as np

SAMPLES_PER_INTERVAL = 3
"""Clearance samples inside every node interval, besides the nodes (on a mesh's polynomials too: with 5 the
3-joint cell on 3 segments of 6 points did not clear in 8 rounds, with 3 it cleared in the 8th)."""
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

    nodes: Array
    """(J, K) the nodes whose values a sample's row reads: its interval's two (Hermite), its segment's (padded by
    repeating the last, with weight 0, to the largest segment) on a mesh."""
    basis: Array
    """(J, B) the sample's position in its interval, s in [0, 1] (Hermite, B = 1), or its Lagrange weights over
    ``nodes`` (a mesh)."""
    seg: Array
    """(J,) segment of the interval."""
    h_factor: Array
    """(J,) dtau / 2 of the interval: its duration h = T h_factor (s)."""
    cols: Array
    """(J, L) column in z of each local value, -1 where it is fixed (a boundary state) or padding."""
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
def _local_functions(scene, pairs: tuple[int, ...], nq: int, width: int = 0):
    """Jitted (values, Jacobians, Hessians) of the kept pairs' distances over samples of local values v and their
    basis b (see :class:`ClearanceData`): Hermite (``width`` 0) or a segment's polynomial of ``width`` nodes.

    The derivatives go through q only (nq directions, not the local values): with q(v) from the Hermite basis,
    dq/dv = [H00 I, H01 I, h H10 I, h H11 I, H10 qd_k + H11 qd_k+1], and the only second derivatives of q(v) are
    d2q / dh dqd_k = H10 I and d2q / dh dqd_k+1 = H11 I; on a polynomial dq/dv = [w_1 I, ..., w_p I] and q(v) is
    linear.
    """
    with jax.ensure_compile_time_eval():  # constants, also when first called inside a trace (the ipm's)
        dist = pair_distance_fn(scene, pairs)
        eye = jnp.eye(nq)
    L = 4 * nq + 1 if width == 0 else width * nq

    def q_and_dq(v, b):
        if width:
            return b @ v.reshape(width, nq), jnp.concatenate([w * eye for w in b], 1), None
        s = b[0]
        qa, qb, va, vb, h = v[:nq], v[nq : 2 * nq], v[2 * nq : 3 * nq], v[3 * nq : 4 * nq], v[4 * nq]
        h00, h01, h10, h11 = hermite_basis(s)
        q = h00 * qa + h01 * qb + h * (h10 * va + h11 * vb)
        dq = jnp.concatenate([h00 * eye, h01 * eye, h * h10 * eye, h * h11 * eye, (h10 * va + h11 * vb)[:, None]], 1)
        return q, dq, (h10, h11)

    def at(v, b):
        return dist(q_and_dq(v, b)[0])

    def jac(v, b):
        q, dq, _ = q_and_dq(v, b)
        closest = dist.closest(q)
        return jax.jacfwd(lambda x: dist.at(x, closest))(q) @ dq  # (P, L)

    def hess(v, b, lam):
        q, dq, hermite = q_and_dq(v, b)

        def weighted(x):  # s* following x: the exact Hessian (see jaxocp.collision.distance)
            return lam @ dist.at(x, dist.refined(x))

        grad = jax.grad(weighted)
        gq, hq = grad(q), jax.jacfwd(grad)(q)
        if hermite is None:
            return dq.T @ hq @ dq
        h10, h11 = hermite
        cross = jnp.zeros((L, L))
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


def _gather(rows, xp, X, durations, nodes, seg, h_factor=None):
    """The samples' local values (J, L) from the node states X (n, nx) and the segment durations (s), in NumPy
    or JAX (``xp``): Hermite [q_a, q_b, qd_a, qd_b, h], or a segment's node positions."""
    nq = rows.tr.problem.dynamics.nq
    if rows.width:
        return X[nodes, :nq].reshape(nodes.shape[0], -1)
    h = durations[seg] * (rows.h_factor if h_factor is None else h_factor)
    a, b = nodes[:, 0], nodes[:, 1]
    return xp.concatenate([X[a, :nq], X[b, :nq], X[a, nq:], X[b, nq:], h[:, None]], axis=1)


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
    nodes: np.ndarray
    """(J, K) the nodes each sample's row reads (see :class:`ClearanceData`)."""
    basis: np.ndarray
    """(J, B) each sample's s (Hermite) or Lagrange weights (a mesh's polynomial)."""
    width: int
    """0 for Hermite rows, else the nodes of the largest segment (polynomial rows)."""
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
        """(J, L): each sample's node positions, velocities and interval duration h (s) (Hermite), or its segment's
        node positions (a mesh's polynomial)."""
        tr = self.tr
        _, X, _ = tr.unpack(np.asarray(z, dtype=np.float64), task)
        return _gather(self, np, np.asarray(X), np.asarray(tr.durations(np.asarray(z))), self.nodes, self.seg)

    def _fns(self):
        return _local_functions(self.scene, self.pairs, self.tr.problem.dynamics.nq, self.width)

    def distances(self, z: np.ndarray, task: Task) -> np.ndarray:
        """Distances (J, P) in m of the kept pairs at the samples."""
        return np.asarray(self._fns()[0](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.basis)))

    def values(self, z: np.ndarray, task: Task) -> np.ndarray:
        return self.distances(z, task).ravel()

    def jacobian_values(self, z: np.ndarray, task: Task) -> np.ndarray:
        J = np.asarray(self._fns()[1](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.basis)))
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
            jnp.asarray(self.nodes),
            jnp.asarray(self.basis, f64),
            jnp.asarray(self.seg),
            jnp.asarray(self.h_factor, f64),
            jnp.asarray(self.cols),
            jnp.asarray(self.scales, f64),
            jnp.asarray(self.active, f64),
            jnp.asarray(np.where(self.active[:, None], self.lower.reshape(-1, self.P), self.margins[None]), f64),
        )

    def traced_local_values(self, z: Array, task: Task) -> Array:
        """:meth:`local_values` in JAX, from ``task.clearance``."""
        d = task.clearance
        _, X, _ = self.tr.unpack(z, task)
        return _gather(self, jnp, X, self.tr.durations(z), d.nodes, d.seg, d.h_factor)

    def traced_values(self, z: Array, task: Task) -> Array:
        """Distances (J P,) in m of the kept pairs at the samples (0 on padding rows)."""
        d = task.clearance
        return (self._fns()[0](self.traced_local_values(z, task), d.basis) * d.active[:, None]).ravel()

    def traced_jacobian(self, z: Array, task: Task, nz: int) -> Array:
        """The rows' Jacobian as a dense (J P, nz) array."""
        d = task.clearance
        J = self._fns()[1](self.traced_local_values(z, task), d.basis)  # (J, P, L)
        mask = (d.cols >= 0) * d.active[:, None]
        vals = J * (d.scales * mask)[:, None, :]
        rows = jnp.arange(J.shape[0] * J.shape[1]).reshape(J.shape[0], J.shape[1], 1)
        cols = jnp.where(d.cols >= 0, d.cols, 0)[:, None, :]
        return jnp.zeros((rows.size, nz)).at[rows, cols].add(vals)

    def traced_hessian(self, z: Array, lam: Array, task: Task, nz: int) -> Array:
        """sum_i lam_i times the Hessian of row i, as a dense symmetric (nz, nz) array (lam (J P,))."""
        d = task.clearance
        lam = lam.reshape(-1, self.P) * d.active[:, None]
        H = self._fns()[2](self.traced_local_values(z, task), d.basis, lam)  # (J, L, L)
        w = d.scales * (d.cols >= 0)
        cols = jnp.where(d.cols >= 0, d.cols, 0)
        return jnp.zeros((nz, nz)).at[cols[:, :, None], cols[:, None, :]].add(H * w[:, :, None] * w[:, None, :])

    def hessian_values(self, z: np.ndarray, lam: np.ndarray, task: Task) -> np.ndarray:
        lam = np.asarray(lam, dtype=np.float64).reshape(-1, self.P) * self.active[:, None]
        H = np.asarray(
            self._fns()[2](jnp.asarray(self.local_values(z, task)), jnp.asarray(self.basis), jnp.asarray(lam))
        )
        H = H * self.scales[:, :, None] * self.scales[:, None, :]
        keep = self.hess_map >= 0
        return np.bincount(self.hess_map[keep], weights=H[keep], minlength=self.hess_rows.size)


def sample_list(tr: Layout, extra=()) -> list[tuple[int, float]]:
    """(interval, s) of every sample of ``tr``'s problem before padding: the standard ones, its collision's extra
    samples and ``extra``."""
    col = tr.problem.collision
    return sorted(set(base_samples(tr)) | {(int(k), float(s)) for k, s in (*col.extra, *extra)})


def build_clearance_rows(tr: Layout, extra=(), samples_at_least: int = 0) -> ClearanceRows | None:
    """The clearance rows of ``tr``'s problem (its kept pairs at the standard samples and the ``extra`` (interval,
    s) samples, padded to a multiple of :data:`SAMPLE_BUCKET` and to at least ``samples_at_least``, as batch
    members that share one executable need), or None when the problem keeps no pair."""
    col = getattr(tr.problem, "collision", None)
    if col is None or not col.kept:
        return None
    pairs = tuple(col.kept)
    margins = np.array([col.margin_of(col.scene.pairs[i]) for i in pairs])
    intervals = node_intervals(tr)
    samples = sample_list(tr, extra)
    count = len(samples)
    total = -(-max(count, samples_at_least) // SAMPLE_BUCKET) * SAMPLE_BUCKET
    samples = np.array(samples + [samples[-1]] * (total - count), dtype=np.float64)
    active = np.arange(total) < count
    k = samples[:, 0].astype(int)
    seg = intervals[k, 3].astype(int)
    h_factor = 0.5 * intervals[k, 2]
    polynomial = default_interp(tr.problem) != "hermite"  # the rows sit on what the export is
    place = _polynomial_samples if polynomial else _hermite_samples
    nodes, basis, cols, scales, width = place(tr, samples, intervals[k])
    P, L = len(pairs), cols.shape[1]
    lower = np.where(active[:, None], margins[None] + SLACK_M, INACTIVE).ravel()
    upper = np.full(total * P, np.inf)
    jac_mask = np.broadcast_to((cols >= 0)[:, None, :], (total, P, L)).copy()
    rows = np.broadcast_to(np.arange(total * P).reshape(total, P, 1), (total, P, L))
    jac_rows, jac_cols = rows[jac_mask], np.broadcast_to(cols[:, None, :], (total, P, L))[jac_mask]
    # Hessian: the lower triangle (row >= col in z) of every sample's local block, in one shared pattern whose
    # entries come in the order they first occur (sample by sample, row-major)
    c1, c2 = cols[:, :, None], cols[:, None, :]
    lower_tri = (c1 >= 0) & (c2 >= 0) & (c2 <= c1)
    keys = (c1 * (tr.nz + 1) + c2)[lower_tri]
    uniq, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    hess_map = np.full((total, L, L), -1, dtype=int)
    hess_map[lower_tri] = rank[inverse.ravel()]
    entries = uniq[order]
    return ClearanceRows(
        tr,
        col.scene,
        pairs,
        margins,
        samples,
        active,
        nodes,
        basis,
        width,
        h_factor,
        seg,
        cols,
        scales,
        lower,
        upper,
        jac_mask,
        jac_rows.astype(int),
        jac_cols.astype(int),
        entries // (tr.nz + 1),
        entries % (tr.nz + 1),
        hess_map,
    )


def _hermite_samples(tr: Layout, samples: np.ndarray, intervals: np.ndarray):
    """(nodes, basis, cols, scales, width 0) of Hermite rows: each sample's interval's two nodes' q and qd, and h."""
    nq = tr.problem.dynamics.nq
    total = len(samples)
    a, b = intervals[:, 0].astype(int), intervals[:, 1].astype(int)
    seg, h_factor = intervals[:, 3].astype(int), 0.5 * intervals[:, 2]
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
    return np.stack([a, b], axis=1), samples[:, 1:2].copy(), cols, scales, 0


def _polynomial_samples(tr: Layout, samples: np.ndarray, intervals: np.ndarray):
    """(nodes, basis, cols, scales, width) of polynomial rows on a mesh: each sample's segment's node positions
    and its Lagrange weights over them, padded to the largest segment (weight 0, no column)."""
    nq = tr.problem.dynamics.nq
    width = max(tr.mesh.points)
    total = len(samples)
    slices = tr.mesh.slices()
    taus = [LGL.create(p).tau for p in tr.mesh.points]
    fixed_state = {0, tr.n_states - 1}
    state = tr.mesh.state_of_node
    nodes = np.zeros((total, width), dtype=int)
    basis = np.zeros((total, width))
    cols = np.full((total, width * nq), -1, dtype=int)
    scales = np.zeros((total, width * nq))
    for j, (a, _, _, seg) in enumerate(intervals):
        sl, tau = slices[int(seg)], taus[int(seg)]
        i = int(a) - sl.start
        at = tau[i] + samples[j, 1] * (tau[i + 1] - tau[i])
        p = sl.stop - sl.start
        nodes[j, :p], nodes[j, p:] = np.arange(sl.start, sl.stop), sl.stop - 1
        basis[j, :p] = interpolation_matrix(tau, [at])[0]
        for slot in range(p):
            node = sl.start + slot
            if int(state[node]) not in fixed_state:
                cols[j, slot * nq : (slot + 1) * nq] = tr.x_col(node, np.arange(nq))
                scales[j, slot * nq : (slot + 1) * nq] = tr.x_scale[:nq]
    return nodes, basis, cols, scales, width
