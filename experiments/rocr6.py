"""Reproduce the paper's ROCR6 result (Section 5, Tables 3, A3, A4): minimum time 0.903 s.

Usage: python experiments/rocr6.py [--nodes 20 50 100] [--out experiments/results]
The task is velocity-limited (joint 5 moves 1.57 rad at <= 1.74 rad/s), so with bounds enforced at the LGL
points t_f = 0.9023 / (1 - 2 / (N (N + 1))), N = nodes - 1; the script prints that bound beside each solve.
Writes rocr6.json and rocr6_<nodes>n.png.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jaxocp
from jaxocp.plotting import plot_solutions

import jax

PAPER_TF = 0.903


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--out", default="experiments/results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for nodes in args.nodes:
        sol = jaxocp.solve(jaxocp.preset("rocr6", nodes=nodes), solver="ipopt")
        N = nodes - 1
        bound = 1.57 / 1.74 / (1 - 2 / (N * (N + 1)))
        peak = float(abs(sol.tau).max() / 21.21)
        rows.append(
            {
                **sol.to_dict(arrays=False),
                "discrete_speed_bound_s": bound,
                "paper_tf": PAPER_TF,
                "peak_torque_fraction": peak,
            }
        )
        print(
            f"ROCR6 {nodes:>4} nodes: t_f = {sol.tf:.6f} s ({sol.status}, {sol.iterations} it, {sol.wall_s:.2f} s); "
            f"discrete speed bound {bound:.6f} s; peak |tau| {100 * peak:.0f} % of 21.21 N m; paper {PAPER_TF} s",
            flush=True,
        )
        plot_solutions(
            [sol],
            [f"t_f={sol.tf:.5f} s"],
            out / f"rocr6_{nodes}n.png",
            title=f"ROCR6, {nodes} LGL nodes (currents in A)",
        )
    (out / "rocr6.json").write_text(
        json.dumps({"experiment": "ROCR6", "device": str(jax.devices()[0]), "rows": rows}, indent=1)
    )
    print("wrote", out / "rocr6.json")


if __name__ == "__main__":
    main()
