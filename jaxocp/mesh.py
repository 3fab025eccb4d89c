"""Multi-segment LGL meshes: several LGL segments end to end over [0, t_f], states continuous at the junctions.

A mesh of S segments with n_s points each has n = sum n_s nodes: a junction is two nodes at the same time, the
last of one segment and the first of the next. They share one state (continuity) but have their own controls,
so a control may jump there (a bang-bang switch, the entry of a speed-limited arc). Each segment's defects are
those of a single LGL segment over its own duration T_s (s),

    D_s X_s - (T_s / 2) f(X_s, U_s) = 0,

and the durations are NLP variables with sum T_s = t_f: the breakpoints move to where the solution needs them
(the switching times), which a fixed mesh can only approach by bisection. ``fractions`` are the durations'
initial split of t_f. With ``free_durations=False`` the split stays at the fractions (T_s = fraction_s t_f,
linear rows of IPOPT's): a fixed mesh, whose only free time is t_f. A cold solve of a fixed mesh takes fewer
iterations, since free breakpoints slide along a flat valley of t_f (measured, R3M2 Table 1 on 5 x 20 points:
56 iterations fixed, t_f 0.495393 s; 131 free, ending at a local optimum of 0.497607 s). :func:`jaxocp.refine`
keeps them free. A one-segment mesh is the paper's single LGL segment; a plain ``nodes=N`` problem has it.
Times are in s; ``tau`` is the normalised time 2 t / t_f - 1 in [-1, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import LGL, MIN_POINTS, interpolation_matrix

import numpy as np

MAX_SEGMENTS = 64
MAX_SEGMENT_POINTS = 60
NODE_BATCH = 20
"""Multi-segment meshes evaluate the model in batches of this many nodes (the last one padded), so that every
mesh of a refinement runs on the compiled node functions of a 20-node single segment."""


@dataclass(frozen=True)
class Mesh:
    """LGL points per segment (each >= 3), the initial split of t_f among the segments (fractions, sum 1) and
    whether the split is free (NLP variables) or fixed at the fractions."""

    points: tuple[int, ...]
    fractions: tuple[float, ...]
    free_durations: bool = True

    def __post_init__(self) -> None:
        try:
            pts = tuple(int(p) for p in self.points)
            fr = np.asarray(self.fractions, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            raise JaxocpInputError(f"mesh points must be integers and fractions numbers, got {self!r}") from None
        if not 1 <= len(pts) <= MAX_SEGMENTS:
            raise JaxocpInputError(f"a mesh has 1..{MAX_SEGMENTS} segments, got {len(pts)}")
        top = MAX_SEGMENT_POINTS if len(pts) > 1 else 10**6  # one segment: the problem's node limit applies
        if any(p != q for p, q in zip(pts, self.points, strict=True)) or not all(MIN_POINTS <= p <= top for p in pts):
            raise JaxocpInputError(
                f"mesh points per segment must be integers in [{MIN_POINTS}, {MAX_SEGMENT_POINTS}], got {self.points}"
            )
        if fr.size != len(pts) or not np.all(np.isfinite(fr)) or np.any(fr <= 0):
            raise JaxocpInputError(f"mesh fractions must be {len(pts)} finite numbers > 0, got {self.fractions}")
        if not isinstance(self.free_durations, bool | np.bool_):
            raise JaxocpInputError(f"mesh free_durations must be True or False, got {self.free_durations!r}")
        object.__setattr__(self, "free_durations", bool(self.free_durations))
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "fractions", tuple(float(f) for f in fr / fr.sum()))

    @classmethod
    def single(cls, n: int) -> Mesh:
        return cls((int(n),), (1.0,))

    @classmethod
    def uniform(cls, segments: int, points: int, free_durations: bool = True) -> Mesh:
        """``segments`` equal segments of ``points`` LGL points each (durations free, or fixed at t_f / S)."""
        return cls((int(points),) * int(segments), (1.0,) * int(segments), free_durations)

    @property
    def segments(self) -> int:
        return len(self.points)

    @property
    def n(self) -> int:
        """Nodes (junctions count twice)."""
        return int(sum(self.points))

    @property
    def n_states(self) -> int:
        """Distinct node states: n minus one per junction."""
        return self.n - (self.segments - 1)

    @cached_property
    def starts(self) -> np.ndarray:
        """Index of every segment's first node (S,)."""
        return np.concatenate([[0], np.cumsum(self.points)[:-1]]).astype(int)

    def slices(self) -> list[slice]:
        return [slice(int(s), int(s) + p) for s, p in zip(self.starts, self.points, strict=True)]

    @cached_property
    def segment_of_node(self) -> np.ndarray:
        return np.repeat(np.arange(self.segments), self.points)

    @cached_property
    def state_of_node(self) -> np.ndarray:
        """Index of each node's state among the n_states distinct ones (a junction's two nodes share one)."""
        return np.arange(self.n) - self.segment_of_node

    @cached_property
    def state_nodes(self) -> np.ndarray:
        """For each distinct state the first node that holds it (n_states,)."""
        _, first = np.unique(self.state_of_node, return_index=True)
        return first

    @cached_property
    def D(self) -> np.ndarray:
        """Block-diagonal LGL differentiation matrices (n, n), each on its segment's own tau_s in [-1, 1]."""
        D = np.zeros((self.n, self.n))
        for sl, p in zip(self.slices(), self.points, strict=True):
            D[sl, sl] = LGL.create(p).D
        return D

    def tau_nodes(self, fractions=None) -> np.ndarray:
        """Normalised node times 2 t / t_f - 1 (n,) for segment fractions (default: the mesh's)."""
        if self.segments == 1:
            return LGL.create(self.points[0]).tau
        fr = np.asarray(self.fractions if fractions is None else fractions, dtype=np.float64)
        return 2.0 * self.node_times(fr) / fr.sum() - 1.0

    @property
    def tau(self) -> np.ndarray:
        return self.tau_nodes()

    def node_times(self, durations) -> np.ndarray:
        """Node times (n,) in s from the segment durations (S,) in s."""
        T = np.atleast_1d(np.asarray(durations, dtype=np.float64))
        if self.segments == 1:
            return LGL.create(self.points[0]).times(float(T[0]))
        t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
        local = np.concatenate([LGL.create(p).tau for p in self.points])
        s = self.segment_of_node
        t = t0[s] + 0.5 * T[s] * (local + 1.0)
        t[self.starts[1:]] = t0[1:]  # a junction's two nodes at exactly the same time
        t[self.starts[1:] - 1] = t0[1:]
        return t

    @property
    def fixed_durations(self) -> bool:
        """Whether the segment durations are tied to t_f by the fractions (several segments, not free)."""
        return self.segments > 1 and not self.free_durations

    def to_dict(self) -> dict:
        out = {"points": list(self.points), "fractions": list(self.fractions)}
        return out if self.free_durations else {**out, "free_durations": False}


