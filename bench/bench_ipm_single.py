"""One task through the jitted JAX interior point (``solver="ipm"``), after compile, against IPOPT on the same task.

Usage: python bench/bench_ipm_single.py [--cases r3m2:20:ref:0 r3m2:20:mjx:0 r3m1:100:mjx:7] [--repeats 3]
                                        [--out bench/results/ipm_single_cpu.json]
A case is ROBOT:NODES:DYNAMICS:LOAD_KG; a solver "ipm", "ipopt" or one with options, "ipm:mu_strategy=adaptive".
Per case and solver: the first call's wall time (compile or cache load
included), the best solve time of ``--repeats`` after it, iterations, t_f, status and the solver that finished
it ("ipm+ipopt": the ipm stopped short and IPOPT's warm restart finished; iterations are then both runs'); phase 1
only (no effort phase), no open-loop check.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)

from bench_common import device_header, solver_of  # the script's folder is on sys.path


def one_case(case: str, solver: str, repeats: int) -> dict:
    robot, nodes, dynamics, load = case.split(":")
    problem = jaxocp.preset(robot, nodes=int(nodes), dynamics=dynamics, load_kg=float(load))
    run = lambda: jaxocp.solve(problem, solver=solver_of(solver), open_loop=False, effort_phase="off")  # noqa: E731
    t0 = time.perf_counter()
    sol = run()
    first = time.perf_counter() - t0
    best = min(run().wall_s for _ in range(repeats))
    restart = sol.timings.get("restarted") or {}
    return {"case": case, "solver": solver, "solved_by": sol.solver, "first_call_s": first, "solve_s": best,
            "iterations": sol.iterations, "tf": sol.tf, "status": sol.status, "factorizations":
            sol.timings.get("factorizations"), "before_restart": {k: restart.get(k) for k in
            ("status_before", "iterations_before", "restart_iterations")} if restart else None}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", nargs="+", default=["r3m2:20:ref:0", "r3m2:20:mjx:0", "r3m1:100:mjx:7"])
    ap.add_argument("--solvers", nargs="+", default=["ipm", "ipopt"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="bench/results/ipm_single_cpu.json")
    a = ap.parse_args()
    result = device_header(rows=[])
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for case in a.cases:
        for solver in a.solvers:
            result["rows"].append(one_case(case, solver, a.repeats))
            print(json.dumps(result["rows"][-1]), flush=True)
            out.write_text(json.dumps(result, indent=1) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
