"""The effort phase on R3M1 random tasks (issue 15): phase 1's t_f, status and largest control rate, phase 2's,
and whether phase 1 needed its warm restart.

Usage: python bench/bench_effort_phase.py [--count 16] [--out bench/results/effort_phase_cpu.json]
The tasks are ``random_tasks(preset("r3m1", nodes=20), 16, seed=0)`` (70 % spread, 0-15 kg): the set on which
tasks 8, 14 and 15 once stopped at IPOPT's acceptable level (406, 156 and 346 iterations).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.sweep import random_tasks
from jaxocp.transcription import build, task_of

import jax
import numpy as np


def control_figures(problem, t: np.ndarray, u: np.ndarray) -> dict:
    """Per actuator: largest |du/dt| (control units/s) and the total variation sum |du| over the nodes relative
    to the half range (how often and how far a control swings)."""
    half = 0.5 * (problem.u_upper - problem.u_lower)
    du = np.abs(np.diff(u, axis=0))
    return {
        "max_du_dt_per_actuator": (du / np.diff(t)[:, None]).max(axis=0).tolist(),
        "total_variation_per_actuator": (du.sum(axis=0) / half).tolist(),
    }


def phase1_controls(sol) -> tuple[np.ndarray, np.ndarray]:
    tr = build(sol.problem)
    tf, _, U = tr.unpack(sol.phase1_z, task_of(sol.problem))
    return np.asarray(tr.node_times(sol.phase1_z)), np.asarray(U)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--count", type=int, default=16)
    ap.add_argument("--solver", default="ipopt", choices=["ipopt", "ipm"])
    ap.add_argument("--out", default="bench/results/effort_phase_cpu.json")
    args = ap.parse_args()
    tasks = random_tasks(jaxocp.preset("r3m1", nodes=20), args.count, seed=0)
    rows = []
    for i, p in enumerate(tasks):
        t0 = time.perf_counter()
        s = jaxocp.solve(p, solver=args.solver, open_loop=False)
        e = s.effort_phase
        restarted = e["restarted_phase1"]
        row = {
            "task": i,
            "load_kg": p.load_kg,
            "status": s.status,
            "used": e["used"],
            "verified": s.verification.meets(),
            "tf_phase1": e["tf_phase1"],
            "tf_phase2": e.get("tf_phase2"),
            "tf_rise_rel": None if e.get("tf_phase2") is None else e["tf_phase2"] / e["tf_phase1"] - 1.0,
            "status_phase1": e["status_phase1"],
            "phase1_before_restart": None if restarted is None else restarted["status_before"],
            "iterations_phase1": e["iterations_phase1"],
            "iterations_phase2": e.get("iterations_phase2"),
            "max_du_dt_phase1": e["max_du_dt_phase1"],
            "max_du_dt_phase2": e.get("max_du_dt_phase2"),
            "effort_phase1": e["effort_phase1"],
            "effort_phase2": e.get("effort_phase2"),
            "wall_s": time.perf_counter() - t0,
        }
        if s.phase1_z is not None:
            row["phase1"] = control_figures(p, *phase1_controls(s))
            row["phase2"] = control_figures(p, s.t, s.u)
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"device": str(jax.devices()[0]), "solver": args.solver, "rows": rows}, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
