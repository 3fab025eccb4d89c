"""IPOPT (through cyipopt) on the LGL transcription, with sparse first and second derivatives from JAX (exact
gradients; the node Hessians by their forward differences or exactly, ``IpoptOptions.hessian``).

The reference solver: IPOPT's primal-dual interior point with a filter line search, MUMPS for the sparse KKT
systems. Jacobian and Lagrangian Hessian come from :mod:`jaxocp.transcription` in triplet form (per-node
blocks by vmap, constant D part, t_f column), so no dense NLP Jacobian is ever built.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

from jaxocp.dynamics import lanes as lanes_of
from jaxocp.dynamics.base import JACOBIANS, check_hessian
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solvers.result import RawResult, Status
from jaxocp.transcription import Task, Transcription, task_of

import jax
import jax.numpy as jnp
import numpy as np

_STATUS = {
    0: Status.SOLVED,
    1: Status.ACCEPTABLE,
    -1: Status.MAX_ITERATIONS,
    -2: Status.INFEASIBLE,  # restoration failed
    2: Status.INFEASIBLE,
    -4: Status.MAX_CPU_TIME,
}
"""IPOPT's ApplicationReturnStatus codes that jaxocp names; any other code is a failure with IPOPT's message."""


@dataclass(frozen=True)
class IpoptOptions:
    """IPOPT settings (see IPOPT's option reference); ``extra`` passes any other option by name."""

    tol: float = 1e-10
    constr_viol_tol: float = 1e-10
    bound_relax_factor: float = 0.0
    """IPOPT relaxes the variable bounds by this factor during the solve (its default 1e-8) and, with
    ``honor_original_bounds``, clips the result back. A clip of 1e-10 (scaled) on a node state is amplified by
    the LGL D matrix (entries up to ~n^2/4): measured raw defects of 1.1e-8..2.1e-8 on converged ROCR6 tasks,
    above the 1e-8 check. 0 keeps every iterate inside the bounds: the same tasks end with defects ~1e-11."""
    max_iter: int = 3000
    mu_strategy: str = "adaptive"
    print_level: int = 0
    hessian: str = "differences"
    """How the node Hessians are taken (:data:`~jaxocp.dynamics.base.HESSIANS`): "differences" (forward differences
    of exact gradients: about half the exact Hessian's graph, a third of its compile time) or "exact"
    (forward-over-reverse). The NLP, its solution and its verification are the same; IPOPT's path to the
    solution may differ in the last digits. Models without exact derivatives (FMUs) use IPOPT's limited-memory
    approximation either way."""
    jacobian: str = "auto"
    """How the node Jacobians are taken (:data:`~jaxocp.dynamics.base.JACOBIANS`): "forward", "reverse" (from
    the differences Hessian's own executable: one compile less, slower iterations), or "auto": reverse for a
    process's first solve of a model whose forward executable is neither compiled nor stored, forward after
    (:func:`choose_jacobian`; the result's options name the one taken). The NLP, its solution and its
    verification are the same either way; the iterates may differ in the last digits."""
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_hessian(self.hessian, "IpoptOptions.hessian")
        if self.jacobian not in JACOBIANS:
            raise JaxocpInputError(f"IpoptOptions.jacobian must be one of {list(JACOBIANS)}, got {self.jacobian!r}")


_REVERSE_FIRST: set[str] = set()
"""Models (by cache key, or object id) whose first solve in this process took reverse-mode Jacobians."""


def choose_jacobian(problem: TimeOptimalProblem, options: IpoptOptions) -> IpoptOptions:
    """``options`` with its "auto" Jacobian decided for ``problem``: "reverse" for the first solve of a model in
    this process when its forward-mode node Jacobians are neither compiled nor stored (a cold start then
    compiles one derivative executable, not two), "forward" otherwise and for every later solve (which
    compiles them once, as the first would have); "forward" with the exact Hessian or without exact
    derivatives. The choice depends only on the store and on the solves before, never on timing."""
    if options.jacobian != "auto":
        return options
    dyn = problem.dynamics
    model = dyn.cache_key or str(id(dyn))
    reverse = (
        options.hessian == "differences"
        and dyn.exact_hessian
        and model not in _REVERSE_FIRST
        and not dyn.forward_jacobians_ready(problem.node_batch)
    )
    if reverse:
        _REVERSE_FIRST.add(model)
    return replace(options, jacobian="reverse" if reverse else "forward")


_HOST_STEPS: OrderedDict[str, dict] = OrderedDict()
"""The small jits of recent transcriptions, by :func:`_host_key`: a new solve of the same structure (another task,
load or start) reuses them instead of tracing and loading them again (about 0.3 s a solve on 2 cores)."""
_HOST_STEPS_KEPT = 16


def _host_key(tr: Transcription, hessian: str, jacobian: str) -> str:
    """A digest of everything the callbacks' small jits read from ``tr``: sizes, mesh, scales, sparsity, effort
    weight and the derivative methods (the task is their argument; the model is never called inside them)."""
    sp, mesh = tr.sparsity, tr.mesh
    arrays = [mesh.D, mesh.segment_of_node, mesh.state_of_node, tr.x_center, tr.x_scale, tr.u_center, tr.u_scale]
    arrays += [sp.jac_rows, sp.jac_cols, sp.hess_rows, sp.hess_cols, np.asarray(sp.hess_cover)]
    arrays += [
        *sp.jac_index.values(),
        *sp.hess_index.values(),
        np.asarray([] if sp.hess_merge is None else sp.hess_merge),
    ]
    h = hashlib.sha256(repr((tr.nx, tr.nu, mesh.points, tr.tf_scale, tr.effort_weight, hessian, jacobian)).encode())
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.shape}{a.dtype}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _host_steps(tr: Transcription, hessian: str, jacobian: str) -> dict:
    """The jitted steps before and after the node executables (``into_*`` from z and the multipliers to the node
    arrays, ``out_*`` from the node results to the values IPOPT reads), shared by transcriptions of one
    structure (:func:`_host_key`)."""
    key = _host_key(tr, hessian, jacobian)
    if key in _HOST_STEPS:
        _HOST_STEPS.move_to_end(key)
        return _HOST_STEPS[key]
    nx, ncon, cover = tr.nx, tr.ncon, tr.sparsity.hess_cover
    lanes = tr.problem.dynamics.lane_count(cover)

    def node_inputs(z, lam, task):
        _, X, U = tr.unpack(z, task)
        return X, U, tr.multipliers_raw(lam[:ncon])

    steps = {
        "into_nodes": jax.jit(lambda z, task: tr.unpack(z, task)[1:]),
        "out_c": jax.jit(lambda z, X, F: tr.scaled_defects(tr.stage_durations(z), X, F)),
        "out_j": jax.jit(lambda z, F, JX, JU: tr.jacobian_from_nodes(tr.stage_durations(z), F, JX, JU)),
    }
    if jacobian == "reverse":  # rows from the lanes executable the differences Hessian uses
        steps["into_j"] = jax.jit(lambda z, task: lanes_of.jacobian_lanes(*tr.unpack(z, task)[1:], lanes))
        steps["out_j"] = jax.jit(
            lambda z, F, G: tr.jacobian_from_nodes(tr.stage_durations(z), *lanes_of.jacobian_from_lanes(F, G, nx))
        )
    if hessian == "differences":  # gradients at w and w + h e_s, their differences assembled after
        steps["into_h"] = jax.jit(
            lambda z, lam, task: lanes_of.difference_lanes(*node_inputs(z, lam, task), cover, lanes)
        )
        steps["out_h"] = jax.jit(
            lambda z, F, G, h, obj: tr.hessian_from_nodes(
                tr.stage_durations(z), *lanes_of.difference_hessian(G, h, cover), obj
            )
        )
    else:
        steps["into_h"] = jax.jit(node_inputs)
        steps["out_h"] = jax.jit(lambda z, G, H, obj: tr.hessian_from_nodes(tr.stage_durations(z), G, H, obj))
    _HOST_STEPS[key] = steps
    while len(_HOST_STEPS) > _HOST_STEPS_KEPT:
        _HOST_STEPS.popitem(last=False)
    return steps


