"""100 nodes as one LGL segment or as a fixed mesh of 5 x 20 or 10 x 10 points (``Mesh.uniform(5, 20,
free_durations=False)``, CLI ``--nodes 100 --segments 5``)
and, for R3M2, the free mesh of the same points: t_f, iterations and the solve after compile (IPOPT, forward-mode
Jacobians, phase 1), each the best of two runs. Writes bench/results/fixed_mesh_cpu.json.

    python bench/bench_fixed_mesh.py
"""

from __future__ import annotations

import json
import os
import platform
import time

import jaxocp
from jaxocp.mesh import Mesh
from jaxocp.solvers.ipopt import IpoptOptions

import jax

OUT = os.path.join(os.path.dirname(__file__), "results", "fixed_mesh_cpu.json")
CASES = [
    ("r3m2", {}, "one segment, 100 nodes", None),
    ("r3m2", {}, "fixed 5 x 20", Mesh.uniform(5, 20, free_durations=False)),
    ("r3m2", {}, "fixed 10 x 10", Mesh.uniform(10, 10, free_durations=False)),
    ("r3m2", {}, "free 5 x 20", Mesh.uniform(5, 20)),
    ("r3m1", {"load_kg": 7.0}, "one segment, 100 nodes", None),
    ("r3m1", {"load_kg": 7.0}, "fixed 5 x 20", Mesh.uniform(5, 20, free_durations=False)),
    ("r3m1", {"load_kg": 7.0}, "fixed 10 x 10", Mesh.uniform(10, 10, free_durations=False)),
]


def main() -> None:
    solver = jaxocp.IPOPT(options=IpoptOptions(jacobian="forward"))
    rows = []
    for robot, kw, label, mesh in CASES:
        problem = jaxocp.preset(robot, nodes=100, **kw) if mesh is None else jaxocp.preset(robot, mesh=mesh, **kw)
        runs = []
        for _ in range(3):  # the first compiles
            t0 = time.perf_counter()
            sol = jaxocp.solve(problem, solver=solver, open_loop=False, effort_phase="off")
            runs.append((sol, time.perf_counter() - t0))
        best = min(runs[1:], key=lambda r: r[0].wall_s)[0]
        row = {
            "robot": robot,
            "load_kg": kw.get("load_kg", 0.0),
            "mesh": label,
            "status": best.status,
            "tf": best.tf,
            "iterations": best.iterations,
            "solve_s": best.wall_s,
            "ipopt_internal_s": best.timings.get("ipopt_internal_s"),
            "derivative_eval_s": best.timings.get("derivative_eval_s"),
            "max_defect": best.max_defect,
            "max_bound_violation": best.max_bound_violation,
            "first_call_s": runs[0][1],
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = {"machine": platform.machine(), "cpus": os.cpu_count(), "jax": jax.__version__, "rows": rows}
    with open(OUT, "w") as fh:
        json.dump(out, fh, indent=1)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
