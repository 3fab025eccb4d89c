"""The dynamics interface every right-hand side implements: xdot = f(x, u, params).

x = (q, qd) with q in rad and qd in rad/s (shape (2 nq,)), u = actuator controls in the model's units (V or A,
shape (nu,)), params = :class:`Params` (traced: changing them never recompiles). ``rhs`` is a pure JAX function,
jit-, vmap- and grad-able; :meth:`Dynamics.evaluate` is the validated, eager entry point for users.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from jaxocp._cache.traces import CachedFunction
from jaxocp.dynamics import lanes as lanes_of
from jaxocp.dynamics.lanes import DIFFERENCE_STEP
from jaxocp.dynamics.mjcf_model import apply_changes, load_mjmodel, set_payload
from jaxocp.errors import JaxocpInputError

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.extend.core import jaxpr_as_fun

if TYPE_CHECKING:
    from jax.extend.core import ClosedJaxpr

Array = jax.Array
TRACE_COUNTS = {"second_order": 0}
"""How often this process traced a node Hessian pass (a warm start from the export cache traces none)."""
HESSIANS = ("differences", "exact")
"""How the node Hessian of mu . f is taken: "differences", forward differences of exact reverse-mode gradients
(one vmapped vector-Jacobian product per direction: a graph of the size of one gradient), or "exact",
forward-over-reverse automatic differentiation (a second-order graph about twice as large, 3x as long to compile)."""


JACOBIANS = ("auto", "forward", "reverse")
"""How the node Jacobians are taken: "forward" (``jacfwd``, an executable of its own: the fastest to run),
"reverse" (rows of vector-Jacobian products from the lanes executable that also gives the "differences" Hessian,
:mod:`jaxocp.dynamics.lanes`: no executable of its own to compile, slower to run), or "auto": for IPOPT, reverse
for a process's first solve of a model whose forward executable is neither compiled nor stored, forward from then
on; for the ipm, reverse on an accelerator and forward on a CPU (:func:`jaxocp.solvers.ipm.chosen_jacobian`); with
the "differences" Hessian only (the exact Hessian takes forward Jacobians)."""


def without_empty_equations(graph: ClosedJaxpr) -> ClosedJaxpr:
    """``graph`` without the equations whose outputs are all empty arrays, nor those that only feed them (an
    empty array is replaced by a constant of its shape). MJX's general stages emit many for features a model
    does not have: 2,675 of R3M2's 6,333 (its one fixed tendon runs the spatial-tendon code on zero wraps),
    172 of R3M1's 4,729. Every other equation runs as before on the same inputs, so f is the same to the last
    bit; its derivatives' traces and graphs are smaller. The graph as it was where the rebuilt one is not valid
    (or this jax has no such public graph types)."""
    try:
        from jax.extend.core import ClosedJaxpr, Jaxpr, Var, check_jaxpr
    except ImportError:
        return graph
    jaxpr = graph.jaxpr

    def empty(v) -> bool:
        return isinstance(v, Var) and int(np.prod(v.aval.shape)) == 0

    live = {v for v in jaxpr.outvars if isinstance(v, Var) and not empty(v)}
    kept = []
    for eqn in reversed(jaxpr.eqns):
        if eqn.effects or any(v in live for v in eqn.outvars):
            kept.append(eqn)
            live.update(v for v in eqn.invars if isinstance(v, Var) and not empty(v))
    kept.reverse()
    if len(kept) == len(jaxpr.eqns):
        return graph
    made = {v for eqn in kept for v in eqn.outvars} | set(jaxpr.invars) | set(jaxpr.constvars)
    needed = [*(v for eqn in kept for v in eqn.invars), *jaxpr.outvars]
    zeros = list(dict.fromkeys(v for v in needed if empty(v) and v not in made))
    try:
        pruned = Jaxpr([*jaxpr.constvars, *zeros], jaxpr.invars, jaxpr.outvars, kept, jaxpr.effects, jaxpr.debug_info)
        check_jaxpr(pruned)
    except Exception:  # noqa: BLE001  (another jax's Jaxpr: keep the graph whole)
        return graph
    return ClosedJaxpr(pruned, [*graph.consts, *(np.zeros(v.aval.shape, v.aval.dtype) for v in zeros)])


def forward_columns(f: Callable[[Array, Array], Array], x: Array, u: Array, cols: np.ndarray) -> Array:
    """Columns ``cols`` (sorted indices into w = (x, u)) of df/dw, (nx, len(cols)), by forward tangents: the
    state's columns and the control's apart, so a control tangent leaves every stage that reads only the state
    (kinematics, inertia, its factorisation) without a tangent (JAX's symbolic zeros). On the 2-core CPU, R3M1's
    MJX Jacobian at 100 nodes took 6.9 ms this way against 8.5-9.5 ms with one tangent over w, and compiled in
    the same time (22.1 s against 22.9 s); the two agreed to 2e-14."""
    nx, eye = x.shape[0], np.eye(x.shape[0] + u.shape[0])
    parts = []
    if np.any(cols < nx):
        parts.append(jax.vmap(lambda t: jax.jvp(lambda x: f(x, u), (x,), (t,))[1])(eye[cols[cols < nx], :nx]))
    if np.any(cols >= nx):
        parts.append(jax.vmap(lambda t: jax.jvp(lambda u: f(x, u), (u,), (t,))[1])(eye[cols[cols >= nx], nx:]))
    return jnp.concatenate(parts).T if parts else jnp.zeros((nx, 0))


def check_hessian(method: str, field: str = "hessian") -> None:
    """Raise :class:`JaxocpInputError` naming ``field`` unless ``method`` is one of :data:`HESSIANS`."""
    if method not in HESSIANS:
        raise JaxocpInputError(f"{field} must be one of {list(HESSIANS)}, got {method!r}")


class Params(NamedTuple):
    """Traced parameters of a robot model."""

    load_kg: Array | float = 0.0
    """Payload mass at the model's load point (kg)."""


RHS = Callable[[Array, Array, Params], Array]
_GRAPH_LOCK = threading.Lock()
Torque = Callable[[Array, Array, Params], Array]


@dataclass(frozen=True, eq=False)
class Dynamics:
    """A robot's forward dynamics with the static data a problem needs.

    Attributes:
      name: model name.
      nq: number of joints (hinge or slide); the state has 2 nq entries.
      nu: number of actuators (controls).
      rhs: pure function (x (2nq,), u (nu,), Params) -> xdot (2nq,) = (qd, qdd) in rad/s, rad/s^2.
      joint_torque: pure function (x, u, Params) -> actuator joint torques (nq,) in N m.
      joint_names, actuator_names: names in model order.
      q_range: (nq, 2) joint position limits in rad (m for slide joints), NaN rows for unlimited joints, or None.
      qd_max: (nq,) joint speed limits in rad/s, or None.
      ctrl_range: (nu, 2) control limits in the control's units, NaN rows where the model gives none, or None.
      has_payload: whether ``Params.load_kg`` acts on the model.
      mjcf_path: the MJCF file the model came from, if any (used for MuJoCo open-loop checks).
      kind: a short label of the implementation ("mjx", "reference", "fmu").
      exact_hessian: whether second derivatives of ``rhs`` exist (False for finite-difference FMUs).
      payload_body: the MJCF body that carries the load, if any.
      actuators: how each MJCF actuator became a control (:class:`~jaxocp.dynamics.mjcf_model.ActuatorInfo`).
      keyframes: the MJCF keyframes, name -> qpos (nq,).
      lock: MJCF joints held fixed at their reference position.
      notes: what loading the model dropped or changed (e.g. frictionloss).
      removed_assets: asset files that were not loaded (not needed for the dynamics).
      mjcf_degrees: whether the MJCF file gives angles in degrees (MuJoCo's default); ranges here are in rad.
      source: how to build this model again ({"preset": NAME, "dynamics": KIND} or {"mjcf": PATH, ...}).
      rhs_model: for MJX models, ``rhs`` with offsets added to MJX model fields, (x, u, Params, {field: offset})
        -> xdot: what :mod:`jaxocp.sensitivity` differentiates for MJCF parameters; None otherwise.
      cache_key: a hash of everything ``rhs`` computes from (the compiled model): its traced node functions are
        kept on disk under it (:mod:`jaxocp._cache`); None keeps them in this process only.
    """

    name: str
    nq: int
    nu: int
    rhs: RHS
    joint_torque: Torque
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    q_range: np.ndarray | None = None
    qd_max: np.ndarray | None = None
    ctrl_range: np.ndarray | None = None
    has_payload: bool = True
    mjcf_path: Path | None = None
    kind: str = "mjx"
    exact_hessian: bool = True
    payload_body: str | None = "payload"
    actuators: tuple = ()
    keyframes: dict = field(default_factory=dict)
    lock: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    removed_assets: tuple[str, ...] = ()
    mjcf_degrees: bool = False
    source: dict = field(default_factory=dict)
    cache_key: str | None = None
    rhs_model: Callable | None = field(default=None, repr=False)
    _jitted: dict = field(default_factory=dict, repr=False)

    @property
    def nx(self) -> int:
        return 2 * self.nq

    def mjmodel(self, load_kg: float = 0.0):
        """A fresh C ``mujoco.MjModel`` of exactly the model planned on (servos replaced, constraints off),
        with the load (kg) on the payload body; None without an MJCF file."""
        if self.mjcf_path is None:
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the notes were issued when the model was first loaded
            model = load_mjmodel(self.mjcf_path, self.lock)
        apply_changes(model, self.source.get("changes") or {})
        pid = -1 if self.payload_body is None else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.payload_body)
        set_payload(model, pid, load_kg, float(model.body_mass[pid]) if pid >= 0 else 0.0)
        return model

    def rhs_graph(self, x: Array, u: Array, params: Params) -> Array:
        """``rhs`` evaluated from its graph (a jaxpr), traced through the model's Python code once per process:
        the node functions' derivatives are traced from it, not from MuJoCo MJX's stages again (tracing MJX
        through a Jacobian or a Hessian took 2-3x as long as evaluating its graph does). The same operations
        as ``rhs``. Inside a sharded map (a mesh in context) ``rhs`` is traced itself: a graph's shapes carry the
        mesh it was traced under."""
        if not jax.sharding.get_abstract_mesh().empty:
            return self.rhs(x, u, params)
        with _GRAPH_LOCK:
            graph = self._jitted.get("rhs_graph")
            if graph is None:
                x0, u0 = jnp.zeros(self.nx), jnp.zeros(self.nu)
                rhs = lambda x, u, load: self.rhs(x, u, Params(load))  # noqa: E731
                # kept beside the jitted node functions: one graph per model and process
                graph = jax.make_jaxpr(rhs)(x0, u0, jnp.float64(0.0))
                graph = self._jitted["rhs_graph"] = without_empty_equations(graph)
        return jaxpr_as_fun(graph)(x, u, jnp.asarray(params.load_kg, jnp.float64))[0]

    def _cached_jit(self, key: str | tuple, make: Callable) -> Callable:
        """``jax.jit(make())``, traced once per process and, with a ``cache_key``, kept on disk across processes."""
        if key not in self._jitted:
            self._jitted[key] = CachedFunction(None if self.cache_key is None else f"{self.cache_key}:{key}", make)
        return self._jitted[key]

    def node_rhs(self, X: Array, U: Array, load_kg: Array) -> Array:
        """f at n nodes: X (n, nx), U (n, nu) -> (n, nx) (jit-compiled once per shape)."""
        return self._node_rhs_jit()(X, U, load_kg)

    def _node_rhs_jit(self) -> Callable:
        make = lambda: jax.vmap(lambda x, u, load: self.rhs_graph(x, u, Params(load)), in_axes=(0, 0, None))  # noqa: E731
        return self._cached_jit("node_rhs", make)

    def warm_ups(self, n: int, cover: tuple[int, ...], hessian: str) -> list[Callable]:
        """Calls that compile (or load) IPOPT's node functions for ``n`` nodes without running them, the longest
        first: with exact derivatives the node Hessian along ``cover`` (:meth:`node_hessians`; with
        "differences" the lanes executable, which also serves reverse-mode Jacobians), then f and the joint
        torques (the verification's). Each takes ``traced``, an optional :class:`threading.Event` set when its
        trace is done: tracing holds Python's lock, so a caller may start the next call's trace only then and
        let it overlap the compile."""
        X, U, load = jnp.zeros((n, self.nx)), jnp.zeros((n, self.nu)), jnp.float64(0.0)
        calls = []
        if self.exact_hessian and hessian == "differences":
            W, C, _ = lanes_of.difference_lanes(X, U, X, cover, self.lane_count(cover))
            calls.append(lambda traced=None: self._node_lanes_jit(W.shape[1]).warm(W, C, load, traced=traced))
        elif self.exact_hessian:
            hess = self._second_order_jit(cover, False, hessian)
            calls.append(lambda traced=None: hess.warm(X, U, X, load, traced=traced))
        calls.append(lambda traced=None: self._node_rhs_jit().warm(X, U, load, traced=traced))
        torques = self._cached_jit("node_torques", self._node_torques_make)
        calls.append(lambda traced=None: torques.warm(X, U, load, traced=traced))
        return calls

    def lane_count(self, cover: tuple[int, ...] | None = None) -> int:
        """Lanes per node of the lanes executable (:func:`~jaxocp.dynamics.lanes.lane_count`; default cover:
        the states, a rigid arm's)."""
        return lanes_of.lane_count(self.nx, tuple(range(self.nx)) if cover is None else tuple(cover))

    def node_lanes(self, W: Array, C: Array, load_kg: Array) -> tuple[Array, Array]:
        """f (n, L, nx) and c . df/dw (n, L, nw) at every lane: points W (n, L, nw), cotangents C (n, L, nx)
        (:mod:`jaxocp.dynamics.lanes`; jit-compiled once per shape, on the CPU in chunks of nodes)."""
        return self._node_lanes_jit(W.shape[1])(W, C, load_kg)

    def _node_lanes_jit(self, lanes: int) -> Callable:
        nx = self.nx

        def one(W, C, load):
            TRACE_COUNTS["second_order"] += 1  # at trace time only: what a warm start must not do
            p = Params(load)

            def lane(w, c):
                fw, pull = jax.vjp(lambda w: self.rhs_graph(w[:nx], w[nx:], p), w)
                return fw, pull(c)[0]

            return jax.vmap(lane)(W, C)

        return self._cached_jit(("node_lanes", lanes), lambda: over_nodes(one, lanes * self.nq))

    def node_jacobians_reverse(
        self, X: Array, U: Array, load_kg: Array, lanes: int | None = None
    ) -> tuple[Array, Array, Array]:
        """:meth:`node_jacobians` by rows of reverse-mode products, from the lanes executable with ``lanes``
        lanes per node (default :meth:`lane_count`: the shape the differences Hessian along the states uses)."""
        W, C = lanes_of.jacobian_lanes(X, U, lanes or self.lane_count())
        F, G = self.node_lanes(W, C, load_kg)
        return lanes_of.jacobian_from_lanes(F, G, self.nx)

    def forward_jacobians_ready(self, n: int) -> bool:
        """Whether the forward-mode node Jacobians for ``n`` nodes run without a compile (compiled in this
        process, or stored)."""
        X, U = jnp.zeros((n, self.nx)), jnp.zeros((n, self.nu))
        return self._node_jacobians_jit().ready(X, U, jnp.float64(0.0))

    def node_torques(self, X: Array, U: Array, load_kg: Array) -> Array:
        """Joint torques (n, nq) in N m at n nodes."""
        return self._cached_jit("node_torques", self._node_torques_make)(X, U, load_kg)

    def _node_torques_make(self) -> Callable:
        return jax.vmap(lambda x, u, load: self.joint_torque(x, u, Params(load)), in_axes=(0, 0, None))

    def members_rhs(self, X: Array, U: Array, load_kg: Array) -> Array:
        """f at the nodes of B members in one call: X (B, n, nx), U (B, n, nu), load_kg (B,) (kg) -> (B, n, nx)."""
        return self._cached_jit("members_rhs", lambda: jax.vmap(self._node_rhs_jit().make(), in_axes=(0, 0, 0)))(
            X, U, load_kg
        )

    def members_torques(self, X: Array, U: Array, load_kg: Array) -> Array:
        """Joint torques (N m) at the nodes of B members in one call: as :meth:`members_rhs`, -> (B, n, nq)."""
        return self._cached_jit("members_torques", lambda: jax.vmap(self._node_torques_make(), in_axes=(0, 0, 0)))(
            X, U, load_kg
        )

    def node_jacobians(self, X: Array, U: Array, load_kg: Array) -> tuple[Array, Array, Array]:
        """f (n, nx), df/dx (n, nx, nx) and df/du (n, nx, nu) at n nodes (jit-compiled once per shape)."""
        return self._node_jacobians_jit()(X, U, load_kg)

    def _node_jacobians_jit(self) -> Callable:
        def make():
            def one(x, u, load):
                p = Params(load)
                jw = forward_columns(lambda x, u: self.rhs_graph(x, u, p), x, u, np.arange(self.nx + self.nu))
                return self.rhs_graph(x, u, p), jw[:, : self.nx], jw[:, self.nx :]

            return jax.vmap(one, in_axes=(0, 0, None))

        return self._cached_jit("node_jacobians", make)

    def node_functions(self, cover: tuple[int, ...] | None = None, hessian: str = "exact") -> dict[str, Callable]:
        """IPOPT's node functions before jit, by name ("rhs", "jacobians", "hessians"; arguments as
        :meth:`node_rhs`, :meth:`node_jacobians`, :meth:`node_hessians` less ``cover`` and ``hessian``): what
        their graphs measure (``jax.jit(fn).lower(...)``). The "differences" Hessian is the lanes executable
        with its bookkeeping (:mod:`jaxocp.dynamics.lanes`)."""
        fns = {"rhs": self._node_rhs_jit().make(), "jacobians": self._node_jacobians_jit().make()}
        if hessian != "differences":
            return fns | {"hessians": self._second_order_jit(cover, False, hessian).make()}
        cover = tuple(range(self.nx + self.nu)) if cover is None else tuple(int(i) for i in cover)
        count = self.lane_count(cover)
        lanes = self._node_lanes_jit(count).make()

        def hessians(X, U, mu, load):
            W, C, h = lanes_of.difference_lanes(X, U, mu, cover, count)
            return lanes_of.difference_hessian(lanes(W, C, load)[1], h, cover)

        return fns | {"hessians": hessians}

    def node_hessians(
        self,
        X: Array,
        U: Array,
        mu: Array,
        load_kg: Array,
        cover: tuple[int, ...] | None = None,
        hessian: str = "exact",
    ) -> tuple[Array, Array]:
        """Gradient (n, nx+nu) and Hessian (n, nx+nu, nx+nu) of mu_k . f(x_k, u_k) over w_k = (x_k, u_k).

        ``cover``: the directions (indices into w) along which the Hessian's columns are taken; the other
        columns follow by symmetry, so every structural nonzero H[a, b] needs a or b in it (the transcription
        probes one: ``Sparsity.hess_cover`` of :mod:`jaxocp.transcription.sparsity`). Default: all directions.
        ``hessian``: one of :data:`HESSIANS`; the gradient is exact either way. "differences" runs on the lanes
        executable (:mod:`jaxocp.dynamics.lanes`).
        """
        if hessian == "differences":
            cover = tuple(range(self.nx + self.nu)) if cover is None else tuple(int(i) for i in cover)
            W, C, h = lanes_of.difference_lanes(X, U, mu, cover, self.lane_count(cover))
            _, G = self.node_lanes(W, C, load_kg)
            return lanes_of.difference_hessian(G, h, cover)
        return self._second_order_jit(cover, False, hessian)(X, U, mu, load_kg)

    def node_derivatives(
        self,
        X: Array,
        U: Array,
        mu: Array,
        load_kg: Array,
        cover: tuple[int, ...] | None = None,
        hessian: str = "exact",
        jacobian: str = "forward",
    ) -> tuple[Array, Array, Array, Array, Array]:
        """f (n, nx), df/dx (n, nx, nx), df/du (n, nx, nu) and the gradient and Hessian of mu_k . f_k over
        w_k = (x_k, u_k) in one pass (the primal is evaluated once). ``cover`` and ``hessian`` as in
        :meth:`node_hessians`; the Jacobian columns outside the cover (all of them with "differences") cost one
        forward tangent each, or, with "differences" and ``jacobian="reverse"``, the Jacobian's rows are nx more
        lanes of the Hessian's vmapped reverse pass (one kind of graph: a smaller compile)."""
        return self._second_order_jit(cover, True, hessian, jacobian == "reverse")(X, U, mu, load_kg)

    def _second_order_jit(
        self, cover: tuple[int, ...] | None, with_jacobian: bool, hessian: str, reverse_rows: bool = False
    ) -> Callable:
        check_hessian(hessian)
        nx, nw = self.nx, self.nx + self.nu
        cover = tuple(range(nw)) if cover is None else tuple(int(i) for i in cover)
        s_idx = np.asarray(cover, dtype=int)
        exact = hessian == "exact"
        t_idx = np.setdiff1d(np.arange(nw), s_idx) if exact else np.arange(nw)
        basis = np.eye(nw)

        def one(x, u, m, load):
            TRACE_COUNTS["second_order"] += 1  # at trace time only: what a warm start must not do
            p = Params(load)

            def f(w):
                return self.rhs_graph(w[:nx], w[nx:], p)

            def f_and_grad(w):
                fw, pull = jax.vjp(f, w)
                return fw, pull(m)[0]

            def f_and_vjp(w, c):
                fw, pull = jax.vjp(f, w)
                return fw, pull(c)[0]

            w = jnp.concatenate([x, u])
            if exact:  # forward over reverse: J[:, S]^T (|S|, nx) and H[S, :] (|S|, nw) from one linearisation
                (fw, grad), lin = jax.linearize(f_and_grad, w)
                js, hs = jax.vmap(lin)(jnp.asarray(basis[s_idx]))
            else:  # exact gradients at w and at w + h e_s, one vmapped reverse pass
                h = DIFFERENCE_STEP * jnp.maximum(1.0, jnp.abs(w[s_idx]))
                points = jnp.concatenate([w[None], w[None] + jnp.asarray(basis[s_idx]) * h[:, None]])
                if reverse_rows:  # and the Jacobian's rows: nx more lanes at w, cotangents e_i
                    points = jnp.concatenate([points, jnp.broadcast_to(w, (nx, nw))])
                    cots = jnp.concatenate([jnp.broadcast_to(m, (1 + s_idx.size, nx)), jnp.eye(nx)])
                    fws, grads = jax.vmap(f_and_vjp)(points, cots)
                else:
                    fws, grads = jax.vmap(f_and_grad)(points)
                fw, grad = fws[0], grads[0]
                hs = (grads[1 : 1 + s_idx.size] - grad) / h[:, None]
                hs = hs.at[:, s_idx].set(0.5 * (hs[:, s_idx] + hs[:, s_idx].T))  # the S x S block symmetric
            H = jnp.zeros((nw, nw)).at[s_idx].set(hs).at[:, s_idx].set(hs.T)
            if not with_jacobian:
                return grad, H
            if reverse_rows and not exact:
                Jw = grads[1 + s_idx.size :]
                return fw, Jw[:, :nx], Jw[:, nx:], grad, H
            jt = forward_columns(lambda x, u: self.rhs_graph(x, u, p), x, u, t_idx)
            Jw = jnp.zeros((nx, nw)).at[:, t_idx].set(jt)
            if exact:
                Jw = Jw.at[:, s_idx].set(js.T)
            return fw, Jw[:, :nx], Jw[:, nx:], grad, H

        key = ("second_order", cover, with_jacobian, hessian) + (("reverse",) if reverse_rows else ())
        if with_jacobian:  # the ipm's pass, traced inside its solver: one vmap (chunking it is unmeasured there)
            return self._cached_jit(key, lambda: jax.vmap(one, (0, 0, 0, None)))
        return self._cached_jit(key, lambda: over_nodes(one, len(cover) * self.nq))

    def check_inputs(self, x: np.ndarray, u: np.ndarray, load_kg: float) -> None:
        """Raise :class:`JaxocpInputError` for wrong shapes or non-finite x, u or load (batch dims allowed)."""
        for label, arr, size in (("x", x, self.nx), ("u", u, self.nu)):
            if arr.shape[-1:] != (size,):
                raise JaxocpInputError(f"{label} must have last dimension {size} for {self.name}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr))[0].tolist()
                raise JaxocpInputError(f"{label} has a non-finite value at index {bad}; all values must be finite")
        load = np.asarray(load_kg, dtype=np.float64)
        if not np.all(np.isfinite(load)) or np.any(load < 0):
            raise JaxocpInputError(f"load_kg must be finite and >= 0 kg, got {load_kg}")
        if np.any(load != 0) and not self.has_payload:
            raise JaxocpInputError(f"{self.name} has no payload body, so load_kg must be 0, got {load_kg}")

    def evaluate(self, x: np.ndarray, u: np.ndarray, load_kg: float = 0.0) -> np.ndarray:
        """Validated xdot for a state x (..., 2nq) and control u (..., nu); leading batch dims broadcast."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        self.check_inputs(x, u, load_kg)
        batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], np.shape(load_kg))
        xb = np.broadcast_to(x, batch + (self.nx,)).reshape(-1, self.nx)
        ub = np.broadcast_to(u, batch + (self.nu,)).reshape(-1, self.nu)
        lb = np.broadcast_to(np.asarray(load_kg, dtype=np.float64), batch).reshape(-1)
        batched = self._cached_jit("batched", lambda: jax.vmap(lambda x, u, m: self.rhs(x, u, Params(m))))
        out = batched(xb, ub, lb)
        return np.asarray(out).reshape(batch + (self.nx,))


CPU_NODE_WORK = 768
"""On the CPU, the node Hessian pass that IPOPT calls runs over chunks of at most this many node x direction x
joint units (``lax.map`` over vmapped chunks): one ``vmap`` over all nodes outgrows the caches. Measured on 2 cores,
the node Hessian along the states: R3M2 at 100 nodes 46.6 ms vmapped (all 9 directions) -> 11 ms in chunks of
~34 nodes; R3M1 at 100 nodes 222 ms -> 45 ms in chunks of 10 (60 or 240 lanes: 57, 67 ms); R3M1 at 20 nodes
17.5 -> 11 ms. Other backends vmap over every node."""


def over_nodes(one: Callable, work_per_node: int) -> Callable:
    """``one(x_k, u_k, ..., load)`` over the leading (node) axis of its array arguments, ``load`` shared:
    ``vmap``, on the CPU in equal chunks of about ``CPU_NODE_WORK / work_per_node`` nodes (a ``lax.map`` over
    vmapped chunks, the last padded with copies of the last node), ``work_per_node`` being the tangent
    directions times the joints. Chosen at trace time from the shapes and the backend."""

    def batched(*args):
        *nodes, load = args
        n = nodes[0].shape[0]
        every = jax.vmap(one, (0,) * len(nodes) + (None,))
        chunks = -(-n * max(1, work_per_node) // CPU_NODE_WORK)
        if jax.default_backend() != "cpu" or chunks <= 1:
            return every(*args)
        size = -(-n // chunks)
        rows, _ = pad_to_multiple(tuple(nodes), size)
        out = jax.lax.map(lambda r: every(*r, load), tuple(r.reshape(-1, size, *r.shape[1:]) for r in rows))
        return jax.tree.map(lambda o: o.reshape(-1, *o.shape[2:])[:n], out)

    return batched


def pad_to_multiple(args: tuple, multiple: int) -> tuple[tuple, int]:
    """Pad every array's leading axis to a multiple of ``multiple`` by repeating the last member."""
    size = jax.tree.leaves(args)[0].shape[0]
    extra = -size % multiple
    if extra == 0:
        return args, size
    return jax.tree.map(lambda a: jnp.concatenate([a, jnp.repeat(a[-1:], extra, axis=0)]), args), size