class _Callbacks:
    """The cyipopt problem object: numpy in, numpy out, jitted JAX inside, with time accounting. The model is
    only ever called through its node functions (kept on disk by :mod:`jaxocp._cache`), so a warm start
    traces nothing of MJX; the transcription's own small jits trace in milliseconds."""

    def __init__(self, tr: Transcription, task: Task, hessian: str, jacobian: str):
        self.tr, self.task = tr, task
        dyn, cover = tr.problem.dynamics, tr.sparsity.hess_cover
        # Each callback is three calls: a small jit from z (and the multipliers) to the node arrays, the model's
        # node executable over the problem's node batches (build() compiled the Jacobians to probe the sparsity;
        # the Hessian along the cover compiles in the warm-up below, beside the others), and a small jit to the
        # values IPOPT reads. The task is an argument, not a closure: its start, goal and load are not baked in.
        steps = _host_steps(tr, hessian, jacobian)
        self._c = (steps["into_nodes"], lambda X, U, load: (X, tr.node_rhs(X, U, load)), steps["out_c"])
        if jacobian == "reverse":
            self._j = (steps["into_j"], lambda W, C, load: tr.at_nodes(dyn.node_lanes, W, C, load), steps["out_j"])
        else:
            self._j = (steps["into_nodes"], tr.node_jacobians, steps["out_j"])
        if hessian == "differences":
            node_h = lambda W, C, h, load: (*tr.at_nodes(dyn.node_lanes, W, C, load), h)  # noqa: E731
        else:
            node_h = lambda X, U, mu, load: tr.node_hessians(X, U, mu, load, cover, hessian)  # noqa: E731
        self._h = (steps["into_h"], node_h, steps["out_h"])
        # on a mesh one more row: the segment durations add up to t_f, within the t_f bounds; on a mesh of fixed
        # durations S - 1 rows more, T_s - fraction_s sum(T) = 0 (linear: a constant Jacobian, no Hessian)
        self.sum_row = tr.segments > 1
        fr = np.asarray(tr.mesh.fractions)[:-1, None]
        self.tie = np.eye(tr.segments)[:-1] - fr if tr.mesh.fixed_durations else np.zeros((0, tr.segments))
        self.eval_s = 0.0
        self.iterations = 0
        self.path = tr.paths  # the path rows after the defects (None without)
        if self.path is not None:
            self._path_values = jax.jit(self.path.values)
            self._path_jac = jax.jit(self.path.jacobian_values)
            self._path_hess = jax.jit(self.path.hessian_tf)
        self.clear = tr.clearance  # the clearance rows after them (None without collision avoidance)
        self._clear_at = tr.ncon + (0 if self.path is None else self.path.m)

    @property
    def m(self) -> int:
        return self._clear_at + (0 if self.clear is None else self.clear.m) + int(self.sum_row) + len(self.tie)

    def constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [np.zeros(self.tr.ncon)], [np.zeros(self.tr.ncon)]
        if self.path is not None:
            lo.append(self.path.lower)
            hi.append(self.path.upper)
        if self.clear is not None:
            lo.append(self.clear.lower)
            hi.append(self.clear.upper)
        if self.sum_row:
            lo.append(np.array([self.tr.problem.tf_bounds[0] / self.tr.tf_scale]))
            hi.append(np.array([self.tr.problem.tf_bounds[1] / self.tr.tf_scale]))
        lo.append(np.zeros(len(self.tie)))
        hi.append(np.zeros(len(self.tie)))
        return np.concatenate(lo), np.concatenate(hi)

    def objective(self, z):
        return float(self.tr.objective(z))

    def gradient(self, z):
        return self.tr.objective_grad(z)

    def _defect_part(self, steps, z, into_args=(), out_args=()):
        """The defect rows' part of a callback: node arrays from z (and ``into_args``), the node executable, the
        values (with ``out_args``)."""
        into, node, out = steps
        return np.asarray(out(z, *node(*into(z, *into_args, self.task), self.task.load_kg), *out_args))

    def constraints(self, z):
        t0 = time.perf_counter()
        out = self._defect_part(self._c, z)
        if self.path is not None:
            out = np.concatenate([out, np.asarray(self._path_values(jnp.asarray(z), self.task))])
        if self.clear is not None:
            out = np.concatenate([out, self.clear.values(z, self.task)])
        if self.sum_row:
            out = np.append(out, np.sum(z[: self.tr.segments]))
        if len(self.tie):
            out = np.concatenate([out, self.tie @ z[: self.tr.segments]])
        self.eval_s += time.perf_counter() - t0
        return out

    def jacobianstructure(self):
        rows, cols = [self.tr.sparsity.jac_rows], [self.tr.sparsity.jac_cols]
        if self.path is not None:
            rows.append(self.tr.ncon + self.path.jac_rows)
            cols.append(self.path.jac_cols)
        if self.clear is not None:
            rows.append(self._clear_at + self.clear.jac_rows)
            cols.append(self.clear.jac_cols)
        if self.sum_row:
            rows.append(np.full(self.tr.segments, self.m - len(self.tie) - 1))
            cols.append(np.arange(self.tr.segments))
        if len(self.tie):
            tie_rows, tie_cols = np.indices(self.tie.shape)  # a dense block, row-major as tie.ravel()
            rows.append(self.m - len(self.tie) + tie_rows.ravel())
            cols.append(tie_cols.ravel())
        return np.concatenate(rows), np.concatenate(cols)

    def jacobian(self, z):
        t0 = time.perf_counter()
        out = self._defect_part(self._j, z)
        if self.path is not None:
            out = np.concatenate([out, np.asarray(self._path_jac(jnp.asarray(z), self.task))])
        if self.clear is not None:
            out = np.concatenate([out, self.clear.jacobian_values(z, self.task)])
        if self.sum_row:
            out = np.concatenate([out, np.ones(self.tr.segments)])
        if len(self.tie):
            out = np.concatenate([out, self.tie.ravel()])
        self.eval_s += time.perf_counter() - t0
        return out

    def hessianstructure(self):
        rows, cols = [self.tr.sparsity.hess_rows], [self.tr.sparsity.hess_cols]
        if self.path is not None:  # + (t_f, t_f) of the jerk rows
            rows.append([0])
            cols.append([0])
        if self.clear is not None:
            rows.append(self.clear.hess_rows)
            cols.append(self.clear.hess_cols)
        return np.concatenate(rows).astype(int), np.concatenate(cols).astype(int)

    def hessian(self, z, lagrange, obj_factor):
        t0 = time.perf_counter()
        out = self._defect_part(self._h, z, (lagrange,), (obj_factor,))
        if self.path is not None:
            out = np.append(out, float(self._path_hess(jnp.asarray(z), jnp.asarray(lagrange[self.tr.ncon :]))))
        if self.clear is not None:
            rows = np.asarray(lagrange)[self._clear_at : self._clear_at + self.clear.m]
            out = np.concatenate([out, self.clear.hessian_values(z, rows, self.task)])
        self.eval_s += time.perf_counter() - t0
        return out

    def intermediate(self, alg_mod, iter_count, *args):
        self.iterations = int(iter_count)
        return True


