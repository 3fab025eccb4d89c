"""Solver benchmark on R3M2 (Table 1 task): iterations, compile and solve wall time, t_f, per solver.

Usage: python bench/bench_solvers.py [--nodes 20 100] [--solvers ipopt ipm] [--dynamics ref mjx]
                                     [--repeat 3] [--out bench/results/solvers_cpu.json]
Wall time is the best of ``repeat`` solves after compilation (compile time reported separately).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)

import jax


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "ipm", "al"])
    ap.add_argument("--dynamics", nargs="+", default=["ref", "mjx"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="bench/results/solvers_cpu.json")
    args = ap.parse_args()
    result = {
        "device": str(jax.devices()[0]),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "runs": [],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for nodes in args.nodes:
        for dyn in args.dynamics:
            problem = jaxocp.preset("r3m2", nodes=nodes, dynamics=dyn)
            for solver in args.solvers:
                sols = [jaxocp.solve(problem, solver=solver, open_loop=False) for _ in range(args.repeat)]
                best = min(sols, key=lambda s: s.wall_s)
                row = {
                    "nodes": nodes,
                    "dynamics": dyn,
                    "solver": solver,
                    "tf": best.tf,
                    "status": best.status,
                    "iterations": best.iterations,
                    "wall_s": best.wall_s,
                    "wall_s_all": [s.wall_s for s in sols],
                    "compile_s_first": sols[0].compile_s,
                    "max_defect": best.max_defect,
                    "max_bound_violation": best.max_bound_violation,
                    "timings": best.timings,
                }
                result["runs"].append(row)
                print(json.dumps(row), flush=True)
                out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