def segment_bounds(t_nodes: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Start and end time (s) of every segment (S, 2) from the node times."""
    return np.stack([t_nodes[mesh.starts], t_nodes[mesh.starts + np.asarray(mesh.points) - 1]], axis=1)


def interpolate(mesh: Mesh, t_nodes: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The collocation polynomials of node values (n, m) at times t (s): each t on its segment's polynomial
    (at a junction the later segment's, right-continuous; t_f on the last)."""
    values = np.asarray(values, dtype=np.float64)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    ends = segment_bounds(t_nodes, mesh)
    seg = np.clip(np.searchsorted(ends[:, 0], t, side="right") - 1, 0, mesh.segments - 1)
    out = np.empty((t.size, *values.shape[1:]))
    for s, sl in enumerate(mesh.slices()):
        hit = seg == s
        if not hit.any():
            continue
        a, b = ends[s]
        local = 2.0 * (t_nodes[sl] - a) / (b - a) - 1.0
        L = interpolation_matrix(local, 2.0 * (t[hit] - a) / (b - a) - 1.0)
        out[hit] = np.tensordot(L, values[sl], axes=(1, 0))
    return out


def node_batch(n: int, segments: int) -> int:
    """How many nodes the model's node functions are evaluated on at once: n for one segment, else
    :data:`NODE_BATCH`."""
    return n if segments == 1 else NODE_BATCH


def in_batches(fn, arrays, load_kg, batch: int):
    """``fn(*rows, load_kg)`` of a node function over node arrays of any length n, ``batch`` rows at a time (the
    last batch padded with its last row), so only the executable for ``batch`` nodes is used; JAX arrays out.
    The padding and slicing, and the joining of the results, are one jitted call each (eager indexing cost ~30
    dispatches a call: a third of a 100-node IPOPT solve on 2 cores)."""
    n = arrays[0].shape[0]
    split, join = _batching(n, batch)
    parts = [fn(*rows, load_kg) for rows in split(*arrays)]
    return join(parts)


_BATCHING: dict[tuple[int, int], tuple] = {}


def _batching(n: int, batch: int):
    """The jitted split (arrays of n rows -> the padded batches' rows, batch by batch) and join (the batches'
    results -> n rows, a tuple of results joined member by member) for n rows in batches of ``batch``."""
    if (n, batch) not in _BATCHING:
        import jax
        import jax.numpy as jnp

        pad = (-n) % batch

        def split(*arrays):
            grown = [jnp.concatenate([a, jnp.repeat(a[-1:], pad, 0)]) for a in map(jnp.asarray, arrays)]
            return [tuple(g[i : i + batch] for g in grown) for i in range(0, n + pad, batch)]

        def join(parts):
            if isinstance(parts[0], tuple):
                return tuple(jnp.concatenate(p)[:n] for p in zip(*parts, strict=True))
            return jnp.concatenate(parts)[:n]

        _BATCHING[n, batch] = (jax.jit(split), jax.jit(join))
    return _BATCHING[n, batch]