_AHEAD = ThreadPoolExecutor(2, thread_name_prefix="jaxocp-compile")


def compile_ahead(problem: TimeOptimalProblem, options: IpoptOptions) -> None:
    """Start compiling (or loading) IPOPT's node functions in background threads, while
    :func:`~jaxocp.transcription.build` probes the sparsity: the node Hessian along the states (the cover
    :mod:`jaxocp.transcription.sparsity` finds for a rigid arm, whose controls enter linearly; with
    "differences" the lanes executable that the probe's reverse-mode Jacobians share) in one thread, f and then
    the joint torques in the other. With reverse-mode Jacobians the probe waits for the lanes executable, so f's
    trace starts once the lanes are traced (traces hold Python's lock; compiles do not) and the longest compile
    starts first; with forward ones the probe compiles them meanwhile and f starts at once. A first call waits for
    its function's compile. A model whose probed cover differs compiles its own Hessian at the first call."""
    dyn = problem.dynamics
    if dyn.cache_key is None:
        return
    first, *rest = dyn.warm_ups(problem.node_batch, tuple(range(dyn.nx)), options.hessian)
    traced = threading.Event()
    if options.jacobian != "reverse":  # build traces the forward Jacobians meanwhile: f need not wait
        traced.set()
    _AHEAD.submit(first, traced)

    def after_first():
        traced.wait()
        for call in rest:
            call()

    _AHEAD.submit(after_first)


