"""A batch's judging and assembly: one call of the model per member against all members in a few calls.

Usage: python bench/bench_batch_checks.py [--robot r3m1] [--size 512] [--nodes 20]
                                          [--out bench/results/batch_checks.json]
``--size`` seeded random tasks at their initial guesses (judged as if the backend had solved them: the work
of a converged member without solving; the hints a failed member gets, one node-Jacobian call each, are left
out, as a converged member has none), judged and assembled one by one (``jaxocp.verify.judge`` and
``jaxocp.solution.assemble``, what ``solve_batch`` did per member) and together (``judge_many`` and
``assemble_many`` with ``batched=True``), in one process, alternating. Per way: the first call's seconds (a
compile or cache load of the members executables included) and ms per member after it (median of 3 rounds).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp import verify
from jaxocp.solution import assemble, assemble_many
from jaxocp.solvers.result import RawResult, Status
from jaxocp.sweep import random_tasks
from jaxocp.transcription import build
from jaxocp.verify import Outcome, judge, judge_many

import numpy as np
from bench_common import device_header  # the script's folder is on sys.path


def raws_of(robot: str, size: int, nodes: int) -> list[RawResult]:
    problems = random_tasks(jaxocp.preset(robot, nodes=nodes), size)
    tr = build(problems[0])
    member = lambda p: dataclasses.replace(tr, problem=p)  # noqa: E731
    return [RawResult(member(p), p, "ipm", tr.initial_guess(p), None, Status.SOLVED, 1, 0.0, 0.0) for p in problems]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="r3m1")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="bench/results/batch_checks.json")
    a = ap.parse_args()
    verify.infeasibility_hints = lambda problem: []  # what a converged member gets (see above)
    raws = raws_of(a.robot, a.size, a.nodes)
    ways = {
        "one_by_one": (lambda rs: [judge(r) for r in rs], lambda os: [assemble(o, False) for o in os]),
        "together": (lambda rs: judge_many(rs, batched=True), lambda os: assemble_many(os, False, batched=True)),
    }
    out = device_header(robot=a.robot, size=a.size, nodes=a.nodes)
    rows = {k: {"judge_ms": [], "assemble_ms": []} for k in ways}
    for k, (judge_fn, assemble_fn) in ways.items():  # first calls: compiles or cache loads
        t0 = time.perf_counter()
        verdicts = judge_fn(raws[:1] * 2)
        rows[k]["judge_first_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        assemble_fn([Outcome(raws[0], verdicts[0])] * 2)
        rows[k]["assemble_first_s"] = time.perf_counter() - t0
    for _ in range(a.rounds):
        for k, (judge_fn, assemble_fn) in ways.items():
            t0 = time.perf_counter()
            verdicts = judge_fn(raws)
            rows[k]["judge_ms"].append(1e3 * (time.perf_counter() - t0) / a.size)
            outcomes = [Outcome(r, v) for r, v in zip(raws, verdicts, strict=True)]
            t0 = time.perf_counter()
            assemble_fn(outcomes)
            rows[k]["assemble_ms"].append(1e3 * (time.perf_counter() - t0) / a.size)
    for k, row in rows.items():
        row["judge_ms_median"] = float(np.median(row["judge_ms"]))
        row["assemble_ms_median"] = float(np.median(row["assemble_ms"]))
        row["statuses"] = sorted({v.status for v in ways[k][0](raws[:8])})
    out["ways"] = rows
    print(json.dumps(out, indent=1), flush=True)
    path = Path(a.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    print("wrote", path)


if __name__ == "__main__":
    main()
