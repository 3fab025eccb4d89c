"""Cost growth: IPOPT wall time (after compile), iterations, time per iteration and t_f against the node count
for R3M2 and R3M1 (the Table 1/2 tasks), and against the number of joints (3, 6, 7) at 20 nodes.

Usage: python bench/bench_growth.py [--nodes 20 40 60 100 150 200] [--robots r3m2 r3m1]
                                    [--out bench/results/growth_cpu.json]
The 7-joint arm is the Menagerie-style test arm (``tests/models/arm7_menagerie_style.xml``). The effort phase
is off (pure minimum time), so every row is one NLP solve.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)

ARM7 = Path(__file__).resolve().parents[1] / "tests" / "models" / "arm7_menagerie_style.xml"


def row(label: str, problem) -> dict:
    t0 = time.perf_counter()
    jaxocp.solve(problem, open_loop=False, effort_phase="off")  # compile (or load) once
    first_s = time.perf_counter() - t0
    sol = jaxocp.solve(problem, open_loop=False, effort_phase="off")
    r = {
        "case": label,
        "joints": problem.dynamics.nq,
        "nodes": problem.nodes,
        "variables": 1 + (problem.nodes - 2) * 2 * problem.dynamics.nq + problem.nodes * problem.dynamics.nu,
        "status": sol.status,
        "tf": sol.tf,
        "iterations": sol.iterations,
        "solve_s": sol.wall_s,
        "s_per_iteration": sol.wall_s / max(sol.iterations, 1),
        "derivative_eval_s": sol.timings.get("derivative_eval_s"),
        "ipopt_internal_s": sol.timings.get("ipopt_internal_s"),
        "first_call_s": first_s,
    }
    print(json.dumps(r), flush=True)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 60, 100, 150, 200])
    ap.add_argument("--robots", nargs="+", default=["r3m2", "r3m1"])
    ap.add_argument("--out", default="bench/results/growth_cpu.json")
    a = ap.parse_args()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"solver": "ipopt", "by_nodes": [], "by_joints": []}
    arm7 = jaxocp.TimeOptimalProblem.from_mjcf(ARM7, "key:home", "key:ready", nodes=20, payload_body="tool")
    for robot in a.robots:  # the 20-node rows of by_nodes are by_joints' rows; arm7 after the first robot
        for n in a.nodes:
            result["by_nodes"].append(row(robot, jaxocp.preset(robot, nodes=n)))
            if n == 20:
                result["by_joints"].append(result["by_nodes"][-1])
            out.write_text(json.dumps(result, indent=1))
        if robot == a.robots[0]:
            result["by_joints"].append(row("arm7", arm7))
            out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