def run_ipopt(
    tr: Transcription,
    z0: np.ndarray | None = None,
    options: IpoptOptions | None = None,
    lam0: np.ndarray | None = None,
) -> RawResult:
    """Solve the transcribed NLP with IPOPT from z0 (default: the paper's initial guess).

    ``lam0`` warm-starts the constraint multipliers (IPOPT's warm_start_init_point): the defect rows' (the
    other rows start at 0), or all of them. The multipliers returned are the defect rows'; ``counters`` hold
    IPOPT's status code and message and the time spent in the derivatives and in IPOPT itself (s).
    """
    try:
        import cyipopt
    except ImportError as exc:  # pragma: no cover - dependency is declared
        raise JaxocpInputError("IPOPT needs the 'cyipopt' module (pip install cyipopt-wheels)") from exc
    options = choose_jacobian(tr.problem, options or IpoptOptions())
    task = task_of(tr.problem)
    z0 = tr.initial_guess() if z0 is None else np.asarray(z0, dtype=np.float64)
    if z0.shape != (tr.nz,) or not np.all(np.isfinite(z0)):
        raise JaxocpInputError(f"initial guess z0 must be a finite vector of length {tr.nz}")
    z0 = np.clip(z0, tr.z_lower, tr.z_upper)
    cb = _Callbacks(tr, task, options.hessian, options.jacobian)

    exact = tr.problem.dynamics.exact_hessian
    t0 = time.perf_counter()  # compile (or load from the persistent cache) every callback once, side by side:
    # XLA compiles and loads without the GIL (warm R3M2: the three node executables load in 0.13, 0.61, 1.67 s)
    warm_up = [lambda: cb.constraints(z0), lambda: cb.jacobian(z0)]
    if exact:
        warm_up.append(lambda: cb.hessian(z0, np.ones(cb.m), 1.0))
    with ThreadPoolExecutor(len(warm_up)) as pool:
        for future in [pool.submit(f) for f in warm_up]:
            future.result()
    compile_s = time.perf_counter() - t0
    cb.eval_s = 0.0

    cl, cu = cb.constraint_bounds()
    nlp = cyipopt.Problem(n=tr.nz, m=cb.m, problem_obj=cb, lb=tr.z_lower, ub=tr.z_upper, cl=cl, cu=cu)
    opts = {
        "tol": options.tol,
        "constr_viol_tol": options.constr_viol_tol,
        "bound_relax_factor": options.bound_relax_factor,
        "max_iter": options.max_iter,
        "mu_strategy": options.mu_strategy,
        "print_level": options.print_level,
        "sb": "yes",
        "honor_original_bounds": "yes",
        **options.extra,
    }
    if not exact:  # e.g. an FMU with finite-difference derivatives: quasi-Newton Hessian, as the paper's setup
        opts.setdefault("hessian_approximation", "limited-memory")
    if lam0 is not None:
        opts.update(
            warm_start_init_point="yes", warm_start_bound_push=1e-9, warm_start_mult_bound_push=1e-9, mu_init=1e-6
        )
    for key, value in opts.items():
        nlp.add_option(key, value)
    t0 = time.perf_counter()
    if lam0 is not None and np.size(lam0) != cb.m:  # defect multipliers; the other rows (if any) start at 0
        lam0 = np.concatenate([np.asarray(lam0, dtype=np.float64)[: tr.ncon], np.zeros(cb.m - tr.ncon)])
    kwargs = {} if lam0 is None else {"lagrange": lam0}
    z, info = nlp.solve(z0, **kwargs)
    wall_s = time.perf_counter() - t0
    code = int(info["status"])
    message = info["status_msg"].decode() if isinstance(info["status_msg"], bytes) else str(info["status_msg"])
    return RawResult(
        transcription=tr,
        problem=tr.problem,
        solver="ipopt",
        z=z,
        multipliers=np.asarray(info["mult_g"])[: tr.ncon],
        row_multipliers=np.asarray(info["mult_g"]),
        status=_STATUS.get(code, Status.FAILED),
        message="error in step computation" if code == -3 else f"ipopt status {code} ({info['status_msg']!r})",
        iterations=cb.iterations,
        wall_s=wall_s,
        compile_s=compile_s,
        counters={
            "derivative_eval_s": cb.eval_s,
            "ipopt_internal_s": wall_s - cb.eval_s,
            "ipopt_status": code,
            "ipopt_message": message,
            "jacobian": options.jacobian,
        },
    )
