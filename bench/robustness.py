"""Robustness suites: seeded random tasks within 95 % of the joint ranges and loads 0-15 kg, every one solved
and verified; convergence rates, iteration percentiles and failure statuses per robot and solver.

Usage: python bench/robustness.py [--sets r3m2:ipopt:200 r3m2:ipm:200 r3m1:ipopt:100 r3m1:ipm:100
                                           rocr6:ipopt:50:0-1 arm7:ipopt:30] [--nodes 20] [--spread 0.95]
                                  [--out bench/results/robustness_cpu.json]
ipopt solves one task at a time, ipm the whole set in one batched call (``jaxocp.solve_batch``); both with
the default effort phase (on for six or more joints). ``arm7`` is the Menagerie-style 7-joint test arm
(``tests/models/arm7_menagerie_style.xml``, 15 nodes, payload on ``tool``). A set may name its load range
(``:LO-HI`` kg, default 0-15). Every task also records whether the actuators can hold its start and goal at
rest (``start_and_goal_holdable``; the ROCR6's 0.21 A bounds hold 191 of 200 random poses at 0 kg, 119 at 1 kg,
none at 15 kg): the rate among those is ``converged_of_holdable`` / ``holdable_tasks``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.sweep import random_tasks

import jax
import numpy as np

ARM7 = Path(__file__).resolve().parents[1] / "tests" / "models" / "arm7_menagerie_style.xml"


def base_problem(robot: str, nodes: int):
    if robot == "arm7":
        return jaxocp.TimeOptimalProblem.from_mjcf(ARM7, "key:home", "key:ready", nodes=15, payload_body="tool")
    return jaxocp.preset(robot, nodes=nodes)


def run_set(
    robot: str, solver: str, count: int, nodes: int, spread: float, loads: tuple[float, float] = (0.0, 15.0)
) -> dict:
    base = base_problem(robot, nodes)
    tasks = random_tasks(base, count, seed=0, spread=spread, keep_first=False, load_range_kg=loads)
    held = [_holdable(p) for p in tasks]
    t0 = time.perf_counter()
    if solver == "ipm":
        sols = jaxocp.solve_batch(tasks)
    else:
        sols = [jaxocp.solve(p, solver=solver, open_loop=False) for p in tasks]
    wall = time.perf_counter() - t0
    rows = []
    for i, s in enumerate(sols):
        between = jaxocp.trajectory.between_nodes_check(s)["hermite"]
        ep = s.effort_phase or {}
        restarts = [r["status_before"] for r in (ep.get("restarted_phase1"), s.timings.get("restarted")) if r]
        rows.append(
            {
                "task": i,
                "status": s.status,
                "solver": s.solver,
                "restarted_from": restarts,  # statuses a warm IPOPT restart started from (phase 1, returned phase)
                "tf": s.tf,
                "iterations": s.iterations,
                "max_defect": s.max_defect,
                "max_bound_violation": s.max_bound_violation,
                "verified": s.verification.meets(),
                "between_nodes_max_violation": max(between[f"max_{k}_violation"] for k in ("q", "qd", "u")),
                "effort_phase": None if s.effort_phase is None else s.effort_phase["used"],
                "status_phase1": None if s.effort_phase is None else s.effort_phase["status_phase1"],
                "load_kg": s.problem.load_kg,
                "start_and_goal_holdable": held[i],
            }
        )
    its = np.array([r["iterations"] for r in rows])
    statuses = [r["status"] for r in rows]
    solvers = [r["solver"] for r in rows]
    ok = [r["status"] == "converged" and r["verified"] for r in rows]
    return {
        "robot": robot,
        "solver": solver,
        "tasks": count,
        "loads_kg": list(loads),
        "holdable_tasks": int(sum(held)),
        "converged_of_holdable": int(sum(g and h for g, h in zip(ok, held, strict=True))),
        "nodes": tasks[0].nodes,
        "spread": spread,
        "converged_and_verified": int(sum(ok)),
        "rate": float(np.mean(ok)),
        "status_counts": {k: statuses.count(k) for k in sorted(set(statuses))},
        "solver_counts": {k: solvers.count(k) for k in sorted(set(solvers))},
        "tasks_with_ipopt_restart": int(sum(bool(r["restarted_from"]) for r in rows)),
        "iterations_p50_p90_p99_max": [float(np.percentile(its, p)) for p in (50, 90, 99)] + [int(its.max())],
        "wall_s": wall,
        "failures": [r for r, good in zip(rows, ok, strict=True) if not good],
        "rows": rows,
    }


def _holdable(problem) -> bool:
    """Whether the actuators can hold the start and the goal at rest within their bounds (least squares)."""
    from jaxocp.hints import holding_controls

    u = holding_controls(problem)
    return bool(np.all((u >= problem.u_bounds[:, 0] - 1e-12) & (u <= problem.u_bounds[:, 1] + 1e-12)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    default = ["r3m2:ipopt:200", "r3m2:ipm:200", "r3m1:ipopt:100", "r3m1:ipm:100"]
    default += ["rocr6:ipopt:50:0-1", "arm7:ipopt:30"]
    ap.add_argument("--sets", nargs="+", default=default)
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--spread", type=float, default=0.95)
    ap.add_argument("--out", default="bench/results/robustness_cpu.json")
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"device": str(jax.devices()[0]), "jax": jax.__version__, "sets": []}
    for item in args.sets:
        robot, solver, count, *load = item.split(":")  # robot:solver:count[:lo-hi kg]
        loads = tuple(float(v) for v in load[0].split("-")) if load else (0.0, 15.0)
        r = run_set(robot, solver, int(count), args.nodes, args.spread, loads)
        result["sets"].append(r)
        summary = {k: v for k, v in r.items() if k not in ("rows", "failures")}
        print(json.dumps(summary), flush=True)
        out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
