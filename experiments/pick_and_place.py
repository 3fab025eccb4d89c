"""A pick-and-place cycle on the Manutec r3 (R3M2, MJX): home -> approach (passed) -> pick (held at rest) ->
lift (passed) -> place (held at rest) -> retreat, as one minimum-time NLP, against the same five moves solved
one by one, rest to rest. Writes experiments/results/pick_and_place_r3m2.json and _r3m2.png (legs shaded,
waypoints marked) and the ROS 2 trajectory of the cycle (pick_and_place_r3m2.yaml).

Usage: python experiments/pick_and_place.py [--nodes 12] [--out experiments/results]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.problem import Waypoint

import numpy as np

HOME, RETREAT = [0.0, -1.5, 0.0], [1.0, -1.5, 0.3]
CYCLE = [
    ("approach", [0.2, -1.7, 0.6], False),
    ("pick", [0.3, -1.9, 0.9], True),
    ("lift", [0.5, -1.6, 0.6], False),
    ("place", [1.0, -1.9, 0.9], True),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, default=12, help="LGL points per leg")
    ap.add_argument("--out", default="experiments/results")
    args = ap.parse_args()
    out = Path(args.out)
    base = jaxocp.preset("r3m2", nodes=args.nodes, q0=HOME, qf=RETREAT)
    via = [Waypoint(np.asarray(q), stop=stop) for _, q, stop in CYCLE]
    t0 = time.perf_counter()
    cycle = jaxocp.solve(base.replace(via=via))
    cycle_s = time.perf_counter() - t0
    q, _ = cycle.problem.knots()
    moves = [jaxocp.solve(base.replace(q0=a, qf=b), open_loop=False) for a, b in zip(q[:-1], q[1:], strict=True)]
    names = [name for name, _, _ in CYCLE] + ["retreat"]
    rec = {
        "robot": "r3m2",
        "nodes_per_leg": args.nodes,
        "status": cycle.status,
        "cycle_tf_s": cycle.tf,
        "iterations": cycle.iterations,
        "wall_s_with_compile": cycle_s,
        "solve_s": cycle.wall_s,
        "max_defect": cycle.max_defect,
        "legs": [{"name": n, **g} for n, g in zip(names, cycle.legs, strict=True)],
        "separate_moves_tf_s": [m.tf for m in moves],
        "separate_moves_status": [m.status for m in moves],
        "separate_sum_s": sum(m.tf for m in moves),
        "open_loop": cycle.open_loop,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "pick_and_place_r3m2.json").write_text(json.dumps(rec, indent=1))
    cycle.plot(out / "pick_and_place_r3m2.png", labels=[f"cycle t_f = {cycle.tf:.4f} s"])
    cycle.to_ros2(out / "pick_and_place_r3m2.yaml", rate_hz=100.0)
    print(json.dumps({k: v for k, v in rec.items() if k != "legs"}, indent=1))
    for g in rec["legs"]:
        print(f"{g['name']:>8}: {g['start_s']:.4f} + {g['duration_s']:.4f} s ({g['mode']})")


if __name__ == "__main__":
    main()
