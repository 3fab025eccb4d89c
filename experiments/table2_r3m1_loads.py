"""Reproduce the paper's Table 2 and Figure 5: R3M1 minimum time at 0 / 7 / 15 kg, 20 and 100 LGL nodes.

Usage: python experiments/table2_r3m1_loads.py [--nodes 20 100] [--out experiments/results]
20 nodes: one vmapped ipm sweep over the three loads, for both candidate geometries (MSL RobotR3, the default,
and the original r3). 100 nodes: IPOPT per load (sparse; the dense ipm is slow at this size on a CPU), each
load solved from the cold guess and warm-started from the previous load, the better converged t_f reported.
Writes table2_r3m1.json and table2_r3m1_<nodes>n.png (overlays per load).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jaxocp
from jaxocp.plotting import plot_solutions

import jax

PAPER = {
    20: {0.0: (16.644, 0.476), 7.0: (8.144, 0.497), 15.0: (15.319, 0.522)},
    100: {0.0: (468.226, 0.475), 7.0: (383.118, 0.496), 15.0: (469.191, 0.521)},
}
LOADS = [0.0, 7.0, 15.0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--out", default="experiments/results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for nodes in args.nodes:
        for robot in ("r3m1", "r3m1-r3") if nodes == 20 else ("r3m1",):
            problem = jaxocp.preset(robot, nodes=nodes)
            if nodes <= 40:
                sols = jaxocp.sweep(problem, loads=LOADS)
            else:
                # each load from the paper's cold guess and warm-started from the previous load: the better
                # converged one is reported (a warm start can settle in a worse local optimum)
                sols, prev, choice = [], None, {}
                for load in LOADS:
                    p = problem.replace(load_kg=load)
                    cold = jaxocp.solve(p, solver="ipopt", open_loop=False)
                    warm = cold if prev is None else jaxocp.solve(p, solver="ipopt", warm_start=prev, open_loop=False)
                    ok = [s for s in (cold, warm) if s.converged] or [cold]
                    prev = min(ok, key=lambda s: s.tf)
                    choice[load] = {
                        "tf_cold": cold.tf,
                        "status_cold": cold.status,
                        "iterations_cold": cold.iterations,
                        "tf_warm": warm.tf,
                        "status_warm": warm.status,
                        "iterations_warm": warm.iterations,
                        "chosen": "cold" if prev is cold else "warm",
                    }
                    sols.append(prev)
            for s in sols:
                cpu, tf_paper = PAPER[nodes][s.problem.load_kg]
                rows.append(
                    {
                        **s.to_dict(arrays=False),
                        **(choice.get(s.problem.load_kg, {}) if nodes > 40 else {}),
                        "geometry": robot,
                        "paper_tf": tf_paper,
                        "paper_cpu_s": cpu,
                        "rel_diff_to_paper": (s.tf - tf_paper) / tf_paper,
                    }
                )
                print(
                    f"{robot:>8} {nodes:>4} nodes {s.problem.load_kg:>4g} kg: t_f = {s.tf:.6f} s ({s.status}, "
                    f"{s.solver}, {s.iterations} it, solve {s.wall_s:.2f} s)   paper: {tf_paper:.3f} s in "
                    f"{cpu:.1f} s   diff {100 * (s.tf - tf_paper) / tf_paper:+.2f} %",
                    flush=True,
                )
            (out / "table2_r3m1.json").write_text(
                json.dumps(  # after every row group: partial runs keep results
                    {
                        "experiment": "Table 2, R3M1 loads",
                        "device": str(jax.devices()[0]),
                        "jax": jax.__version__,
                        "rows": rows,
                    },
                    indent=1,
                )
            )
            if robot == "r3m1":
                plot_solutions(
                    sols,
                    [f"{load:g} kg: t_f={s.tf:.4f} s" for load, s in zip(LOADS, sols, strict=True)],
                    out / f"table2_r3m1_{nodes}n.png",
                    title=f"R3M1 (MSL geometry), {nodes} LGL nodes (cf. paper Figure 5)",
                )
    result = {
        "experiment": "Table 2, R3M1 loads",
        "device": str(jax.devices()[0]),
        "jax": jax.__version__,
        "rows": rows,
    }
    (out / "table2_r3m1.json").write_text(json.dumps(result, indent=1))
    print("wrote", out / "table2_r3m1.json")


if __name__ == "__main__":
    main()
