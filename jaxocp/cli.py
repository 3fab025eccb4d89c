"""Command line: ``jaxocp solve ROBOT ...`` (progress on stderr; ``--json`` puts one JSON object on stdout)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from jaxocp.errors import JaxocpInputError


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _cmd_solve(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.plotting import plot_solutions

    t0 = time.perf_counter()
    problem = jaxocp.preset(
        args.robot, nodes=args.nodes, load_kg=args.load, dynamics=args.dynamics, q0=args.q0, qf=args.qf
    )
    _log(
        f"jaxocp: {args.robot} ({problem.dynamics.kind}), {problem.nodes} LGL nodes, load {problem.load_kg} kg, "
        f"solver {args.solver}; compiling derivatives (cached after the first run)..."
    )
    sol = jaxocp.solve(problem, solver=args.solver)
    _log(
        f"jaxocp: {sol.status}: t_f = {sol.tf:.6f} s, {sol.iterations} iterations, solve {sol.wall_s:.3f} s "
        f"(compile {sol.compile_s:.1f} s), max defect {sol.max_defect:.2e}, "
        f"max bound violation {sol.max_bound_violation:.2e}, total {time.perf_counter() - t0:.1f} s"
    )
    if sol.open_loop:
        _log(
            f"jaxocp: open-loop MuJoCo RK4 terminal error: q {sol.open_loop['max_terminal_q_error_rad']:.2e} rad, "
            f"qd {sol.open_loop['max_terminal_qd_error_rad_s']:.2e} rad/s"
        )
    record = sol.to_dict()
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stem = f"{args.robot}_{problem.nodes}n_{problem.load_kg:g}kg_{args.solver}"
        (out / f"{stem}.json").write_text(json.dumps(record, indent=1))
        plot_solutions(
            [sol],
            [f"{args.solver} t_f={sol.tf:.5f} s"],
            out / f"{stem}.png",
            title=f"{args.robot}, {problem.nodes} nodes, {problem.load_kg:g} kg",
        )
        _log(f"jaxocp: wrote {out / stem}.json and .png")
    if args.json:
        print(json.dumps(record))
    return 0 if sol.converged else 2


def _devices(text: str) -> str | int:
    if text == "all":
        return "all"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'all' or a device count, got {text!r}") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.sweep import random_tasks, sweep_problems

    t0 = time.perf_counter()
    problem = jaxocp.preset(args.robot, nodes=args.nodes, dynamics=args.dynamics)
    if args.random:
        problems = random_tasks(problem, args.random, seed=args.seed)
        what = f"{args.random} seeded random tasks (seed {args.seed})"
    else:
        loads = args.loads if args.loads is not None else [problem.load_kg]
        problems = sweep_problems(problem, loads=loads)
        what = f"loads {loads} kg"
    _log(f"jaxocp: sweep {args.robot}, {problem.nodes} LGL nodes, {what}: one batched ipm solve...")
    sols = jaxocp.solve_batch(problems, devices=args.devices, batch_mode=args.batch_mode)
    total = time.perf_counter() - t0
    for s in sols if len(sols) <= 20 else []:
        _log(
            f"jaxocp:   load {s.problem.load_kg:g} kg: {s.status}, t_f = {s.tf:.6f} s, {s.iterations} it, "
            f"defect {s.max_defect:.1e}"
        )
    converged = sum(s.converged for s in sols)
    how = sols[0].timings
    _log(
        f"jaxocp: {converged}/{len(sols)} converged; batch solve {sols[0].wall_s:.3f} s on {how['devices']} "
        f"device(s), {how['batch_mode']} (compile {sols[0].compile_s:.1f} s), total {total:.1f} s"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "results": [s.to_dict() for s in sols],
                    "wall_s": sols[0].wall_s,
                    "compile_s": sols[0].compile_s,
                    "total_s": total,
                    "devices": how["devices"],
                    "batch_mode": how["batch_mode"],
                }
            )
        )
    return 0 if converged == len(sols) else 2


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.fmu import build_fmu, crosscheck
    from jaxocp.fmu.builder import default_fmu_path
    from jaxocp.robots import table_of

    problem = jaxocp.preset(args.robot, load_kg=args.load)
    path = args.fmu
    if path is None:
        table = table_of(args.robot)
        path = default_fmu_path(table)
        _log(f"jaxocp: building {path} from the tabulated data of {table.name}...")
        build_fmu(table, path)
    solution = None
    if args.trajectory:
        _log("jaxocp: solving the preset task for the trajectory check...")
        solution = jaxocp.solve(problem, open_loop=False)
    report = crosscheck(problem, path, samples=args.samples, rel_tol=args.rel_tol, solution=solution)
    if "open_loop" in report:
        ol = report["open_loop"]
        _log(
            f"jaxocp: FMU open loop under the optimal controls: terminal q error "
            f"{max(ol['terminal_q_error_rad']):.2e} rad, "
            f"max deviation from plan {ol['max_q_deviation_from_plan_rad']:.2e} rad"
        )
    _log(
        f"jaxocp: {report['samples']} samples, max relative qdd error {report['max_rel_error']:.2e} "
        f"(per joint {', '.join(f'{v:.1e}' for v in report['max_rel_error_per_joint'])}); "
        + ("agrees" if report["agrees"] else f"DISAGREES on joints {report['disagreeing_joints']}")
    )
    if args.json:
        print(json.dumps(report))
    return 0 if report["agrees"] else 3


def build_parser() -> argparse.ArgumentParser:
    from jaxocp.robots import PRESETS
    from jaxocp.solvers import SOLVERS

    parser = argparse.ArgumentParser(
        prog="jaxocp",
        description="Time-optimal robot arm trajectories (LGL pseudospectral collocation over MuJoCo MJX dynamics).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve", help="solve a robot's minimum-time point-to-point problem")
    s.add_argument("robot", help=f"robot preset: {', '.join(sorted(PRESETS))}")
    s.add_argument("--nodes", type=int, default=20, help="number of LGL points (default 20)")
    s.add_argument("--load", type=float, default=0.0, help="payload mass in kg (default 0)")
    s.add_argument("--q0", type=_floats, default=None, help="start joint positions in rad, comma-separated")
    s.add_argument("--qf", type=_floats, default=None, help="goal joint positions in rad, comma-separated")
    s.add_argument("--solver", default="ipopt", choices=SOLVERS, help="NLP solver (default ipopt)")
    s.add_argument("--dynamics", default="mjx", help="mjx (MJCF in MuJoCo MJX, default) or ref (closed form)")
    s.add_argument("--json", action="store_true", help="print one JSON object with the result on stdout")
    s.add_argument("--out", default=None, help="folder for the JSON result and a plot")
    s.set_defaults(func=_cmd_solve)
    w = sub.add_parser("sweep", help="solve several payloads (or random tasks) of one robot in one batched solve")
    w.add_argument("robot", help=f"robot preset: {', '.join(sorted(PRESETS))}")
    w.add_argument("--loads", type=_floats, default=None, help="payload masses in kg, comma-separated")
    w.add_argument("--nodes", type=int, default=20, help="number of LGL points (default 20)")
    w.add_argument("--dynamics", default="mjx", help="mjx (default) or ref (closed form, r3m2 only)")
    w.add_argument("--random", type=int, default=0, help="instead of loads: N seeded random starts, goals and loads")
    w.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")
    w.add_argument("--devices", type=_devices, default=None, help="'all' or a count: shard the batch over devices")
    w.add_argument("--batch-mode", default="auto", choices=("auto", "vmap", "map"), help="vmap or lax.map per device")
    w.add_argument("--json", action="store_true", help="print one JSON object with all results on stdout")
    w.set_defaults(func=_cmd_sweep)
    c = sub.add_parser("crosscheck", help="compare an FMU's forward dynamics with the MJX model")
    c.add_argument("robot", help=f"robot preset: {', '.join(sorted(PRESETS))}")
    c.add_argument("--fmu", default=None, help="FMU path (default: build one from the robot's tabulated data)")
    c.add_argument("--load", type=float, default=0.0, help="payload mass in kg (default 0)")
    c.add_argument("--samples", type=int, default=1000, help="random states/controls within the bounds")
    c.add_argument("--rel-tol", type=float, default=1e-9, help="relative qdd tolerance per joint")
    c.add_argument(
        "--trajectory", action="store_true", help="also solve the task and check along its trajectory and open loop"
    )
    c.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    c.set_defaults(func=_cmd_crosscheck)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except JaxocpInputError as exc:
        print(f"jaxocp: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
