"""A user's own arm: the 7-joint Menagerie-style test arm (tests/models/arm7_menagerie_style.xml), home -> ready.

Usage: python bench/bench_own_arm.py [--nodes 15 20] [--solvers ipopt ipm] [--repeat 2]
                                     [--out bench/results/own_arm_cpu.json]
Each (solver, nodes) runs in a fresh process with the compile cache off (``JAXOCP_CACHE_DIR=off``): "cold" is
that process's first solve (model load, trace, compile and solve: what a first ``jaxocp solve --mjcf`` costs),
"after compile" the best of ``repeat`` further solves in the same process. Reports t_f, iterations, status and
the task's speed bound (max over joints of |qf - q0| / qd_max).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARM7 = ROOT / "tests" / "models" / "arm7_menagerie_style.xml"


def one(solver: str, nodes: int, repeat: int) -> dict:
    t0 = time.perf_counter()
    import jaxocp

    t_import = time.perf_counter() - t0
    problem = jaxocp.TimeOptimalProblem.from_mjcf(ARM7, "key:home", "key:ready", nodes=nodes, payload_body="tool")
    sol = jaxocp.solve(problem, solver=solver, open_loop=False)
    cold = time.perf_counter() - t0
    walls = []
    for _ in range(repeat):
        again = jaxocp.solve(problem, solver=solver, open_loop=False)
        walls.append(again.wall_s)
        assert again.tf == sol.tf or abs(again.tf - sol.tf) < 1e-12
    return {
        "solver": solver,
        "nodes": nodes,
        "status": sol.status,
        "tf_s": sol.tf,
        "tf_speed_bound_s": problem.tf_speed_bound,
        "tf_over_speed_bound": sol.tf / problem.tf_speed_bound,
        "iterations": sol.iterations,
        "max_defect": sol.max_defect,
        "max_bound_violation": sol.max_bound_violation,
        "effort_weight_s": problem.effort_weight,
        "cold_process_s": cold,
        "import_s": t_import,
        "cold_compile_s": sol.compile_s,
        "cold_solve_s": sol.wall_s,
        "after_compile_solve_s": min(walls) if walls else None,
        "after_compile_solve_runs_s": walls,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[15, 20])
    ap.add_argument("--solvers", nargs="+", default=["ipopt", "ipm"])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default="bench/results/own_arm_cpu.json")
    ap.add_argument("--one", nargs=2, metavar=("SOLVER", "NODES"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.repeat)))
        return
    import jaxocp  # noqa: F401

    import jax
    import mujoco

    result = {
        "device": str(jax.devices()[0]),
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "model": str(ARM7.relative_to(ROOT)),
        "task": "key:home -> key:ready, payload body 'tool', load 0 kg",
        "runs": [],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "JAXOCP_CACHE_DIR": "off"}
    for solver in args.solvers:
        for nodes in args.nodes:
            cmd = [sys.executable, __file__, "--one", solver, str(nodes), "--repeat", str(args.repeat)]
            res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
            run = json.loads(res.stdout.strip().splitlines()[-1])
            result["runs"].append(run)
            print(json.dumps(run), flush=True)
            out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
