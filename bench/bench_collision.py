"""Collision avoidance on the 7-joint test arm in its cell (tests/models/arm7_scene.xml, 20 nodes, IPOPT): solve
time and iterations with and without the obstacles, the pairs kept, the starts and rounds, and a figure of the
closest pair's distance over time with the margin, from C MuJoCo at the 1 kHz export samples.

Each task is solved twice in this process: the first solve includes the compile (and the disk cache's state),
the second is the solve after compile. Writes bench/results/collision_cpu.json and
bench/results/collision_clearance.png.

Usage: python bench/bench_collision.py [--nodes 20] [--out bench/results]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.trajectory import sample_states, sample_times

import numpy as np

SCENE = Path(__file__).resolve().parent.parent / "tests" / "models" / "arm7_scene.xml"


def _run(problem) -> tuple[object, dict]:
    figures = {}
    for label in ("first", "after_compile"):
        t0 = time.perf_counter()
        sol = jaxocp.solve(problem, open_loop=False)
        figures[f"{label}_s"] = time.perf_counter() - t0
    c = sol.between_nodes.get("collision", {})
    starts = c.get("starts", [])
    figures.update(
        status=sol.status,
        tf_s=sol.tf,
        iterations=sol.iterations,
        iterations_all_solves=sum(r["iterations"] for s in starts for r in s["rounds"]) or sol.iterations,
        solves=sum(len(s["rounds"]) for s in starts) or 1,
        starts=[s["start"] for s in starts],
        pairs=c.get("pairs", 0),
        kept_pairs=len(c.get("kept", [])),
        extra_samples=c.get("extra_samples", 0),
        closest_pair=c.get("closest_pair"),
        closest_distance_m=c.get("closest_distance_m"),
        collision_free=c.get("within"),
    )
    return sol, figures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--out", default="bench/results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    problem = jaxocp.TimeOptimalProblem.from_mjcf(SCENE, "key:left", "key:right", nodes=args.nodes)
    free_sol, free = _run(problem.replace(collision=False))
    sol, avoid = _run(problem)
    scene = problem.collision.scene
    # what the obstacle-free plan does in the cell, and the closest pair of both over time (C MuJoCo, 1 kHz)
    curves = {}
    for label, s in (("obstacle-free plan", free_sol), ("collision-free plan", sol)):
        t = sample_times(s.tf, 1000.0)
        d = scene.distances(sample_states(s, t)["q"], distmax=1.0)
        curves[label] = (t, d.min(axis=1), [scene.pairs[i].name for i in np.argmin(d, axis=1)])
    free["closest_distance_in_the_cell_m"] = float(curves["obstacle-free plan"][1].min())
    result = {
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "case": f"arm7 cell, key:left -> key:right, {args.nodes} nodes, IPOPT, margin {problem.collision.margin_m} m",
        "without_obstacles": free,
        "with_obstacles": avoid,
        "tf_increase_s": avoid["tf_s"] - free["tf_s"],
    }
    (out / "collision_cpu.json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.4))
    for label, (t, dmin, _) in curves.items():
        ax.plot(t, 1e3 * dmin, label=label)
    margin = problem.collision.margin_m
    ax.axhline(1e3 * margin, color="k", ls="--", lw=1, label=f"margin {margin * 1e3:g} mm")
    ax.axhline(0.0, color="r", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("closest geom pair (mm)")
    ax.set_ylim(-60, 120)
    ax.set_title(f"arm7 cell: t_f {free['tf_s']:.4f} s through the box, {avoid['tf_s']:.4f} s around it")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "collision_clearance.png", dpi=120)


if __name__ == "__main__":
    main()
