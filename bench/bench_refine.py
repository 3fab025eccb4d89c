"""The refinement table of issue 17: single LGL segments of 20 and 100 nodes beside the refined multi-segment
mesh, for the R3M2 Table 1 task and an R3M1 Table 2 task. Per row: segments, nodes, NLP variables, t_f,
between-node error (every node interval integrated under the exported controls), open-loop terminal error under
the exported (bounded) controls, solve time (IPOPT, after compile) and wall time. JSON to --out.

    python bench/bench_refine.py --robots r3m2 r3m1 --tol 1e-4 --out bench/results/refine_cpu.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp
from jaxocp.io import machine, versions
from jaxocp.transcription import build


def row(label: str, sol, wall_s: float) -> dict:
    integ = sol.between_nodes["integrated"]
    mesh = sol.problem.node_mesh
    out = {
        "case": label,
        "segments": mesh.segments,
        "nodes": mesh.n,
        "variables": build(sol.problem).nz,
        "tf": sol.tf,
        "status": sol.status,
        "max_rel_error": integ["max_rel_error"],
        "max_q_error_rad": integ["max_q_error_rad"],
        "max_qd_error_rad_s": integ["max_qd_error_rad_s"],
        "open_loop_q_error_rad": sol.open_loop["max_terminal_q_error_rad"],
        "solve_s": sol.wall_s,
        "wall_s": wall_s,
    }
    if sol.refinement:
        out["solve_s"] = sum(r["solve_s"] for r in sol.refinement["rounds"])
        out["mesh_tol"] = sol.refinement["mesh_tol"]
        out["met"] = sol.refinement["met"]
        out["rounds"] = sol.refinement["rounds"]
    print(json.dumps({k: v for k, v in out.items() if k != "rounds"}), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", nargs="+", default=["r3m2", "r3m1"])
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--load", type=float, default=None, help="payload kg (default: 0 for r3m2, 7 for r3m1)")
    ap.add_argument("--out", default="bench/results/refine_cpu.json")
    args = ap.parse_args()
    results = {"versions": versions(), "machine": machine(), "mesh_tol": args.tol, "rows": {}}
    if Path(args.out).is_file():  # other robots' rows stay
        results["rows"] = json.loads(Path(args.out).read_text()).get("rows", {})
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    for robot in args.robots:
        load = args.load if args.load is not None else (7.0 if robot == "r3m1" else 0.0)
        rows = []
        for nodes in (20, 100):
            jaxocp.solve(jaxocp.preset(robot, nodes=nodes, load_kg=load), open_loop=False)  # compile
            t0 = time.perf_counter()
            sol = jaxocp.solve(jaxocp.preset(robot, nodes=nodes, load_kg=load))
            rows.append(row(f"{robot} {load:g} kg, one segment of {nodes}", sol, time.perf_counter() - t0))
            results["rows"][robot] = rows
            Path(args.out).write_text(json.dumps(results, indent=1))
        t0 = time.perf_counter()
        sol = jaxocp.refine(jaxocp.preset(robot, nodes=20, load_kg=load), mesh_tol=args.tol)
        rows.append(row(f"{robot} {load:g} kg, refined (mesh_tol {args.tol:g})", sol, time.perf_counter() - t0))
        results["rows"][robot] = rows
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
