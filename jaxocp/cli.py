"""Command line: ``jaxocp solve ROBOT ...`` (progress on stderr; ``--json`` puts one JSON object on stdout)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path

from jaxocp._cache import executables
from jaxocp.errors import JaxocpInputError

import numpy as np


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _position(text: str) -> list[float] | str:
    """Joint positions in rad (comma-separated) or an MJCF keyframe ``key:NAME``."""
    return text if text.startswith("key:") else _floats(text)


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a sample rate > 0 Hz, got {text!r}")
    return value


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _limit(values: list[float] | None):
    """A CLI bound: one number for every joint, else one per joint."""
    return None if values is None else (values[0] if len(values) == 1 else values)


_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--q0 -1.5,0,0`` -> ``--q0=-1.5,0,0``: argparse reads a value starting with '-' as an option otherwise."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def _problem(args: argparse.Namespace, **task):
    """The problem the arguments name: a preset (ROBOT) or an MJCF file (--mjcf), with the given bounds."""
    import jaxocp

    if (args.robot is None) == (args.mjcf is None):
        from jaxocp.robots import PRESETS

        raise JaxocpInputError(
            f"name a robot preset ({', '.join(sorted(PRESETS))}) or --mjcf PATH, not both or neither"
        )
    bounds = {
        "qd_max": _limit(args.qd_max),
        "u_max": _limit(args.u_max),
        "jerk_max": _limit(args.jerk_max),
        "udot_max": _limit(args.udot_max),
    }
    bounds = {k: v for k, v in bounds.items() if v is not None}
    if args.mjcf is not None:
        for key in ("q0", "qf"):
            if task.get(key) is None:
                raise JaxocpInputError(
                    f"--{key} is required with --mjcf or --urdf: {'{'}comma-separated rad{'}'} or key:NAME"
                )
        extra = {} if args.effort_weight is None else {"effort_weight": args.effort_weight}
        return jaxocp.TimeOptimalProblem.from_mjcf(
            args.mjcf,
            nodes=args.nodes,
            payload_body=args.payload_body,
            lock=args.lock or (),
            load_kg=args.load,
            **task,
            **bounds,
            **extra,
        )
    if args.payload_body is not None or args.lock:
        raise JaxocpInputError("--payload-body and --lock apply to --mjcf models only")
    problem = jaxocp.preset(args.robot, nodes=args.nodes, load_kg=args.load, dynamics=args.dynamics, **task)
    changes = dict(bounds)
    if args.effort_weight is not None:
        changes["effort_weight"] = args.effort_weight
    return problem.replace(**changes) if changes else problem


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


PROGRESS_S = 5.0
"""Seconds between the progress lines of a continuous batch (``jaxocp sweep``)."""


def _every(seconds: float):
    """A progress callback that logs the first line and then at most one line every ``seconds``."""
    last = -float("inf")

    def report(line: str) -> None:
        nonlocal last
        now = time.perf_counter()
        if now - last >= seconds:
            last = now
            _log(f"jaxocp:   {line}")

    return report


def _cmd_solve(args: argparse.Namespace) -> int:
    t_start = time.perf_counter()
    import jaxocp
    from jaxocp.trajectory import export_interp

    t0 = time.perf_counter()
    import_s = t0 - t_start
    problem = _with_segments(args, _with_task(args, _problem(args, q0=args.q0, qf=args.qf)))
    model_load_s = time.perf_counter() - t0
    if args.tasks:
        if args.mesh_tol is not None:
            raise JaxocpInputError("--mesh-tol refines one task: leave out --tasks")
        return _solve_tasks(args, problem, jaxocp.solve)
    label = args.robot or problem.name
    if args.mesh_tol is not None:  # before any compile
        if not 1e-10 <= args.mesh_tol <= 1.0:
            raise JaxocpInputError(f"mesh_tol must be a relative error in [1e-10, 1], got {args.mesh_tol}")
        if args.solver != "ipopt":
            raise JaxocpInputError(f"--mesh-tol needs --solver ipopt (free segment durations), got {args.solver!r}")
        if args.sensitivity:
            raise JaxocpInputError("--sensitivity works on one LGL segment: leave out --mesh-tol")
    servos = [a for a in problem.dynamics.actuators if a.replaced]
    if servos:
        listed = ", ".join(f"{a.name} [{a.u_bounds[0]:g}, {a.u_bounds[1]:g}]" for a in servos)
        _log(f"jaxocp: {len(servos)} servo(s) planned as direct force inputs (N m or N): {listed}")
    warm = None
    if args.warm_start:
        warm = jaxocp.load_solution(args.warm_start)
        if warm.problem.dynamics.nq != problem.dynamics.nq:
            raise JaxocpInputError(
                f"--warm-start {args.warm_start} is for a model with {warm.problem.dynamics.nq} joints"
            )
    if args.sensitivity:
        from jaxocp.sensitivity import parameter_names

        parameter_names(problem, args.sensitivity)  # a bad name fails before the solve
    _log(
        f"jaxocp: {label} ({problem.dynamics.kind}), {problem.nodes} LGL nodes, load {problem.load_kg} kg, "
        f"solver {args.solver}; compiling derivatives (cached after the first run)..."
    )
    if args.mesh_tol is not None:
        sol = jaxocp.refine(
            problem,
            solver=_solver(args),
            mesh_tol=args.mesh_tol,
            max_nodes=args.mesh_max_nodes,
            warm_start=warm,
            effort_phase=args.effort_phase,
        )
        _report_refinement(sol)
    else:
        sol = jaxocp.solve(problem, solver=_solver(args), warm_start=warm, effort_phase=args.effort_phase)
    _log(
        f"jaxocp: {sol.status}: t_f = {sol.tf:.6f} s, {sol.iterations} iterations, solve {sol.wall_s:.3f} s "
        f"(compile {sol.compile_s:.1f} s), max defect {sol.max_defect:.2e}, "
        f"max bound violation {sol.max_bound_violation:.2e}, total {time.perf_counter() - t0:.1f} s"
    )
    _report_restarts(sol)
    for g in sol.legs or ():
        _log(
            f"jaxocp: leg {g['leg'] + 1}: {g['start_s']:.6f} + {g['duration_s']:.6f} s to {g['to']} ({g['mode']}), "
            f"exported trajectory {g['q_error_rad']:.1e} rad from it"
        )
    _report_collision(sol)
    _report_effort_phase(sol)
    for hint in sol.hints:
        _log(f"jaxocp: hint: {hint}")
    _report_execution(sol, args.interp)
    sens = _report_sensitivity(sol, args.sensitivity) if args.sensitivity else None
    sol.timings.update(import_s=import_s, model_load_s=model_load_s, total_s=time.perf_counter() - t_start)
    record = sol.to_dict()
    if sens is not None:
        record["sensitivity"] = sens.to_dict()
    if args.out:
        out = Path(args.out)
        mesh = sol.problem.node_mesh
        where = f"{mesh.n} nodes" + (f" in {mesh.segments} segments" if mesh.segments > 1 else "")
        _write_member(sol, out, args.rate, args.interp, f"{label}, {where}, {problem.load_kg:g} kg")
        how = export_interp(sol, args.interp)
        _log(
            f"jaxocp: wrote {out}/solution.json, trajectory.csv and trajectory.yaml (ROS 2 JointTrajectory; "
            f"{args.rate:g} Hz, {how}) and plot.png"
        )
    if args.json:
        print(json.dumps(record))
    return 0 if sol.converged else 2


def _report_refinement(sol) -> None:
    ref = sol.refinement
    for row in ref["rounds"]:
        _log(
            f"jaxocp: mesh round {row['round']}: {row['segments']} segment(s), {row['nodes']} nodes, "
            f"{row['variables']} variables, t_f = {row['tf']:.7f} s, between-node error {row['max_rel_error']:.2e}, "
            f"{row['status']}, {row['iterations']} iterations, {row['solve_s']:.2f} s"
        )
    verdict = "met" if ref["met"] else "NOT met"
    _log(f"jaxocp: mesh tolerance {ref['mesh_tol']:g} {verdict} after {len(ref['rounds'])} round(s)")


def _report_sensitivity(sol, names: tuple[str, ...]):
    """Derivatives of t_f* (logged, returned) when the solve reached an optimum; None otherwise."""
    from jaxocp.sensitivity import sensitivity

    if sol.status not in ("converged", "acceptable"):
        _log(f"jaxocp: no sensitivities: the solve ended {sol.status}")
        return None
    sens = sensitivity(sol, names)
    units = {"load_kg": "s/kg", "u": "s per control unit", "qd": "s/(rad/s)", "q": "s/rad"}
    for name, value in sens.values.items():
        text = np.array2string(np.asarray(value), separator=", ", formatter={"float_kind": lambda v: f"{v:.5g}"})
        unit = units.get(name, units.get(name.split("_")[0], "s per unit of the MJCF field"))
        _log(f"jaxocp: d {sens.of.split(' (')[0].split(':')[0]} / d {name} = {text} {unit}")
    _log(f"jaxocp: (KKT stationarity at the point {sens.stationarity:.1e}; {sens.active_bounds} variables on bounds)")
    return sens


def _read_tasks(path: str) -> list[dict]:
    """Tasks from CSV (header with q0, qf and optional load, qd0, qdf, tf_guess, via, via_stop; vectors
    space-separated, waypoints of ``via`` ';'-separated, ``via_stop`` 1-based waypoint numbers) or JSON lines (one
    object per line with the same keys; ``via`` a list of q lists or of {"q", "qd", "stop"} objects)."""
    file = Path(path)
    if not file.is_file():
        raise JaxocpInputError(f"--tasks file not found: {file}")
    lines = [line for line in file.read_text().splitlines() if line.strip()]
    known = {"q0", "qf", "qd0", "qdf", "load", "load_kg", "tf_guess", "via", "via_stop"}
    tasks = []
    if lines and lines[0].lstrip().startswith("{"):
        for i, line in enumerate(lines, 1):
            try:
                tasks.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise JaxocpInputError(f"--tasks {file}, line {i}: not JSON ({exc.msg})") from None
    else:
        import csv

        for i, row in enumerate(csv.DictReader(lines), 1):
            task = {}
            for key, value in row.items():
                if key is None or value is None or not value.strip():
                    continue
                key = key.strip()
                if key in ("via", "via_stop"):
                    task[key] = value
                elif key.startswith("q"):
                    try:
                        task[key] = [float(v) for v in value.replace(",", " ").split()]
                    except ValueError:
                        raise JaxocpInputError(
                            f"--tasks {file}, task {i}: {key} must be numbers (rad or rad/s, space-separated), "
                            f"got {value!r}"
                        ) from None
                else:
                    task[key] = value
            tasks.append(task)
    for i, task in enumerate(tasks, 1):
        unknown = set(task) - known
        if unknown:
            raise JaxocpInputError(
                f"--tasks {file}, task {i}: unknown fields {sorted(unknown)}; allowed: {sorted(known)}"
            )
        if "load" in task:
            task["load_kg"] = task.pop("load")
        if "via" in task or "via_stop" in task:
            _task_waypoints(task, f"--tasks {file}, task {i}")
        for key in ("load_kg", "tf_guess"):
            if key in task:
                try:
                    task[key] = float(task[key])
                except (TypeError, ValueError):
                    raise JaxocpInputError(f"--tasks {file}, task {i}: {key} must be a number") from None
    if not tasks:
        raise JaxocpInputError(f"--tasks {file} holds no task")
    return tasks


def _task_waypoints(task: dict, label: str) -> None:
    """A task's ``via`` (CSV text or a JSON list) and ``via_stop`` as the problem's ``via`` list, in place."""
    via, stops = task.get("via"), task.pop("via_stop", None)
    if isinstance(via, str):
        try:
            via = [[float(v) for v in w.replace(",", " ").split()] for w in via.split(";")]
        except ValueError:
            raise JaxocpInputError(
                f"{label}: via must be ';'-separated waypoints of numbers (rad), got {via!r}"
            ) from None
    if not isinstance(via, list) or not via or any(isinstance(w, list) and not w for w in via):
        raise JaxocpInputError(f"{label}: via must be a non-empty list of waypoints, got {task.get('via')!r}")
    via = [dict(w) if isinstance(w, dict) else {"q": w} for w in via]
    if stops is not None:
        for j in _indices(str(stops).replace(" ", ","), len(via), f"{label}: via_stop"):
            via[j]["stop"] = True
    task["via"] = via


def _solve_tasks(args: argparse.Namespace, problem, solve) -> int:
    """One JSON object per task on stdout (compiled once: tasks are traced), progress on stderr."""
    problems = [problem.replace(**task) for task in _read_tasks(args.tasks)]  # all validated before solving
    ok = 0
    for i, p in enumerate(problems):
        t0 = time.perf_counter()
        sol = solve(p, solver=_solver(args), effort_phase=args.effort_phase)
        ok += sol.converged
        sol.timings["total_s"] = time.perf_counter() - t0
        _log(f"jaxocp: task {i + 1}/{len(problems)}: {sol.status}, t_f = {sol.tf:.6f} s, {sol.iterations} it, "
             f"{sol.timings['total_s']:.2f} s")  # fmt: skip
        if args.out:
            _write_member(sol, Path(args.out) / f"task_{i:03d}", args.rate, args.interp, f"task {i + 1}")
        print(json.dumps({"task": i, **sol.to_dict()}), flush=True)
    _log(f"jaxocp: {ok}/{len(problems)} tasks converged")
    return 0 if ok == len(problems) else 2


def _report_effort_phase(sol) -> None:
    e = sol.effort_phase
    if not e:
        return
    if e["used"] == "phase 2":
        _log(
            f"jaxocp: effort phase: t_f {e['tf_phase1']:.7f} -> {e['tf_phase2']:.7f} s (tolerance {e['tol']:g} "
            f"relative), control effort {e['effort_phase1']:.4f} -> {e['effort_phase2']:.4f}, max |du/dt| "
            f"{e['max_du_dt_phase1']:.3g} -> {e['max_du_dt_phase2']:.3g} per s, {e['iterations_phase2']} iterations"
        )
    else:
        _log(f"jaxocp: effort phase not used: returned {e['used']}")


def _report_collision(sol) -> None:
    """One line on the collision check of the exported trajectory (and one per skipped geom or pair)."""
    c = (sol.between_nodes or {}).get("collision")
    if not c:
        return
    for line in (*c.get("skipped", ()), *c.get("fitted", ())):
        _log(f"jaxocp: collision: {line}")
    if not c.get("samples"):
        return
    starts = c.get("starts", [])
    rounds = sum(len(s["rounds"]) for s in starts)
    _log(
        f"jaxocp: collision: {len(c['kept'])} of {c['pairs']} geom pairs kept as rows; at {c['samples']} samples "
        f"({c['rate_hz']:g} Hz) of the exported trajectory the closest is {c['closest_pair']} at "
        f"{c['closest_distance_m'] * 1e3:.4f} mm (t = {c['closest_t_s']:.3f} s, margin {c['margin_m'] * 1e3:g} mm): "
        f"{'collision-free' if c['within'] else 'NOT collision-free'}"
        + (f"; {len(starts)} start(s), {rounds} solve(s)" if starts else "")
    )


def _report_restarts(sol) -> None:
    """Say when a result came from an IPOPT restart (see :func:`jaxocp.solvers.phases.ipopt_rescue`)."""
    phase1 = (sol.effort_phase or {}).get("restarted_phase1")
    final = sol.timings.get("restarted")
    for label, r in (("phase 1", phase1), ("the result", None if final is phase1 else final)):
        if r:
            how = (
                "a warm IPOPT restart from there"
                if r.get("start", "warm") == "warm"
                else "IPOPT from the initial guess"
            )
            _log(
                f"jaxocp: {label} stopped {r['status_before']!r} after {r['iterations_before']} iterations; {how} "
                f"converged in {r['restart_iterations']} more (t_f {r['tf_before']:.6f} s before)"
            )


def _report_execution(sol, interp: str) -> None:
    """Say plainly what a controller gets between the nodes and how far open loop ends from the goal."""
    from jaxocp.trajectory import export_interp

    interp = export_interp(sol, interp)
    bn = sol.between_nodes or {}
    lgl = bn.get("lgl", {})
    path = bn.get("path")
    if path:
        parts = [f"jerk up to {path['max_jerk_ratio']:.5f}x" if "max_jerk_ratio" in path else ""]
        parts.append(f"control rate up to {path['max_udot_ratio']:.5f}x" if "max_udot_ratio" in path else "")
        verdict = "within" if path["within_limits"] else "NOT within"
        _log(
            f"jaxocp: {' and '.join(p for p in parts if p)} of the limit at {path['samples']} samples of the "
            f"exported polynomial: {verdict} the limits"
        )
    if interp == "lgl" and not path and any(lgl.get(f"max_{k}_violation", 0) > 0 for k in ("q", "qd", "u")):
        _log(
            "jaxocp: warning: the LGL polynomial leaves the bounds between the nodes (controls up to "
            f"{lgl['max_u_ratio']:.3g}x, velocities {lgl['max_qd_ratio']:.3g}x, positions {lgl['max_q_ratio']:.3g}x "
            "of their range); the default --interp hermite stays inside them"
        )
    integ = bn.get("integrated")
    if integ:
        _log(
            f"jaxocp: between the nodes, each interval integrated under the exported controls ends up to "
            f"{integ['max_q_error_rad']:.2e} rad / {integ['max_qd_error_rad_s']:.2e} rad/s from the next node "
            f"({integ['max_rel_error']:.2e} of a state's half range, interval {integ['worst_interval']})"
            + ("; more --nodes, or --mesh-tol with ipopt, make that smaller" if integ["max_rel_error"] > 1e-2 else "")
        )
    if sol.open_loop:
        within = "stays within every bound"
        if path:
            excess = max(0.0, max(lgl.get(f"max_{k}_ratio", 0.0) for k in ("q", "qd", "u")) - 1.0)
            within = f"stays within every bound to {excess:.1e} of its half range"
        _log(
            f"jaxocp: the exported trajectory {within}; run open loop (MuJoCo RK4, exported "
            f"controls) it ends {sol.open_loop['max_terminal_q_error_rad']:.2e} rad / "
            f"{sol.open_loop['max_terminal_qd_error_rad_s']:.2e} rad/s from the goal: feedback must correct that"
        )


def _write_member(sol, out: Path, rate_hz: float, interp: str, title: str) -> None:
    from jaxocp.plotting import plot_solutions

    out.mkdir(parents=True, exist_ok=True)
    sol.save(out / "solution.json")
    sol.to_csv(out / "trajectory.csv", rate_hz, interp)
    sol.to_ros2(out / "trajectory.yaml", rate_hz, interp)
    plot_solutions([sol], [f"{sol.solver} t_f={sol.tf:.5f} s"], out / "plot.png", title=title)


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
    problem = _problem(args, q0=args.q0, qf=args.qf)
    engine = args.engine or ("dask" if args.tasks or args.cluster or args.resume or args.workers else "batch")
    if engine == "dask":
        for flag, value in (("--mu-strategy", args.mu_strategy), ("--jacobian", args.jacobian)):
            if value is not None:
                raise JaxocpInputError(f"{flag} works with --engine batch: leave it out on a Dask cluster")
        return _sweep_on_cluster(args, problem)
    if args.tasks:
        raise JaxocpInputError("--tasks runs on the Dask engine: leave out --engine batch")
    if args.random:
        problems = random_tasks(problem, args.random, seed=args.seed)
        what = f"{args.random} seeded random tasks (seed {args.seed})"
    else:
        loads = args.loads if args.loads is not None else [problem.load_kg]
        problems = sweep_problems(problem, loads=loads)
        what = f"loads {loads} kg"
    _log(f"jaxocp: sweep {args.robot or problem.name}, {problem.nodes} LGL nodes, {what}: one batched ipm solve...")
    chosen = {k: v for k, v in (("mu_strategy", args.mu_strategy), ("jacobian", args.jacobian)) if v is not None}
    sols = jaxocp.solve_batch(
        problems,
        options=jaxocp.IPMOptions(**chosen) if chosen else None,
        devices=args.devices,
        batch_mode=args.batch_mode,
        effort_phase=args.effort_phase,
        slots=args.slots,
        progress=_every(PROGRESS_S),
    )
    total = time.perf_counter() - t0
    for s in sols if len(sols) <= 20 else []:
        _log(
            f"jaxocp:   load {s.problem.load_kg:g} kg: {s.status}, t_f = {s.tf:.6f} s, {s.iterations} it, "
            f"defect {s.max_defect:.1e}"
        )
    converged = sum(s.converged for s in sols)
    how = sols[0].timings
    if args.out:
        _write_sweep(sols, Path(args.out), args.rate, args.interp)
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
                    "jacobian": how.get("jacobian"),  # the ipm's node Jacobian mode taken
                }
            )
        )
    return 0 if converged == len(sols) else 2


def _sweep_on_cluster(args: argparse.Namespace, problem) -> int:
    """``jaxocp sweep --engine dask``: the tasks in chunks on a Dask cluster (see :mod:`jaxocp.distributed`)."""
    from jaxocp.distributed import run_sweep
    from jaxocp.sweep import random_tasks

    if not args.out:
        raise JaxocpInputError("the Dask engine appends to a table: give --out DIR")
    if args.tasks and args.random:
        raise JaxocpInputError("give --tasks FILE or --random N, not both")
    if args.tasks:
        tasks = _read_tasks(args.tasks)
    elif args.random:
        tasks = [
            {"q0": p.q0.tolist(), "qf": p.qf.tolist(), "load_kg": p.load_kg}
            for p in random_tasks(problem, args.random, seed=args.seed)
        ]
    elif args.loads is not None:
        tasks = [{"load_kg": float(v)} for v in args.loads]
    else:
        raise JaxocpInputError("the Dask engine needs --tasks FILE, --random N or --loads")
    where = (
        args.cluster
        or os.environ.get("DASK_SCHEDULER_ADDRESS")
        or f"a local cluster ({args.workers or 'one worker per core'})"
    )
    _log(f"jaxocp: sweep of {len(tasks)} tasks in chunks of {args.chunk} on {where}; table {args.out}/results.csv")
    summary = run_sweep(
        problem, tasks, args.out, cluster=args.cluster, workers=args.workers, chunk_size=args.chunk,
        resume=args.resume, solver=args.solver, effort_phase=args.effort_phase, batch_mode=args.batch_mode,
        solutions=args.solutions,
    )  # fmt: skip
    counts = ", ".join(f"{v} {k}" for k, v in sorted(summary["counts"].items()))
    _log(
        f"jaxocp: {summary['recorded']}/{summary['tasks']} tasks in the table ({counts}); {summary['wall_s']:.1f} s"
        + ("; interrupted: --resume continues" if summary["interrupted"] else "")
    )
    if args.json:
        print(json.dumps(summary))
    if summary["interrupted"]:
        return 130
    return 0 if summary["counts"].get("converged", 0) == summary["tasks"] else 2


def _write_sweep(sols, out: Path, rate_hz: float, interp: str) -> None:
    """sweep.csv (one row per member) and member_NNN/ (each member's solution.json, trajectory.csv, plot.png)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = ["member,load_kg,status,tf_s,iterations,max_defect,max_bound_violation,q0,qf"]
    for i, s in enumerate(sols):
        p = s.problem
        q0, qf = (" ".join(f"{v:.17g}" for v in x) for x in (p.q0, p.qf))
        rows.append(
            f"{i},{p.load_kg:.17g},{s.status},{s.tf:.17g},{s.iterations},{s.max_defect:.3e},"
            f'{s.max_bound_violation:.3e},"{q0}","{qf}"'
        )
        _write_member(s, out / f"member_{i:03d}", rate_hz, interp, f"member {i}, load {p.load_kg:g} kg")
    (out / "sweep.csv").write_text("\n".join(rows) + "\n")
    _log(f"jaxocp: wrote {out}/sweep.csv and member_000..{len(sols) - 1:03d}/")


def _cmd_plot(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.plotting import plot_solutions

    if len(args.solutions) == 1 and Path(args.solutions[0]).is_dir():  # a sweep folder: t_f over its inputs
        from jaxocp.distributed import read_table
        from jaxocp.plotting import plot_sweep

        out = plot_sweep(read_table(args.solutions[0]), args.out, title=args.title or "")
        _log(f"jaxocp: wrote {out}")
        return 0
    sols = [jaxocp.load_solution(p) for p in args.solutions]
    first = sols[0].problem
    for path, s in zip(args.solutions, sols, strict=True):
        if s.problem.dynamics.joint_names != first.dynamics.joint_names:
            raise JaxocpInputError(f"{path} is for another robot than {args.solutions[0]}; overlay one robot's plans")
    labels = args.labels.split(",") if args.labels else None
    if labels is not None and len(labels) != len(sols):
        raise JaxocpInputError(f"--labels needs {len(sols)} names, got {len(labels)}")
    out = plot_solutions(sols, labels, args.out, title=args.title or "", interp=args.interp)
    _log(f"jaxocp: wrote {out}")
    return 0


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.fmu import VariableMap, build_fmu, crosscheck
    from jaxocp.fmu.builder import default_fmu_path
    from jaxocp.robots import table_of

    variables = VariableMap.parse(args.map) if args.map else None
    if args.mjcf is not None and (args.q0 is None or args.qf is None):
        from jaxocp.dynamics.mjx import from_mjcf

        dyn = from_mjcf(args.mjcf, payload_body=args.payload_body, lock=tuple(args.lock or ()))
        rng = np.where(np.isfinite(dyn.q_range), dyn.q_range, 0.0) if dyn.q_range is not None else None
        mid = rng.mean(axis=1) if rng is not None else np.zeros(dyn.nq)  # any task: only samples are compared
        args.q0 = mid if args.q0 is None else args.q0
        args.qf = mid if args.qf is None else args.qf
    problem = _problem(args, q0=args.q0, qf=args.qf)
    control_unit = None
    path = args.fmu
    if args.robot is not None:
        table = table_of(args.robot)
        control_unit = table.control_unit
        if path is None:
            path = default_fmu_path(table)
            _log(f"jaxocp: building {path} from the tabulated data of {table.name}...")
            build_fmu(table, path)
    elif path is None:
        raise JaxocpInputError("--mjcf needs --fmu PATH (jaxocp builds FMUs only for the presets' tabulated data)")
    solution = None
    if args.trajectory:
        _log("jaxocp: solving the task for the trajectory check...")
        solution = jaxocp.solve(problem, open_loop=False)
    report = crosscheck(
        problem,
        path,
        samples=args.samples,
        rel_tol=args.rel_tol,
        solution=solution,
        variables=variables,
        control_unit=control_unit,
    )
    m = report["mapping"]
    _log(
        f"jaxocp: FMU variables ({m['how']}): q = {', '.join(m['q'])}; qd = {', '.join(m['qd'])}; "
        f"u = {', '.join(m['u'])}; load = {m['load']}" + "".join(f"\njaxocp:   {note}" for note in m["notes"])
    )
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


def _add_model_args(p: argparse.ArgumentParser, presets) -> None:
    p.add_argument("robot", nargs="?", default=None, help=f"robot preset: {', '.join(sorted(presets))} (or --mjcf)")
    p.add_argument(
        "--mjcf", "--urdf", dest="mjcf", default=None, help="MJCF (or URDF) file of your own arm instead of a preset"
    )
    p.add_argument("--nodes", type=int, default=20, help="number of LGL points (default 20)")
    p.add_argument("--load", type=float, default=0.0, help="payload mass in kg (default 0)")
    p.add_argument(
        "--q0", type=_position, default=None, help="start joint positions in rad, comma-separated, or key:NAME"
    )
    p.add_argument(
        "--qf", type=_position, default=None, help="goal joint positions in rad, comma-separated, or key:NAME"
    )
    p.add_argument(
        "--qd-max", type=_floats, default=None, help="joint speed limits in rad/s: one value or one per joint"
    )
    p.add_argument(
        "--u-max", type=_floats, default=None, help="symmetric control limits: one value or one per actuator"
    )
    p.add_argument(
        "--jerk-max",
        type=_floats,
        default=None,
        help="jerk limits in rad/s^3 (one value or one per joint), held between the nodes too (solver ipopt)",
    )
    p.add_argument(
        "--udot-max",
        type=_floats,
        default=None,
        help="control-rate limits in control units/s (one value or one per actuator), held between the nodes too",
    )
    p.add_argument("--payload-body", default=None, help="MJCF body that carries the load (default: 'payload')")
    p.add_argument("--lock", type=_names, default=None, help="MJCF joints held fixed at their reference position")
    p.add_argument(
        "--effort-weight",
        type=float,
        default=None,
        help="weight (s) of the mean squared scaled control added to t_f (default 0 for presets, 1e-4 for --mjcf)",
    )
    p.add_argument("--dynamics", default="mjx", help="mjx (MJCF in MuJoCo MJX, default) or ref (closed form, r3m2)")


def _add_task_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--via",
        default=None,
        help="waypoints between q0 and qf, ';'-separated, each comma-separated rad or key:NAME (one LGL segment of "
        "--nodes points per leg; passed with a free velocity unless --via-stop or --via-qd say otherwise)",
    )
    p.add_argument("--via-stop", default=None, help="waypoints held at rest: 1-based indices, comma-separated")
    p.add_argument(
        "--via-qd", default=None, help="waypoint velocities in rad/s: 'INDEX=v1,v2,...', ';'-separated (1-based)"
    )
    p.add_argument(
        "--via-dwell", default=None, help="dwell times at rest in s: 'INDEX=SECONDS', ';'-separated (1-based)"
    )
    p.add_argument("--qd0", type=_floats, default=None, help="start joint velocities in rad/s (default 0)")
    p.add_argument("--qdf", type=_floats, default=None, help="goal joint velocities in rad/s (default 0)")
    for flag, text in (
        ("--tf-max", "upper bound on the total time in s"),
        ("--tf", "a fixed total time in s: the motion of least control effort that takes exactly that long"),
    ):
        p.add_argument(flag, type=float, default=None, help=text)
    p.add_argument(
        "--collision",
        dest="collision",
        action="store_const",
        const=True,
        default=None,
        help="avoid collisions between the model's geoms (default: on when the MJCF has geoms that can meet)",
    )
    p.add_argument("--no-collision", dest="collision", action="store_const", const=False, help="ignore every geom")
    p.add_argument("--margin", type=float, default=None, help="clearance in m every geom pair keeps (default 0.005)")
    p.add_argument(
        "--stand-in",
        default=None,
        help="capsules for mesh geoms: 'NAME=r,x0,y0,z0,x1,y1,z1' (m, in the body's frame), ';'-separated",
    )


def _collision_setting(args: argparse.Namespace):
    """--collision, --no-collision, --margin and --stand-in as the problem's ``collision`` (None: the default)."""
    settings: dict = {}
    if args.margin is not None:
        if not (np.isfinite(args.margin) and args.margin >= 0):
            raise JaxocpInputError(f"--margin must be a finite distance >= 0 m, got {args.margin}")
        settings["margin_m"] = args.margin
    for item in (args.stand_in or "").split(";"):
        if not item.strip():
            continue
        name, sep, values = item.partition("=")
        try:
            nums = _floats(values) if sep else []
        except argparse.ArgumentTypeError:
            nums = []
        if len(nums) != 7:
            raise JaxocpInputError(
                f"--stand-in must be 'NAME=r,x0,y0,z0,x1,y1,z1' items (7 numbers in m), got {item.strip()!r}"
            )
        settings.setdefault("stand_ins", {})[name.strip()] = nums
    if args.collision is False:
        if settings:
            raise JaxocpInputError("--margin and --stand-in set up collision avoidance: leave out --no-collision")
        return False
    if settings:
        return settings
    return args.collision


def _indices(text: str, count: int, flag: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise JaxocpInputError(f"{flag} must be comma-separated waypoint numbers 1..{count}, got {text!r}") from None
    bad = [i for i in out if not 1 <= i <= count]
    if not out or bad:
        raise JaxocpInputError(f"{flag} must name waypoints 1..{count} (of --via), got {text!r}")
    return [i - 1 for i in out]


def _waypoints(args: argparse.Namespace) -> list[dict] | None:
    """--via, --via-stop and --via-qd as the problem's ``via`` list (one clear error per malformed part)."""
    if args.via is None:
        if args.via_stop is not None or args.via_qd is not None or args.via_dwell is not None:
            raise JaxocpInputError("--via-stop, --via-qd and --via-dwell apply to the waypoints of --via")
        return None
    parts = [w.strip() for w in args.via.split(";")]
    if not args.via.strip() or any(not w for w in parts):
        raise JaxocpInputError(
            f"--via must be ';'-separated waypoints, each comma-separated rad or key:NAME, got {args.via!r}"
        )
    via = []
    for j, w in enumerate(parts):
        try:
            via.append({"q": _position(w)})
        except argparse.ArgumentTypeError:
            raise JaxocpInputError(
                f"--via waypoint {j + 1} must be comma-separated rad or key:NAME, got {w!r}"
            ) from None
    for i in _indices(args.via_stop, len(via), "--via-stop") if args.via_stop else ():
        via[i]["stop"] = True
    for item in (args.via_qd or "").split(";"):
        if not item.strip():
            continue
        index, sep, values = item.partition("=")
        if not sep:
            raise JaxocpInputError(f"--via-qd must be 'INDEX=v1,v2,...' items, got {item!r}")
        i = _indices(index, len(via), "--via-qd")[0]
        try:
            via[i]["qd"] = _floats(values)
        except argparse.ArgumentTypeError:
            raise JaxocpInputError(
                f"--via-qd {index}: velocities must be comma-separated rad/s, got {values!r}"
            ) from None
        if via[i].get("stop"):
            raise JaxocpInputError(f"waypoint {index} is in --via-stop and --via-qd: give one")
    for item in (args.via_dwell or "").split(";"):
        if not item.strip():
            continue
        index, sep, value = item.partition("=")
        i = _indices(index, len(via), "--via-dwell")[0] if sep else None
        try:
            seconds = float(value)
        except ValueError:
            seconds = float("nan")
        if i is None or not (seconds >= 0 and np.isfinite(seconds)):
            raise JaxocpInputError(f"--via-dwell must be 'INDEX=SECONDS' items (seconds >= 0), got {item!r}")
        if "qd" in via[i]:
            raise JaxocpInputError(f"waypoint {index} is in --via-qd and --via-dwell: a dwell is at rest")
        via[i].update(stop=True, dwell_s=seconds)
    return via


def _with_task(args: argparse.Namespace, problem):
    """``problem`` with the task options of ``solve`` (waypoints, moving boundary states, durations)."""
    changes = {}
    collision = _collision_setting(args)
    if collision is not None:
        changes["collision"] = collision
    via = _waypoints(args)
    if via is not None:
        changes["via"] = via
    for key in ("qd0", "qdf"):
        if getattr(args, key) is not None:
            changes[key] = getattr(args, key)
    if args.tf is not None and args.tf_max is not None:
        raise JaxocpInputError("give --tf (a fixed duration) or --tf-max (a bound), not both")
    if args.tf is not None or args.tf_max is not None:
        value = args.tf if args.tf is not None else args.tf_max
        flag = "--tf" if args.tf is not None else "--tf-max"
        if not (value > 0 and np.isfinite(value)):
            raise JaxocpInputError(f"{flag} must be a finite time > 0 s, got {value}")
        changes["tf_bounds"] = (value, value) if args.tf is not None else (problem.tf_bounds[0], value)
        if args.tf is not None and args.effort_weight is None:
            changes["effort_weight"] = 1.0
    if not changes:
        return problem
    changed = problem.replace(**changes)
    if changed.tf_bounds[1] < changed.tf_speed_bound:
        flag = "--tf" if args.tf is not None else "--tf-max"
        raise JaxocpInputError(
            f"{flag} {changed.tf_bounds[1]:g} s is below the shortest time the speed limits allow for this task "
            f"({changed.tf_speed_bound:.4g} s); leave it out for the minimum time"
        )
    return changed


def _with_segments(args: argparse.Namespace, problem):
    """``problem`` on ``--segments`` equal LGL segments of fixed durations (t_f / S each), ``--nodes`` in all."""
    from jaxocp.lgl import MIN_POINTS
    from jaxocp.mesh import MAX_SEGMENT_POINTS, Mesh

    segments = args.segments
    if segments is None or segments == 1:
        return problem
    nodes = problem.nodes
    if segments < 1 or nodes % segments or nodes // segments < MIN_POINTS:
        raise JaxocpInputError(
            f"--segments must divide --nodes ({nodes}) into segments of at least {MIN_POINTS} points, got {segments}"
        )
    if nodes // segments > MAX_SEGMENT_POINTS:
        raise JaxocpInputError(
            f"--segments {segments} gives {nodes // segments} points a segment; at most {MAX_SEGMENT_POINTS}: "
            f"use at least {-(-nodes // MAX_SEGMENT_POINTS)} segments"
        )
    if problem.via:
        raise JaxocpInputError("--segments splits one move: a task with --via has one segment per leg already")
    if args.mesh_tol is not None:
        raise JaxocpInputError("--mesh-tol builds its own mesh: leave out --segments")
    return problem.replace(mesh=Mesh.uniform(segments, nodes // segments, free_durations=False))


def _solver(args: argparse.Namespace):
    """The solver object of ``--solver``, with ``--hessian`` and ``--jacobian`` in its options when given."""
    from jaxocp.solvers.choices import as_solver

    solver = as_solver(args.solver)
    mu_strategy = getattr(args, "mu_strategy", None)
    if mu_strategy is not None:
        if args.solver != "ipm":
            raise JaxocpInputError(f"--mu-strategy (the ipm's barrier rule) needs --solver ipm, got {args.solver!r}")
        solver = type(solver)(solver.options._replace(mu_strategy=mu_strategy))
    jacobian = getattr(args, "jacobian", None)
    if jacobian is not None:
        if args.solver not in ("ipopt", "ipm"):
            raise JaxocpInputError(f"--jacobian needs --solver ipopt or ipm, got {args.solver!r}")
        if isinstance(solver.options, tuple):  # a NamedTuple (IPMOptions): forward or reverse
            solver = type(solver)(solver.options._replace(jacobian=jacobian))
        else:
            solver = type(solver)(dataclasses.replace(solver.options, jacobian=jacobian))
    if getattr(args, "hessian", None) is None:
        return solver
    if not hasattr(solver.options, "hessian"):
        raise JaxocpInputError(f"--hessian needs --solver ipopt or ipm (second derivatives), got {args.solver!r}")
    options = solver.options
    if isinstance(options, tuple):  # a NamedTuple (IPMOptions)
        return type(solver)(options._replace(hessian=args.hessian))
    return type(solver)(dataclasses.replace(options, hessian=args.hessian))


def _add_mu_strategy_arg(p: argparse.ArgumentParser, which: str) -> None:
    from jaxocp.solvers.ipm import MU_STRATEGIES

    p.add_argument(
        "--mu-strategy",
        default=None,
        choices=MU_STRATEGIES,
        help=f"{which} barrier rule: adaptive (default: IPOPT's adaptive rule, the quality-function oracle with "
        "the fallback to the monotone rule when the error stops falling: about 0.7x the monotone rule's iterations on "
        "random tasks, every one converged), monotone (Fiacco-McCormick) or probing (Mehrotra's probing alone, as "
        "IPOPT's adaptive mu oracle: a task with several local optima may end in another one)",
    )


def _add_effort_phase_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--effort-phase",
        default="auto",
        choices=("auto", "on", "off"),
        help="second phase at t_f* (within 1e-6 relative) minimising control effort: unique, smooth controls "
        "(auto: on for six or more joints)",
    )


def _add_output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=None, help="folder for solution.json, trajectory.csv and plot.png")
    p.add_argument("--rate", type=_rate, default=1000.0, help="trajectory.csv sample rate in Hz (default 1000)")
    p.add_argument(
        "--interp",
        default="auto",
        choices=("auto", "hermite", "lgl", "lgl_clamped"),
        help="between the nodes: bound-preserving (hermite), the LGL polynomial (lgl), it clamped to the bounds "
        "(lgl_clamped), or auto (default: lgl for jerk- or rate-limited plans, whose limits hold on it, "
        "lgl_clamped on a refined mesh, else hermite)",
    )


def _add_solve_parser(sub, presets: dict, solvers: dict) -> None:
    from jaxocp.dynamics.base import HESSIANS, JACOBIANS

    s = sub.add_parser("solve", help="solve a robot's minimum-time point-to-point problem")
    _add_model_args(s, presets)
    s.add_argument("--solver", default="ipopt", choices=list(solvers), help="NLP solver (default ipopt)")
    _add_task_args(s)
    s.add_argument("--json", action="store_true", help="print one JSON object with the result on stdout")
    _add_output_args(s)
    _add_effort_phase_arg(s)
    s.add_argument(
        "--hessian",
        default=None,
        choices=HESSIANS,
        help="how ipopt and ipm take the node Hessians: differences (default: forward differences of exact "
        "gradients, about a third of the graph to compile) or exact (forward-over-reverse differentiation); the "
        "same solution either way",
    )
    s.add_argument(
        "--jacobian",
        default=None,
        choices=JACOBIANS,
        help="how ipopt takes the node Jacobians: auto (default: reverse-mode rows from the differences Hessian's "
        "executable on a model's first cold solve, one compile less; forward mode after), forward or reverse; ipm: "
        "auto (default: reverse on a GPU, a smaller compile; forward on a CPU, where reverse iterates slower), "
        "forward or reverse; the same solution either way",
    )
    _add_mu_strategy_arg(s, "--solver ipm: the interior point's")
    s.add_argument("--warm-start", default=None, help="a solution.json to start from (any node count)")
    s.add_argument("--tasks", default=None, help="CSV or JSON-lines file of tasks (q0, qf, load, ...): one JSON each")
    s.add_argument(
        "--mesh-tol",
        type=float,
        default=None,
        help="refine the mesh (multi-segment LGL, breakpoints at the switching times) until every node interval, "
        "integrated under the exported controls, ends within this fraction of a state's half range of the next "
        "node (e.g. 1e-3; starts from --nodes points in one segment)",
    )
    s.add_argument("--mesh-max-nodes", type=int, default=200, help="node limit of --mesh-tol (default 200)")
    s.add_argument(
        "--segments",
        type=int,
        default=None,
        help="split the --nodes points into this many equal LGL segments whose durations stay t_f / S (solver "
        "ipopt): many nodes solve several times faster, e.g. --nodes 100 --segments 10 (default 1)",
    )
    s.add_argument(
        "--sensitivity",
        type=_names,
        default=None,
        help="derivatives of t_f* after the solve, comma-separated: load_kg, u_max, qd_max, q_max, u_bounds, "
        "qd_bounds, q_bounds, or MJCF fields like body_mass[link3], actuator_gear[j2]",
    )
    s.set_defaults(func=_cmd_solve)


def _add_sweep_parser(sub, presets: dict, solvers: dict) -> None:
    from jaxocp.dynamics.base import JACOBIANS

    w = sub.add_parser("sweep", help="solve several payloads (or random tasks) of one robot in one batched solve")
    _add_model_args(w, presets)
    w.add_argument("--loads", type=_floats, default=None, help="payload masses in kg, comma-separated")
    w.add_argument("--random", type=int, default=0, help="instead of loads: N seeded random starts, goals and loads")
    w.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")
    w.add_argument("--devices", type=_devices, default=None, help="'all' or a count: shard the batch over devices")
    w.add_argument(
        "--batch-mode",
        default="auto",
        choices=("auto", "vmap", "map", "continuous"),
        help="vmap, lax.map per device, or continuous batching (--slots tasks in flight); auto: lax.map on a CPU, "
        "continuous on one GPU, vmap over several",
    )
    w.add_argument(
        "--slots",
        type=int,
        default=None,
        help="tasks in flight with --batch-mode continuous (default: 1024 on a GPU, 64 on a CPU)",
    )
    w.add_argument(
        "--engine",
        default=None,
        choices=("batch", "dask"),
        help="batch: one batched ipm solve in this process (default for --loads); dask: chunks of tasks on a Dask "
        "cluster, appended to --out DIR/results.csv as they complete (default with --tasks, --cluster, --resume)",
    )
    w.add_argument("--tasks", default=None, help="CSV or JSON-lines file of tasks (q0, qf, load, ...), engine dask")
    w.add_argument(
        "--cluster", default=None, help="Dask scheduler address (default DASK_SCHEDULER_ADDRESS, else a local one)"
    )
    w.add_argument("--workers", type=int, default=None, help="local cluster worker processes (default: one per core)")
    w.add_argument("--chunk", type=int, default=8, help="tasks per submitted chunk (default 8)")
    w.add_argument("--resume", action="store_true", help="continue the sweep in --out, skipping the tasks done")
    w.add_argument(
        "--solver",
        default="ipopt",
        choices=list(solvers),
        help="engine dask: ipopt or al per task, or ipm (each chunk one batched solve, --batch-mode)",
    )
    w.add_argument("--solutions", action="store_true", help="engine dask: also write each task's solution.json")
    _add_mu_strategy_arg(w, "engine batch: the batched interior point's")
    w.add_argument(
        "--jacobian",
        default=None,
        choices=JACOBIANS,
        help="engine batch: how the interior point takes the node Jacobians: auto (default: reverse-mode rows on a "
        "GPU, a smaller compile; forward mode on a CPU), forward (faster iterations: for sweeps of many tens of "
        "thousands of tasks from one stored executable) or reverse; the same solutions either way",
    )
    w.add_argument("--json", action="store_true", help="print one JSON object with all results on stdout")
    _add_effort_phase_arg(w)
    _add_output_args(w)
    w.set_defaults(func=_cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    from jaxocp.pipeline import SOLVERS
    from jaxocp.robots import PRESETS

    parser = _Parser(
        prog="jaxocp",
        description="Time-optimal robot arm trajectories (LGL pseudospectral collocation over MuJoCo MJX dynamics).",
    )
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of any error")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_solve_parser(sub, PRESETS, SOLVERS)
    _add_sweep_parser(sub, PRESETS, SOLVERS)
    i = sub.add_parser("inspect", help="show what jaxocp reads from an MJCF arm: joints, ranges, actuators, bounds")
    i.add_argument("robot", nargs="?", default=None, help=f"robot preset: {', '.join(sorted(PRESETS))}")
    i.add_argument("--mjcf", "--urdf", dest="mjcf", default=None, help="MJCF (or URDF) file of the arm")
    i.add_argument("--lock", type=_names, default=None, help="joints held fixed, comma-separated")
    i.add_argument("--payload-body", default=None, help="body that carries the load")
    i.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    i.set_defaults(func=_cmd_inspect)
    f = sub.add_parser("plot", help="figure of saved solutions: controls in %% of limit, q, qd, bounds, active arcs")
    f.add_argument(
        "solutions",
        nargs="+",
        help="solution.json files (overlaid; one robot), or a sweep folder (t_f over its inputs)",
    )
    f.add_argument("--out", default="plot.png", help="PNG to write (default plot.png)")
    f.add_argument("--labels", default=None, help="legend entries, comma-separated (default: solver, load, t_f)")
    f.add_argument("--title", default=None, help="figure title")
    f.add_argument(
        "--interp", default="auto", choices=("auto", "hermite", "lgl", "lgl_clamped"), help="lines between the nodes"
    )
    f.set_defaults(func=_cmd_plot)
    c = sub.add_parser("crosscheck", help="compare an FMU's forward dynamics with the MJX model")
    _add_model_args(c, PRESETS)
    c.add_argument("--fmu", default=None, help="FMU path (default for presets: build one from their tabulated data)")
    c.add_argument(
        "--map",
        default=None,
        help="FMU variable names, e.g. q=axis[{i}].q,qd=axis[{i}].w,u=voltage[{i}],load=loadMass "
        "(default: jaxocp's names, else inferred from the FMU's model structure)",
    )
    c.add_argument("--samples", type=int, default=1000, help="random states/controls within the bounds")
    c.add_argument("--rel-tol", type=float, default=1e-9, help="relative qdd tolerance per joint")
    c.add_argument(
        "--trajectory", action="store_true", help="also solve the task and check along its trajectory and open loop"
    )
    c.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    c.set_defaults(func=_cmd_crosscheck)
    k = sub.add_parser("cache", help="show (or clear) the compile caches: folders, files and sizes")
    k.add_argument("--clear", action="store_true", help="remove every cached file (the next run compiles anew)")
    k.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    k.set_defaults(func=_cmd_cache)
    return parser


def _cmd_cache(args: argparse.Namespace) -> int:
    from jaxocp._cache.folders import XLA_DIR, cache_folders, clear_folder, folder_usage

    folders = cache_folders(XLA_DIR)
    report = {"cache_dir_env": os.environ.get("JAXOCP_CACHE_DIR"), "enabled": bool(folders), "folders": []}
    for label, folder, kinds in folders:
        entry = {"label": label, **folder_usage(folder, kinds)}
        if args.clear:
            entry["cleared"] = clear_folder(folder, kinds)
        report["folders"].append(entry)
    if args.json:
        print(json.dumps(report))
        return 0
    if not folders:
        print("jaxocp: the compile caches are off (JAXOCP_CACHE_DIR=off): every run traces and compiles anew")
        return 0
    for f in report["folders"]:
        kinds = ", ".join(f"{v['files']} {k} ({v['bytes'] / 1e6:.1f} MB)" for k, v in f["kinds"].items() if v["files"])
        total = f"{f['label']}: {f['path']}: {f['files']} files, {f['bytes'] / 1e6:.1f} MB"
        print(total + (f": {kinds}" if kinds else ""))
        if f["other_files"]:
            print(f"  {f['other_files']} other files there are not jaxocp's or jax's and are left alone")
        if args.clear:
            c = f["cleared"]
            print(f"  cleared: {c['files_removed']} files, {c['bytes_freed'] / 1e6:.1f} MB")
    if not args.clear:
        print("entries of older jaxocp, jax or MuJoCo versions are never used again: `jaxocp cache --clear` frees them")
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    import jaxocp
    from jaxocp.dynamics.mjcf_model import QD_MAX_FIELD
    from jaxocp.robots import mjcf_path as preset_path

    if (args.robot is None) == (args.mjcf is None):
        raise JaxocpInputError("name a robot preset or --mjcf PATH, not both or neither")
    path = args.mjcf or preset_path(jaxocp.robots.model_of(args.robot))
    dyn = jaxocp.from_mjcf(path, payload_body=args.payload_body, lock=args.lock or ())
    joints = []
    for j, name in enumerate(dyn.joint_names):
        lo, hi = dyn.q_range[j]
        joints.append(
            {
                "name": name,
                "range": None if np.isnan(lo) else [float(lo), float(hi)],
                "qd_max": None if dyn.qd_max is None else float(dyn.qd_max[j]),
            }
        )
    missing = []
    if dyn.qd_max is None:
        missing.append(f"velocity limits: pass --qd-max (rad/s) or add <custom><numeric name='{QD_MAX_FIELD}' .../>")
    missing += [
        f"range of joint {j['name']}: the problem needs finite position bounds" for j in joints if j["range"] is None
    ]
    missing += [
        f"input bounds of actuator {a.name}: add ctrlrange or forcerange, or pass --u-max"
        for a in dyn.actuators
        if np.isnan(a.u_bounds[0])
    ]
    report = {
        "model": dyn.name,
        "file": str(path),
        "joints": joints,
        "actuators": [a.to_dict() for a in dyn.actuators],
        "payload_body": dyn.payload_body if dyn.has_payload else None,
        "keyframes": {k: v.tolist() for k, v in dyn.keyframes.items()},
        "locked": list(dyn.lock),
        "assets_not_loaded": list(dyn.removed_assets),
        "notes": list(dyn.notes),
        "missing": missing,
        "collision": _collision_report(dyn),
    }
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{dyn.name} ({path}): {dyn.nq} joints, {dyn.nu} actuators")
    for j in joints:
        rng = "unlimited" if j["range"] is None else f"[{j['range'][0]:.6g}, {j['range'][1]:.6g}]"
        qd = "-" if j["qd_max"] is None else f"+-{j['qd_max']:.6g} rad/s"
        print(f"  joint {j['name']:<16} range {rng:<22} speed {qd}")
    for a in dyn.actuators:
        how = f"{a.kind} servo -> direct force input" if a.replaced else "motor: u = ctrl"
        print(f"  actuator {a.name:<13} on {a.target:<20} {how}, u in {list(a.u_bounds)} ({a.bound_source or 'none'})")
    print(f"  payload body: {report['payload_body']}; keyframes: {sorted(dyn.keyframes)}; locked: {list(dyn.lock)}")
    if dyn.removed_assets:
        print(f"  not loaded (not needed for the dynamics): {', '.join(dyn.removed_assets)}")
    for note in dyn.notes:
        print(f"  note: {note}")
    for m in missing:
        print(f"  missing: {m}")
    col = report["collision"]
    rows = [p["name"] for p in col["pairs"] if p["supported"]]
    print(
        f"  collision: {len(col['pairs'])} geom pairs MuJoCo would collide, {len(rows)} with constraint rows "
        f"(kept for a task when they come within {col['broad_phase_m']:g} m on its path), the rest checked densely"
    )
    for p in col["pairs"]:
        how = "rows" if p["supported"] else "dense check only"
        print(f"    pair {p['name']:<28} {p['kind']:<6} {how}, {p['distance_m']:.4f} m apart at {col['at']}")
    for line in col["skipped"]:
        print(f"    skipped: {line}")
    for line in col["fitted"]:
        print(f"    fitted: {line}")
    return 0


def _collision_report(dyn) -> dict:
    """The model's collision pairs (MuJoCo's filter), their distance at the first keyframe (else qpos0) and what
    was skipped."""
    from jaxocp.collision.scene import BROAD_PHASE_M, collision_scene

    scene = collision_scene(dyn)
    at, q = ("qpos0", None)
    if dyn.keyframes:
        at = f"keyframe {next(iter(dyn.keyframes))}"
        q = np.asarray(next(iter(dyn.keyframes.values())), dtype=np.float64)
    if scene is None:
        return {"pairs": [], "skipped": [], "fitted": [], "broad_phase_m": BROAD_PHASE_M, "at": at}
    q = np.asarray(scene.model.qpos0, dtype=np.float64) if q is None else q
    d = scene.distances(q, distmax=10.0) if scene.pairs else []
    pairs = [
        {"name": p.name, "kind": p.kind, "supported": p.supported, "distance_m": float(di)}
        for p, di in zip(scene.pairs, d, strict=True)
    ]
    return {
        "pairs": pairs,
        "skipped": list(scene.skipped),
        "fitted": list(scene.fitted),
        "broad_phase_m": BROAD_PHASE_M,
        "at": at,
    }


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``jaxocp: error: ...`` and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"jaxocp: error: {message} (see: {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    """The ``jaxocp`` command. Exit status: 0 success, 1 bad input, 2 bad arguments or a solve that did not
    converge, 3 a cross-check that disagrees, 4 an unexpected error (``--debug`` shows its traceback)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(_join_negative_values(argv))
    warnings.formatwarning = lambda message, *_args, **_kw: f"jaxocp: warning: {message}\n"
    try:
        return args.func(args)
    except JaxocpInputError as exc:
        if args.debug:
            raise
        print(f"jaxocp: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("jaxocp: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001  (one line for the user; --debug shows the traceback)
        if args.debug:
            raise
        detail = " ".join(str(exc).split())[:500]
        print(f"jaxocp: error: {type(exc).__name__}: {detail} (run with --debug for the traceback)", file=sys.stderr)
        return 4


def entry() -> None:
    """The console script: :func:`main`, then an exit that skips the interpreter's teardown once the output is
    flushed (XLA freeing every loaded executable at exit took ~0.6 s of a ~5 s warm ``jaxocp solve r3m2``).
    An exception (``--debug``) still unwinds and prints its traceback as usual."""
    code = main()
    executables.write_manifest()  # what the next run of this command prefetches
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
