"""What a batch costs on the host after its solve: judging and assembling each member's solution.

Usage: python bench/bench_batch_host.py [--robot r3m2] [--dynamics ref] [--size 256] [--repeats 3]
                                         [--out bench/results/batch_host_cpu.json]

``jaxocp.solve_batch`` on seeded random tasks (effort weight 1e-3 s), once to compile, then ``--repeats`` times:
the host part is the call's wall time less the batched solve's own (``wall_s``), per member in ms.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.sweep import random_tasks

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m2")
    ap.add_argument("--dynamics", default="ref")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="bench/results/batch_host_cpu.json")
    args = ap.parse_args()
    base = jaxocp.preset(args.robot, nodes=20, dynamics=args.dynamics).replace(effort_weight=1e-3)
    tasks = random_tasks(base, args.size, seed=0)
    jaxocp.solve_batch(tasks)  # compile
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        sols = jaxocp.solve_batch(tasks)
        total = time.perf_counter() - t0
        host = total - sols[0].wall_s
        runs.append({"total_s": total, "batch_wall_s": sols[0].wall_s, "host_s": host})
        print(json.dumps(runs[-1]), flush=True)
    host = [r["host_s"] for r in runs]
    result = {
        "robot": args.robot,
        "dynamics": args.dynamics,
        "size": args.size,
        "converged": int(sum(s.converged for s in sols)),
        "tf_sum": float(np.sum([s.tf for s in sols])),
        "runs": runs,
        "host_ms_per_member_best": 1e3 * min(host) / args.size,
        "host_ms_per_member_median": 1e3 * float(np.median(host)) / args.size,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print("host ms per member (best, median):", result["host_ms_per_member_best"], result["host_ms_per_member_median"])


if __name__ == "__main__":
    main()
