"""Sweeps on Dask against the in-process loop: tasks/s for 1 and 2 local workers and the overhead per chunk.

R3M2, 20 nodes, IPOPT, seeded random tasks. Every configuration first runs a warm-up sweep (its workers compile or
load the executables), then the timed one on fresh task ids; the in-process loop is timed after its own compile.
Overhead per chunk = (1-worker wall - in-process wall) / chunks. Writes bench/results/distributed_cpu.json.

Usage: python bench/bench_distributed.py [--tasks 32] [--chunk 8]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.distributed import run_sweep
from jaxocp.sweep import random_tasks


def _tasks(base, count: int, seed: int) -> list[dict]:
    return [{"q0": p.q0.tolist(), "qf": p.qf.tolist(), "load_kg": p.load_kg} for p in random_tasks(base, count, seed)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tasks", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--out", default="bench/results")
    args = ap.parse_args()
    import distributed

    base = jaxocp.preset("r3m2", nodes=20)
    timed = _tasks(base, args.tasks, seed=1)
    jaxocp.solve(base, open_loop=False)  # compile in this process
    t0 = time.perf_counter()
    for task in timed:
        jaxocp.solve(base.replace(**task), open_loop=False)
    in_process = time.perf_counter() - t0
    result = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "case": f"R3M2, 20 nodes, IPOPT, {args.tasks} random tasks, chunks of {args.chunk}",
        "in_process": {"wall_s": in_process, "tasks_per_s": args.tasks / in_process},
    }
    for workers in (1, 2):
        with (
            distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
            ) as cluster,
            tempfile.TemporaryDirectory() as tmp,
        ):
            warm = _tasks(base, 2 * workers, seed=2)
            run_sweep(base, warm, Path(tmp) / "warm", cluster=cluster.scheduler_address, chunk_size=1, progress=False)
            t0 = time.perf_counter()
            s = run_sweep(
                base, timed, Path(tmp) / "run", cluster=cluster.scheduler_address, chunk_size=args.chunk,
                progress=False,
            )  # fmt: skip
            wall = time.perf_counter() - t0
        result[f"dask_{workers}_workers"] = {
            "wall_s": wall,
            "tasks_per_s": args.tasks / wall,
            "converged": s["counts"].get("converged", 0),
        }
    chunks = -(-args.tasks // args.chunk)
    result["overhead_per_chunk_s"] = (result["dask_1_workers"]["wall_s"] - in_process) / chunks
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "distributed_cpu.json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
