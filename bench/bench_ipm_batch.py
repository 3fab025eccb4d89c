"""Batched ipm throughput: B seeded random tasks (start, goal, load) of one robot solved in one vmapped call.

Usage: python bench/bench_ipm_batch.py [--robot r3m2|r3m1|rocr6] [--sizes 1 64 1024 8192] [--nodes 20]
                                       [--dynamics mjx|ref]
                                       [--out bench/results/ipm_batch.json]
For each batch size: compile time, wall time after compile, solves per second, converged fraction,
iterations (the batch runs until its slowest member stops), and t_f of the Table 1 task (member 0) next to a
single solve on the same device.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.solvers._compile import executable, structure_key
from jaxocp.solvers.ipm import STATUS_CODES, IPMOptions, make_ipm
from jaxocp.transcription import build, task_of

import jax
import jax.numpy as jnp
import numpy as np


def tasks(robot: str, count: int, nodes: int, dynamics: str, seed: int = 0):
    """Member 0 is the paper's task; the others have random start, goal (within 70 % of q_max) and load."""
    rng = np.random.default_rng(seed)
    first = jaxocp.preset(robot, nodes=nodes, dynamics=dynamics)
    out = [first]
    while len(out) < count:
        q0, qf = (rng.uniform(-0.7, 0.7, first.q_max.size) * first.q_max for _ in range(2))
        load = float(rng.uniform(0, 15)) if first.dynamics.has_payload else 0.0
        out.append(first.replace(q0=q0, qf=qf, load_kg=load))
    return out[:count]


def run(robot: str, size: int, nodes: int, dynamics: str, options: IPMOptions) -> dict:
    problems = tasks(robot, size, nodes, dynamics)
    tr = build(problems[0])
    batch = jax.tree.map(lambda *xs: jnp.stack(xs), *[task_of(p) for p in problems])
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in problems]))
    lam0 = jnp.zeros((size, tr.ncon))
    mu0 = jnp.full(size, options.mu_init)
    exe, compile_s = executable(
        ("bench", structure_key(problems[0]), options), lambda: jax.vmap(make_ipm(tr, options)), batch, z0, lam0, mu0
    )
    jax.block_until_ready(exe(batch, z0, lam0, mu0))  # warm-up (allocations)
    t0 = time.perf_counter()
    res = jax.block_until_ready(exe(batch, z0, lam0, mu0))
    wall_s = time.perf_counter() - t0
    codes = np.asarray(res.code)
    its = np.asarray(res.iterations)
    tf = np.asarray(res.z[:, 0]) * tr.tf_scale
    return {
        "robot": robot,
        "batch": size,
        "compile_s": compile_s,
        "wall_s": wall_s,
        "solves_per_s": size / wall_s,
        "us_per_solve": 1e6 * wall_s / size,
        "converged_fraction": float(np.mean(codes == 0)),
        "status_counts": {STATUS_CODES[int(c)]: int(np.sum(codes == c)) for c in np.unique(codes)},
        "iterations_max": int(its.max()),
        "iterations_median": float(np.median(its)),
        "tf_table1_member0": float(tf[0]),
        "tf_min": float(tf.min()),
        "tf_max": float(tf.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m2")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 8192])
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--dynamics", default="mjx")
    ap.add_argument("--out", default="bench/results/ipm_batch.json")
    args = ap.parse_args()
    options = IPMOptions()
    result = {
        "device": str(jax.devices()[0]),
        "device_kind": jax.devices()[0].device_kind,
        "jax": jax.__version__,
        "robot": args.robot,
        "nodes": args.nodes,
        "dynamics": args.dynamics,
        "options": options._asdict(),
        "runs": [],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for size in args.sizes:
        r = run(args.robot, size, args.nodes, args.dynamics, options)
        result["runs"].append(r)
        print(json.dumps(r), flush=True)
        out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
