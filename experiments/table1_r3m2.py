"""Reproduce the paper's Table 1 and Figure 4: R3M2 minimum time with 20 and 100 LGL nodes, REF, MJX and FMU rows.

The FMU row is the paper's own method: an FMU (built from the tabulated data) as a black-box RHS with
finite-difference derivatives and IPOPT's quasi-Newton Hessian.

Usage: python experiments/table1_r3m2.py [--nodes 20 100] [--solver ipopt] [--out experiments/results]
Writes table1_r3m2.json (per row: t_f, status, defect, bound violation, iterations, solve and compile times)
and table1_r3m2.png (controls, positions, velocities; REF and MJX overlaid per node count).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.plotting import plot_solutions

import jax

# Paper Table 1 (Xiong et al. 2022): model -> nodes -> (CPU time s, t_f s); its FMU row is the analogue of MJX.
PAPER = {"REF": {20: (2.221, 0.498), 100: (196.933, 0.495)}, "FMU": {20: (2.144, 0.498), 100: (125.136, 0.495)}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--solver", default="ipopt")
    ap.add_argument("--out", default="experiments/results")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    rows, sols = [], {}
    for nodes in args.nodes:
        for kind in ("ref", "mjx", "fmu"):
            t0 = time.perf_counter()
            sol = jaxocp.solve(jaxocp.preset("r3m2", nodes=nodes, dynamics=kind), solver=args.solver)
            total = time.perf_counter() - t0
            sols[(kind, nodes)] = sol
            rows.append({**sol.to_dict(arrays=False), "total_s_incl_build": total})
            paper = PAPER["REF" if kind == "ref" else "FMU"][nodes]  # MJX and our FMU both sit beside its FMU row
            print(
                f"{kind.upper():>4} {nodes:>4} nodes: t_f = {sol.tf:.6f} s ({sol.status}, {sol.iterations} it, "
                f"solve {sol.wall_s:.3f} s, compile {sol.compile_s:.1f} s, defect {sol.max_defect:.1e})   "
                f"paper {'REF' if kind == 'ref' else 'FMU'}: t_f = {paper[1]:.3f} s in {paper[0]:.3f} s"
            )
    result = {
        "experiment": "Table 1, R3M2",
        "device": str(jax.devices()[0]),
        "machine": platform.machine(),
        "jax": jax.__version__,
        "solver": args.solver,
        "paper": {m: {str(n): {"cpu_s": v[0], "tf": v[1]} for n, v in d.items()} for m, d in PAPER.items()},
        "rows": rows,
    }
    (out / "table1_r3m2.json").write_text(json.dumps(result, indent=1))
    for nodes in args.nodes:
        plot_solutions(
            [sols[("ref", nodes)], sols[("mjx", nodes)]],
            [f"REF t_f={sols[('ref', nodes)].tf:.5f} s", f"MJX t_f={sols[('mjx', nodes)].tf:.5f} s"],
            out / f"table1_r3m2_{nodes}n.png",
            title=f"R3M2, {nodes} LGL nodes (cf. paper Figure 4)",
        )
    print("wrote", out / "table1_r3m2.json")


if __name__ == "__main__":
    main()
