"""How many iterations each barrier-parameter rule costs, measured with IPOPT on the same tasks.

Usage: python bench/bench_mu_strategy.py [--robots r3m2 r3m1] [--tasks 15] [--out bench/results/mu_strategy_cpu.json]

The JAX interior point updates mu by the monotone Fiacco-McCormick rule. IPOPT offers that rule and adaptive ones
(its mu oracles: the quality function, LOQO's rule and Mehrotra's probing), so its iteration counts on the same
NLPs say what an adaptive rule would save the ipm before anyone writes one. Per robot: the paper's task and
``--tasks`` seeded random tasks (effort weight 1e-3 s), 20 nodes, phase 1 only; per rule: iterations per task,
their sum, converged count, the paper task's t_f.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.sweep import random_tasks

RULES = {
    "monotone": {"mu_strategy": "monotone"},
    "adaptive_quality_function": {"mu_strategy": "adaptive"},
    "adaptive_loqo": {"mu_strategy": "adaptive", "extra": {"mu_oracle": "loqo"}},
    "adaptive_probing": {"mu_strategy": "adaptive", "extra": {"mu_oracle": "probing"}},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", nargs="+", default=["r3m2", "r3m1"])
    ap.add_argument("--tasks", type=int, default=15)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="bench/results/mu_strategy_cpu.json")
    a = ap.parse_args()
    result = {"nodes": 20, "effort_weight_s": 1e-3, "seed": a.seed, "rows": []}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for robot in a.robots:
        paper = jaxocp.preset(robot, nodes=20)
        tasks = [paper] + random_tasks(paper.replace(effort_weight=1e-3), a.tasks, seed=a.seed)
        for rule, kw in RULES.items():
            solver = jaxocp.IPOPT(jaxocp.IpoptOptions(**kw))
            sols = [jaxocp.solve(p, solver=solver, open_loop=False, effort_phase="off") for p in tasks]
            iters = [s.iterations for s in sols]
            row = {"robot": robot, "rule": rule, "iterations": iters, "sum": int(sum(iters))}
            row |= {"converged": int(sum(s.converged for s in sols)), "paper_tf_s": sols[0].tf}
            result["rows"].append(row)
            print(json.dumps(result["rows"][-1]), flush=True)
            out.write_text(json.dumps(result, indent=1) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
