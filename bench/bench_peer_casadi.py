"""Peer baseline: the same LGL NLP of the R3M2 Table 1 task in CasADi (SX, exact Hessian) + IPOPT, beside
jaxocp in the same process, after compile, as time ratios.

Usage: python bench/bench_peer_casadi.py [--nodes 20 40 60 100] [--repeats 3] [--solvers ipopt ipm]
                                         [--out bench/results/peer_casadi_cpu.json]
(needs ``pip install casadi``; not a jaxocp dependency).

Both sides solve exactly one NLP: the variables scaled alike (t_f / 0.1, interior states and all controls to
[-1, 1] by their bounds), the same LGL points and differentiation matrix (jaxocp.lgl), the same scaled
defects and the paper's initial guess, IPOPT with tol = constr_viol_tol = 1e-10 and the adaptive barrier.
The CasADi side evaluates the closed-form R3M2 (:func:`jaxocp.dynamics.reference.r3m2_terms`, the same
formula) symbolically; jaxocp runs with the closed form (``--dynamics ref``) and with MuJoCo MJX, through IPOPT
and, with ``--solvers ipopt ipm``, also through its own jitted interior point (keys ``jaxocp_ipm_ref``, ...;
``ipm:mu_strategy=adaptive`` gives it options, key ``jaxocp_ipm_mu_strategy=adaptive_ref``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import jaxocp  # noqa: I001  (first: float64 and XLA flags before jax)
from jaxocp.dynamics.reference import R3M2_LC, r3m2_terms
from jaxocp.transcription import build

import casadi as ca
import numpy as np
from bench_common import solver_of  # the script's folder is on sys.path


class _CasadiOps:
    sin, cos = staticmethod(ca.sin), staticmethod(ca.cos)

    @staticmethod
    def matrix(rows):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def vector(items):
        return ca.vertcat(*items)


def casadi_solver(nodes: int, mesh=None):
    """(nlpsol, arguments, build seconds, transcription) of the R3M2 Table 1 NLP with jaxocp's layout and scaling:
    one LGL segment of ``nodes`` points, or a fixed ``mesh`` (``Mesh(..., free_durations=False)``) with jaxocp's
    rows after the defects: the durations' sum within the t_f bounds and T_s = fraction_s sum(T)."""
    t0 = time.perf_counter()
    problem = jaxocp.preset("r3m2", nodes=nodes, dynamics="ref", mesh=mesh)
    tr = build(problem)
    n, nx, nu, S, ns = tr.n, tr.nx, tr.nu, tr.segments, tr.n_states
    z = ca.SX.sym("z", tr.nz)
    T = z[:S] * tr.tf_scale  # segment durations (s); one segment: t_f
    xi = ca.reshape(z[S : S + (ns - 2) * nx], nx, ns - 2).T  # row-major like jaxocp
    U = ca.reshape(z[S + (ns - 2) * nx :], nu, n).T
    states = [ca.DM(problem.x0).T]
    for i in range(ns - 2):
        states.append(xi[i, :] * ca.DM(tr.x_scale).T + ca.DM(tr.x_center).T)
    states.append(ca.DM(problem.xf).T)
    X = ca.vertcat(*[states[j] for j in tr.mesh.state_of_node]) if S > 1 else ca.vertcat(*states)
    U = U * ca.repmat(ca.DM(tr.u_scale).T, n, 1) + ca.repmat(ca.DM(tr.u_center).T, n, 1)
    F = []
    for k in range(n):
        q, qd = X[k, :3].T, X[k, 3:].T
        M, h, G = r3m2_terms(q, qd, problem.load_kg, _CasadiOps)
        qdd = ca.solve(M, ca.DM(R3M2_LC) * U[k, :].T - h - G)
        seg = int(tr.mesh.segment_of_node[k]) if S > 1 else 0
        F.append(0.5 * T[seg] * ca.vertcat(qd, qdd).T)
    D = ca.DM(tr.mesh.D)
    defects = (D @ X - ca.vertcat(*F)) / ca.repmat(ca.DM(tr.x_scale).T, n, 1)
    g = [ca.reshape(defects.T, -1, 1)]  # row-major flatten, as jaxocp's constraints
    lbg, ubg = [np.zeros(n * nx)], [np.zeros(n * nx)]
    if S > 1:
        fractions = np.asarray(tr.mesh.fractions)
        g += [ca.sum1(z[:S])] + [z[s] - fractions[s] * ca.sum1(z[:S]) for s in range(S - 1)]
        lbg += [np.r_[problem.tf_bounds[0] / tr.tf_scale, np.zeros(S - 1)]]
        ubg += [np.r_[problem.tf_bounds[1] / tr.tf_scale, np.zeros(S - 1)]]
    same = jaxocp.IpoptOptions()  # jaxocp's defaults, so that both solve the same NLP the same way
    opts = {
        "ipopt.tol": same.tol,
        "ipopt.constr_viol_tol": same.constr_viol_tol,
        "ipopt.bound_relax_factor": same.bound_relax_factor,
        "ipopt.mu_strategy": same.mu_strategy,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.honor_original_bounds": "yes",
        "print_time": False,
    }
    solver = ca.nlpsol("r3m2", "ipopt", {"x": z, "f": ca.sum1(T), "g": ca.vertcat(*g)}, opts)
    args = {"x0": tr.initial_guess(), "lbx": tr.z_lower, "ubx": tr.z_upper}
    args |= {"lbg": np.concatenate(lbg), "ubg": np.concatenate(ubg)}
    return solver, args, time.perf_counter() - t0, tr


