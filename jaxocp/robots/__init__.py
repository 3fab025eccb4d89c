"""Robot presets: MJCF files shipped in ``mjcf/`` and the paper's problems."""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
from pathlib import Path

from jaxocp.dynamics import from_mjcf, r3m2_reference
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem


def mjcf_dir() -> Path:
    """Folder of the shipped MJCF models: the package data ``jaxocp.mjcf`` (``$JAXOCP_MJCF_DIR`` overrides)."""
    if os.environ.get("JAXOCP_MJCF_DIR"):
        return Path(os.environ["JAXOCP_MJCF_DIR"])
    return Path(str(importlib.resources.files("jaxocp.mjcf")))


def mjcf_path(name: str) -> Path:
    """Path of a shipped MJCF model by stem (e.g. ``manutec_r3m2``)."""
    folder = mjcf_dir()
    path = folder / f"{name}.xml"
    if not path.is_file():
        available = sorted(p.stem for p in folder.glob("*.xml"))
        raise JaxocpInputError(f"no shipped MJCF model {name!r} in {folder}; available: {available}")
    return path


def _r3m2(nodes: int, load_kg: float, dynamics: str, **overrides):
    path = mjcf_path("manutec_r3m2")
    makers = {
        "mjx": lambda: from_mjcf(path),
        "ref": lambda: r3m2_reference(mjcf_path=path),
        "fmu": lambda: _fmu_dynamics("r3m2", _dynamics_cache(("r3m2", "mjx"), lambda: from_mjcf(path))),
    }
    dyn = _dynamics_cache(("r3m2", dynamics), lambda: _as_preset("r3m2", dynamics, makers[dynamics]()))
    task = {"q0": [0.0, -1.5, 0.0], "qf": [1.0, -1.95, 1.0]}
    task.update({k: v for k, v in overrides.items() if v is not None})
    return TimeOptimalProblem(dynamics=dyn, nodes=nodes, load_kg=load_kg, name="r3m2", **task)


def _six_axis(model: str, name: str, q0, qf):
    def make(nodes: int, load_kg: float, dynamics: str, **overrides):
        dyn = _dynamics_cache((model, dynamics), lambda: _as_preset(name, dynamics, from_mjcf(mjcf_path(model))))
        task = {"q0": q0, "qf": qf}
        task.update({k: v for k, v in overrides.items() if v is not None})
        return TimeOptimalProblem(dynamics=dyn, nodes=nodes, load_kg=load_kg, name=name, **task)

    return make


def _fmu_dynamics(robot: str, template):
    """The robot's FMU (built from its tabulated data into the FMU cache if missing) as the RHS."""
    from jaxocp.dynamics.fmu import fmu_dynamics
    from jaxocp.fmu import build_fmu
    from jaxocp.fmu.builder import default_fmu_path

    table = table_of(robot)
    path = default_fmu_path(table)
    if not path.is_file():
        build_fmu(table, path)
    return fmu_dynamics(path, template)


_DYNAMICS: dict = {}


def _dynamics_cache(key, make):
    """One Dynamics object per (robot, kind) per process, so compiled node functions are reused."""
    if key not in _DYNAMICS:
        _DYNAMICS[key] = make()
    return _DYNAMICS[key]


def _as_preset(robot: str, kind: str, dyn):
    """The preset's model, labelled with where it comes from (so a saved solution can rebuild it)."""
    return dataclasses.replace(dyn, source={"preset": robot, "dynamics": kind})


R3M1_TASK = ([0.0, -1.5, 0.0, 0.0, 0.0, 0.0], [1.0, -1.95, 1.0, 0.5, 1.0, 0.5])  # paper Table A2
ROCR6_TASK = ([0.0] * 6, [1.07, 0.26, 0.52, 0.78, 1.57, 0.0])  # paper Table A4

PRESETS = {
    "r3m2": (_r3m2, ("mjx", "ref", "fmu"), "Manutec r3, 3 axes (R3M2), paper Table 1: von Stryk's minimum-time task"),
    "r3m1": (
        _six_axis("manutec_r3m1_msl", "r3m1", *R3M1_TASK),
        ("mjx",),
        "Manutec r3, 6 axes (R3M1), paper Table 2 / A2, MSL RobotR3 geometry (default: matches Table 2)",
    ),
    "r3m1-r3": (
        _six_axis("manutec_r3m1_r3", "r3m1-r3", *R3M1_TASK),
        ("mjx",),
        "Manutec r3, 6 axes, Otter's original r3 geometry (the other candidate; t_f 5-7 % above Table 2)",
    ),
    "rocr6": (_six_axis("rocr6", "rocr6", *ROCR6_TASK), ("mjx",), "ROCR6, paper Tables 3, A3, A4 (currents in A)"),
}


_TABLE_OF = {"r3m2": "manutec_r3m2", "r3m1": "manutec_r3m1_msl", "r3m1-r3": "manutec_r3m1_r3", "rocr6": "rocr6"}


def model_of(robot: str) -> str:
    """The stem of the shipped MJCF file behind a preset."""
    if robot not in _TABLE_OF:
        raise JaxocpInputError(f"unknown robot {robot!r}; available: {sorted(_TABLE_OF)}")
    return _TABLE_OF[robot]


def table_of(robot: str):
    """The tabulated source data (:class:`~jaxocp.robots.tables.RobotTable`) behind a preset."""
    from jaxocp.robots.tables import ALL_TABLES

    if robot not in _TABLE_OF:
        raise JaxocpInputError(f"unknown robot {robot!r}; available: {sorted(_TABLE_OF)}")
    return ALL_TABLES[_TABLE_OF[robot]]


def preset(robot: str, nodes: int = 20, load_kg: float = 0.0, dynamics: str = "mjx", **overrides):
    """The paper's problem for ``robot`` as a :class:`~jaxocp.problem.TimeOptimalProblem`.

    Args:
      robot: one of :data:`PRESETS` ("r3m2").
      nodes: number of LGL points.
      load_kg: payload mass (kg).
      dynamics: "mjx" (MuJoCo MJX on the shipped MJCF), "ref" (closed form, where the robot has one) or "fmu"
        (an FMU built from the tabulated data, finite-difference derivatives: the paper's method).
      overrides: q0, qf, qd0, qdf, q_max, qd_max, u_max, tf_bounds, tf_guess (None keeps the preset's).
    """
    if robot not in PRESETS:
        raise JaxocpInputError(f"unknown robot {robot!r}; available: {sorted(PRESETS)}")
    make, kinds, _ = PRESETS[robot]
    if dynamics not in kinds:
        raise JaxocpInputError(f"dynamics for {robot} must be one of {list(kinds)}, got {dynamics!r}")
    return make(nodes, load_kg, dynamics, **overrides)
