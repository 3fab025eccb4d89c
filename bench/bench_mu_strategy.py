"""How many iterations each barrier-parameter rule costs, measured with IPOPT on the same tasks.

Usage: python bench/bench_mu_strategy.py [--robots r3m2 r3m1] [--tasks 15] [--solvers ipopt ipm]
           [--out bench/results/mu_strategy_cpu.json]

IPOPT offers the monotone Fiacco-McCormick rule and adaptive ones (its mu oracles: the quality function, LOQO's
rule and Mehrotra's probing, with or without the KKT-error fallback), so its iteration counts on the same NLPs are
the yardstick for the JAX interior point's own rules (monotone, probing, adaptive). Per robot: the paper's task and
``--tasks`` seeded random tasks (effort weight 1e-3 s), 20 nodes, phase 1 only; per rule: iterations per task,
their sum, converged count, t_f per task. ``--solvers ipm`` runs the ipm's own rules (``IPMOptions.
mu_strategy``) on the same tasks (R3M2 with the closed-form model, R3M1 with MJX), with the solver that finished
each task (the ipm, or IPOPT after a stalled ipm run).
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
    "adaptive_probing_kkt_error": {
        "mu_strategy": "adaptive",
        "extra": {"mu_oracle": "probing", "adaptive_mu_globalization": "kkt-error"},
    },
}
IPM_RULES = ("monotone", "probing", "adaptive")
IPM_DYNAMICS = {"r3m2": "ref", "r3m1": "mjx"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", nargs="+", default=["r3m2", "r3m1"])
    ap.add_argument("--tasks", type=int, default=15)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--solvers", nargs="+", default=["ipopt"], choices=["ipopt", "ipm"])
    ap.add_argument("--out", default="bench/results/mu_strategy_cpu.json")
    a = ap.parse_args()
    result = {"nodes": 20, "effort_weight_s": 1e-3, "seed": a.seed, "rows": []}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for robot, solver_name in ((r, s) for r in a.robots for s in a.solvers):
        dynamics = IPM_DYNAMICS.get(robot, "mjx") if solver_name == "ipm" else "mjx"
        paper = jaxocp.preset(robot, nodes=20, dynamics=dynamics)
        tasks = [paper] + random_tasks(paper.replace(effort_weight=1e-3), a.tasks, seed=a.seed)
        rules = RULES if solver_name == "ipopt" else {r: {"mu_strategy": r} for r in IPM_RULES}
        for rule, kw in rules.items():
            if solver_name == "ipopt":
                solver = jaxocp.IPOPT(jaxocp.IpoptOptions(**kw))
            else:
                solver = jaxocp.IPM(jaxocp.IPMOptions(**kw))
            sols = [jaxocp.solve(p, solver=solver, open_loop=False, effort_phase="off") for p in tasks]
            iters = [s.iterations for s in sols]
            row = {"robot": robot, "solver": solver_name, "dynamics": dynamics, "rule": rule, "iterations": iters}
            row |= {"sum": int(sum(iters)), "converged": int(sum(s.converged for s in sols))}
            row |= {"finished_by": [s.solver for s in sols], "tf_s": [s.tf for s in sols]}
            result["rows"].append(row)
            print(json.dumps(result["rows"][-1]), flush=True)
            out.write_text(json.dumps(result, indent=1) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