def ipopt_own_s(solver, wall_s: float) -> float:
    """The peer's last solve (``wall_s``, s) less its function evaluations (CasADi's timing statistics): IPOPT's
    own time, s."""
    return float(wall_s - sum(v for k, v in solver.stats().items() if k.startswith("t_wall_nlp_")))


def best_of(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def run(nodes: int, repeats: int, solvers: tuple[str, ...] = ("ipopt",)) -> dict:
    solver, args, build_s, tr = casadi_solver(nodes)
    peer_s, res = best_of(lambda: solver(**args), repeats)
    stats = solver.stats()
    row = {
        "nodes": nodes,
        "peer": {
            "build_s": build_s,
            "solve_s": peer_s,
            "tf": float(res["x"][0]) * tr.tf_scale,
            "iterations": int(stats["iter_count"]),
            "status": stats["return_status"],
        },
    }
    for solver, dyn in itertools.product(solvers, ("ref", "mjx")):
        problem = jaxocp.preset("r3m2", nodes=nodes, dynamics=dyn)
        key = dyn if solver == "ipopt" else f"{solver.replace(':', '_')}_{dyn}"
        choice = solver_of(solver)
        jaxocp.solve(problem, solver=choice, open_loop=False)  # compile (or load) once
        sols = [jaxocp.solve(problem, solver=choice, open_loop=False) for _ in range(repeats)]
        # the solver's own wall time (IPOPT with the JAX callbacks, or the jitted ipm), best of the repeats as
        # the peer's is (CasADi's solver call)
        sol = min(sols, key=lambda s: s.wall_s)
        row[f"jaxocp_{key}"] = {"solve_s": sol.wall_s, "tf": sol.tf, "iterations": sol.iterations, "status": sol.status}
        row[f"ratio_{key}_over_peer"] = sol.wall_s / peer_s
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, nargs="+", default=[20, 40, 60, 100])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--solvers", nargs="+", default=["ipopt"], help='"ipopt", "ipm" or "ipm:mu_strategy=adaptive"')
    ap.add_argument("--out", default="bench/results/peer_casadi_cpu.json")
    a = ap.parse_args()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"casadi": ca.__version__, "machine": "cpu", "runs": []}
    for n in a.nodes:
        result["runs"].append(run(n, a.repeats, tuple(a.solvers)))
        out.write_text(json.dumps(result, indent=1))
    print("wrote", out)


if __name__ == "__main__":
    main()
