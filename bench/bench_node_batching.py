"""Paired, in one process: IPOPT solves of 100 nodes on the fixed 10 x 10 mesh (R3M2, and R3M1 with 7 kg; forward
Jacobians, phase 1) with the host-side node batching before and after it became two jitted calls (``in_batches``)
and with the executables' signature before and after it cached dtype and tree names (``_signature``), alternating
old and new five times after one warm-up each. The old code is kept here, verbatim, as the baseline. Writes
bench/results/node_batching_cpu.json: each solve's time, the medians, the median of the pairs' ratios, and the
(t_f, iterations) seen, which must be one pair per robot.

    python bench/bench_node_batching.py
"""

from __future__ import annotations

import json
import os

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
import jaxocp._cache.traces as T
import jaxocp.mesh as M
import jaxocp.transcription.nlp as N
from jaxocp.mesh import Mesh
from jaxocp.solvers.ipopt import IpoptOptions

import jax
import jax.numpy as jnp
import numpy as np

OUT = os.path.join(os.path.dirname(__file__), "results", "node_batching_cpu.json")


def old_in_batches(fn, arrays, load_kg, batch):
    n = arrays[0].shape[0]
    pad = (-n) % batch
    grown = [jnp.concatenate([jnp.asarray(a), jnp.repeat(jnp.asarray(a)[-1:], pad, 0)]) for a in arrays]
    parts = [fn(*(g[i : i + batch] for g in grown), load_kg) for i in range(0, n + pad, batch)]
    if isinstance(parts[0], tuple):
        return tuple(jnp.concatenate(p)[:n] for p in zip(*parts, strict=True))
    return jnp.concatenate(parts)[:n]


def old_sig(args):
    leaves, tree = jax.tree.flatten(args)
    return (str(tree),) + tuple((tuple(np.shape(x)), str(jax.numpy.result_type(x))) for x in leaves)


new_ib, new_sig = M.in_batches, T._signature


def use(old):
    N.in_batches = old_in_batches if old else new_ib
    T._signature = old_sig if old else new_sig


def main() -> None:
    solver = jaxocp.IPOPT(options=IpoptOptions(jacobian="forward"))
    out = {}
    for robot, kw in [("r3m2", {}), ("r3m1", {"load_kg": 7.0})]:
        p = jaxocp.preset(robot, mesh=Mesh.uniform(10, 10, free_durations=False), **kw)
        for old in (True, False):
            use(old)
            jaxocp.solve(p, solver=solver, open_loop=False, effort_phase="off")
        res = {True: [], False: []}
        tfs = set()
        for _ in range(5):
            for old in (True, False):
                use(old)
                s = jaxocp.solve(p, solver=solver, open_loop=False, effort_phase="off")
                res[old].append(s.wall_s)
                tfs.add((repr(s.tf), s.iterations))
        ratio = [n / o for o, n in zip(res[True], res[False], strict=True)]
        out[robot] = {
            "old_s": res[True],
            "new_s": res[False],
            "median_old": float(np.median(res[True])),
            "median_new": float(np.median(res[False])),
            "median_ratio": float(np.median(ratio)),
            "tf_its": sorted(tfs),
        }
        print(robot, json.dumps(out[robot]), flush=True)
    with open(OUT, "w") as f:
        json.dump({"cpus": os.cpu_count(), "jax": jax.__version__, "cases": out}, f, indent=1)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
