"""Speed of the IPOPT path, per node-Hessian method, in one JSON:

* ``cold``: a fresh ``jaxocp solve`` process with an empty cache, wall time and its split (import, model load,
  build with the sparsity probe, tracing, compiling, solve, verification; from the result's ``timings``; the
  trace and compile figures are summed over the threads that overlap them);
* ``after_compile``: the solver's wall time once compiled (best of ``--repeats``), R3M2 beside the CasADi +
  IPOPT peer of ``bench/bench_peer_casadi.py`` built in the same process (the same NLP: one segment, or at 100
  nodes also the fixed mesh of 10 x 10 points), and R3M1 7 kg at 100 nodes (one segment and fixed 10 x 10),
  each split into derivative evaluations and IPOPT's own work (the peer's: its solve less CasADi's evaluation
  times; R3M1 phase 1 only: there the effort phase ends "acceptable" after ~200 iterations, ~280 s);
* ``hlo``: StableHLO lines of the lowered node functions at 20 nodes (f, the node Jacobians, the node Hessian).

Usage: python bench/bench_speed.py [--hessian differences differences:forward exact] [--cold r3m2 r3m1 arm7]
[--out FILE]. A method is a node-Hessian method, optionally with ``:`` and a node-Jacobian method (IpoptOptions
``jacobian``: auto, forward, reverse; default auto). ``--hessian default`` passes no method (for code that has
no ``hessian`` option: run this file with
``PYTHONPATH`` and ``--root`` set to that checkout to measure it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.mesh import Mesh
from jaxocp.transcription import build

import jax
import jax.numpy as jnp
from bench_peer_casadi import best_of, casadi_solver, ipopt_own_s

ROOT = Path(__file__).resolve().parents[1]
ARM7 = ["--mjcf", "tests/models/arm7_menagerie_style.xml", "--q0", "key:home", "--qf", "key:ready",
        "--payload-body", "tool", "--nodes", "15"]  # fmt: skip
COLD = {"r3m2": ["r3m2"], "r3m1": ["r3m1"], "arm7": ARM7}
SPLIT = ("import_s", "model_load_s", "build_s", "traced_s", "compiled_s", "solver_compile_s", "solve_s",
         "verification_s", "total_s")  # fmt: skip


def solver_for(method: str):
    if method == "default":
        return "ipopt"
    hessian, _, jacobian = method.partition(":")
    return jaxocp.IPOPT(jaxocp.IpoptOptions(hessian=hessian, jacobian=jacobian or "auto"))


def cold_run(case: str, method: str, root: Path) -> dict:
    """One ``jaxocp solve`` process with an empty cache folder (the JAX compile cache lives inside it)."""
    hessian, _, jacobian = method.partition(":")
    flags = [] if method == "default" else ["--hessian", hessian] + (["--jacobian", jacobian] if jacobian else [])
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "JAXOCP_CACHE_DIR": str(Path(tmp) / "cache"), "PYTHONPATH": str(root)}
        cmd = [sys.executable, "-m", "jaxocp.cli", "solve", *COLD[case], *flags, "--json"]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=root)
        wall = time.perf_counter() - t0
    if res.returncode != 0:
        return {"wall_s": wall, "error": res.stderr.strip().splitlines()[-1:]}
    sol = json.loads(res.stdout)
    timings = sol.get("timings", {})
    return {
        "wall_s": wall,
        "status": sol["status"],
        "tf": sol["tf"],
        "iterations": sol["iterations"],
        "jacobian": timings.get("jacobian"),
    } | {  # fmt: skip
        k: timings[k] for k in SPLIT if k in timings
    }


PEER_CASES = {"r3m2_20": (20, None), "r3m2_100": (100, None), "r3m2_100_fixed_10x10": (100, (10, 10))}
R3M1_CASES = {"r3m1_7kg_100": None, "r3m1_7kg_100_fixed_10x10": (10, 10)}


def _mesh(shape):
    return None if shape is None else Mesh.uniform(*shape, free_durations=False)


def after_compile(hessian: str, peer_nodes: list[int], repeats: int, peers: dict) -> dict:
    """Solves after compile: R3M2 beside the peer on the same NLP (one segment, or the fixed 10 x 10 mesh at 100
    nodes), R3M1 7 kg at 100 nodes on one segment and on the fixed 10 x 10 mesh."""
    out = {}
    solver = solver_for(hessian)
    for label, (nodes, shape) in PEER_CASES.items():
        if nodes not in peer_nodes:
            continue
        if label not in peers:
            nlp, args, _, tr = casadi_solver(nodes, _mesh(shape))
            runs = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                res = nlp(**args)
                wall = time.perf_counter() - t0
                runs.append((wall, ipopt_own_s(nlp, wall)))
            peer_s, own_s = min(runs)
            peers[label] = {"solve_s": peer_s, "ipopt_internal_s": own_s,
                            "tf": float(res["x"].full()[: tr.segments].sum()) * tr.tf_scale,
                            "iterations": int(nlp.stats()["iter_count"])}  # fmt: skip
        problem = jaxocp.preset("r3m2", nodes=nodes, mesh=_mesh(shape))
        jaxocp.solve(problem, solver=solver, open_loop=False)  # compile once
        _, sol = best_of(lambda p=problem: jaxocp.solve(p, solver=solver, open_loop=False), repeats)
        out[label] = _solve_row(sol) | {"peer": peers[label], "ratio_over_peer": sol.wall_s / peers[label]["solve_s"]}
        print(hessian, f"{label}:", json.dumps(out[label]), flush=True)
    for label, shape in R3M1_CASES.items():  # phase 1 only: at 100 nodes its effort phase stalls
        problem = jaxocp.preset("r3m1", nodes=100, load_kg=7.0, mesh=_mesh(shape))
        once = lambda p=problem: jaxocp.solve(p, solver=solver, open_loop=False, effort_phase="off")  # noqa: E731
        once()
        _, sol = best_of(once, max(1, repeats - 1))
        out[label] = _solve_row(sol)
        print(hessian, f"{label}:", json.dumps(out[label]), flush=True)
    return out


def _solve_row(sol) -> dict:
    t = sol.timings
    return {
        "solve_s": sol.wall_s,
        "tf": sol.tf,
        "status": sol.status,
        "iterations": sol.iterations,
        "derivative_eval_s": t.get("derivative_eval_s"),
        "ipopt_internal_s": t.get("ipopt_internal_s"),
    }


def hlo_lines(robot: str, hessian: str) -> dict:
    """StableHLO lines of the lowered node functions at 20 nodes (tracing only, nothing compiled)."""
    tr = build(jaxocp.preset(robot, nodes=20))
    dyn, n = tr.problem.dynamics, tr.n
    X, U, mu, load = jnp.zeros((n, tr.nx)), jnp.zeros((n, tr.nu)), jnp.zeros((n, tr.nx)), jnp.float64(0.0)
    args_of = {"rhs": (X, U, load), "jacobians": (X, U, load), "hessians": (X, U, mu, load)}
    out = {}
    for name, fn in dyn.node_functions(tr.sparsity.hess_cover, hessian).items():
        args = args_of[name]
        t0 = time.perf_counter()
        text = jax.jit(fn).lower(*args).as_text()
        out[name] = {"lines": text.count("\n"), "trace_s": time.perf_counter() - t0}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--hessian", nargs="+", default=["differences", "exact"])
    ap.add_argument("--cold", nargs="*", default=list(COLD), choices=list(COLD))
    ap.add_argument("--peer-nodes", type=int, nargs="*", default=[20, 100])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-hlo", action="store_true")
    ap.add_argument("--cold-only", action="store_true", help="only the cold processes")
    ap.add_argument("--root", default=str(ROOT), help="the checkout the cold processes run")
    ap.add_argument("--out", default="bench/results/speed_cpu.json")
    args = ap.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "jax": jax.__version__, "methods": {}}  # fmt: skip
    peers: dict = {}
    for hessian in args.hessian:
        row = result["methods"][hessian] = {"cold": {}}
        for case in args.cold:
            row["cold"][case] = cold_run(case, hessian, Path(args.root))
            print(hessian, "cold", case, json.dumps(row["cold"][case]), flush=True)
            out.write_text(json.dumps(result, indent=1))
        if args.cold_only:
            continue
        row["after_compile"] = after_compile(hessian, args.peer_nodes, args.repeats, peers)
        if not args.no_hlo and hessian != "default":
            row["hlo"] = {robot: hlo_lines(robot, hessian.partition(":")[0]) for robot in ("r3m2", "r3m1")}
            print(hessian, "hlo", json.dumps(row["hlo"]), flush=True)
        out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
