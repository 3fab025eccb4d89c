"""The same seeded random tasks solved one by one (``lax.map``) under several ``IPMOptions`` variants, task by
task: status, iterations, the ``step`` calls each task took, Cholesky attempts and trial points, and which tasks
end differently from the first variant (``changed_tasks``: status, iterations, or t_f beyond 1e-12 relative; listed
under ``changed``: those with another status or t_f beyond 1e-7, i.e. another local optimum).

Usage: python bench/bench_ipm_options.py [--robot r3m2] [--size 1024] [--only 2372 3239] [--dynamics ref]
           [--effort-weight 1e-3]
           --variants stall_searches=0 stall_searches=15 [--out bench/results/ipm_options.json]
e.g. the stall rule (``stall_searches``) or the per-call budgets of the inner loops
(``batch_factorizations=1,batch_trials=1``: the iterates stay, the calls grow).

With ``--round-fit A B C`` (s) each variant also gets predicted solves a minute on the device that fit was
measured on: one round of 6 calls of a full batch costs A + B x (most trial points of one slot) + C x (most
Cholesky attempts of one slot). Under budgets F, T every call of a full batch is taken to reach them, so a call
costs (A + 6 (B T + C F)) / 6; a variant without budgets takes ``--round-s`` (the median full round measured).
The prediction is for a continuous batch of ``--batch-tasks`` tasks like these on ``--slots`` slots
(``predicted_solves_per_min``): S = mean calls x tasks / slots calls of the full batch, then, where one task here
took more calls than S, the rest of its calls at ``--tail-round-s`` a round (a batch of a few live slots), so a
budget that stretches a slow task shows up.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.solvers.ipm import STATUS_CODES, IPMOptions, make_ipm
from jaxocp.sweep import random_tasks
from jaxocp.transcription import build, tasks_of

import jax
import jax.numpy as jnp
import numpy as np
from bench_common import parse_variant  # the script's folder is on sys.path

ROUND_CALLS = 6  # calls per round of the continuous batch the fit comes from (jaxocp.solvers.continuous)


def solve_counting_calls(tr, tasks, z0, options: IPMOptions) -> dict:
    """Each task to its end, one after the other, with the ``step`` calls it took."""
    fns = make_ipm(tr, options)

    def one(args):
        task, z = args
        state = fns.init(task, z, jnp.zeros(tr.ncon), jnp.float64(options.mu_init))
        state, calls = jax.lax.while_loop(
            lambda c: fns.running(c[0]), lambda c: (fns.step(c[0], task), c[1] + 1), (state, 0)
        )
        res = fns.finish(state, task)
        return res.code, res.iterations, res.z[0], res.factorizations, res.trials, calls

    t0 = time.perf_counter()
    run = jax.jit(lambda t, z: jax.lax.map(one, (t, z))).lower(tasks, z0).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = {k: np.asarray(v) for k, v in zip(("code", "iterations", "tf", "factorizations", "trials", "calls"),
                                             jax.block_until_ready(run(tasks, z0)), strict=True)}  # fmt: skip
    out["tf"] = out["tf"] * tr.tf_scale
    out["wall_s"], out["compile_s"] = time.perf_counter() - t0, compile_s
    return out


def predicted_call_s(options: IPMOptions, fit: list[float], round_s: float) -> float:
    f, t = options.batch_factorizations or 0, options.batch_trials or 0  # one by one: None is no limit
    if f == 0 and t == 0:
        return round_s / ROUND_CALLS
    if f == 0 or t == 0:
        raise SystemExit("--round-fit predicts budgets on both loops or on neither")
    a, per_trial, per_attempt = fit
    return (a + ROUND_CALLS * (t * per_trial + f * per_attempt)) / ROUND_CALLS


def task_row(r: dict, i: int) -> dict:
    keys = ("iterations", "calls", "trials", "factorizations")
    return {"status": STATUS_CODES[int(r["code"][i])], **{k: int(r[k][i]) for k in keys}, "tf_s": float(r["tf"][i])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="r3m2")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--only", type=int, nargs="+", help="solve only these of the --size seeded tasks (indices)")
    ap.add_argument("--nodes", type=int, default=20)
    ap.add_argument("--dynamics", default="ref")
    ap.add_argument("--effort-weight", type=float, default=1e-3)
    ap.add_argument("--variants", nargs="+", required=True, help='IPMOptions fields, e.g. "stall_searches=0"')
    ap.add_argument("--round-fit", type=float, nargs=3, help="s: intercept, per trial point, per Cholesky attempt")
    ap.add_argument("--round-s", type=float, default=0.0, help="median full round without budgets (s)")
    ap.add_argument("--slots", type=int, default=1024, help="slots of the batch the prediction is for")
    ap.add_argument("--batch-tasks", type=int, default=8192, help="tasks of the batch the prediction is for")
    ap.add_argument("--tail-round-s", type=float, default=0.13, help="a round with a few live slots (s)")
    ap.add_argument("--out", default="bench/results/ipm_options.json")
    a = ap.parse_args()
    base = jaxocp.preset(a.robot, nodes=a.nodes, dynamics=a.dynamics).replace(effort_weight=a.effort_weight)
    problems = random_tasks(base, a.size)
    index = np.arange(a.size)
    if a.only:
        if not all(0 <= i < a.size for i in a.only):
            raise SystemExit(f"--only: task indices must lie in [0, {a.size - 1}]")
        index = np.asarray(a.only)
        problems = [problems[i] for i in index]
        a.size = len(problems)
    tr = build(problems[0])
    tasks = tasks_of(problems)
    z0 = jnp.asarray(np.stack([tr.initial_guess(p) for p in problems]))
    result = {"robot": a.robot, "nodes": a.nodes, "dynamics": a.dynamics, "effort_weight_s": a.effort_weight,
              "tasks": a.size, "only": a.only, "round_fit": a.round_fit, "round_s": a.round_s, "slots": a.slots,
              "batch_tasks": a.batch_tasks, "tail_round_s": a.tail_round_s, "variants": []}  # fmt: skip
    first = None
    for text in a.variants:
        options = IPMOptions(**parse_variant(text))
        r = solve_counting_calls(tr, tasks, z0, options)
        its, calls = int(r["iterations"].sum()), int(r["calls"].sum())
        row = {
            "variant": text,
            "status": {STATUS_CODES[int(c)]: int(np.sum(r["code"] == c)) for c in np.unique(r["code"])},
            "iterations": its,
            "calls": calls,
            "calls_per_iteration": calls / its,
            "factorizations_per_iteration": float(r["factorizations"].sum() / its),
            "trials_per_iteration": float(r["trials"].sum() / its),
            "trials": int(r["trials"].sum()),
            "calls_max": int(r["calls"].max()),
            "calls_max_task": int(index[np.argmax(r["calls"])]),
            "wall_s_cpu": r["wall_s"],  # the solves, after compile (or the cache's load)
            "compile_s_cpu": r["compile_s"],
        }
        if a.round_fit:
            full = calls / a.size * a.batch_tasks / a.slots  # calls of the full batch
            tail = max(0.0, row["calls_max"] - full)  # the slowest task's calls after the rest have finished
            batch_s = predicted_call_s(options, a.round_fit, a.round_s) * full + a.tail_round_s / ROUND_CALLS * tail
            row["predicted_batch_s"] = batch_s
            row["predicted_solves_per_min"] = 60.0 * a.batch_tasks / batch_s
        if first is None:
            first = (r, row)
        else:
            f = first[0]
            changed = (
                (r["code"] != f["code"])
                | (r["iterations"] != f["iterations"])
                | ~np.isclose(r["tf"], f["tf"], rtol=1e-12, atol=0.0)
            )
            row["changed_tasks"] = int(changed.sum())
            row["changed_converged_before"] = int(np.sum(changed & (f["code"] == 0)))
            # listed: the tasks that end with another status or at another t_f (another local optimum, beyond
            # 1e-7 relative); the others changed only their iterations or counts
            moved = (r["code"] != f["code"]) | ~np.isclose(r["tf"], f["tf"], rtol=1e-7, atol=0.0)
            both = (r["code"] == 0) & (f["code"] == 0) & moved
            row["tf_higher"], row["tf_lower"] = (
                int(np.sum(both & (r["tf"] > f["tf"]))),
                int(np.sum(both & (r["tf"] < f["tf"]))),
            )
            row["changed"] = [{"task": int(index[i]), "before": task_row(f, i), "after": task_row(r, i)}
                              for i in np.nonzero(moved)[0]]  # fmt: skip
            if a.round_fit:
                row["predicted_speedup"] = row["predicted_solves_per_min"] / first[1]["predicted_solves_per_min"]
        result["variants"].append(row)
        print(json.dumps(row), flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
