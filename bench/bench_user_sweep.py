"""The user's sweep end to end: ``jaxocp.solve_batch`` on N seeded random tasks, as ``jaxocp sweep --random N`` runs it.

Usage: python bench/bench_user_sweep.py [--robot r3m1] [--size 8192] [--effort-weight 1e-3]
                                        [--effort-phase auto off] [--out bench/results/user_sweep.json]
Unlike ``bench_ipm_batch.py`` (the batched ipm call alone) this times what a user waits for: the batched phase 1,
the host's judging of every member (verification at the nodes and between them), the IPOPT rescue of members that
stalled, the effort phase where it runs, and the assembly of each Solution. Each ``--effort-phase`` entry is one
run in this process; the first also compiles (or loads the executables from the cache). Per run: wall seconds,
the progress lines with their times (the compile, each round, the judging and the IPOPT rescue of each batch),
status and solver counts, converged solves a minute, iterations, the largest defect, the first unconverged tasks
and the effort phase's outcome (which phase each solution is, phase 2's statuses and iteration quantiles).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.sweep import random_tasks

import numpy as np
from bench_common import device_header  # the script's folder is on sys.path

ROUND_KEYS = ("rounds", "tail_rounds", "round_s", "round_live", "round_max_factorizations", "round_max_trials")


def one_run(problems, effort_phase: str) -> dict:
    """One ``solve_batch`` of ``problems``: wall s, progress timeline, status/solver counts, converged a minute."""
    lines: list[tuple[float, str]] = []
    t0 = time.perf_counter()

    def progress(text: str) -> None:
        lines.append((round(time.perf_counter() - t0, 2), text))

    sols = jaxocp.solve_batch(problems, effort_phase=effort_phase, progress=progress)
    wall = time.perf_counter() - t0
    converged = sum(s.converged for s in sols)
    iters = np.array([s.iterations for s in sols])
    phase2 = [s.effort_phase for s in sols if s.effort_phase and "status_phase2" in s.effort_phase]
    it2 = np.array([e["iterations_phase2"] for e in phase2]) if phase2 else np.zeros(1)
    return {
        "effort_phase": effort_phase,
        "wall_s": wall,
        "batch_wall_s": sols[0].wall_s,
        "compile_s": sols[0].compile_s,
        "batch_mode": sols[0].timings.get("batch_mode"),
        "converged": converged,
        "converged_per_min": 60.0 * converged / wall,
        "status": dict(Counter(s.status for s in sols)),
        "solver": dict(Counter(s.solver for s in sols)),
        "iterations_median": float(np.median(iters)),
        "iterations_max": int(iters.max()),
        "max_defect": float(max(s.max_defect for s in sols)),
        "tf_sum_s": float(sum(s.tf for s in sols)),
        "unconverged": [i for i, s in enumerate(sols) if not s.converged][:32],
        # the effort phase: which phase each solution is, phase 2's statuses and iterations
        "used": dict(Counter(s.effort_phase["used"] for s in sols if s.effort_phase)),
        "status_phase2": dict(Counter(e["status_phase2"] for e in phase2)),
        "iterations_phase2_quantiles": dict(
            zip(("50", "90", "99", "max"), np.percentile(it2, [50, 90, 99, 100]).tolist(), strict=True)
        ),
        # each batch's rounds (wall s, tasks running, the most Cholesky attempts and trials of a slot): phase 1's
        # from a solution that is phase 1's, phase 2's from one that is phase 2's
        "rounds": {
            key: {k: s.timings.get(k) for k in ROUND_KEYS}
            for key, s in (
                ("phase1", next((s for s in sols if not s.effort_phase or s.effort_phase["used"] != "phase 2"), None)),
                ("phase2", next((s for s in sols if s.effort_phase and s.effort_phase["used"] == "phase 2"), None)),
            )
            if s is not None
        },
        "progress": lines,
        "progress_lines": len(lines),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m1")
    ap.add_argument("--size", type=int, default=8192)
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--effort-weight", type=float, default=1e-3)
    ap.add_argument("--effort-phase", nargs="+", default=["auto", "off"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="bench/results/user_sweep.json")
    a = ap.parse_args()
    base = jaxocp.preset(a.robot, nodes=a.nodes, effort_weight=a.effort_weight)
    t0 = time.perf_counter()
    problems = random_tasks(base, a.size, seed=a.seed)
    result = device_header(robot=a.robot, nodes=a.nodes, size=a.size, effort_weight_s=a.effort_weight)
    result |= {"tasks_s": time.perf_counter() - t0, "runs": []}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for phase in a.effort_phase:
        run = one_run(problems, phase)
        result["runs"].append(run)
        print(json.dumps({k: v for k, v in run.items() if k != "progress"}), flush=True)
        out.write_text(json.dumps(result, indent=1) + "\n")  # after each run: a cut call keeps what it finished
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
