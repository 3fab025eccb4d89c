"""Where one batched ipm iteration spends its time: each piece of an iteration timed alone, vmapped over B members.

Usage: python bench/bench_ipm_parts.py [--robot r3m1] [--batch 1024] [--nodes 20] [--warm-steps 12]
                                       [--out bench/results/ipm_parts.json]
B seeded random tasks (loads 0-15 kg, effort off) are advanced ``--warm-steps`` iterations (a state from the
middle of a solve), then each piece runs on that state: the node derivative pass, the first-order pass and
one constraint evaluation (a line-search trial), the dense KKT pieces (Hessian scatter, J^T J, Cholesky of
M, one solve with the factor), and the whole iteration (``step``) with the mean and largest inertia attempts
and line-search trials over the batch: under vmap the inner loops run as long as the busiest member's.
Each figure is the median of ``--repeats`` runs after a warm-up run (ms per batched call).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.solvers.ipm import IPMOptions, make_ipm
from jaxocp.sweep import random_tasks
from jaxocp.transcription import build, tasks_of
from jaxocp.transcription.dense import dense_hessian, dense_jacobian, jacobian_gram

import jax
import jax.numpy as jnp
import numpy as np
from bench_common import device_header  # the script's folder is on sys.path


def timed(fn, *args, repeats: int = 5) -> tuple[float, float, object]:
    """(compile s, median run ms, result) of ``jax.jit(fn)(*args)``."""
    t0 = time.perf_counter()
    exe = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    out = jax.block_until_ready(exe(*args))
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(exe(*args))
        runs.append(time.perf_counter() - t0)
    return compile_s, 1e3 * float(np.median(runs)), out


def measure(base, size: int, warm_steps: int, repeats: int, row: dict, save) -> None:
    """Fill ``row`` with the parts of one iteration for ``size`` random variants of ``base``, from a state
    ``warm_steps`` in; ``save()`` after each part (a call cut short keeps what it measured)."""
    problems = random_tasks(base, size)
    tr = build(problems[0])
    o = IPMOptions()
    solve = make_ipm(tr, o)
    tasks = tasks_of(problems)
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in problems]))
    state = jax.vmap(solve.init)(tasks, z0, jnp.zeros((size, tr.ncon)), jnp.full(size, o.mu_init))
    step = jax.jit(jax.vmap(solve.step))
    t0 = time.perf_counter()
    factorizations, trials = [], []
    for _ in range(warm_steps):
        f0, t0_ = np.asarray(state.factorizations), np.asarray(state.trials)
        state = jax.block_until_ready(step(state, tasks))
        factorizations.append(np.asarray(state.factorizations) - f0)
        trials.append(np.asarray(state.trials) - t0_)
    z, lam = state.z, state.lam
    row.update(batch=size, nz=tr.nz, ncon=tr.ncon, warm_steps_s=time.perf_counter() - t0)
    f, t = np.stack(factorizations), np.stack(trials)  # (steps, B)
    row["factorizations_mean"] = float(f.mean())
    row["factorizations_batch_max_mean"] = float(f.max(axis=1).mean())
    row["trials_mean"] = float(t.mean())
    row["trials_batch_max_mean"] = float(t.max(axis=1).mean())
    row["factorizations_per_step_max"] = f.max(axis=1).tolist()
    row["trials_per_step_max"] = t.max(axis=1).tolist()
    parts, compiles = row["parts_ms"], row["compile_s"] = {}, {}

    def put(name, fn, *args):
        compiles[name], parts[name], res = timed(fn, *args, repeats=repeats)
        print(f"B={size} {name}: {parts[name]:.3f} ms (compile {compiles[name]:.1f} s)", flush=True)
        save()
        return res

    def kkt_matrix(d, z, task):
        lo, hi = tr.z_bounds(task)
        sigma = 1.0 / (z - lo) + 1.0 / (hi - z)
        W = dense_hessian(tr, d.hess_vals) + jnp.diag(tr.objective_hess_diag(task))
        return W + jnp.diag(sigma) + jacobian_gram(tr, d.jac) / o.delta_c + 1e-2 * jnp.eye(tr.nz)

    put("step", jax.vmap(solve.step), state, tasks)  # the warm steps' executable (persistent cache)
    d = put("derivatives", jax.vmap(tr.derivatives), z, lam, tasks)
    M = put("kkt_matrix", jax.vmap(kkt_matrix), d, z, tasks)
    L = put("cholesky", jax.vmap(jnp.linalg.cholesky), M)
    rhs = jnp.ones((size, tr.nz))
    put("cho_solve", jax.vmap(lambda L, r: jax.scipy.linalg.cho_solve((L, True), r)), L, rhs)
    put("matvec", jax.vmap(lambda A, r: A @ r), M, rhs)
    put("matmul_nn", jax.vmap(lambda A: A @ A), M)
    put("dense_jacobian", jax.vmap(lambda d: dense_jacobian(tr, d.jac)), d)
    put("constraints", jax.vmap(tr.constraints), z, tasks)
    put("first_derivatives", jax.vmap(tr.first_derivatives), z, tasks)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m1")
    ap.add_argument("--batch", type=int, nargs="+", default=[1024])
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--warm-steps", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="bench/results/ipm_parts.json")
    a = ap.parse_args()
    result = device_header(robot=a.robot, nodes=a.nodes, runs=[])
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    base = jaxocp.preset(a.robot, nodes=a.nodes).replace(effort_weight=0.0)
    for size in a.batch:
        row: dict = {}
        result["runs"].append(row)
        measure(base, size, a.warm_steps, a.repeats, row, lambda: out.write_text(json.dumps(result, indent=1)))
        print(json.dumps({k: v for k, v in row.items() if "per_step" not in k}), flush=True)
        out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
