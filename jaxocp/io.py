"""Files a user keeps: ``solution.json`` (the problem in full, how it was solved, what it achieved, versions) and
``trajectory.csv`` (the exported trajectory at a controller's rate). :func:`read_solution_record` reads the JSON
back (:func:`jaxocp.load_solution` turns it into a :class:`~jaxocp.solution.Solution` with the same arrays, usable
as a warm start). The functions here take a solution and read its attributes; they import no solution type."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import warnings
from pathlib import Path

from jaxocp._version import __version__
from jaxocp.dynamics.mjx import from_mjcf, with_changes
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.robots import preset
from jaxocp.trajectory import export_times, sample

import numpy as np

FORMAT = "jaxocp.solution/1"


def versions() -> dict[str, str]:
    """Versions of jaxocp and what it ran on."""
    import importlib.metadata as md

    out = {"jaxocp": __version__, "python": platform.python_version()}
    for dist in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy", "cyipopt-wheels", "jaxopt"):
        try:
            out[dist] = md.version(dist)
        except md.PackageNotFoundError:
            out[dist] = None
    try:
        import cyipopt

        out["ipopt"] = ".".join(str(v) for v in cyipopt.IPOPT_VERSION)
    except (ImportError, AttributeError):
        out["ipopt"] = None
    return out


def machine() -> dict:
    import jax

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "device": str(jax.devices()[0]),
    }


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def problem_record(prob) -> dict:
    """Everything needed to rebuild the problem: the model's source and every field (units as in the problem)."""
    dyn = prob.dynamics
    source = dict(dyn.source)
    if "mjcf" in source and Path(source["mjcf"]).is_file():
        source["mjcf_sha256"] = file_sha256(source["mjcf"])
    return {
        "source": source,
        "name": prob.name,
        "model": dyn.name,
        "dynamics": dyn.kind,
        "nodes": prob.nodes,
        "q0": prob.q0.tolist(),
        "qf": prob.qf.tolist(),
        "qd0": prob.qd0.tolist(),
        "qdf": prob.qdf.tolist(),
        "q_bounds": prob.q_bounds.tolist(),
        "qd_bounds": prob.qd_bounds.tolist(),
        "u_bounds": prob.u_bounds.tolist(),
        "load_kg": prob.load_kg,
        "tf_bounds": list(prob.tf_bounds),
        "tf_guess": prob.tf_guess,
        "effort_weight": prob.effort_weight,
        "jerk_max": None if prob.jerk_max is None else prob.jerk_max.tolist(),
        "udot_max": None if prob.udot_max is None else prob.udot_max.tolist(),
        "mesh": None if prob.mesh is None else prob.mesh.to_dict(),
        "via": [w.to_dict() for w in prob.via],
        "collision": None if prob.collision is None else prob.collision.settings(),
        "joint_names": list(dyn.joint_names),
        "actuator_names": list(dyn.actuator_names),
    }


def solution_record(sol) -> dict:
    """The JSON object :func:`save_solution` writes."""
    rec = {"format": FORMAT, "problem": problem_record(sol.problem), **sol.to_dict(arrays=True)}
    rec["solver_options"] = sol.options
    rec["z"] = np.asarray(sol.z).tolist()
    rec["multipliers"] = None if sol.multipliers is None else np.asarray(sol.multipliers).tolist()
    rec["phase1_z"] = None if sol.phase1_z is None else np.asarray(sol.phase1_z).tolist()
    rec["verification"] = {
        "max_defect": sol.max_defect,
        "max_bound_violation": sol.max_bound_violation,
        "boundary_error": sol.verification.boundary_error,
    }
    rec["versions"] = versions()
    rec["machine"] = machine()
    return rec


def save_solution(sol, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(solution_record(sol), indent=1))
    return path


