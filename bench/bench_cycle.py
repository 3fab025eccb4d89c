"""Cycles through waypoints against the same moves made rest to rest: total time, iterations and solve time
(after compile), on R3M2 (MJX, 10 nodes per leg) and the 7-joint test arm (MJX, 6 nodes per leg). The rest-to-
rest moves are the cycle that stops at every waypoint (the same legs and nodes: it decouples into the separate
moves), and, as a finer reference, the moves solved one by one at 20 nodes. Writes bench/results/cycle_cpu.json.

Usage: python bench/bench_cycle.py [--out bench/results/cycle_cpu.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _tasks():
    r3m2 = jaxocp.preset("r3m2", nodes=10)
    yield "r3m2", r3m2, [[0.3, -1.6, 0.3], {"q": [0.6, -1.9, 0.6], "stop": True}, [0.8, -1.7, 0.9]]
    arm7 = jaxocp.TimeOptimalProblem.from_mjcf(
        ROOT / "tests" / "models" / "arm7_menagerie_style.xml", q0="key:home", qf="key:ready",
        payload_body="tool", load_kg=1.0, nodes=6,
    )  # fmt: skip
    d, lo, hi = arm7.qf - arm7.q0, arm7.q_bounds[:, 0] + 0.05, arm7.q_bounds[:, 1] - 0.05
    w = [np.clip(arm7.q0 + f * d + off, lo, hi) for f, off in ((0.25, 0.1), (0.5, -0.1), (0.75, 0.05))]
    yield "arm7", arm7, [w[0], {"q": w[1], "stop": True}, w[2]]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="bench/results/cycle_cpu.json")
    args = ap.parse_args()
    rows = {}
    for name, base, via in _tasks():
        problem = base.replace(via=via)
        jaxocp.solve(problem, open_loop=False)  # compile
        t0 = time.perf_counter()
        cycle = jaxocp.solve(problem, open_loop=False)
        cycle_s = time.perf_counter() - t0
        stops_problem = base.replace(via=[{"q": w.q, "stop": True} for w in problem.via])
        t0 = time.perf_counter()
        stops = jaxocp.solve(stops_problem, open_loop=False)
        stops_s = time.perf_counter() - t0
        q, _ = problem.knots()
        moves = [base.replace(q0=a, qf=b, nodes=20) for a, b in zip(q[:-1], q[1:], strict=True)]
        jaxocp.solve(moves[0], open_loop=False)  # compile
        t0 = time.perf_counter()
        separate = [jaxocp.solve(m, open_loop=False) for m in moves]
        separate_s = time.perf_counter() - t0
        rows[name] = {
            "legs": len(via) + 1,
            "modes": [w.mode for w in problem.via],
            "nodes_per_leg": base.nodes,
            "cycle_status": cycle.status,
            "cycle_tf_s": cycle.tf,
            "cycle_iterations": cycle.iterations,
            "cycle_solve_s": cycle_s,
            "leg_durations_s": [g["duration_s"] for g in cycle.legs],
            "max_waypoint_error_rad": max(g["q_error_rad"] for g in cycle.legs),
            "all_stop_status": stops.status,
            "all_stop_tf_s": stops.tf,
            "all_stop_iterations": stops.iterations,
            "all_stop_solve_s": stops_s,
            "cycle_over_all_stop": cycle.tf / stops.tf,
            "separate_status": [s.status for s in separate],
            "separate_tf_s": [s.tf for s in separate],
            "separate_sum_s": sum(s.tf for s in separate),
            "separate_iterations": sum(s.iterations for s in separate),
            "separate_solve_s": separate_s,
            "cycle_over_separate_20_nodes": cycle.tf / sum(s.tf for s in separate),
        }
        print(name, json.dumps(rows[name]), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"machine": platform.processor() or platform.machine(), "cases": rows}, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
