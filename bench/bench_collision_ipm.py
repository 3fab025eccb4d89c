"""Collision avoidance with the JAX interior point: the 3-joint arm past its post (tests/models/arm3_scene.xml,
12 nodes). One task with IPOPT and with the ipm (first solve with the compile, then after compile), and a batch of
random tasks past the post through ``solve_batch`` (every member from its best clear start, batched rounds), with
each member's t_f against its own IPOPT solve.

Writes bench/results/collision_ipm_<device>.json.

Usage: python bench/bench_collision_ipm.py [--tasks 8] [--batch-mode map] [--out bench/results]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.errors import JaxocpInputError

import jax
import numpy as np

SCENE = Path(__file__).resolve().parent.parent / "tests" / "models" / "arm3_scene.xml"


def _figures(sol) -> dict:
    c = sol.between_nodes.get("collision", {})
    rounds = [r for s in c.get("starts", []) for r in s["rounds"]]
    return {
        "status": sol.status,
        "solver": sol.solver,
        "tf_s": sol.tf,
        "iterations_all_solves": sum(r["iterations"] for r in rounds) or sol.iterations,
        "solves": len(rounds) or 1,
        "kept_pairs": len(c.get("kept", [])),
        "collision_free": c.get("within"),
        "min_clearance_over_margin_m": c.get("min_clearance_over_margin_m"),
    }


def _timed(fn) -> tuple[object, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def random_tasks(base, count: int, seed: int = 0) -> list:
    """Tasks past the post: yaw from one side to the other, shoulder and elbow at random, points clear."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        q0 = [rng.uniform(0.6, 1.2), rng.uniform(0.1, 0.5), rng.uniform(0.6, 1.1)]
        qf = [-rng.uniform(0.6, 1.2), rng.uniform(0.1, 0.5), rng.uniform(0.6, 1.1)]
        try:
            out.append(base.replace(q0=q0, qf=qf))
        except JaxocpInputError:  # a point closer than the margin to the post
            continue
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, default=12)
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--batch-mode", default="map")
    ap.add_argument("--out", default="bench/results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    problem = jaxocp.TimeOptimalProblem.from_mjcf(SCENE, "key:left", "key:right", nodes=args.nodes)
    single = {}
    for solver in ("ipopt", "ipm"):
        sol, first_s = _timed(lambda s=solver: jaxocp.solve(problem, solver=s, open_loop=False))
        sol, after_s = _timed(lambda s=solver: jaxocp.solve(problem, solver=s, open_loop=False))
        single[solver] = {"first_s": first_s, "after_compile_s": after_s, **_figures(sol)}
    free = jaxocp.solve(problem.replace(collision=False), open_loop=False)
    tasks = random_tasks(problem, args.tasks)
    refs = [jaxocp.solve(t, open_loop=False) for t in tasks]
    sols, first_s = _timed(lambda: jaxocp.solve_batch(tasks, batch_mode=args.batch_mode))
    sols, after_s = _timed(lambda: jaxocp.solve_batch(tasks, batch_mode=args.batch_mode))
    members = [
        {**_figures(s), "ipopt_tf_s": r.tf, "ipopt_status": r.status, "tf_relative_difference": (s.tf - r.tf) / r.tf}
        for s, r in zip(sols, refs, strict=True)
    ]
    converged = [m for m in members if m["status"] == "converged" and m["collision_free"]]
    both = [m for m in converged if m["ipopt_status"] == "converged"]
    result = {
        "machine": {"platform": platform.platform(), "device": str(jax.devices()[0])},
        "case": f"arm3 cell, {args.nodes} nodes, margin {problem.collision.margin_m} m",
        "single": single,
        "tf_without_obstacles_s": free.tf,
        "tf_relative_difference_ipm_ipopt": (single["ipm"]["tf_s"] - single["ipopt"]["tf_s"]) / single["ipopt"]["tf_s"],
        "batch": {
            "tasks": len(tasks),
            "batch_mode": args.batch_mode,
            "first_s": first_s,
            "after_compile_s": after_s,
            "converged_collision_free": len(converged),
            "solves_per_member_max": max(m["solves"] for m in members),
            "both_converged": len(both),
            "max_abs_tf_relative_difference_where_both_converged": max(abs(m["tf_relative_difference"]) for m in both)
            if both
            else None,
            "members": members,
        },
    }
    name = "cpu" if jax.devices()[0].platform == "cpu" else jax.devices()[0].device_kind.lower().replace(" ", "_")
    (out / f"collision_ipm_{name}.json").write_text(json.dumps(result, indent=1))
    print(json.dumps({k: v for k, v in result.items() if k != "batch"} | {"batch": {
        k: v for k, v in result["batch"].items() if k != "members"}}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