def rebuild_problem(rec: dict) -> TimeOptimalProblem:
    """The :class:`~jaxocp.problem.TimeOptimalProblem` of a problem record."""
    src = rec.get("source") or {}
    fields = {
        "nodes": rec["nodes"],
        "q0": rec["q0"],
        "qf": rec["qf"],
        "qd0": rec["qd0"],
        "qdf": rec["qdf"],
        "q_bounds": rec["q_bounds"],
        "qd_bounds": rec["qd_bounds"],
        "u_bounds": rec["u_bounds"],
        "load_kg": rec["load_kg"],
        "tf_bounds": tuple(rec["tf_bounds"]),
        "tf_guess": rec["tf_guess"],
        "effort_weight": rec["effort_weight"],
        "jerk_max": rec.get("jerk_max"),
        "udot_max": rec.get("udot_max"),
        "mesh": rec.get("mesh"),
        "via": [
            {"q": w["q"], "qd": w.get("qd"), "stop": w.get("mode") == "stop", "dwell_s": w.get("dwell_s", 0.0)}
            for w in rec.get("via") or ()
        ],
        "name": rec["name"],
        "collision": rec.get("collision") or False,  # records from before collision avoidance: none
    }
    if "preset" in src:
        base = preset(src["preset"], nodes=rec["nodes"], dynamics=src.get("dynamics", "mjx"))
        if src.get("changes"):
            fields["dynamics"] = with_changes(base.dynamics, src["changes"])
        return base.replace(**fields)
    if "mjcf" in src:
        path = Path(src["mjcf"])
        if not path.is_file():
            raise JaxocpInputError(f"the solution's model file {path} is missing")
        if src.get("mjcf_sha256") and file_sha256(path) != src["mjcf_sha256"]:
            warnings.warn(f"{path} changed since the solution was saved (sha256 differs)", stacklevel=3)
        lock = tuple(src.get("lock") or ())
        dyn = from_mjcf(path, payload_body=src.get("payload_body"), lock=lock, changes=src.get("changes"))
        return TimeOptimalProblem(dynamics=dyn, **fields)
    raise JaxocpInputError("the solution file names no model source (a preset or an MJCF file)")


def read_solution_record(path: str | Path) -> tuple[dict, TimeOptimalProblem]:
    """The record of a ``solution.json`` written by :func:`save_solution` and its problem, rebuilt."""
    path = Path(path)
    try:
        rec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise JaxocpInputError(f"cannot read solution file {path}: {exc}") from None
    if rec.get("format") != FORMAT:
        raise JaxocpInputError(f"{path} is not a jaxocp solution file (format {rec.get('format')!r}, need {FORMAT!r})")
    return rec, rebuild_problem(rec["problem"])


def csv_columns(sol) -> list[str]:
    dyn = sol.problem.dynamics
    cols = ["t"]
    for key in ("q", "qd", "qdd"):
        cols += [f"{key}_{j}" for j in dyn.joint_names]
    cols += [f"u_{a}" for a in dyn.actuator_names]
    cols += [f"tau_{j}" for j in dyn.joint_names]
    return cols


def write_csv(sol, path: str | Path, rate_hz: float = 1000.0, interp: str = "auto") -> Path:
    """The trajectory at ``rate_hz`` (samples at k / rate_hz, at every waypoint and at t_f) as CSV with a header
    row; columns:
    t (s), q (rad), qd (rad/s), qdd (rad/s^2) per joint, u per actuator, tau (N m) per joint."""
    s = sample(sol, export_times(sol, rate_hz), interp)
    table = np.concatenate([s["t"][:, None], s["q"], s["qd"], s["qdd"], s["u"], s["tau"]], axis=1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, table, delimiter=",", header=",".join(csv_columns(sol)), comments="", fmt="%.17g")
    return path


ROS2_MESSAGE = "trajectory_msgs/msg/JointTrajectory"


def ros2_trajectory(sol, rate_hz: float = 1000.0, interp: str = "auto") -> dict:
    """The exported trajectory as a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` message (a plain dict): the
    joint names, and per sample (the CSV's: k / rate_hz, every waypoint, t_f) positions (rad), velocities
    (rad/s), accelerations (rad/s^2), effort (the joint torques, N m) and ``time_from_start`` (sec, nanosec)."""
    s = sample(sol, export_times(sol, rate_hz), interp)
    points = []
    for k, t in enumerate(s["t"]):
        sec = int(np.floor(t))
        nanosec = min(int(round((t - sec) * 1e9)), 999_999_999)
        points.append(
            {
                "positions": s["q"][k].tolist(),
                "velocities": s["qd"][k].tolist(),
                "accelerations": s["qdd"][k].tolist(),
                "effort": s["tau"][k].tolist(),
                "time_from_start": {"sec": sec, "nanosec": nanosec},
            }
        )
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(sol.problem.dynamics.joint_names),
        "points": points,
    }


def write_ros2_trajectory(sol, path: str | Path, rate_hz: float = 1000.0, interp: str = "auto") -> Path:
    """Write :func:`ros2_trajectory` as YAML (what ``ros2 topic pub TOPIC trajectory_msgs/msg/JointTrajectory
    "$(cat trajectory.yaml)"`` and a ``joint_trajectory_controller`` accept); floats at full precision."""
    import yaml

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(ros2_trajectory(sol, rate_hz, interp), sort_keys=False, default_flow_style=None))
    return path


def read_ros2_trajectory(path: str | Path) -> dict:
    """A ``trajectory.yaml`` read back (the message as a dict)."""
    import yaml

    return yaml.safe_load(Path(path).read_text())


def read_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    """(column names, rows) of a trajectory CSV."""
    path = Path(path)
    with path.open() as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
