"""A 3-load sweep against one solve of the same robot, after compile (issue 16's "sweep <= 1.5x one solve").

Usage: python bench/bench_sweep.py [--robot r3m1] [--nodes 20] [--loads 0 7 15] [--repeats 3]
                                   [--out bench/results/sweep_cpu.json]
For the batched ipm (``jaxocp.sweep``, every batch mode that applies here, effort phase as default) and for
IPOPT one load after the other: wall time of the whole sweep and of one solve (the middle load), best of
``repeats`` after a first run that compiles; their ratio; per-member status, t_f and iterations.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)

import jax


def _best(run, repeats: int) -> tuple[float, list]:
    run()  # compile (or load from the caches)
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _members(sols) -> list[dict]:
    return [{"load_kg": s.problem.load_kg, "status": s.status, "tf": s.tf, "iterations": s.iterations} for s in sols]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m1")
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--loads", type=float, nargs="+", default=[0.0, 7.0, 15.0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--modes", nargs="+", default=["map", "vmap"])
    ap.add_argument("--out", default="bench/results/sweep_cpu.json")
    a = ap.parse_args()
    base = jaxocp.preset(a.robot, nodes=a.nodes)
    mid = base.replace(load_kg=a.loads[len(a.loads) // 2])
    result = {"device": str(jax.devices()[0]), "jax": jax.__version__, "robot": a.robot, "nodes": a.nodes}
    result["loads_kg"] = a.loads
    rows = []

    def row(solver: str, mode: str, one_solve, whole_sweep) -> None:
        one_s, one = _best(one_solve, a.repeats)
        all_s, sols = _best(whole_sweep, a.repeats)
        rows.append(
            {
                "solver": solver,
                "batch_mode": mode,
                "one_solve_s": one_s,
                "sweep_s": all_s,
                "ratio": all_s / one_s,
                "one": _members(one),
                "members": _members(sols),
            }
        )
        print(json.dumps(rows[-1]), flush=True)

    for mode in a.modes:
        row(
            "ipm",
            mode,
            lambda mode=mode: jaxocp.solve_batch([mid], batch_mode=mode),
            lambda mode=mode: jaxocp.sweep(base, loads=a.loads, batch_mode=mode),
        )
    row(
        "ipopt",
        "one after the other",
        lambda: [jaxocp.solve(mid, open_loop=False)],
        lambda: [jaxocp.solve(base.replace(load_kg=m), open_loop=False) for m in a.loads],
    )
    result["runs"] = rows
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
